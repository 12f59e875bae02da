"""Pages read the same on every machine: values are settled to 12 significant digits before
they are printed, and numbers that measure rounding print as such."""

import numpy as np
import pandas as pd
import pytest

from noisekit.report.markdown import ROUNDING, markdown_table, rounding_or, settle

pytestmark = pytest.mark.reproducibility


def test_a_value_on_a_printed_tie_prints_alike_whatever_its_last_bits():
    # 1 - 1.5e-4 (the finite-time page's equilibrium ratio at t = 1e4 tau) lies on the tie
    # of its 4th digit: two BLAS kernels gave it 1.3e-14 apart, printed 0.9998 and 0.9999
    ties = 0.99985 + np.array([-2, -1, 0, 1, 2]) * np.spacing(0.99985)
    assert {format(float(v), ".4g") for v in ties} == {"0.9998", "0.9999"}
    assert {format(settle(float(v)), ".4g") for v in ties} == {"0.9999"}
    table = markdown_table(pd.DataFrame({"ratio": ties}))
    assert table.count("0.9999") == 5
    assert settle(1.0 / 3.0) == pytest.approx(1.0 / 3.0, rel=1e-12)


def test_rounding_sized_numbers_print_as_rounding():
    assert rounding_or(7.06e-14, "+.3g", 100, " %") == f"< {ROUNDING * 100:g} %"
    assert rounding_or(-3.7e-13) == f"< {ROUNDING:g}"
    assert rounding_or(0.0) == "0"
    assert rounding_or(-0.0164e-2, "+.3g", 100, " %") == "-0.0164 %"
    assert rounding_or(2.5e-3, ".1e") == "2.5e-03"
