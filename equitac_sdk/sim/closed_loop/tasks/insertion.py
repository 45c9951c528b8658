"""The insertion test shared by Flower and Straw: a tip into an open vessel.

The tip is in when it is deeper than DEPTH_FOR_SUCCESS_M below the rim and
within the opening; it jams when the held object keeps touching the vessel
with the tip still above the rim for JAM_TIME_S; it misses when the tip
goes below the rim outside the opening. Distances in m, times in s.
"""
from __future__ import annotations

import numpy as np

DEPTH_FOR_SUCCESS_M = 0.03
JAM_TIME_S = 0.3
JAM_ABOVE_RIM_M = -0.005   # tip higher than rim - 5 mm counts as "not in yet"


def tip_state(tip_m: np.ndarray, vessel_xy_m: np.ndarray, rim_z_m: float, inner_radius_m: float):
    """(radial distance m, depth below the rim m, inside the opening?) of the tip."""
    r = float(np.linalg.norm(tip_m[:2] - vessel_xy_m))
    depth = float(rim_z_m - tip_m[2])
    return r, depth, r < inner_radius_m


class InsertionMonitor:
    """Jam timer and verdicts for one vessel; `task_error` is the tip's radial distance from the axis, m."""

    def __init__(self, dt_s: float):
        self.dt_s = dt_s
        self.jam_s = 0.0

    def verdict(self, tip_m, vessel_xy_m, rim_z_m, inner_radius_m, touching: bool):
        """'in', 'missed', 'jammed' or '' (still going), and the radial error (m)."""
        r, depth, inside = tip_state(tip_m, vessel_xy_m, rim_z_m, inner_radius_m)
        if inside and depth >= DEPTH_FOR_SUCCESS_M:
            return "in", r
        if depth > 0.005 and not inside:
            return "missed", r
        self.jam_s = self.jam_s + self.dt_s if (touching and depth < -JAM_ABOVE_RIM_M) else 0.0
        if self.jam_s >= JAM_TIME_S:
            return "jammed", r
        return "", r
