"""Analytic normal maps of a small asymmetric object, for the estimator tests (pure numpy).

The object is a height function of a few Gaussian bumps placed asymmetrically
(no rotational symmetry, so its yaw is well defined modulo 2 pi). Rotating the
object counter-clockwise by `angle_rad` in the sensor frame (x along +W, y up)
is done analytically (the height is evaluated in object coordinates and the
gradient rotated back), so these maps check the SDK's rotation conventions
without using the SDK's own rotation code.
"""
from __future__ import annotations

import numpy as np

# (centre x, centre y, sigma, amplitude), lengths in units of L = min(H, W) / 4.
BUMPS = ((0.5, 0.1, 0.20, 1.0), (-0.3, 0.6, 0.12, 0.7), (-0.2, -0.5, 0.25, 0.8), (0.1, -0.05, 0.08, 0.5))


def bump_normals(h_px=48, w_px=48, angle_rad=0.0, shift_xy_px=(0.0, 0.0), scale=1.0, height=0.3):
    """(h_px, w_px, 3) float32 unit normals (nx, ny_up, nz) of the bump object.

    angle_rad: CCW rotation of the object about the image centre; shift_xy_px: its
    translation (x right, y up) in px; scale: object size factor; height: bump height / L.
    """
    rr, cc = np.mgrid[0:h_px, 0:w_px].astype(np.float64)
    x = cc - (w_px - 1) / 2.0 - shift_xy_px[0]
    y = -(rr - (h_px - 1) / 2.0) - shift_xy_px[1]
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    xo, yo = c * x + s * y, -s * x + c * y  # sensor -> object coordinates (rotate by -angle)
    length = 0.25 * min(h_px, w_px) * scale
    gxo = np.zeros_like(x)
    gyo = np.zeros_like(x)
    for bx, by, sig, amp in BUMPS:
        u, v, sg = xo - bx * length, yo - by * length, sig * length
        g = amp * height * length * np.exp(-(u * u + v * v) / (2 * sg * sg))
        gxo += -u / (sg * sg) * g
        gyo += -v / (sg * sg) * g
    # gradient back to sensor coordinates (rotate by +angle)
    gx, gy = c * gxo - s * gyo, s * gxo + c * gyo
    n = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    return (n / np.linalg.norm(n, axis=-1, keepdims=True)).astype(np.float32)


def canonical_frames(n=3, h_px=48, w_px=48, max_shift_px=2.0, seed=0):
    """(n, h_px, w_px, 3) canonical frames of the bump object with small random translations."""
    rng = np.random.default_rng(seed)
    shifts = [(0.0, 0.0)] + [tuple(rng.uniform(-max_shift_px, max_shift_px, 2)) for _ in range(n - 1)]
    return np.stack([bump_normals(h_px, w_px, 0.0, s) for s in shifts])
