"""The import direction of the layers (README "Architecture", DESIGN.md "Data flow").

Every import in ``noisekit`` and ``flowdata`` (top level, inside functions, relative or
absolute) is resolved to the module it names and checked against the layer table below: a
module may import its own layer and the ones below it, never a higher one, and ``flowdata``
imports nothing of ``noisekit``. The checker is a plain function of a source tree, so the
second test plants violations in a copy of the tree and sees each of them reported.
``reprokit`` (the environment fingerprint and tolerant comparison of stored tables) lies
below both packages and imports neither. Within ``flowdata`` the sub-packages are layers too
(``FLOWDATA_LAYERS``): the boundary integrals, then the vessels and the 3D room, then the
datasets, then the features, figures and command line.
"""

from __future__ import annotations

import ast
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

#: Layers, bottom up. ``flowdata`` is a separate package that noisekit's studies read.
LAYERS = ("foundation", "sensor", "estimation", "study", "report", "top")
FOUNDATION = {"noisekit.validation"}
#: What each layer may import besides the layers below it and itself.
EXTRA = {"study": {"flowdata"}, "report": {"flowdata"}, "top": {"flowdata"}}
#: flowdata's layers, bottom up (a rank each; equal ranks may not import each other).
FLOWDATA_LAYERS = {"bie": 0, "vessels": 1, "sphere": 1, "datasets": 2}


def flowdata_layer(module: str) -> str:
    """The sub-package of a flowdata module ("top" for the facade, features, figures, CLI)."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in FLOWDATA_LAYERS else "top"


def flowdata_ok(own: str, other: str) -> bool:
    a, b = flowdata_layer(own), flowdata_layer(other)
    rank = {**FLOWDATA_LAYERS, "top": 3}
    return a == b or rank[b] < rank[a] or other in ("flowdata", "flowdata.__version__")


def layer_of(module: str) -> str | None:
    """The layer of a noisekit module name, "flowdata" for flowdata, "reprokit" for
    reprokit, None for others."""
    parts = module.split(".")
    if parts[0] in ("flowdata", "reprokit"):
        return parts[0]
    if parts[0] != "noisekit":
        return None
    if any(module == f or module.startswith(f + ".") for f in FOUNDATION):
        return "foundation"
    if len(parts) >= 2 and parts[1] in LAYERS[1:5]:
        return parts[1]
    return "top"  # noisekit itself (the facade), noisekit.cli


def imported_modules(path: Path, module: str, is_package: bool):
    """(line, module name) of every import statement in the file, relative ones resolved."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module.split(".") if is_package else module.split(".")[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module
            yield node.lineno, target
            for alias in node.names:  # "from . import x" may name a submodule x
                yield node.lineno, f"{target}.{alias.name}"


def violations(root: Path) -> list[str]:
    """Every import in ``root``/noisekit, flowdata and reprokit that breaks the layer
    table."""
    found = []
    for path in [p for package in ("noisekit", "flowdata", "reprokit")
                 for p in sorted((root / package).rglob("*.py"))]:
        rel = path.relative_to(root).with_suffix("")
        parts = list(rel.parts)
        is_package = parts[-1] == "__init__"
        module = ".".join(parts[:-1] if is_package else parts)
        own = layer_of(module)
        reported = set()  # one report per import statement
        for line, target in imported_modules(path, module, is_package):
            other = layer_of(target)
            if own == other == "flowdata" and line not in reported \
                    and not flowdata_ok(module, target):
                reported.add(line)
                found.append(f"{rel}.py:{line}: {module} ({flowdata_layer(module)}) imports "
                             f"{target} ({flowdata_layer(target)})")
                continue
            if other is None or other == own or line in reported:
                continue
            if other == "reprokit":
                ok = True  # below every package
            elif own == "reprokit":
                ok = False  # imports neither flowdata nor noisekit
            elif own == "flowdata":
                ok = False  # flowdata imports nothing of noisekit
            elif other == "flowdata":
                ok = "flowdata" in EXTRA.get(own, set())
            else:
                ok = LAYERS.index(other) <= LAYERS.index(own)
            if not ok:
                reported.add(line)
                found.append(f"{rel}.py:{line}: {module} ({own}) imports {target} ({other})")
    return found


