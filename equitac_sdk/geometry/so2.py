"""Planar rotations and the double-angle code of the in-hand yaw.

Conventions (docs/frames.md): angles in rad, counter-clockwise positive about
+z of the frame in question; for image-plane quantities that frame is the
sensor frame (x along +W, y up = along -H, z out of the gel towards the camera).
"""
from __future__ import annotations

import numpy as np

TWO_PI = 2.0 * np.pi
HALF_PI = 0.5 * np.pi


def wrap_to_pi(angle_rad):
    """Wrap angles to the half-open interval [-pi, pi)."""
    a = np.mod(np.asarray(angle_rad, dtype=np.float64) + np.pi, TWO_PI) - np.pi
    # np.mod can return TWO_PI - eps rounding to exactly pi on the high side.
    return np.where(a >= np.pi, a - TWO_PI, a)


def wrap_to_half_pi(angle_rad):
    """Wrap angles to [-pi/2, pi/2): the range of a pi-periodic (axial) yaw."""
    a = np.mod(np.asarray(angle_rad, dtype=np.float64) + HALF_PI, np.pi) - HALF_PI
    return np.where(a >= HALF_PI, a - np.pi, a)


def wrap_to_pi_float(angle_rad: float) -> float:
    """wrap_to_pi of one Python float, without numpy's per-call cost (per-frame scalar code)."""
    a = (float(angle_rad) + np.pi) % TWO_PI - np.pi
    return a if a < np.pi else a - TWO_PI


def wrap_to_half_pi_float(angle_rad: float) -> float:
    """wrap_to_half_pi of one Python float, without numpy's per-call cost (per-frame scalar code)."""
    a = (float(angle_rad) + HALF_PI) % np.pi - HALF_PI
    return a if a < HALF_PI else a - np.pi


def rot2(angle_rad):
    """(..., 2, 2) rotation matrices R(theta) = [[c, -s], [s, c]]."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def rotate_vectors(vectors, angle_rad):
    """Rotate (..., 2) vectors by angle_rad (broadcast); returns a new array."""
    v = np.asarray(vectors, dtype=np.float64)
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y = v[..., 0], v[..., 1]
    return np.stack([c * x - s * y, s * x + c * y], -1)


def encode_double_angle(alpha_t_rad):
    """Target yaw alpha_t -> (cos -2 alpha_t, sin -2 alpha_t), the paper's network target.

    alpha_t and alpha_t + pi map to the same vector, so pi-symmetric objects
    have one label. Shape (...,) -> (..., 2).
    """
    a = -2.0 * np.asarray(alpha_t_rad, dtype=np.float64)
    return np.stack([np.cos(a), np.sin(a)], -1)


def decode_double_angle(vector):
    """(..., 2) double-angle vector -> alpha_t in [-pi/2, pi/2).

    alpha_t = -atan2(sin, cos) / 2, then wrapped: atan2 returns -pi for a
    negative zero sine, which would otherwise decode to +pi/2, outside the range.
    The vector need not be unit length; its norm is the estimator's confidence.
    """
    v = np.asarray(vector, dtype=np.float64)
    return wrap_to_half_pi(-0.5 * np.arctan2(v[..., 1], v[..., 0]))
