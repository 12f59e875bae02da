"""The numerical environment: what, besides the seed, sets the last bits of a result.

A float computed by the same code from the same inputs can differ in its last bits between
machines: the BLAS library picks a kernel for the processor (or the one that
``OPENBLAS_CORETYPE`` names), and each kernel sums in its own order; numpy, scipy and numba
releases change their own kernels. :func:`numerical_environment` records those facts, read
from the loaded libraries with ``threadpoolctl`` (the BLAS library, its version and the
kernel it runs), so that a stored table says where it was made. Two environments with equal
fingerprints (:func:`same_environment`) give bit-identical results; between others, results
agree to the tolerance that their arithmetic allows, never bit for bit.
"""

from __future__ import annotations

import platform
import sys
from importlib import metadata

__all__ = ["numerical_environment", "same_environment", "describe"]

#: Packages whose release changes floating-point results.
PACKAGES = ("numpy", "scipy", "numba", "pandas", "pyarrow")


def _version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def _blas() -> list[dict]:
    """The BLAS libraries loaded in this process (numpy's and scipy's), each with its
    library, version, kernel ("architecture") and thread layer, sorted; loading
    ``scipy.linalg`` first, so that its library is among them."""
    try:
        import numpy  # noqa: F401 - loads numpy's BLAS
        import scipy.linalg  # noqa: F401 - loads scipy's BLAS
        from threadpoolctl import threadpool_info
    except ImportError:  # threadpoolctl is a dependency; without it, say so
        return [{"error": "threadpoolctl not installed"}]
    libs = []
    for info in threadpool_info():
        if info.get("user_api") != "blas":
            continue
        libs.append({"library": info.get("internal_api"), "prefix": info.get("prefix"),
                     "version": info.get("version"),
                     "kernel": info.get("architecture"),
                     "threading": info.get("threading_layer")})
    return sorted(libs, key=lambda d: tuple(str(v) for v in d.values()))


def numerical_environment() -> dict:
    """The fingerprint of this process's numerical environment (a JSON-able dict): the
    processor's architecture, Python's and each of ``PACKAGES``' versions, and the loaded
    BLAS libraries with their kernels."""
    return {"machine": platform.machine(),
            "python": ".".join(map(str, sys.version_info[:3])),
            "packages": {name: _version(name) for name in PACKAGES},
            "blas": _blas()}


def same_environment(recorded, current: dict | None = None) -> bool:
    """Whether ``recorded`` (a fingerprint read from a sidecar, or None where the file has
    none) equals ``current`` (default: this process's): only then are bit-identical results
    to be expected."""
    if not isinstance(recorded, dict):
        return False
    return recorded == (current if current is not None else numerical_environment())


def describe(env) -> str:
    """A one-line account of a fingerprint, for messages: the BLAS kernels and the
    library versions, or that the file records none."""
    if not isinstance(env, dict):
        return "an unrecorded environment (the file has no fingerprint)"
    blas = ", ".join(f"{b.get('library')} {b.get('version')} kernel {b.get('kernel')}"
                     for b in env.get("blas", [])) or "no BLAS"
    pk = ", ".join(f"{k} {v}" for k, v in sorted(env.get("packages", {}).items()) if v)
    return f"{env.get('machine')}, {blas}; {pk}"
