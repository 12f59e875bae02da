"""``python -m flowdata`` and the ``flowdata`` console script: :mod:`flowdata.cli`, loaded by
:func:`reprokit.console.start` (a Ctrl-C while it loads is one line, exit status 130)."""

from reprokit.console import start


def main(argv=None) -> int:
    return start("flowdata.cli", "flowdata", argv)


if __name__ == "__main__":
    raise SystemExit(main())
