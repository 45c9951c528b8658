"""Axes of a contact, read straight off a normal map (no learning).

Two rotation-covariant summaries, both axes (defined modulo pi), in the sensor
frame (x along +W, y up, angles CCW from +x, in rad, [-pi/2, pi/2)):

* normal_axis_rad: the dominant direction of the in-plane normals, i.e. the
  double-angle mean of (nx, ny) weighted by their length. A long edge or stick
  tilts the gel across itself, so the stick's own axis is this one + pi/2.
* mask_axis_rad: the principal axis of the contact mask (second moments).

Both turn by theta when the contact turns by theta: the properties the tests check.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from equitac_sdk.geometry.so2 import wrap_to_half_pi_float


def normal_axis(normals, mask) -> tuple[float, float]:
    """(axis rad, coherence 0..1) of the in-plane normals inside mask.

    normals: (H, W, 3) float sensor-frame normals; mask: (H, W) bool.
    coherence = |sum w e^{2i phi}| / sum w (1: all parallel, 0: isotropic, e.g. a ball).
    Returns (nan, 0.0) for an empty mask or a flat contact.
    """
    inside = np.asarray(normals)[np.asarray(mask, dtype=bool)]  # convert only the contact
    return in_plane_axis(inside[:, 0].astype(np.float64), inside[:, 1].astype(np.float64))


def in_plane_axis(nx: np.ndarray, ny: np.ndarray) -> tuple[float, float]:
    """(axis rad, coherence) of in-plane normal components (N,) float64 (see normal_axis).

    w e^{2i phi} = (nx + i ny)^2 / w: the sums are dot products with 1 / w,
    the per-pixel guard's hottest line on a press of ~15,000 pixels. einsum,
    not np.dot: OpenBLAS runs a dot of that length on every core and its
    threads spin, which doubles the whole correct() when the other core is
    busy (the robot's policy; `equitac bench latency --busy-cores 2`).
    """
    w = np.sqrt(nx * nx + ny * ny)
    total = float(w.sum())
    if total <= 1e-12:
        return float("nan"), 0.0
    inv = 1.0 / np.maximum(w, 1e-12)
    c = float(np.einsum("i,i->", nx * nx - ny * ny, inv))
    s = float(np.einsum("i,i->", 2.0 * nx * ny, inv))
    return wrap_to_half_pi_float(0.5 * math.atan2(s, c)), math.hypot(c, s) / total


def mask_moments(mask) -> tuple[int, float, float, float]:
    """(pixel count, sxx, syy, sxy) of a (H, W) bool mask: pixel-centre second moments, px^2, sensor frame (y up).

    cv2.moments of the binary image: one pass in C instead of a nonzero and
    three means (a press covers thousands of pixels on every frame).
    """
    m = cv2.moments(np.ascontiguousarray(mask, dtype=bool).view(np.uint8), binaryImage=True)
    n = int(round(m["m00"]))
    if n == 0:
        return 0, 0.0, 0.0, 0.0
    return n, m["mu20"] / n, m["mu02"] / n, -m["mu11"] / n  # rows grow downwards: y up flips sxy


def mask_axis(mask) -> tuple[float, float]:
    """(principal axis rad, elongation 0..1) of a (H, W) bool mask, sensor frame (y up).

    elongation = 1 - sqrt(minor / major eigenvalue) of the pixel covariance
    (0: round, -> 1: a thin line). (nan, 0.0) for fewer than 3 pixels.
    """
    return axis_of_moments(*mask_moments(mask))


def axis_of_moments(n: int, sxx: float, syy: float, sxy: float) -> tuple[float, float]:
    """(principal axis rad, elongation) from mask_moments (see mask_axis)."""
    if n < 3:
        return float("nan"), 0.0
    angle = 0.5 * math.atan2(2.0 * sxy, sxx - syy)  # math, not numpy: scalars, on every frame
    spread = math.hypot(0.5 * (sxx - syy), sxy)
    major, minor = 0.5 * (sxx + syy) + spread, max(0.5 * (sxx + syy) - spread, 0.0)
    elongation = 1.0 - math.sqrt(minor / major) if major > 0 else 0.0
    return wrap_to_half_pi_float(angle), float(elongation)
