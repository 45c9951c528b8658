"""Surface gradients <-> unit normals, and the image <-> sensor frame change.

Two frames meet here, and mixing them up mirrors every normal field:

* image gradients (what the MLP predicts, what ball-press geometry gives):
  gx = dz/du, gy = dz/dv with u along +W (columns) and v along +H (rows,
  downwards); z is the gel surface height towards the camera, in the same
  units as u and v, so the gradients are dimensionless slopes and do not
  depend on the pixel pitch or the image resolution.
* the SDK's sensor frame (NormalMap, the equivariant network): x along +W,
  y UP (along -H), z out of the gel towards the camera.

With y = -v, dz/dy = -gy, so the upward normal n = (-dz/dx, -dz/dy, 1)/|.|
is (-gx, +gy, 1)/|.| in the sensor frame. Written with image axes it would be
(-gx, -gy, 1)/|.|: the same vector with its second component mirrored.
"""
from __future__ import annotations

import numpy as np


def gradients_to_normals(gx, gy) -> np.ndarray:
    """Image gradients -> unit normals in the sensor frame (y up).

    gx, gy: (...,) float arrays, dz/du and dz/dv (v downwards), dimensionless.
    Returns (..., 3) float32 (nx, ny, nz) = (-gx, gy, 1) / sqrt(gx^2 + gy^2 + 1);
    nz > 0 always, a flat gel (0, 0) gives (0, 0, 1).
    """
    gx = np.asarray(gx, dtype=np.float32)
    gy = np.asarray(gy, dtype=np.float32)
    inv = 1.0 / np.sqrt(gx * gx + gy * gy + np.float32(1.0))
    return np.stack([-gx * inv, gy * inv, inv], axis=-1)


def normals_to_gradients(normals) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of gradients_to_normals: (..., 3) sensor-frame normals (nz > 0) -> (gx, gy) image gradients."""
    n = np.asarray(normals, dtype=np.float64)
    nz = n[..., 2]
    return -n[..., 0] / nz, n[..., 1] / nz


def angular_error_deg(normals_a, normals_b) -> np.ndarray:
    """Angle between two (..., 3) normal fields in degrees, (...,) float64.

    Uses atan2(|a x b|, a . b), accurate also for small angles (arccos of the
    dot product loses precision below ~1 deg); inputs need not be unit length.
    """
    a = np.asarray(normals_a, dtype=np.float64)
    b = np.asarray(normals_b, dtype=np.float64)
    cross = np.linalg.norm(np.cross(a, b), axis=-1)
    dot = np.sum(a * b, axis=-1)
    return np.degrees(np.arctan2(cross, dot))
