"""What the flowdata command-line tests share: strict JSON and the one-line error rule."""

import json

from flowdata.cli import main


def strict_json(text):
    """Parse JSON refusing NaN / Infinity (Python's json accepts them by default)."""
    def bad(c):
        raise AssertionError(f"non-standard JSON constant {c}")

    return json.loads(text, parse_constant=bad)


def fails(capsys, argv, name):
    """argv exits 2 with one stderr line naming ``name``; with --json also one JSON error."""
    assert main(argv) == 2
    cap = capsys.readouterr()
    lines = cap.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("flowdata: error: ") and name in lines[0]
    assert "Traceback" not in cap.err and cap.out == ""
    assert main(argv + ["--json"]) == 2
    cap = capsys.readouterr()
    err = strict_json(cap.out)["error"]
    assert name in err and "\n" not in err
    return err
