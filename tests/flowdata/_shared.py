"""What the flowdata tests share: a cheap resolution, strict JSON and the CLI's one-line
error rule."""

import json

import flowdata
from flowdata.cli import main

#: About 0.1 s a solve (32 robot nodes, coarse walls): for pipeline and fault tests, whose
#: claims (resume, keys, worker independence) do not depend on the resolution.
CHEAP = flowdata.Resolution(n_robot=32, grading=1.2, h_max_over_d=1.5, n_gl=8,
                            length_over_d=3.0)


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
