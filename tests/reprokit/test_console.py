"""The console scripts load their command line through ``reprokit.console.start``: a Ctrl-C
during the 2-7 s of imports is one line and exit status 130, not a traceback (issue 20)."""

import subprocess
import sys

import pytest

import reprokit.console as console


def test_an_interruption_while_loading_is_one_line_and_status_130(monkeypatch, capsys):
    def interrupted(name):
        raise KeyboardInterrupt

    monkeypatch.setattr(console, "import_module", interrupted)
    assert console.start("noisekit.cli", "noisekit") == 130
    err = capsys.readouterr().err
    assert err == "noisekit: interrupted (Ctrl-C) while starting; nothing was done\n"


@pytest.mark.parametrize("package", ["noisekit", "flowdata"])
def test_the_console_scripts_run_their_command_line(package):
    """``python -m PACKAGE`` (the console script's function) runs the package's CLI."""
    done = subprocess.run([sys.executable, "-m", package, "--help"], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 0 and done.stdout.startswith(f"usage: {package}")


def test_the_installed_entry_points_are_the_console_functions():
    import tomllib
    from pathlib import Path

    scripts = tomllib.loads((Path(__file__).parents[2] / "pyproject.toml").read_text())[
        "project"]["scripts"]
    assert scripts == {"noisekit": "noisekit.__main__:main", "flowdata": "flowdata.__main__:main"}
