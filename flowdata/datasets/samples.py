"""Public loader of the stored sample set: ``flowdata.load()``.

Stresses are stored on ``n_phi`` = 720 uniform angles phi_j = 2 pi j / 720 in the vessel
frame. ``SampleSet.stresses`` evaluates them at sensor angles theta_j = 2 pi j / n from the
robot's front, i.e. at phi = psi + theta_j, by trigonometric interpolation of the stored
samples. The stored patterns are band-limited to machine precision well below 360 modes
(spectral tail ~1e-14 of max |f|), so the interpolation error is at round-off level.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from flowdata.bie.quadrature import trig_interpolate
from reprokit.files import path_argument

from .store import DATA_DIR, DatasetError, StoredTable, read_dataset

__all__ = ["SampleSet", "load", "DEFAULT_PATH"]

DEFAULT_PATH = DATA_DIR / "samples.parquet"


class SampleSet(StoredTable):
    """The stored samples. ``table`` has one row per solved state (schema: ``store``)."""

    @property
    def samples(self) -> pd.DataFrame:
        """Scalar columns of every row, indexed by sample_id."""
        return self.table.drop(columns=["fn", "ft"]).set_index("sample_id", drop=False)

    @property
    def train(self) -> pd.DataFrame:
        s = self.samples
        return s[s["split"] == "train"]

    @property
    def test(self) -> pd.DataFrame:
        s = self.samples
        return s[s["split"] == "test"]

    @property
    def motion_pairs(self) -> pd.DataFrame:
        """One row per pair: columns of the t = 0 state, and ``*_t1`` of the moved state."""
        s = self.samples
        a = s[s["split"] == "motion_t0"]
        b = s[s["split"] == "motion_t1"]
        return a.merge(b, on="pair_id", suffixes=("", "_t1"), validate="one_to_one")

    @property
    def phi(self) -> np.ndarray:
        n = int(self.meta["n_phi"])
        return 2.0 * np.pi * np.arange(n) / n

    def row(self, sample_id: int) -> pd.Series:
        """The stored row of ``sample_id``; ValueError naming the allowed ids otherwise."""
        hits = self.table.index[self.table["sample_id"] == sample_id]
        if len(hits) != 1:
            lo, hi = int(self.table["sample_id"].min()), int(self.table["sample_id"].max())
            raise ValueError(f"sample_id must be an id in [{lo}, {hi}], got {sample_id!r}")
        return self.table.loc[hits[0]]

    def vessel_stresses(self, sample_id: int) -> tuple[np.ndarray, np.ndarray]:
        """Stored (f_n, f_t) in Pa at ``phi`` (vessel frame)."""
        r = self.row(sample_id)
        return np.asarray(r["fn"], dtype=float), np.asarray(r["ft"], dtype=float)

    def stresses(self, sample_id: int, n_sensors: int = 30, psi: float | None = None):
        """(f_n, f_t) in Pa at theta_j = 2 pi j / n_sensors from the robot's front.

        phi = psi + theta_j, with psi the sample's stored orientation unless given (rad).
        """
        if not isinstance(n_sensors, (int, np.integer)) or n_sensors < 1:
            raise ValueError(f"n_sensors must be an integer >= 1, got {n_sensors!r}")
        r = self.row(sample_id)
        if psi is None:
            psi = float(r["psi"])
        elif not np.isfinite(psi):
            raise ValueError(f"psi must be a finite angle in rad, got {psi!r}")
        theta = 2.0 * np.pi * np.arange(n_sensors) / n_sensors
        vals = trig_interpolate(np.column_stack([np.asarray(r["fn"]), np.asarray(r["ft"])]),
                                psi + theta)
        return vals[:, 0], vals[:, 1]


def load(path: str | Path | None = None, verify: bool = True) -> SampleSet:
    """Load and validate the stored sample set (schema version and SHA-256 checksum).

    Raises ``DatasetError`` (a ValueError) if the file is missing, truncated, altered or of
    another schema version.
    """
    df, meta = read_dataset(path_argument(path, "path", DEFAULT_PATH), verify=verify)
    return SampleSet(table=df, meta=meta)


__all__ += ["DatasetError"]