def test_no_module_imports_a_higher_layer():
    assert violations(ROOT) == []


def test_every_layer_is_a_package_and_holds_modules():
    for layer in LAYERS[1:5]:
        pkg = ROOT / "noisekit" / layer
        assert (pkg / "__init__.py").exists()
        assert len(list(pkg.glob("*.py"))) >= 3
    loose = {p.stem for p in (ROOT / "noisekit").glob("*.py")}
    assert loose == {"__init__", "__main__", "cli"} | {m.split(".")[1] for m in FOUNDATION}


@pytest.mark.parametrize("where, line, layer", [
    ("noisekit/sensor/theory.py", "from ..study.sweep import run_sweep", "study"),
    ("noisekit/estimation/fourier.py", "from noisekit.report import tables", "report"),
    ("noisekit/study/montecarlo.py", "from ..cli import main", "top"),
    ("noisekit/sensor/design.py", "import flowdata", "flowdata"),
    ("noisekit/validation.py", "from .sensor import design", "sensor"),
    ("flowdata/bie/solver.py", "from noisekit.sensor.design import Fluid", "sensor"),
    ("flowdata/bie/geometry.py", "from flowdata.vessels.straight import RADIUS", "vessels"),
    ("flowdata/vessels/scene.py", "from flowdata.datasets.store import sha256_file",
     "datasets"),
    ("flowdata/datasets/sampling.py", "from flowdata.cli import main", "top"),
    ("flowdata/vessels/straight.py", "from flowdata.sphere import x", "sphere"),
    ("reprokit/compare.py", "import flowdata", "flowdata"),
    ("reprokit/environment.py", "from noisekit.sensor import design", "sensor"),
])
def test_a_planted_violation_is_reported(tmp_path, where, line, layer):
    for package in ("noisekit", "flowdata", "reprokit"):
        shutil.copytree(ROOT / package, tmp_path / package,
                        ignore=shutil.ignore_patterns("__pycache__", "data"))
    target = tmp_path / where
    # inside a function, where a deferred import hides from a glance at the top of the file
    target.write_text(target.read_text() + f"\n\ndef _planted():\n    {line}\n")
    found = violations(tmp_path)
    assert len(found) == 1 and where in found[0] and f"({layer})" in found[0], found


@pytest.mark.parametrize("package", ["noisekit/sensor", "noisekit/estimation", "noisekit/study",
                                     "noisekit/report", "flowdata/bie", "flowdata/vessels",
                                     "flowdata/datasets", "flowdata/datasets/scenarios",
                                     "reprokit"])
def test_every_package_docstring_names_its_modules(package):
    """A reader finds every module of a package from its docstring."""
    folder = ROOT / package
    doc = ast.get_docstring(ast.parse((folder / "__init__.py").read_text())) or ""
    modules = sorted(p.stem for p in folder.glob("*.py") if p.stem != "__init__")
    modules += sorted(p.name for p in folder.iterdir()
                      if p.is_dir() and (p / "__init__.py").exists())
    missing = [m for m in modules if f"``{m}``" not in doc and f"reprokit.{m}`" not in doc]
    assert missing == [], f"{package}/__init__.py does not name {missing}"


def test_flowdata_has_no_import_circle():
    """No chain of imports (at any depth of the code) leads from a flowdata module back to
    itself; a package's ``__init__`` counts only through the names it imports."""
    graph = {}
    for path in sorted((ROOT / "flowdata").rglob("*.py")):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        module = ".".join(parts[:-1] if is_package else parts)
        graph[module] = {t for _, t in imported_modules(path, module, is_package)}
    graph = {m: {t for t in ts if t in graph and t != m and not m.startswith(t + ".")}
             for m, ts in graph.items()}  # "from flowdata import __version__" is no edge

    def cycle_from(start):
        stack, seen = [(start, [start])], set()
        while stack:
            node, path = stack.pop()
            for nxt in graph[node]:
                if nxt == start:
                    return path + [start]
                if nxt not in seen:
                    seen.add(nxt)
                    stack.append((nxt, path + [nxt]))
        return None

    circles = [c for m in graph if (c := cycle_from(m))]
    assert circles == [], circles[:3]
