"""The stored flow solutions as noisekit sees them (read only through ``flowdata.load``).

``FlowSet`` holds the scalar columns of every stored state and its vessel-frame Fourier modes
(:mod:`noisekit.study.patterns`), indexed by sample id, so that readings for any sensor count,
orientation and averaging window are cheap to form. What the studies derive from the set (fitted
estimators, training readings, surrogates) is memoised on it (:meth:`FlowSet.cached`), so
it lives and is freed with its owner.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..sensor.constants import ROBOT_RADIUS_UM
from .patterns import sensor_stresses, vessel_modes

__all__ = ["FlowSet", "load_flow"]


@dataclass(frozen=True)
class FlowSet:
    samples: pd.DataFrame  # flowdata scalar columns, indexed by sample_id
    modes: np.ndarray  # (rows, 2, K + 1), row order of ``samples``
    meta: dict
    _memo: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def cached(self, kind: str, key, compute, maxsize: int = 64):
        """``compute()``, memoised on this flow set under ``(kind, key)`` (``key`` hashable):
        of each kind the ``maxsize`` most recently used results are kept."""
        store = self._memo.setdefault(kind, OrderedDict())
        if key in store:
            store.move_to_end(key)
            return store[key]
        value = store[key] = compute()
        if len(store) > maxsize:
            store.popitem(last=False)
        return value

    def cache_clear(self) -> None:
        """Forget every memoised result (a benchmark's cold start)."""
        self._memo.clear()

    def __getstate__(self):  # a pickled flow set (for a worker) leaves its memo behind
        state = dict(self.__dict__)
        state["_memo"] = {}
        return state

    def __setstate__(self, state):
        self.__dict__.update(state)

    def split(self, name: str) -> pd.DataFrame:
        names = sorted(self.samples["split"].unique())
        if name not in names:
            raise ValueError(f"split must be one of {names}; got {name!r}")
        return self.samples[self.samples["split"] == name]

    def motion_pairs(self) -> pd.DataFrame:
        a, b = self.split("motion_t0"), self.split("motion_t1")
        return a.merge(b, on="pair_id", suffixes=("", "_t1"), validate="one_to_one")

    @property
    def min_gap(self) -> float:
        """The smallest robot-wall gap of the stored set's sampling recipe, um (flowdata's
        ``MIN_GAP``): the support of the efficient estimators' prior in rp."""
        from flowdata.datasets.sampling import MIN_GAP

        return float(MIN_GAP)

    def rows(self, sample_ids) -> np.ndarray:
        return self.samples.index.get_indexer(np.asarray(sample_ids))

    def stresses(self, sample_ids, n: int, psi=None, *, omega=None, time: float = 0.0):
        """Noise-free readings (len(ids), 2, n) in Pa; psi defaults to the stored one."""
        rows = self.rows(sample_ids)
        if np.any(rows < 0):
            raise ValueError("sample_ids must be stored sample ids")
        if psi is None:
            psi = self.samples["psi"].to_numpy()[rows]
        return sensor_stresses(self.modes[rows], psi, n, omega=omega, time=time)


def load_flow(path=None) -> FlowSet:
    """Load and validate the stored set (``flowdata.load``) and precompute its modes.

    The set must be solved for noisekit's robot (``radius_um`` = ``ROBOT_RADIUS_UM``, 1 um):
    every design and estimator assumes that radius (ValueError otherwise)."""
    import os

    import flowdata

    if path is not None and (not isinstance(path, (str, os.PathLike)) or not str(path).strip()):
        raise ValueError(f"path must be the .parquet path of a stored flow set or None (the "
                         f"package's); got {path!r}")
    s = flowdata.load(path)
    radius = s.meta.get("radius_um")
    if radius != ROBOT_RADIUS_UM:
        raise ValueError(f"{path or 'the stored flow set'} is solved for a robot of radius "
                         f"{radius!r} um; noisekit's designs assume {ROBOT_RADIUS_UM} um")
    t = s.table
    modes = vessel_modes(np.stack(t["fn"].to_numpy()), np.stack(t["ft"].to_numpy()))
    samples = t.drop(columns=["fn", "ft"]).set_index("sample_id", drop=False)
    return FlowSet(samples=samples, modes=modes, meta=dict(s.meta))
