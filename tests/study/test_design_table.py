"""The long-format design table (noisekit.study.design_table.tidy, issue 21 item 2): the same
numbers as the wide sweep table, found by selecting rows instead of parsing column names."""

import numpy as np
import pandas as pd
import pytest

from noisekit.study.design_table import GROUPS, METRICS, tidy


def _wide():
    """Two designs x two variants, each metric a distinct number."""
    rows = []
    for k, (time, variant) in enumerate([(5e-3, "snapshot"), (5e-3, "efficient"),
                                         (2e-2, "snapshot"), (2e-2, "efficient")]):
        row = {"n": 30, "time": time, "coverage": 0.5, "size": None, "shape": 8.0,
               "speed_scale": 1.0, "rotation": False, "variant": variant,
               "snr_analytic": 210.0 * time / 5e-3}
        for j, m in enumerate(METRICS):
            for g, suffix in enumerate(GROUPS.values()):
                v = 100.0 * k + 10.0 * j + g
                row[f"{m}{suffix}"] = v
                name, sep, group = f"{m}{suffix}".partition(":")
                row[f"{name}_low{sep}{group}"], row[f"{name}_high{sep}{group}"] = v - 0.5, v + 0.5
            row[f"{m}_floor"] = -(100.0 * k + j)
        rows.append(row)
    return pd.DataFrame(rows)


def test_every_number_of_the_wide_table_is_a_row_of_the_long_one():
    wide = _wide()
    long = tidy(wide)
    # 4 rows x (3 groups noisy + 1 floor)
    assert len(long) == 16 and set(long["group"]) == set(GROUPS)
    assert set(long["noise"]) == {"noisy", "floor"}
    for _, r in wide.iterrows():
        for label, suffix in GROUPS.items():
            row = long[(long["time"] == r["time"]) & (long["variant"] == r["variant"])
                       & (long["group"] == label) & (long["noise"] == "noisy")]
            assert len(row) == 1
            for m in METRICS:
                assert row[m].iloc[0] == r[f"{m}{suffix}"]
                assert row[f"{m}_high"].iloc[0] - row[f"{m}_low"].iloc[0] == pytest.approx(1.0)
        floor = long[(long["time"] == r["time"]) & (long["variant"] == r["variant"])
                     & (long["noise"] == "floor")]
        assert len(floor) == 1 and floor["group"].iloc[0] == "all"
        assert floor["rp_rms"].iloc[0] == r["rp_rms_floor"]
        assert np.isnan(floor["rp_rms_low"].iloc[0])  # no interval for a floor
    assert (long["snr_analytic"].to_numpy()[:4] == wide["snr_analytic"].to_numpy()).all()


def test_a_table_without_the_keys_is_refused():
    with pytest.raises(ValueError, match="sweep table"):
        tidy(pd.DataFrame({"n": [30]}))
