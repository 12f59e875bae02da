"""Command-line interface of flowdata (placeholder until the solver lands)."""

import sys


def main(argv=None) -> int:
    print("flowdata: the Stokes solver has not landed yet", file=sys.stderr)
    return 2
