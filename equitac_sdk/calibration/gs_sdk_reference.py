"""gs_sdk's own reconstruction, written out in numpy: the independent check of an import.

gs_sdk (the GelSight calibration tool the paper's code uses) stores a per-pixel
MLP `BGRXYMLPNet` (fc1 5->32, fc2, fc3 32->32, fc4 32->2, ReLU between) as a
torch state_dict. Its conventions, read from gs_sdk's `gs_reconstruct.py` and
`calibration/prepare_data.py`:

* input per pixel: (B, G, R) / 255 of the raw frame as cv2.imread gives it,
  then x = u / W and y = v / H (u, v integer column / row indices);
* output: gradient *angles*; the gradient of a press is
  G = tan(out(frame)) - tan(out(background));
* labels were arctan2(dx, dz) of a ball seen from the camera, i.e. gs_sdk's
  height grows away from the camera (a press is a dent, dz/du > 0 right of
  its centre).

The SDK's gradients point the other way (z towards the camera, a press is a
cap; equitac_sdk.calibration.sphere), so g_sdk = -G and, with
reconstruction.gradients, the sensor-frame normal (y up) is
(G_x, -G_y, 1) / |.|. Nothing here is shared with the ONNX export, which folds
the same conventions into weights: the two agreeing is the import's test.
"""
from __future__ import annotations

import numpy as np

GS_SDK_LAYERS = ("fc1", "fc2", "fc3", "fc4")


def gs_sdk_features(image_bgr: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 BGR -> (H, W, 5) float64 gs_sdk features [B/255, G/255, R/255, u/W, v/H]."""
    h, w = image_bgr.shape[:2]
    xx, yy = np.meshgrid(np.arange(w) / w, np.arange(h) / h, indexing="xy")
    return np.concatenate([np.asarray(image_bgr, np.float64) / 255.0, xx[..., None], yy[..., None]], axis=2)


def gs_sdk_mlp(state: dict, features: np.ndarray) -> np.ndarray:
    """BGRXYMLPNet forward pass in float64: (..., 5) features -> (..., 2) gradient angles (rad).

    state: {"fc1.weight": (32, 5), "fc1.bias": (32,), ..., "fc4.weight": (2, 32), ...} numpy arrays.
    """
    x = np.asarray(features, np.float64)
    for k, name in enumerate(GS_SDK_LAYERS):
        x = x @ np.asarray(state[f"{name}.weight"], np.float64).T + np.asarray(state[f"{name}.bias"], np.float64)
        if k < len(GS_SDK_LAYERS) - 1:
            x = np.maximum(x, 0.0)
    return x


def gs_sdk_gradients(state: dict, image_bgr: np.ndarray, background_bgr: np.ndarray) -> np.ndarray:
    """gs_sdk's G = tan(out(frame)) - tan(out(background)), (H, W, 2) float64, gs_sdk's sign (a press is a dent)."""
    return np.tan(gs_sdk_mlp(state, gs_sdk_features(image_bgr))) - np.tan(
        gs_sdk_mlp(state, gs_sdk_features(background_bgr)))


def gs_sdk_sensor_normals(state: dict, image_bgr: np.ndarray, background_bgr: np.ndarray) -> np.ndarray:
    """Unit normals in the SDK's sensor frame (x along +W, y up, z towards the camera), (H, W, 3) float64."""
    g = gs_sdk_gradients(state, image_bgr, background_bgr)
    n = np.stack([g[..., 0], -g[..., 1], np.ones(g.shape[:2])], axis=-1)
    return n / np.linalg.norm(n, axis=-1, keepdims=True)
