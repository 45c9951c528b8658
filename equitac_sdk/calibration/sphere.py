"""Analytic geometry of a ball pressed into the gel: the calibration's ground truth.

A ball of radius R px pressed until its contact circle has radius a px leaves
the gel surface (seen from the camera, z towards it) as the cap
z(r) = sqrt(R^2 - r^2) - sqrt(R^2 - a^2) for r < a, with r the distance to the
contact centre. Its image gradients (u right, v down, see
equitac_sdk.reconstruction.gradients) are
gx = -(x - cx) / sqrt(R^2 - r^2),  gy = -(y - cy) / sqrt(R^2 - r^2).
All lengths are full-resolution px of the calibration images; gradients are
dimensionless, so they hold at any resolution.
"""
from __future__ import annotations

import numpy as np


def pixel_centres_full_res(hw_px, scale: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) full-resolution px coordinates of the pixel centres of a grid downsampled by `scale`.

    Pixel u of the downsampled grid averages full-resolution pixels
    u*scale .. u*scale + scale - 1, whose mean centre is (u + 0.5) * scale - 0.5.
    Returns two (h, w) float64 arrays for hw_px = (h, w) of the downsampled grid.
    """
    h, w = (int(v) for v in hw_px)
    x = (np.arange(w, dtype=np.float64) + 0.5) * scale - 0.5
    y = (np.arange(h, dtype=np.float64) + 0.5) * scale - 0.5
    return np.broadcast_to(x[None, :], (h, w)), np.broadcast_to(y[:, None], (h, w))


def sphere_gradients(x, y, centre_xy_px, contact_radius_px: float, ball_radius_px: float):
    """Image gradients of the pressed-ball cap at points (x, y) (full-resolution px).

    Returns (gx, gy, inside): float64 arrays shaped like x, zero outside the
    contact disc, and the bool disc mask r < contact_radius_px.
    Requires contact_radius_px < ball_radius_px (a cap, not a hemisphere).
    """
    if not 0 < contact_radius_px < ball_radius_px:
        raise ValueError(f"contact radius {contact_radius_px} px must lie in (0, ball radius {ball_radius_px} px)")
    dx = np.asarray(x, dtype=np.float64) - centre_xy_px[0]
    dy = np.asarray(y, dtype=np.float64) - centre_xy_px[1]
    r2 = dx * dx + dy * dy
    inside = r2 < contact_radius_px ** 2
    den = np.sqrt(np.maximum(ball_radius_px ** 2 - r2, 1e-12))
    gx = np.where(inside, -dx / den, 0.0)
    gy = np.where(inside, -dy / den, 0.0)
    return gx, gy, inside


def sphere_height(x, y, centre_xy_px, contact_radius_px: float, ball_radius_px: float) -> np.ndarray:
    """Cap height above the undeformed gel (px, towards the camera), zero outside the contact disc."""
    dx = np.asarray(x, dtype=np.float64) - centre_xy_px[0]
    dy = np.asarray(y, dtype=np.float64) - centre_xy_px[1]
    r2 = dx * dx + dy * dy
    base = np.sqrt(ball_radius_px ** 2 - contact_radius_px ** 2)
    return np.where(r2 < contact_radius_px ** 2, np.sqrt(np.maximum(ball_radius_px ** 2 - r2, 0.0)) - base, 0.0)


def press_depth(contact_radius: float, ball_radius: float) -> float:
    """Indentation depth of a ball whose contact circle has the given radius (same unit as the inputs)."""
    if not 0 <= contact_radius <= ball_radius:
        raise ValueError(f"contact radius {contact_radius} must lie in [0, ball radius {ball_radius}]")
    return float(ball_radius - np.sqrt(ball_radius ** 2 - contact_radius ** 2))
