"""The no-contact background frame stored with a model, and its statistics.

The calibration background travels inside the ONNX metadata as a lossless
PNG (base64 text, ~190 kB at 480x640), so a shipped model reconstructs out of
the box; a user-captured background of the same aspect replaces it.
"""
from __future__ import annotations

import base64

import cv2
import numpy as np

from equitac_sdk.errors import ModelMetadataError


def encode_background_png(image_rgb: np.ndarray) -> str:
    """(H, W, 3) uint8 RGB -> base64 text of a lossless PNG (stored as RGB semantics)."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(image_rgb[..., ::-1]), [cv2.IMWRITE_PNG_COMPRESSION, 9])
    if not ok:
        raise ValueError("PNG encoding of the background failed")
    return base64.b64encode(buf.tobytes()).decode("ascii")


def decode_background_png(text: str, expected_hw_px=None) -> np.ndarray:
    """Inverse of encode_background_png -> (H, W, 3) uint8 RGB; ModelMetadataError if unusable."""
    try:
        raw = np.frombuffer(base64.b64decode(text.encode("ascii"), validate=True), dtype=np.uint8)
        bgr = cv2.imdecode(raw, cv2.IMREAD_COLOR)
    except (ValueError, TypeError, AttributeError) as exc:
        raise ModelMetadataError(f"stored background is not base64 PNG text ({exc}); expected a PNG image") from exc
    if bgr is None or bgr.ndim != 3:
        raise ModelMetadataError("stored background does not decode as a colour PNG; expected a PNG image")
    if expected_hw_px is not None and tuple(bgr.shape[:2]) != tuple(expected_hw_px):
        raise ModelMetadataError(
            f"stored background is {bgr.shape[0]}x{bgr.shape[1]} px; metadata says {tuple(expected_hw_px)}"
        )
    return np.ascontiguousarray(bgr[..., ::-1])


def background_statistics(image_rgb: np.ndarray) -> dict:
    """Per-channel mean and standard deviation (uint8 levels) of a background frame.

    Stored in the metadata so a replacement background can be compared with the
    calibration one (a very different mean means other LEDs or exposure).
    """
    x = np.asarray(image_rgb, dtype=np.float64).reshape(-1, 3)
    return {"mean_rgb": [round(float(v), 3) for v in x.mean(0)], "std_rgb": [round(float(v), 3) for v in x.std(0)]}
