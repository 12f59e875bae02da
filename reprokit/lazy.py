"""A package's public names imported from their modules on first use (PEP 562).

``import noisekit`` loaded numba, scipy.stats and pandas for every exported name (3.7 s);
every spawned worker imports its package before the module of its task. With
:func:`lazy_exports` the package module binds its ``__getattr__`` and ``__dir__``: a name is
imported when first read and bound in the package, so later reads cost nothing; ``__all__``
and ``from package import *`` are unchanged.
"""

from __future__ import annotations

import sys
from collections.abc import Callable
from importlib import import_module

__all__ = ["lazy_exports"]


def lazy_exports(package: str, exports: dict[str, str]) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for the package named ``package`` whose name ``n`` lives
    in the module ``exports[n]`` (relative to the package, for example ``".study.flow"``)."""

    def __getattr__(name: str):
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(import_module(module, package), name)
        setattr(sys.modules[package], name, value)  # later reads skip this function
        return value

    def __dir__() -> list[str]:
        names = vars(sys.modules[package])
        return sorted(set(names) | set(names.get("__all__", ())))

    return __getattr__, __dir__
