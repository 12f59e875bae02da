"""``python -m noisekit`` and the ``noisekit`` console script: :mod:`noisekit.cli`, loaded by
:func:`reprokit.console.start` (a Ctrl-C while it loads is one line, exit status 130)."""

from reprokit.console import start


def main(argv=None) -> int:
    return start("noisekit.cli", "noisekit", argv)


if __name__ == "__main__":
    raise SystemExit(main())
