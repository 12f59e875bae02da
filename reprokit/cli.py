"""What the command lines of both packages (``flowdata``, ``noisekit``) share: the frame of
their ``main`` and the parser's reading of negative numbers.

* :func:`run_command`: runs a command's work. Within it SIGTERM stops the work as Ctrl-C
  does (:func:`reprokit.signals.stop_on_signals`); an interruption is one line on stderr,
  ``<label>: interrupted (Ctrl-C): <what is done and kept>; rerun to resume`` (with
  ``as_json`` also ``{"error": ...}`` on stdout), never a traceback, and exit status 128 +
  the signal number (130 for SIGINT, 143 for SIGTERM, as a shell reports a process ended by
  it). A closed stdout (``flowdata info | head -1``) ends it without a message, exit status
  141 (128 + SIGPIPE, what a shell reports for a tool ended by the closed pipe).
* :class:`ArgumentParser`: argparse's parser, taking ``-1e3``, ``-1e-1``, ``-.5``,
  ``-inf`` and comma lists such as ``-1e-3,2e-3`` for values, not options (argparse reads
  only ``-1`` and ``-1.5`` so, and answers "expected one argument" to ``--stress -1e3``).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
from collections.abc import Callable

from .signals import exit_status, interrupted, signals_ignored, stop_on_signals

__all__ = ["ArgumentParser", "run_command", "NEGATIVE_NUMBER", "CLOSED_PIPE_STATUS"]

#: Exit status of a command whose stdout was closed by its reader (128 + SIGPIPE).
CLOSED_PIPE_STATUS = 128 + 13
_NUMBER = r"(?:\d+\.?\d*(?:[eE][+-]?\d+)?|\.\d+(?:[eE][+-]?\d+)?|inf(?:inity)?|nan)"
#: A command-line word that is a negative number (or a comma list starting with one).
NEGATIVE_NUMBER = re.compile(rf"^-{_NUMBER}(?:,\s*[-+]?{_NUMBER})*$", re.IGNORECASE)


class ArgumentParser(argparse.ArgumentParser):
    """argparse's parser that reads a negative number in any notation (``NEGATIVE_NUMBER``)
    as a value. Its sub-parsers are of the same class (argparse's default)."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = NEGATIVE_NUMBER


def _stdout_to_devnull() -> None:
    """Point stdout at the null device, so that the interpreter's last flush at exit does
    not report the closed pipe again."""
    try:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, sys.stdout.fileno())
        os.close(fd)
    except (OSError, ValueError):  # no file descriptor (a captured stdout)
        pass


def run_command(body: Callable[[], int], label: str, as_json: bool = False) -> int:
    """Run ``body()`` (a command's work, returning its exit status) and return its exit
    status, with interruptions and a closed stdout as the module docstring says; ``label``
    begins the line (e.g. "noisekit design")."""
    try:
        try:
            with stop_on_signals():
                status = body()
                sys.stdout.flush()  # a closed pipe is found here, not at the interpreter's exit
            return status
        except KeyboardInterrupt as exc:
            with signals_ignored():
                line = f"{label}: {interrupted(exc)}"
                if as_json:
                    print(json.dumps({"error": line}), flush=True)
                print(line, file=sys.stderr, flush=True)
            return exit_status(exc)
    except BrokenPipeError:
        _stdout_to_devnull()
        return CLOSED_PIPE_STATUS
