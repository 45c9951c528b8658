"""Coverage of the gel by the training presses: which cells a calibration has seen."""
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk.calibration.coverage import CalibrationCoverageWarning, press_coverage, warn_if_sparse


def test_presses_in_one_corner_cover_one_cell_and_warn():
    cov = press_coverage((480, 640), [[50.0, 50.0], [60.0, 40.0]], [20.0, 20.0], [0, 1])
    assert cov["grid"] == [3, 4] and cov["covered"] == pytest.approx(1 / 12)
    assert [0, 0] not in cov["empty_cells"] and len(cov["empty_cells"]) == 11
    with pytest.warns(CalibrationCoverageWarning, match="8% of the gel"):
        warn_if_sparse(cov)


def test_a_press_in_every_cell_covers_the_gel_without_a_warning():
    ys, xs = np.meshgrid((np.arange(3) + 0.5) * 160, (np.arange(4) + 0.5) * 160, indexing="ij")
    centres = np.stack([xs.ravel(), ys.ravel()], 1)
    cov = press_coverage((480, 640), centres, np.full(12, 10.0), range(12))
    assert cov["covered"] == 1.0 and cov["empty_cells"] == []
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert warn_if_sparse(cov) is None


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(st.floats(0, 639), st.floats(0, 479), st.floats(1, 200)), min_size=1, max_size=8))
def test_coverage_only_grows_with_more_presses(presses):
    c = np.array([[x, y] for x, y, _ in presses])
    r = np.array([q for _, _, q in presses])
    fractions = [press_coverage((480, 640), c, r, range(k))["covered"] for k in range(1, len(presses) + 1)]
    assert all(a <= b for a, b in zip(fractions, fractions[1:])) and 0 < fractions[0] <= 1
