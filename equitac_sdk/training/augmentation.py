"""Rotation augmentation of training fields and the matching label transform (pure numpy).

Frames are (S, S, 3) float32 squares (already through estimation.preprocess),
sensor frame: x along +W, y up (along -H), angles counter-clockwise positive
as displayed, in rad.

Why the label turns the other way: rotating the input by g shows the object
rotated counter-clockwise by g in the sensor frame; the gripper must then turn
by -g more, so alpha_t -> wrap_to_half_pi(alpha_t - g). In the double-angle code
(cos -2 alpha_t, sin -2 alpha_t) that is a rotation of the target by +2g, which
is exactly how the network's irrep(2) output turns under the same input rotation
(estimator_net): augmentation, label and network agree.

Normals rotate as a vector field (grid + vector turn, flat gel filled in from
outside); RGB frames (ablation) rotate as scalar images, filled with a per-frame
background colour.
"""
from __future__ import annotations

from typing import cast

import numpy as np

from equitac_sdk.errors import FrameShapeError, InputError
from equitac_sdk.geometry.so2 import TWO_PI, encode_double_angle, wrap_to_half_pi
from equitac_sdk.geometry.vector_field import FLAT_NORMAL, rotate_scalar_image, rotate_vector_field


def rotate_label(alpha_t_rad, angle_rad):
    """Target yaw after rotating the input by angle_rad: wrap_to_half_pi(alpha_t - angle). (...,) float64."""
    return wrap_to_half_pi(np.asarray(alpha_t_rad, dtype=np.float64) - np.asarray(angle_rad, dtype=np.float64))


def held_out_angles_rad(n_angles: int) -> np.ndarray:
    """(n,) angles (k + 1/3) * 2 pi / n, rad: evenly spaced, none a multiple of 45 deg for n = 16 or 24."""
    return (np.arange(n_angles) + 1.0 / 3.0) * (2 * np.pi / n_angles)


def calibration_angles_rad(n_angles: int) -> np.ndarray:
    """(n,) angles (k + 1/2) * 2 pi / n, rad: a full turn that shares no angle with held_out_angles_rad(n)."""
    return (np.arange(n_angles) + 0.5) * (2 * np.pi / n_angles)


def _check_square(field, name):
    f = np.asarray(field)
    if f.ndim != 3 or f.shape[2] != 3 or f.shape[0] != f.shape[1]:
        raise FrameShapeError(f"{name} has shape {f.shape}; expected (S, S, 3)")
    return f


def shift_field(field: np.ndarray, shift_xy_px, fill) -> np.ndarray:
    """Translate a (H, W, C) field by integer pixels, exactly (no interpolation).

    shift_xy_px: (dx, dy) in px, dx along +x (+W), dy along +y (up, i.e. -H).
    Pixels shifted in from outside get `fill` (C values). Vectors do not turn.
    Returns a new array of the input dtype.
    """
    f = np.asarray(field)
    dx, dy = (int(v) for v in shift_xy_px)
    h, w = f.shape[:2]
    out = np.empty_like(f)
    out[...] = np.asarray(fill, dtype=f.dtype)
    dr = -dy  # rows grow downwards
    src_r = slice(max(0, -dr), min(h, h - dr))
    dst_r = slice(max(0, dr), min(h, h + dr))
    src_c = slice(max(0, -dx), min(w, w - dx))
    dst_c = slice(max(0, dx), min(w, w + dx))
    if src_r.start < src_r.stop and src_c.start < src_c.stop:
        out[dst_r, dst_c] = f[src_r, src_c]
    return out


def augment_normals(field: np.ndarray, angle_rad: float, shift_xy_px=(0, 0)) -> np.ndarray:
    """Rotate a (S, S, 3) unit normal field by angle_rad about its centre, then shift it.

    Rotation: geometry.vector_field.rotate_vector_field (bilinear grid resampling,
    (nx, ny) turned by R(angle), renormalised, flat (0, 0, 1) from outside; exact
    for multiples of 90 deg). Returns a new float32 array; the input is unchanged.
    """
    f = _check_square(field, "normal field")
    rotated = rotate_vector_field(f, float(angle_rad))
    return shift_field(rotated, shift_xy_px, FLAT_NORMAL).astype(np.float32, copy=False)


