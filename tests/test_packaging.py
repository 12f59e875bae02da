"""A non-editable install carries every stored file: the package-data globs of
pyproject.toml match each data file that git tracks under flowdata/data/ (a wheel once left
out the five stored scenarios, so `noisekit scenarios` found none), and the packages found
include reprokit."""

import fnmatch
import subprocess
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]


def test_package_data_covers_every_tracked_data_file():
    try:
        tracked = subprocess.run(["git", "ls-files", "flowdata/data"], cwd=ROOT, check=True,
                                 capture_output=True, text=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    # the files each glob selects, as setuptools expands it (a * does not cross a folder)
    selected = {p.relative_to(ROOT).as_posix() for g in _config()["package-data"]["flowdata"]
                for p in (ROOT / "flowdata").glob(g)}
    assert tracked, "no stored data tracked"
    missing = [f for f in tracked if f not in selected]
    assert missing == [], f"left out of the wheel: {missing}"
    assert any("scenarios/" in f for f in tracked)


def test_every_package_is_included():
    include = _config()["packages"]["find"]["include"]
    for package in ("noisekit", "flowdata", "reprokit"):
        assert any(fnmatch.fnmatch(package, g) for g in include), package


def _tracked(prefix: str) -> list[str]:
    try:
        return subprocess.run(["git", "ls-files", prefix], cwd=ROOT, check=True,
                              capture_output=True, text=True).stdout.split()
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """The wheel built (``pip wheel``, isolated build) from a copy of the tracked files, so
    that no stale build folder of the checkout leaks into it and nothing is written there."""
    import shutil
    import sys

    src = tmp_path_factory.mktemp("src")
    for name in _tracked("."):
        if (ROOT / name).is_file():
            (src / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / name, src / name)
    out = tmp_path_factory.mktemp("wheel")
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", str(src), "--no-deps",
                          "-q", "-w", str(out)], capture_output=True, text=True)
    if run.returncode != 0:
        pytest.skip(f"cannot build a wheel here: {run.stderr[-500:]}")
    (found,) = out.glob("noisekit-*.whl")
    return found


def test_the_wheel_carries_every_stored_file_byte_for_byte(wheel):
    import hashlib
    import zipfile

    with zipfile.ZipFile(wheel) as z:
        inside = {n: hashlib.sha256(z.read(n)).hexdigest() for n in z.namelist()
                  if n.startswith("flowdata/data/")}
        modules = {n for n in z.namelist() if n.endswith(".py")}
    stored = {n: hashlib.sha256((ROOT / n).read_bytes()).hexdigest()
              for n in _tracked("flowdata/data")}
    assert inside == stored
    tracked_py = {n for n in _tracked(".") if n.endswith(".py")
                  and n.startswith(("noisekit/", "flowdata/", "reprokit/"))}
    assert modules == tracked_py  # every module, and no stale one


@pytest.mark.slow  # about 2 min: a fresh virtual environment (python3 -m pytest -m slow)
def test_an_installed_wheel_finds_its_data_and_writes_nothing(wheel, tmp_path):
    """Installed without -e into a fresh environment, `noisekit scenarios --json` run from
    an empty folder finds all five scenarios, and writes nothing in the folder or inside
    the installed package; `flowdata info` verifies the stored set."""
    import json
    import os
    import sys

    env_dir = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(env_dir)], check=True)
    py = env_dir / "bin" / "python"
    subprocess.run([str(py), "-m", "pip", "install", "-q", str(wheel)], check=True,
                   capture_output=True)
    site = Path(subprocess.run([str(py), "-c", "import noisekit, pathlib; "
                                "print(pathlib.Path(noisekit.__file__).parents[1])"],
                               check=True, capture_output=True, text=True).stdout.strip())

    def listing():
        return sorted(str(p.relative_to(site)) for p in site.rglob("*")
                      if p.parts[len(site.parts)].split("-")[0] in
                      ("noisekit", "flowdata", "reprokit"))

    before = listing()
    work = tmp_path / "empty"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["NOISEKIT_CACHE_DIR"] = str(tmp_path / "user-cache")
    run = subprocess.run([str(env_dir / "bin" / "noisekit"), "scenarios", "--json"], cwd=work,
                         env=env, capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    found = json.loads(run.stdout)
    assert found["missing"] == {}, found["missing"]  # a wheel without them listed all five
    assert {r["scenario"] for r in found["comparison"]} == {"ellipse", "cells", "group"}
    assert found["locomotion"]
    info = subprocess.run([str(env_dir / "bin" / "flowdata"), "info", "--json"], cwd=work,
                          env=env, capture_output=True, text=True)
    assert info.returncode == 0, info.stderr
    assert list(work.iterdir()) == []
    assert listing() == before
