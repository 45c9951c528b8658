"""Rotation of a tactile normal field as an SO(2) vector field.

An in-hand rotation g about the sensor z axis moves every pixel (grid rotation)
and turns every in-plane normal (nx, ny) by R_g, while nz is unchanged: the
paper's g . N. Fields are (H, W, 3) in the sensor frame (x along +W, y up,
z out of the gel); positive angles are counter-clockwise as the image is shown.
"""
from __future__ import annotations

import numpy as np
import cv2

from equitac_sdk.errors import FrameShapeError

FLAT_NORMAL = (0.0, 0.0, 1.0)


def _check_field(field):
    f = np.asarray(field)
    if f.ndim != 3 or f.shape[2] not in (2, 3):
        raise FrameShapeError(f"normal field has shape {f.shape}; expected (H, W, 3) or (H, W, 2)")
    return f


def rotate_field_quarter_turns(field, k):
    """Rotate a field by k * 90 deg exactly (no interpolation). Returns a new array."""
    f = _check_field(field)
    k = int(k) % 4
    out = np.rot90(f, k, axes=(0, 1)).copy()
    c, s = [(1, 0), (0, 1), (-1, 0), (0, -1)][k]
    x, y = out[..., 0].copy(), out[..., 1].copy()
    out[..., 0] = c * x - s * y
    out[..., 1] = s * x + c * y
    return out


def rotate_vector_field(field, angle_rad, fill=FLAT_NORMAL, interpolation=cv2.INTER_LINEAR):
    """Rotate a (H, W, 3|2) vector field by angle_rad about the image centre.

    Pixels that come from outside the grid get `fill` (a flat gel by default);
    3-channel fields are renormalised to unit length after interpolation.
    Exact multiples of 90 deg on square grids take the exact path.
    Returns a new float32 array; the input is not modified.
    """
    f = _check_field(field).astype(np.float32, copy=False)
    h, w, c = f.shape
    quarter = angle_rad / (0.5 * np.pi)
    if h == w and abs(quarter - round(quarter)) < 1e-12:
        return rotate_field_quarter_turns(f, int(round(quarter))).astype(np.float32)
    # cv2 with positive angle rotates counter-clockwise as displayed (y down on screen).
    M = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), float(np.degrees(angle_rad)), 1.0)
    fill_values = tuple(float(v) for v in fill[:c])
    warped = np.stack(
        [
            cv2.warpAffine(f[..., i], M, (w, h), flags=interpolation,
                           borderMode=cv2.BORDER_CONSTANT, borderValue=fill_values[i])
            for i in range(c)
        ],
        -1,
    )
    cos, sin = np.float32(np.cos(angle_rad)), np.float32(np.sin(angle_rad))
    x, y = warped[..., 0].copy(), warped[..., 1].copy()
    warped[..., 0] = cos * x - sin * y
    warped[..., 1] = sin * x + cos * y
    if c == 3:
        warped /= np.maximum(np.linalg.norm(warped, axis=-1, keepdims=True), 1e-12)
    return warped


def rotate_scalar_image(image, angle_rad, fill=0.0, interpolation=cv2.INTER_LINEAR):
    """Rotate a (H, W) or (H, W, C) image (scalars per channel, no vector turn)."""
    img = np.asarray(image)
    h, w = img.shape[:2]
    M = cv2.getRotationMatrix2D(((w - 1) / 2.0, (h - 1) / 2.0), float(np.degrees(angle_rad)), 1.0)
    return cv2.warpAffine(img, M, (w, h), flags=interpolation,
                          borderMode=cv2.BORDER_CONSTANT, borderValue=fill)
