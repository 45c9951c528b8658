"""Frame -> network input, shared by training and runtime (numpy + OpenCV only).

Written once here; equitac_sdk.training imports it, so a model sees the same
pixels when trained and when run. Steps for a normal map (H, W, 3), sensor
frame (x along +W, y up, z out of the gel):

1. crop the centred square of side min(H, W) (rows/cols offset (H - s) // 2, (W - s) // 2),
2. resize to input_px x input_px with cv2.INTER_AREA (area averaging: no aliasing
   of the fine thread patterns when shrinking),
3. renormalise every vector to unit length (averaging shortens them); a
   vanishing vector becomes the flat normal (0, 0, 1),
4. channels first: (3, S, S) float32 in the order (nx, ny_up, nz).

The RGB ablation uses steps 1, 2 and 4 on colours scaled to [0, 1].
"""
from __future__ import annotations

import cv2
import numpy as np

from equitac_sdk.errors import ConfigError, FrameDtypeError, FrameShapeError, NonFiniteError
from equitac_sdk.tactile import check_rgb_image

NORMAL_CHANNELS = ("nx", "ny_up", "nz")
RGB_CHANNELS = ("r", "g", "b")


def _check_input_px(input_px) -> int:
    if not isinstance(input_px, (int, np.integer)) or int(input_px) <= 0:
        raise ConfigError(f"input_px is {input_px!r}; expected a positive int (network input side in px)")
    return int(input_px)


def _check_hw3_float(array, name):
    if not isinstance(array, np.ndarray):
        raise FrameDtypeError(f"{name} is a {type(array).__name__}; expected a numpy.ndarray (H, W, 3)")
    if array.ndim != 3 or array.shape[2] != 3 or min(array.shape[:2]) < 1:
        raise FrameShapeError(f"{name} has shape {array.shape}; expected (H, W, 3) with H, W >= 1")
    if not np.issubdtype(array.dtype, np.floating):
        raise FrameDtypeError(f"{name} has dtype {array.dtype}; expected a float array")
    if not np.all(np.isfinite(array)):
        raise NonFiniteError(f"{name} contains NaN or Inf; expected finite values")
    return array


def center_square(image: np.ndarray) -> np.ndarray:
    """(H, W, ...) -> (s, s, ...) centred crop, s = min(H, W). A view of the input (not written to)."""
    h, w = image.shape[:2]
    s = min(h, w)
    r0, c0 = (h - s) // 2, (w - s) // 2
    return image[r0:r0 + s, c0:c0 + s]


def _resize_square(image: np.ndarray, input_px: int) -> np.ndarray:
    sq = np.ascontiguousarray(center_square(image), dtype=np.float32)
    if sq.shape[0] == input_px:
        return sq.copy()
    return cv2.resize(sq, (input_px, input_px), interpolation=cv2.INTER_AREA)


def square_normals(normals: np.ndarray, input_px: int) -> np.ndarray:
    """(H, W, 3) float normals -> (S, S, 3) float32 unit normals, S = input_px (steps 1-3).

    Returns a new array; the input is not modified.
    """
    s = _check_input_px(input_px)
    _check_hw3_float(normals, "normal map")
    out = _resize_square(normals, s)  # a new float32 array, safe to write
    norm = np.sqrt(np.einsum("ijk,ijk->ij", out, out))
    flat = norm < 1e-6
    out /= np.maximum(norm, np.float32(1e-6))[..., None]
    if flat.any():
        out[flat] = (0.0, 0.0, 1.0)
    return out


def normals_to_input(normals: np.ndarray, input_px: int) -> np.ndarray:
    """(H, W, 3) normal map -> (3, S, S) float32 network input (nx, ny_up, nz)."""
    return np.ascontiguousarray(square_normals(normals, input_px).transpose(2, 0, 1))


def square_rgb01(image01: np.ndarray, input_px: int) -> np.ndarray:
    """(H, W, 3) float RGB in [0, 1] -> (S, S, 3) float32 (steps 1-2). New array."""
    s = _check_input_px(input_px)
    _check_hw3_float(image01, "RGB image")
    return _resize_square(image01, s)


def rgb_to_input(image: np.ndarray, input_px: int) -> np.ndarray:
    """(H, W, 3) uint8 RGB tactile frame -> (3, S, S) float32 in [0, 1] (the rgb ablation's input)."""
    check_rgb_image(image)
    sq = square_rgb01(image.astype(np.float32) / np.float32(255.0), input_px)
    return np.ascontiguousarray(sq.transpose(2, 0, 1))
