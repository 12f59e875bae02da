"""The README's Python examples run as written (one process, in order, from an empty folder):
an example that names a moved or renamed function fails here."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def python_examples() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), re.S)


def test_the_readme_has_python_examples():
    examples = python_examples()
    assert len(examples) >= 4
    assert any("run_sweep" in e for e in examples)


def test_the_readme_python_examples_run(tmp_path):
    script = "\n\n".join(python_examples())
    run = subprocess.run([sys.executable, "-c", script], cwd=tmp_path, capture_output=True,
                         text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    assert list(tmp_path.iterdir()) == []  # the examples write nothing
