"""Rotation-invariant features of one contact: what the unknown-object signature is made of.

Every feature is a pure function of a NormalMap (normals (H, W, 3) sensor
frame, contact mask (H, W) bool, mm_per_px) that does not change when the
contact turns about the sensor z axis or moves on the pad, and is in physical
units (mm, deg) so that one signature serves any output resolution:

  log_area_mm2     log of the contact area, mm^2
  log_length_mm    log of the contact's length, 4 sqrt(major second moment), mm
  elongation       1 - sqrt(minor / major second moment) (0 round, -> 1 a line)
  compactness      log(perimeter^2 / (4 pi area)) of the mask outline (0 a disc)
  solidity         area / convex-hull area (1 convex, less for teeth and gaps)
  coherence        |double-angle mean| of the in-plane normals (1 parallel, 0 isotropic)
  axis_relation    cos 2 (normal axis - mask axis) (-1: normals across the shape, a stick)
  tilt_mean_deg    mean angle of the normals from +z inside the contact, deg
  tilt_p90_deg     90th percentile of that angle, deg
  flat_fraction    share of the contact tilted less than 2 deg (flat tops)
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from equitac_sdk.geometry.contact_axes import axis_of_moments, in_plane_axis, mask_moments

FEATURE_NAMES = ("log_area_mm2", "log_length_mm", "elongation", "compactness", "solidity", "coherence",
                 "axis_relation", "tilt_mean_deg", "tilt_p90_deg", "flat_fraction")
FLAT_TILT_DEG = 2.0


def _outline(mask_u8):
    contours, _ = cv2.findContours(mask_u8, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    return contours


def _around_contact(mask: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mask and normals cut to the contact's bounding box plus a 1 px empty border (views).

    Every feature is invariant to where the contact sits, so the cut changes
    none of them; a press covers a few percent of the pad, and the per-pixel
    work (nonzero, moments, outline) shrinks with it. The border keeps the
    outline exactly as it is in the whole map.
    """
    x, y, w, h = cv2.boundingRect(np.ascontiguousarray(mask).view(np.uint8))
    if w == 0 or h == 0:
        return mask, normals
    r0, c0 = max(y - 1, 0), max(x - 1, 0)
    r1, c1 = min(y + h + 1, mask.shape[0]), min(x + w + 1, mask.shape[1])
    return mask[r0:r1, c0:c1], normals[r0:r1, c0:c1]


def linear_percentile(values: np.ndarray, q: float) -> float:
    """The q-th percentile (0..100) of a non-empty 1-D array, as np.percentile's default 'linear' method.

    Two order statistics by np.partition and the same interpolation, without
    np.percentile's general machinery (a third of the guard's time on a press).
    """
    v = np.asarray(values).ravel()
    k = (v.size - 1) * (float(q) / 100.0)
    lo = int(math.floor(k))
    hi = min(lo + 1, v.size - 1)
    part = np.partition(v, (lo, hi)) if hi != lo else np.partition(v, lo)
    a, b = float(part[lo]), float(part[hi])
    frac = k - lo
    return a + (b - a) * frac if frac else a


def contact_features(normals, mask, mm_per_px: float) -> np.ndarray:
    """(len(FEATURE_NAMES),) float64 features of one contact (see module docstring); NaN-free.

    normals: (H, W, 3) float sensor-frame unit normals; mask: (H, W) bool, at least one pixel;
    mm_per_px: pitch of this map. Inputs are not modified.
    """
    full_mask = np.ascontiguousarray(mask, dtype=bool)
    full_normals = np.ascontiguousarray(normals)
    m, _ = _around_contact(full_mask, full_normals)
    n_px, sxx, syy, sxy = mask_moments(m)
    if n_px == 0:
        raise ValueError("contact_features needs a non-empty contact mask")
    mm2 = float(mm_per_px) ** 2
    spread = math.hypot(0.5 * (sxx - syy), sxy)
    major = 0.5 * (sxx + syy) + spread + 1.0 / 12.0  # + a pixel's own second moment
    length_mm = 4.0 * math.sqrt(major) * float(mm_per_px)
    m_axis, elongation = axis_of_moments(n_px, sxx, syy, sxy)
    contours = _outline(np.ascontiguousarray(m).view(np.uint8))
    perimeter = sum(cv2.arcLength(c, True) for c in contours)
    compactness = math.log(max(perimeter, 1.0) ** 2 / (4.0 * math.pi * n_px) + 1e-9)
    hull = cv2.convexHull(np.concatenate(contours).reshape(-1, 2)) if contours else None
    hull_area = cv2.contourArea(hull) if hull is not None else 0.0
    solidity = min(1.0, n_px / hull_area) if hull_area > 0 else 1.0
    # (n_px, 3): one gather (np.take of the flat indices) for every per-pixel feature
    inside = np.take(full_normals.reshape(-1, 3), np.flatnonzero(full_mask), axis=0)
    n_axis, coherence = in_plane_axis(inside[:, 0].astype(np.float64), inside[:, 1].astype(np.float64))
    relation = math.cos(2.0 * (n_axis - m_axis)) if math.isfinite(n_axis) and math.isfinite(m_axis) else 0.0
    # the tilt in the normals' own precision (float32 arccos is twice as fast; features agree to 1e-5 deg),
    # its mean accumulated in float64
    tilt = np.degrees(np.arccos(np.clip(inside[:, 2], -1.0, 1.0)))
    return np.array([
        math.log(n_px * mm2), math.log(length_mm), elongation, compactness, solidity, coherence, relation,
        float(tilt.mean(dtype=np.float64)), linear_percentile(tilt, 90.0),
        float(np.count_nonzero(tilt < FLAT_TILT_DEG)) / n_px,
    ], dtype=np.float64)
