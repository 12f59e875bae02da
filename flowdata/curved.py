"""``python -m flowdata.curved [OUT_DIR] [WORKERS]``: an alias of
``flowdata scenario curved [--out OUT_DIR] [--workers WORKERS]``, which computes (or resumes)
scenario (a), the robot carried through the curved vessel, by the plan of
``flowdata.curved_plan``; kept because the benchmark records name it.
"""

from __future__ import annotations

import sys

__all__ = ["main"]


def main(argv=None) -> int:
    """Run ``flowdata scenario curved`` with the positional ``[OUT_DIR] [WORKERS]``; returns
    the command's exit status."""
    from .cli import main as cli_main

    args = list(sys.argv[1:] if argv is None else argv)
    opts = ["--out", args[0]] if args else []
    opts += ["--workers", *args[1:]] if len(args) > 1 else []
    return cli_main(["scenario", "curved", *opts])


if __name__ == "__main__":  # pragma: no cover - python -m flowdata.curved
    sys.exit(main())
