"""reprokit: what makes a stored number reproducible, below both flowdata and noisekit.

* :mod:`reprokit.environment`: the fingerprint of the numerical environment (library
  versions, the BLAS library and the kernel it runs) that each stored table records;
* :mod:`reprokit.compare`: stored floats compared at a stated tolerance, with a message that
  names the environment that made the file;
* :mod:`reprokit.tasks`: the resumable task runner of every pipeline (keys, checksummed
  entries, spawned single-thread workers, Dask), with :mod:`reprokit.fingerprint`, the code
  fingerprint of its keys (syntax trees without docstrings, found through the imports);
* :mod:`reprokit.paths`: the per-user cache folder, where nothing else says where to write.

It imports nothing of ``flowdata`` or ``noisekit`` (``tests/test_layers.py``).
"""

from .compare import TableMismatch, assert_tables_close, table_differences
from .environment import numerical_environment, same_environment

__all__ = ["numerical_environment", "same_environment", "table_differences",
           "assert_tables_close", "TableMismatch"]
