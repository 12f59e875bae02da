"""The console scripts' first step: a command line loaded so that Ctrl-C while it loads is
one line too.

A command's module imports numpy, numba, scipy and pandas before its ``main`` runs (2 to 7
s on a slow machine); a Ctrl-C then printed Python's traceback of the import. :func:`start`
imports the module itself: an interruption there is the line ``<label>: interrupted
(Ctrl-C) while starting; nothing was done`` and exit status 130, as within the command
(:func:`reprokit.cli.run_command`).
"""

from __future__ import annotations

import sys
from importlib import import_module

__all__ = ["start"]


def start(module: str, label: str, argv=None) -> int:
    """Import ``module`` (a command line with a ``main(argv)``) and return ``main(argv)``;
    ``label`` names the command in the line of an interruption during the import."""
    try:
        command = import_module(module)
    except KeyboardInterrupt:
        print(f"{label}: interrupted (Ctrl-C) while starting; nothing was done",
              file=sys.stderr, flush=True)
        return 130
    return command.main(argv)
