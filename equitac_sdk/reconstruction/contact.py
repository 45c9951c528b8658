"""Contact mask: where the gel differs clearly from its background frame.

Rule, in this order (all at the output resolution):
1. m = |frame - background| (L2 over R, G, B; uint8 levels), Gaussian-blurred
   with sigma blur_sigma_mm, so sensor noise and JPEG speckle do not pass;
2. m > threshold_rgb_levels;
3. an opening with a 3x3 kernel drops isolated specks, and components
   smaller than min_area_mm2 are dropped (dust, scratches, marker dots);
4. holes are filled: the flat top of a pressed object barely changes colour
   (zero gradient looks like no contact) but is inside the contact;
5. erosion by erosion_mm removes the rim, where the gel's shading and the
   object's shadow change colour without the gel touching the object.
Sizes are in mm so the same rule holds at every output resolution.
"""
from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from pydantic import ConfigDict, Field
from equitac_sdk.configuration import EquitacConfig


_CHANNEL_SUM = np.ones((1, 3), dtype=np.float32)


class ContactMaskConfig(EquitacConfig):
    """Parameters of the contact mask (see module docstring)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    threshold_rgb_levels: float = Field(default=20.0, gt=0.0, le=441.0)
    blur_sigma_mm: float = Field(default=0.06, ge=0.0, le=2.0)
    erosion_mm: float = Field(default=0.1, ge=0.0, le=5.0)
    min_area_mm2: float = Field(default=0.3, ge=0.0)
    flatten_outside: bool = True  # normals outside the mask set to (0, 0, 1)


def difference_magnitude(diff_hwc: np.ndarray) -> np.ndarray:
    """(H, W, 3) float32 colour difference (uint8 levels) -> (H, W) float32 L2 magnitude.

    OpenCV's per-pixel multiply, channel sum and sqrt: one pass each over the
    interleaved frame, the same values as sqrt(d0^2 + d1^2 + d2^2) in float32.
    """
    d = np.ascontiguousarray(diff_hwc, dtype=np.float32)
    squared_sum = cv2.transform(cv2.multiply(d, d), _CHANNEL_SUM)
    return cv2.sqrt(squared_sum).reshape(d.shape[:2])


def contact_mask(magnitude: np.ndarray, config: ContactMaskConfig, mm_per_px: float) -> np.ndarray:
    """(H, W) float32 difference magnitude -> (H, W) bool contact mask (the input is not modified)."""
    m: np.ndarray = np.asarray(magnitude, dtype=np.float32)
    sigma_px = config.blur_sigma_mm / mm_per_px
    if sigma_px >= 0.3:
        m = cv2.GaussianBlur(m, (0, 0), sigma_px)
    mask: np.ndarray = (m > config.threshold_rgb_levels).astype(np.uint8)
    mask = cv2.morphologyEx(mask, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8))
    contours, _ = cv2.findContours(mask, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    min_area_px = config.min_area_mm2 / (mm_per_px * mm_per_px)
    mask[:] = 0
    kept: list[Any] = [c for c in contours if cv2.contourArea(c) >= min_area_px]
    if kept:
        cv2.drawContours(mask, kept, -1, (1, 0, 0, 0), thickness=cv2.FILLED)  # colour 1 (OpenCV Scalar)
    r = int(round(config.erosion_mm / mm_per_px))
    if r > 0:
        kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        mask = cv2.erode(mask, kernel)
    return mask.astype(bool)
