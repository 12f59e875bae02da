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
