"""Pure functions from the SDK's values to what a viewer draws (numpy only; no rerun, no copies of inputs kept).

Conventions: tactile images are (H, W, ...) with x along +W and y up (the sensor frame, docs/frames.md),
so a direction at angle a from the sensor x axis is (cos a, -sin a) in image (column, row) units.
"""
from __future__ import annotations

import math

import numpy as np

AXIS_COLOURS = np.array([[230, 40, 40], [40, 200, 40], [40, 90, 230]], dtype=np.uint8)  # x, y, z


def normals_rgb_u8(normals) -> np.ndarray:
    """(H, W, 3) unit normals -> (H, W, 3) uint8 image, round(255 (n + 1) / 2) per channel."""
    n = np.asarray(normals, dtype=np.float32)
    return np.clip(np.rint((n + 1.0) * 127.5), 0, 255).astype(np.uint8)


def contact_centroid_px(mask) -> tuple[float, float]:
    """(column, row) of the contact's centroid, px; the image centre for an empty mask."""
    m = np.asarray(mask, dtype=bool)
    rows, cols = np.nonzero(m)
    if rows.size == 0:
        return (m.shape[1] - 1) / 2.0, (m.shape[0] - 1) / 2.0
    return float(cols.mean()), float(rows.mean())


def axis_segment_px(mask, angle_rad: float, half_length_px: float | None = None) -> np.ndarray:
    """(2, 2) float32 end points (column, row) of a line through the contact's centroid at angle_rad.

    angle_rad: from the sensor x axis, counter-clockwise as the image is shown (y up).
    half_length_px: default 0.4 x the shorter image side.
    """
    m = np.asarray(mask)
    half = 0.4 * min(m.shape[:2]) if half_length_px is None else float(half_length_px)
    cx, cy = contact_centroid_px(m)
    dx, dy = half * math.cos(angle_rad), -half * math.sin(angle_rad)
    return np.array([[cx - dx, cy - dy], [cx + dx, cy + dy]], dtype=np.float32)


def chunk_positions(T_world_tcp) -> np.ndarray:
    """(m, 4, 4) TCP poses -> (m, 3) float32 positions (world, m): the chunk as a line strip."""
    T = np.asarray(T_world_tcp, dtype=np.float64)
    return T[:, :3, 3].astype(np.float32)


def tcp_axes(T_world_tcp, length_m: float = 0.02) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arrows of every pose's x, y, z axes: origins (3m, 3), vectors (3m, 3) in m, colours (3m, 3) uint8."""
    T = np.asarray(T_world_tcp, dtype=np.float64)
    m = T.shape[0]
    origins = np.repeat(T[:, :3, 3], 3, axis=0)
    vectors = (T[:, :3, :3].transpose(0, 2, 1) * float(length_m)).reshape(3 * m, 3)  # columns = axes
    colours = np.tile(AXIS_COLOURS, (m, 1))
    return origins.astype(np.float32), vectors.astype(np.float32), colours
