"""Lazy exports (PEP 562): ``import noisekit`` loads none of the heavy libraries, and every
exported name still resolves to its module's object."""

import subprocess
import sys

import pytest

import flowdata.datasets.scenarios
import noisekit
import reprokit


@pytest.mark.parametrize("package", [noisekit, reprokit, flowdata.datasets.scenarios])
def test_every_exported_name_is_its_modules_object_and_listed(package):
    for name in package.__all__:
        value = getattr(package, name)
        assert name in dir(package)
        home = sys.modules[getattr(value, "__module__", package.__name__)]
        assert getattr(home, name, value) is value
    with pytest.raises(AttributeError, match="has no attribute 'no_such_name'"):
        _ = package.no_such_name


def test_importing_noisekit_loads_no_heavy_library():
    """A fresh interpreter: after ``import noisekit`` none of numba, scipy, pandas,
    matplotlib or statsmodels is in ``sys.modules`` (they were all loaded before)."""
    heavy = ["numba", "scipy", "pandas", "matplotlib", "statsmodels"]
    code = f"import sys, noisekit; print([m for m in {heavy!r} if m in sys.modules])"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout
    assert out.strip() == "[]"
