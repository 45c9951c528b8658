"""Planar shape primitives the object height maps are built from.

Pure numpy functions of coordinates in mm (any broadcastable shapes, float64
out). They exist so that each object in `objects.py` reads as a short
description of its geometry (outline, edge profile, relief) instead of a
page of array arithmetic. Nothing here knows about sensors or rendering.
"""
from __future__ import annotations

import numpy as np


def smoothstep(t):
    """C1 ramp 3t^2 - 2t^3 of t clipped to [0, 1]; 0 below, 1 above.

    Used for steps and relief flanks: a height map with a jump would give
    Taxim infinite gradients, a real surface never has one.
    """
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def elliptic_edge_height(inside_depth_mm, thickness_mm, edge_width_mm):
    """Height (mm) of a plate of `thickness_mm` whose edge is a quarter ellipse.

    inside_depth_mm: distance from the outline towards the inside (mm; <= 0
    outside the outline). The edge rises from 0 at the outline to the full
    thickness `edge_width_mm` further in, with a vertical tangent at the
    outline and a horizontal one at the face, so there is no height jump
    anywhere (a plate with a sharp edge has a vertical wall that a deep press
    would reach with an infinite slope).
    """
    t = np.asarray(inside_depth_mm, dtype=np.float64)
    u = np.clip(t / edge_width_mm, 0.0, 1.0)
    return np.where(t > 0.0, thickness_mm * np.sqrt(1.0 - (1.0 - u) ** 2), 0.0)


def segment_distance_mm(x_mm, y_mm, x0_mm, y0_mm, x1_mm, y1_mm):
    """Euclidean distance (mm) from points to the segment (x0, y0)-(x1, y1).

    A zero-length segment is a point (the distance to it is radial).
    """
    x = np.asarray(x_mm, dtype=np.float64)
    y = np.asarray(y_mm, dtype=np.float64)
    dx, dy = x1_mm - x0_mm, y1_mm - y0_mm
    length2 = dx * dx + dy * dy
    if length2 == 0.0:
        return np.hypot(x - x0_mm, y - y0_mm)
    s = np.clip(((x - x0_mm) * dx + (y - y0_mm) * dy) / length2, 0.0, 1.0)
    return np.hypot(x - (x0_mm + s * dx), y - (y0_mm + s * dy))


def raised_stroke_height(distance_mm, half_width_mm, flank_mm, height_mm):
    """Height (mm) of an embossed stroke at `distance_mm` from its centre line.

    Full `height_mm` up to `half_width_mm - flank_mm`, falling smoothly to 0 at
    `half_width_mm`: a relief with flanks of width `flank_mm`.
    """
    d = np.asarray(distance_mm, dtype=np.float64)
    return height_mm * smoothstep((half_width_mm - d) / flank_mm)


def trapezoid_wave(phase, crest_fraction, flank_fraction):
    """Periodic thread profile in [0, 1]: 1 on the crest, 0 in the root.

    phase: in periods (any real); one period is a crest flat of
    `crest_fraction`, a falling flank of `flank_fraction`, a root flat and a
    rising flank of the same width. crest + 2 flank <= 1 (checked by callers).
    """
    p = np.asarray(phase, dtype=np.float64)
    # distance from the crest centre, in periods, in [0, 0.5]
    d = np.abs(p - np.floor(p + 0.5))
    return np.clip((0.5 * crest_fraction + flank_fraction - d) / flank_fraction, 0.0, 1.0)
