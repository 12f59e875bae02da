"""Output paths checked before any work (presentation layer).

A command's pages, tables and figures are listed by their writers (``design_files``,
``reproduction_files``, ...); :func:`check_outputs` refuses, before anything is computed, an
output folder that cannot be written, a listed file whose name is taken by a folder (or
anything but a regular file) and a subfolder (``figures/``, the cache) whose name is taken by
a file, naming the option and the path the user gave.
"""

from __future__ import annotations

from pathlib import Path

from reprokit.files import check_output_files, check_output_folder

__all__ = ["check_outputs"]


def check_outputs(out, files=(), folders=(), name: str = "out") -> Path:
    """Return ``out`` as a Path after checking it (:func:`reprokit.files.check_output_folder`),
    ``files`` (each a regular file if it exists; :func:`reprokit.files.check_output_files`)
    and ``folders`` and the parents of ``files`` below ``out`` (each a folder if it exists);
    ValueError naming ``name`` and the path otherwise."""
    folder = check_output_folder(out, name)
    files = [Path(f) for f in files]
    below = {Path(f) for f in folders} | {f.parent for f in files}
    for sub in sorted(below):
        for part in (sub, *sub.parents):  # reports/.cache/sweep: .cache too
            if part == folder or folder not in part.parents:
                continue
            if part.exists() and not part.is_dir():
                raise ValueError(f"{name}: {str(part)!r} exists and is not a folder (the "
                                 "command writes files in it); move it away or choose "
                                 f"another {name}")
    check_output_files(files, folder, name)
    return folder