def augment_rgb(image01: np.ndarray, angle_rad: float, shift_xy_px=(0, 0), fill_rgb=(0.0, 0.0, 0.0)) -> np.ndarray:
    """Rotate a (S, S, 3) float RGB image (scalars: colours do not turn), then shift it. New float32 array."""
    f = np.ascontiguousarray(_check_square(image01, "RGB image"), dtype=np.float32)
    k = float(angle_rad) / (0.5 * np.pi)
    if abs(k - round(k)) < 1e-12:
        rotated = np.rot90(f, int(round(k)) % 4, axes=(0, 1)).copy()
    else:
        rotated = rotate_scalar_image(f, float(angle_rad), fill=tuple(float(v) for v in fill_rgb))
    return shift_field(rotated, shift_xy_px, fill_rgb).astype(np.float32, copy=False)


def background_rgb(image01: np.ndarray) -> np.ndarray:
    """(3,) per-channel median of the border pixels: the gel's no-contact colour, the RGB fill."""
    f = np.asarray(image01)
    border = np.concatenate([f[0], f[-1], f[1:-1, 0], f[1:-1, -1]], axis=0)
    return np.median(border, axis=0).astype(np.float32)


def sample_augmentation(rng: np.random.Generator, n: int, rotate: bool, max_shift_px: int):
    """Draw n augmentations: angles (n,) float64 uniform in [0, 2 pi) (zeros if not rotate),
    shifts (n, 2) int uniform in [-max_shift_px, max_shift_px]."""
    if n < 0 or max_shift_px < 0:
        raise InputError(f"n={n}, max_shift_px={max_shift_px}; expected non-negative ints")
    angles = rng.uniform(0.0, TWO_PI, size=n) if rotate else np.zeros(n)
    shifts = rng.integers(-max_shift_px, max_shift_px + 1, size=(n, 2))
    return angles, shifts


def augment_batch(fields: np.ndarray, alpha_t_rad: np.ndarray, angles_rad: np.ndarray, shifts_xy_px: np.ndarray,
                  input_kind: str = "normals", fill_rgb: np.ndarray | None = None):
    """Build one training batch.

    fields: (B, S, S, 3) float32 squares; alpha_t_rad: (B,) labels of the unrotated fields;
    angles_rad: (B,), shifts_xy_px: (B, 2) int; fill_rgb: (B, 3) for input_kind "rgb".
    Returns x: (B, 3, S, S) float32 network input, target: (B, 2) float32 double-angle
    vectors encode_double_angle(rotate_label(alpha_t, angle)).
    """
    f = np.asarray(fields)
    if f.ndim != 4:
        raise FrameShapeError(f"fields have shape {f.shape}; expected (B, S, S, 3)")
    if input_kind not in ("normals", "rgb"):
        raise InputError(f"input_kind {input_kind!r}; expected 'normals' or 'rgb'")
    if input_kind == "rgb" and fill_rgb is None:
        raise InputError("fill_rgb is None; expected (B, 3) background colours for input_kind 'rgb'")
    out = np.empty((f.shape[0], 3, f.shape[1], f.shape[2]), dtype=np.float32)
    for i in range(f.shape[0]):
        if input_kind == "normals":
            a = augment_normals(f[i], angles_rad[i], shifts_xy_px[i])
        else:
            a = augment_rgb(f[i], angles_rad[i], shifts_xy_px[i], cast(np.ndarray, fill_rgb)[i])
        out[i] = a.transpose(2, 0, 1)
    target = encode_double_angle(rotate_label(alpha_t_rad, angles_rad)).astype(np.float32)
    return out, target
