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

import math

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


def _check_hw3_float(array, name, finite: bool = True):
    if not isinstance(array, np.ndarray):
        raise FrameDtypeError(f"{name} is a {type(array).__name__}; expected a numpy.ndarray (H, W, 3)")
    if array.ndim != 3 or array.shape[2] != 3 or min(array.shape[:2]) < 1:
        raise FrameShapeError(f"{name} has shape {array.shape}; expected (H, W, 3) with H, W >= 1")
    if not np.issubdtype(array.dtype, np.floating):
        raise FrameDtypeError(f"{name} has dtype {array.dtype}; expected a float array")
    if finite and not np.all(np.isfinite(array)):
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


def _renormalise(out: np.ndarray) -> np.ndarray:
    """Unit vectors in place (area averaging shortens them); a vanishing vector becomes (0, 0, 1)."""
    norm = np.sqrt(np.einsum("ijk,ijk->ij", out, out))
    flat = norm < 1e-6
    out /= np.maximum(norm, np.float32(1e-6))[..., None]
    if flat.any():
        out[flat] = (0.0, 0.0, 1.0)
    return out


def square_normals(normals: np.ndarray, input_px: int) -> np.ndarray:
    """(H, W, 3) float normals -> (S, S, 3) float32 unit normals, S = input_px (steps 1-3).

    Returns a new array; the input is not modified.
    """
    s = _check_input_px(input_px)
    _check_hw3_float(normals, "normal map")
    return _renormalise(_resize_square(normals, s))  # a new float32 array, safe to write


def area_blocks(side_px: int, input_px: int) -> tuple[int, int] | None:
    """(p, q): every p source px of a side_px square area-resize to exactly q of input_px, or None.

    INTER_AREA maps the source window [i * r, (i + 1) * r), r = side / input,
    onto output pixel i, so a source block starting at a multiple of p
    (r = p / q in lowest terms) resizes on its own to the same values as in
    the whole square, provided r is exact in binary (q a power of two: 240 ->
    96 is 5 / 2, 120 -> 96 is 5 / 4). None: shrinking with another ratio, or
    no shrinking at all (then the whole square is resized as before).
    """
    if side_px <= input_px:
        return None
    g = math.gcd(side_px, input_px)
    p, q = side_px // g, input_px // g
    return (p, q) if q & (q - 1) == 0 else None


_FLAT_SQUARES: dict[tuple[int, int], np.ndarray] = {}  # (side, input_px) -> resized flat square; a few sizes


def _flat_square(side_px: int, input_px: int) -> np.ndarray:
    """The whole flat square (0, 0, 1) area-resized to input_px and renormalised, as the full path
    computes it (cached)."""
    key = (side_px, input_px)
    cached = _FLAT_SQUARES.get(key)
    if cached is None:
        flat = np.zeros((side_px, side_px, 3), dtype=np.float32)
        flat[..., 2] = 1.0
        cached = _renormalise(cv2.resize(flat, (input_px, input_px), interpolation=cv2.INTER_AREA))
        cached.setflags(write=False)
        _FLAT_SQUARES[key] = cached
    return cached


def square_contact_normals(normals: np.ndarray, contact_mask: np.ndarray, input_px: int) -> np.ndarray:
    """square_normals(normals, input_px) for a map that is exactly (0, 0, 1) outside contact_mask.

    Resizes only the block-aligned bounding box of the contact (area_blocks)
    and pastes it into the resized flat square: the same values at a fraction
    of the cost (a press covers a few percent of the pad). Falls back to the
    whole square where the ratio has no exact blocks. The caller guarantees
    the flatness (NormalMap.flat_outside_contact); inputs are not modified.
    """
    S = _check_input_px(input_px)
    _check_hw3_float(normals, "normal map", finite=False)  # the box is checked below; outside it is flat
    h, w = normals.shape[:2]
    side = min(h, w)
    blocks = area_blocks(side, S)
    mask_sq = center_square(np.asarray(contact_mask, dtype=bool))
    if blocks is None or mask_sq.shape != (side, side):
        return square_normals(normals, S)
    p, q = blocks
    x, y, bw, bh = cv2.boundingRect(np.ascontiguousarray(mask_sq).view(np.uint8))
    out = _flat_square(side, S).copy()
    if bw == 0 or bh == 0:
        return out
    x0, y0 = (x // p) * p, (y // p) * p
    x1, y1 = -(-(x + bw) // p) * p, -(-(y + bh) // p) * p
    block = np.ascontiguousarray(center_square(normals)[y0:y1, x0:x1], dtype=np.float32)
    if not np.all(np.isfinite(block)):
        raise NonFiniteError("normal map contains NaN or Inf in the contact; expected finite values")
    ow, oh = (x1 - x0) // p * q, (y1 - y0) // p * q
    oy, ox = y0 // p * q, x0 // p * q
    # renormalising is per pixel: only the pasted box needs it, the rest is the cached flat square's
    out[oy:oy + oh, ox:ox + ow] = _renormalise(cv2.resize(block, (ow, oh), interpolation=cv2.INTER_AREA))
    return out


def normals_to_input(normals: np.ndarray, input_px: int) -> np.ndarray:
    """(H, W, 3) normal map -> (3, S, S) float32 network input (nx, ny_up, nz)."""
    return np.ascontiguousarray(square_normals(normals, input_px).transpose(2, 0, 1))


def square_normal_map(normal_map, input_px: int) -> np.ndarray:
    """NormalMap -> (S, S, 3) unit normals (steps 1-3); only the contact's box when the map is flat outside it."""
    if normal_map.flat_outside_contact:
        return square_contact_normals(normal_map.normals, normal_map.contact_mask, input_px)
    return square_normals(normal_map.normals, input_px)


def normal_map_to_input(normal_map, input_px: int) -> np.ndarray:
    """NormalMap -> (3, S, S) network input (see square_normal_map)."""
    return np.ascontiguousarray(square_normal_map(normal_map, input_px).transpose(2, 0, 1))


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
