"""How much of the gel the training presses cover.

The MLP takes the pixel position (U, V) as input because the LEDs light every
part of the gel differently: where no press was made it extrapolates. Split
the pad into a grid of cells; a cell is covered when a training contact disc
reaches its centre or a press centre lies in it. Too few covered cells -> a
CalibrationCoverageWarning naming the empty ones.
"""
from __future__ import annotations

import warnings

import numpy as np

#: (rows, columns) of the coverage grid over the pad.
DEFAULT_GRID = (3, 4)
#: Covered share of cells below which calibrate() warns.
DEFAULT_MIN_COVERAGE = 0.75


class CalibrationCoverageWarning(UserWarning):
    """The training presses cover only part of the gel."""


def press_coverage(hw_px, centres_xy_px, radii_px, indices, grid=DEFAULT_GRID) -> dict:
    """{"grid": [rows, cols], "covered": fraction 0..1, "empty_cells": [[row, col], ...]} of the presses `indices`.

    hw_px: (H, W) of the press images; centres (N, 2) and radii (N,) in px of those images.
    """
    h, w = (int(v) for v in hw_px)
    rows, cols = (int(v) for v in grid)
    c = np.asarray(centres_xy_px, dtype=np.float64)[list(indices)].reshape(-1, 2)
    r = np.asarray(radii_px, dtype=np.float64)[list(indices)].reshape(-1)
    covered = np.zeros((rows, cols), bool)
    for i in range(rows):
        for j in range(cols):
            y0, y1, x0, x1 = i * h / rows, (i + 1) * h / rows, j * w / cols, (j + 1) * w / cols
            cx, cy = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
            inside = (c[:, 0] >= x0) & (c[:, 0] < x1) & (c[:, 1] >= y0) & (c[:, 1] < y1)
            reaches = np.hypot(c[:, 0] - cx, c[:, 1] - cy) <= r
            covered[i, j] = bool(np.any(inside | reaches))
    return {"grid": [rows, cols], "covered": float(covered.mean()),
            "empty_cells": [[int(i), int(j)] for i, j in zip(*np.nonzero(~covered))]}


def warn_if_sparse(coverage: dict, min_coverage: float = DEFAULT_MIN_COVERAGE) -> str | None:
    """Warn (CalibrationCoverageWarning) and return the message when coverage is below min_coverage."""
    if coverage["covered"] >= min_coverage:
        return None
    rows, cols = coverage["grid"]
    text = (f"the training presses cover {coverage['covered']:.0%} of the gel ({rows}x{cols} cells; empty "
            f"(row, col), top-left first: {[tuple(c) for c in coverage['empty_cells']]}): normals there are "
            "extrapolated; press the ball over the whole pad")
    warnings.warn(text, CalibrationCoverageWarning, stacklevel=2)
    return text
