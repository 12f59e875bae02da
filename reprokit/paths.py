"""Where the toolkit may write when the user named no folder: a per-user cache directory,
never the installed package (site-packages may be read-only, and a package that rewrites
its own data cannot be trusted).

* :func:`user_cache_dir`: ``$NOISEKIT_CACHE_DIR`` if set, else the platform's per-user cache
  folder for "noisekit" (``platformdirs``: ``~/.cache/noisekit`` on Linux).
* :func:`configure_numba_cache`: numba's on-disk cache of compiled kernels
  (``cache=True``) goes there too, unless ``NUMBA_CACHE_DIR`` is set; numba would otherwise
  write ``__pycache__`` files beside the installed sources.
"""

from __future__ import annotations

import os
from pathlib import Path

__all__ = ["CACHE_ENV", "user_cache_dir", "configure_numba_cache"]

#: Environment variable that overrides the per-user cache folder.
CACHE_ENV = "NOISEKIT_CACHE_DIR"


def user_cache_dir(*parts: str) -> Path:
    """The per-user cache folder (``$NOISEKIT_CACHE_DIR`` or the platform's), with ``parts``
    appended; not created here (a writer creates what it writes)."""
    base = os.environ.get(CACHE_ENV, "").strip()
    if not base:
        import platformdirs

        base = platformdirs.user_cache_dir("noisekit", appauthor=False)
    return Path(base).expanduser().joinpath(*parts)


def configure_numba_cache() -> None:
    """Send numba's kernel cache to ``user_cache_dir("numba")`` unless ``NUMBA_CACHE_DIR`` is
    set; effective only before numba is first imported (numba reads it once)."""
    if "NUMBA_CACHE_DIR" not in os.environ:
        os.environ["NUMBA_CACHE_DIR"] = str(user_cache_dir("numba"))
