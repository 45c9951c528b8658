"""One picture of one tactile frame: raw frame | normal map | contact mask, axes and status drawn on.

Pure numpy + OpenCV (no matplotlib), so the live view and the import report
use the same drawing at sensor rate. Colour code of the normal map as in
calibration.figures (R = (nx + 1)/2, G = (ny + 1)/2, B = nz; flat gel light blue).
Axes are drawn in the sensor frame convention (angle CCW from +x, y up).
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from equitac_sdk.calibration.figures import normal_map_to_rgb
from equitac_sdk.reconstruction.resolution import resize_image
from equitac_sdk.tactile import NormalMap, check_rgb_image

GREEN = (60, 220, 60)
RED = (235, 60, 60)
YELLOW = (240, 220, 40)


def _text(img, text, row, colour=(255, 255, 255)):
    y = 16 + 18 * row
    cv2.putText(img, text, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (6, y), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour, 1, cv2.LINE_AA)


def draw_axis(img, angle_rad: float, colour, length_fraction: float = 0.4, thickness: int = 2) -> None:
    """Draw a line through the image centre at angle_rad (sensor frame: CCW from +x, y up), in place."""
    if angle_rad is None or not math.isfinite(angle_rad):
        return
    h, w = img.shape[:2]
    r = length_fraction * min(h, w)
    cx, cy = (w - 1) / 2.0, (h - 1) / 2.0
    dx, dy = r * math.cos(angle_rad), -r * math.sin(angle_rad)  # y up -> rows down
    cv2.line(img, (int(round(cx - dx)), int(round(cy - dy))), (int(round(cx + dx)), int(round(cy + dy))), colour,
             thickness, cv2.LINE_AA)


def tactile_panel(frame_rgb, normal_map: NormalMap, *, axes=(), lines=(), status_colour=(255, 255, 255)) -> np.ndarray:
    """(h, 3 w, 3) uint8 RGB panel at the normal map's size.

    frame_rgb: (H, W, 3) uint8 RGB (resized to the normal map). axes: [(angle rad, RGB colour, label)] drawn on
    the normal map. lines: text lines written on the mask panel (the first in status_colour).
    """
    frame = check_rgb_image(frame_rgb)
    h, w = normal_map.contact_mask.shape
    raw = np.ascontiguousarray(resize_image(frame, (h, w))).copy()
    colour = normal_map_to_rgb(normal_map.normals)
    mask = np.repeat((normal_map.contact_mask * 255).astype(np.uint8)[..., None], 3, axis=2)
    _text(raw, "frame", 0)
    _text(colour, "normal map", 0)
    for k, (angle, c, label) in enumerate(axes):
        draw_axis(colour, angle, c)
        _text(colour, label, k + 1, c)
    _text(mask, f"contact {normal_map.contact_fraction:.1%}", 0)
    for k, line in enumerate(lines):
        _text(mask, line, k + 1, status_colour if k == 0 else (255, 255, 255))
    return np.concatenate([raw, colour, mask], axis=1)
