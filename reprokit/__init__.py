"""reprokit: what makes a stored number reproducible, below both flowdata and noisekit.

* :mod:`reprokit.environment`: the fingerprint of the numerical environment (library
  versions, the BLAS library and the kernel it runs) that each stored table records;
* :mod:`reprokit.compare`: stored floats compared at a stated tolerance, with a message that
  names the environment that made the file;
* :mod:`reprokit.tasks`: the resumable task runner of every pipeline (keys, checksummed
  entries, spawned single-thread workers, Dask), with :mod:`reprokit.fingerprint`, the code
  fingerprint of its keys (syntax trees without docstrings, found through the imports);
* :mod:`reprokit.tables`: the one store of tables for both packages (a parquet file and a
  JSON sidecar with its SHA-256 and the SHA-256 of the sidecar's own fields, both verified
  when loaded), in flowdata's and noisekit's
  formats, on :mod:`reprokit.files`: atomic writes, SHA-256 of files and output paths
  checked before any work;
* :mod:`reprokit.paths`: the per-user cache folder, where nothing else says where to write;
* :mod:`reprokit.signals`: Ctrl-C and SIGTERM stop a run in about a second, keeping what is
  done (:class:`~reprokit.signals.Interrupted` says what), and worker processes end with
  their parent;
* :mod:`reprokit.console`: the console scripts' start (a Ctrl-C while a command line loads
  is one line too);
* :mod:`reprokit.lazy`: a package's names imported from their modules on first use;
* :mod:`reprokit.cli`: what both command lines share: the frame of their ``main`` (one line
  and exit status 130 or 143 on an interruption, a closed stdout ends quietly) and a parser
  that reads ``-1e3`` as a number.

It imports nothing of ``flowdata`` or ``noisekit`` (``tests/test_layers.py``).
"""

from .environment import numerical_environment, same_environment
from .lazy import lazy_exports

#: The comparison helpers import pandas: loaded on first use (PEP 562), so that a process
#: that only needs the cache folder or the task runner (``reprokit.paths``, imported by
#: ``import noisekit``) does not pay for it.
__getattr__, __dir__ = lazy_exports(__name__, {n: ".compare" for n in (
    "TableMismatch", "assert_tables_close", "table_differences")})

__all__ = ["numerical_environment", "same_environment", "table_differences",
           "assert_tables_close", "TableMismatch"]
