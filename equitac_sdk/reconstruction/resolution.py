"""Frame sizes relative to the calibration: aspect checks, pitch, pixel coordinates.

A frame at another resolution is the same gel seen with a coarser or finer
pixel grid: the calibration at (Hc, Wc) px and mm_per_px serves an (H, W)
frame of the same aspect with a pitch mm_per_px * Wc / W. The MLP's pixel
coordinates (U, V) are normalised to the full sensor, so one model serves
every size.
"""
from __future__ import annotations

import cv2
import numpy as np

from equitac_sdk.errors import FrameShapeError


def check_same_aspect(hw_px, calibration_hw_px, name="frame") -> tuple[int, int]:
    """Return (H, W) as ints; FrameShapeError unless H:W equals the calibration's exactly.

    Exact (integer cross-multiplication) because a frame of another aspect is
    another crop or another camera mode, and would silently shift U, V.
    """
    h, w = (int(v) for v in hw_px)
    hc, wc = (int(v) for v in calibration_hw_px)
    if h <= 0 or w <= 0 or h * wc != w * hc:
        raise FrameShapeError(
            f"{name} is {h}x{w} px (aspect {w / max(h, 1):.4f}); expected the calibration's aspect "
            f"{hc}x{wc} px (W/H {wc / hc:.4f}), e.g. {hc}x{wc} or {hc // 2}x{wc // 2} px"
        )
    return h, w


def mm_per_px_at(hw_px, calibration_hw_px, calibration_mm_per_px: float) -> float:
    """Pixel pitch (mm/px) of an (H, W) frame of the calibrated sensor."""
    return float(calibration_mm_per_px) * float(calibration_hw_px[1]) / float(hw_px[1])


def normalised_pixel_coordinates(hw_px) -> tuple[np.ndarray, np.ndarray]:
    """(U, V) of every pixel centre, each (H, W) float32 in (-1, 1).

    U = 2 (u + 0.5) / W - 1 along +W, V = 2 (v + 0.5) / H - 1 along +H (down).
    Pixel centres, not indices, so a 2x-downsampled pixel gets the mean
    coordinate of the four full-resolution pixels it averages.
    """
    h, w = (int(v) for v in hw_px)
    u = (2.0 * (np.arange(w, dtype=np.float64) + 0.5) / w - 1.0).astype(np.float32)
    v = (2.0 * (np.arange(h, dtype=np.float64) + 0.5) / h - 1.0).astype(np.float32)
    return np.broadcast_to(u[None, :], (h, w)).copy(), np.broadcast_to(v[:, None], (h, w)).copy()


def resize_image(image: np.ndarray, hw_px) -> np.ndarray:
    """Resize an (H, W, C) image to hw_px: area averaging when shrinking, bilinear when enlarging.

    Area averaging is what a coarser sensor pixel would integrate, so colours
    keep their meaning for the per-pixel MLP. Returns the input itself when
    the size already matches (callers must not write into it).
    """
    h, w = (int(v) for v in hw_px)
    if image.shape[:2] == (h, w):
        return image
    interp = cv2.INTER_AREA if h < image.shape[0] else cv2.INTER_LINEAR
    return cv2.resize(image, (w, h), interpolation=interp)
