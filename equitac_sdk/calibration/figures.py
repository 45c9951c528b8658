"""Review figure: raw frame | colour-coded normal map | contact mask, one row per press.

Colour code of a normal (sensor frame, y up): R = (nx + 1)/2, G = (ny + 1)/2,
B = nz, so a flat gel is (128, 128, 255) (light blue), normals tilted right
are pinker, tilted up (towards the top of the image) greener.
"""
from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np


def normal_map_to_rgb(normals) -> np.ndarray:
    """(H, W, 3) sensor-frame normals -> (H, W, 3) uint8 RGB colour code (see module docstring)."""
    n = np.asarray(normals, dtype=np.float32)
    rgb = np.stack([(n[..., 0] + 1) * 0.5, (n[..., 1] + 1) * 0.5, np.clip(n[..., 2], 0, 1)], axis=-1)
    return np.clip(np.rint(rgb * 255), 0, 255).astype(np.uint8)


def _label(img, text):
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 3, cv2.LINE_AA)
    cv2.putText(img, text, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (255, 255, 255), 1, cv2.LINE_AA)
    return img


def press_figure(reconstructor, press_set, indices, circles=None) -> np.ndarray:
    """(rows * h, 3 * w, 3) uint8 RGB: per press the frame, its normal map and mask at the reconstructor's size.

    circles: optional (centres (N, 2), radii (N,)) in full-resolution px, drawn in white on the mask panel.
    """
    rows = []
    for i in indices:
        nmap = reconstructor.reconstruct(press_set.images[i])
        h, w = nmap.contact_mask.shape
        raw = cv2.resize(press_set.images[i], (w, h), interpolation=cv2.INTER_AREA)
        colour = normal_map_to_rgb(nmap.normals)
        mask = np.repeat((nmap.contact_mask * 255).astype(np.uint8)[..., None], 3, axis=2)
        if circles is not None:
            s = w / press_set.hw_px[1]
            c = circles[0][i]
            cv2.circle(mask, (int(round((c[0] + 0.5) * s - 0.5)), int(round((c[1] + 0.5) * s - 0.5))),
                       int(round(circles[1][i] * s)), (255, 80, 80), 1, cv2.LINE_AA)
        rows.append(np.concatenate([_label(raw.copy(), f"press {i}: frame"), _label(colour, "normal map"),
                                    _label(mask, "contact mask (label circle red)")], axis=1))
    return np.concatenate(rows, axis=0)


def save_rgb_png(path, image_rgb) -> Path:
    """Write an RGB uint8 image as PNG (cv2 writes BGR, so the channels are swapped here)."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(p), np.ascontiguousarray(image_rgb[..., ::-1])):
        raise OSError(f"could not write {p}")
    return p
