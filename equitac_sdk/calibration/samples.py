"""Per-pixel training samples (dR, dG, dB, U, V) -> (gx, gy) from ball presses.

Features are exactly what the runtime feeds the ONNX graph (see
equitac_sdk.reconstruction.onnx_reconstructor): the colour difference
press - background in uint8 levels (RGB) and the pixel centre (U, V)
normalised to the full sensor, or (features="absolute") the frame's and the
background's colours beside U, V. Targets are the analytic cap gradients
(image frame, v down), area-averaged like the colours when a scale > 1
stands for a lower-resolution frame.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from equitac_sdk.calibration.sphere import pixel_centres_full_res, sphere_gradients
from equitac_sdk.errors import CalibrationError
from equitac_sdk.reconstruction.resolution import normalised_pixel_coordinates, resize_image


@dataclass(frozen=True)
class PressGrid:
    """One press at one scale: features (h, w, 5) float32, targets (h, w, 2) float32,
    contact (h, w) bool (pixel fully inside the disc), flat (h, w) bool (far from it)."""

    features: np.ndarray
    targets: np.ndarray
    contact: np.ndarray
    flat: np.ndarray


def press_grid(image_rgb, background_rgb, centre_xy_px, radius_px: float, ball_radius_px: float,
               scale: int = 1, flat_margin: float = 1.5, contact_target: str = "area",
               features: str = "difference") -> PressGrid:
    """Features and ground truth of one press downsampled by `scale` (centre, radii in full-res px).

    contact_target="area": a contact pixel lies wholly inside the disc and its
    target is the area mean of the full-resolution gradients. "centre": a
    contact pixel has its centre inside the disc and its target is the ball's
    gradient at that centre; this is how `equitac bench normals` scores, and it
    also trains the rim pixels that straddle the contact edge (CalibrationConfig).
    features="difference": (h, w, 5) [dR, dG, dB, U, V]; "absolute": (h, w, 8)
    [R, G, B, U, V, bgR, bgG, bgB], the two layouts the runtime feeds its graph.
    """
    h_full, w_full = image_rgb.shape[:2]
    if h_full % scale or w_full % scale:
        raise CalibrationError(f"press size {h_full}x{w_full} px is not divisible by scale {scale}")
    hw = (h_full // scale, w_full // scale)
    img = resize_image(image_rgb, hw).astype(np.float32)
    bg = resize_image(background_rgb, hw).astype(np.float32)
    u, v = normalised_pixel_coordinates(hw)
    uv = [u[..., None], v[..., None]]
    if features == "difference":
        feats = np.concatenate([img - bg] + uv, axis=-1)
    elif features == "absolute":
        feats = np.concatenate([img] + uv + [bg], axis=-1)
    else:
        raise CalibrationError(f"features {features!r}; expected 'difference' or 'absolute'")
    xs, ys = pixel_centres_full_res(hw, scale)
    if contact_target == "centre":
        gx, gy, inside = sphere_gradients(xs, ys, centre_xy_px, radius_px, ball_radius_px)
        targets, inside_f = np.stack([gx, gy], axis=-1).astype(np.float32), inside.astype(np.float32)
    elif contact_target == "area":
        x, y = pixel_centres_full_res((h_full, w_full))
        gx, gy, inside = sphere_gradients(x, y, centre_xy_px, radius_px, ball_radius_px)
        targets = np.stack([gx, gy], axis=-1).astype(np.float32)
        inside_f = inside.astype(np.float32)
        if scale > 1:
            targets = resize_image(targets, hw)
            inside_f = resize_image(inside_f, hw)
    else:
        raise CalibrationError(f"contact_target {contact_target!r}; expected 'area' or 'centre'")
    dist = np.hypot(xs - centre_xy_px[0], ys - centre_xy_px[1])
    return PressGrid(feats.astype(np.float32), np.asarray(targets, np.float32), inside_f > 0.999,
                     dist > flat_margin * radius_px)


def sample_presses(press_set, indices, centres_xy_px, radii_px, *, scales=(1, 2), contact_per_press=6000,
                   flat_per_press=3000, flat_margin=1.5, seed=0, contact_target="area", features="difference"):
    """Random contact and flat pixels of the given presses at every scale.

    Returns (features (N, 5) float32, targets (N, 2) float32). Per press and
    scale at most contact_per_press contact pixels (all if fewer) and
    flat_per_press flat pixels, whose target is a zero gradient.
    """
    rng = np.random.default_rng(seed)
    feats, targs = [], []
    for i in indices:
        for s in scales:
            g = press_grid(press_set.images[i], press_set.background, centres_xy_px[i], float(radii_px[i]),
                           press_set.ball_radius_px, s, flat_margin, contact_target, features)
            for mask, n in ((g.contact, contact_per_press), (g.flat, flat_per_press)):
                idx = np.flatnonzero(mask)
                if n == 0 or idx.size == 0:
                    continue
                pick = idx if idx.size <= n else rng.choice(idx, n, replace=False)
                feats.append(g.features.reshape(-1, g.features.shape[-1])[pick])
                targs.append(g.targets.reshape(-1, 2)[pick] if mask is g.contact else np.zeros((pick.size, 2),
                                                                                             np.float32))
    if not feats:
        raise CalibrationError("no training pixels: every press was skipped or has no contact disc")
    return np.concatenate(feats), np.concatenate(targs)
