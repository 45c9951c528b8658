"""Non-learned yaw estimators: what an engineer would try before training.

Both need one canonical reference normal map (the object as in the
demonstrations) and plug into TactileCorrector like the network does.
They are the baselines of `equitac bench angles`:

* PrincipalAxisYawEstimator: orientation of the contact region's second
  moments. No training, ~0.1 ms; blind to anything that does not change the
  outline (a round coin, a thread pattern inside a round contact) and only
  defined up to pi.
* RegistrationYawEstimator: in-plane rotation search that registers the
  reference normal field onto the frame's (centroid-aligned, coarse-to-fine,
  parabolic peak refinement), in the spirit of NormalFlow. Uses the whole
  field, so it sees texture, but every frame costs a few hundred rotations.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.estimation.preprocess import square_normals
from equitac_sdk.geometry.so2 import encode_double_angle, wrap_to_half_pi, wrap_to_pi
from equitac_sdk.geometry.vector_field import rotate_vector_field
from equitac_sdk.tactile import NormalMap


def contact_weight(normals_sq: np.ndarray) -> np.ndarray:
    """(S, S) weight of each pixel: in-plane tilt |(nx, ny)| (0 on a flat gel)."""
    return np.linalg.norm(normals_sq[..., :2], axis=-1)


def principal_axis_rad(weight: np.ndarray) -> tuple[float, float]:
    """(axis angle in [-pi/2, pi/2) sensor frame (y up), elongation 0..1) of a weight image.

    elongation = 1 - lambda_min / lambda_max of the second-moment matrix:
    0 for a round blob (no axis), towards 1 for a line.
    """
    h, w = weight.shape
    total = float(weight.sum())
    if total <= 0.0:
        return 0.0, 0.0
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    x, y = cols, -rows  # y up
    mx, my = (weight * x).sum() / total, (weight * y).sum() / total
    dx, dy = x - mx, y - my
    sxx, syy, sxy = (weight * dx * dx).sum() / total, (weight * dy * dy).sum() / total, (weight * dx * dy).sum() / total
    angle = 0.5 * math.atan2(2.0 * sxy, sxx - syy)
    tr, det = sxx + syy, sxx * syy - sxy * sxy
    disc = math.sqrt(max(tr * tr / 4.0 - det, 0.0))
    lmax, lmin = tr / 2.0 + disc, tr / 2.0 - disc
    return float(wrap_to_half_pi(angle)), float(1.0 - lmin / lmax) if lmax > 0 else 0.0


def _estimate(theta_rad: float, confidence: float) -> YawEstimate:
    alpha_t = float(wrap_to_half_pi(-theta_rad))
    return YawEstimate(double_angle=encode_double_angle(alpha_t) * confidence, alpha_t_rad=alpha_t,
                       confidence=float(np.clip(confidence, 0.0, 1.0)))


class PrincipalAxisYawEstimator:
    """In-hand yaw = principal axis of the contact now minus that of the reference."""

    def __init__(self, reference: NormalMap, input_px: int = 96):
        self.input_px = int(input_px)
        self._reference_axis, _ = principal_axis_rad(contact_weight(square_normals(reference.normals, self.input_px)))

    def estimate(self, normal_map: NormalMap) -> YawEstimate:
        axis, elongation = principal_axis_rad(contact_weight(square_normals(normal_map.normals, self.input_px)))
        return _estimate(float(wrap_to_half_pi(axis - self._reference_axis)), elongation)


def centre_on_contact(normals_sq: np.ndarray) -> np.ndarray:
    """Translate a square field so its contact centroid sits at the image centre (flat fill)."""
    wgt = contact_weight(normals_sq)
    total = float(wgt.sum())
    s = normals_sq.shape[0]
    if total <= 0:
        return normals_sq
    rows, cols = np.mgrid[0:s, 0:s]
    shift = ((s - 1) / 2.0 - (wgt * cols).sum() / total, (s - 1) / 2.0 - (wgt * rows).sum() / total)
    M = np.array([[1, 0, shift[0]], [0, 1, shift[1]]], dtype=np.float32)
    fill = (0.0, 0.0, 1.0)
    return np.stack([cv2.warpAffine(normals_sq[..., i], M, (s, s), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_CONSTANT, borderValue=(fill[i], 0.0, 0.0, 0.0))
                     for i in range(3)], -1)


class RegistrationYawEstimator:
    """In-hand yaw = rotation that best maps the reference normal field onto the frame's.

    score(g) = sum over pixels of <R_g . n_ref(R_g^-1 p), n(p)> restricted to
    (nx, ny): only tilted (contact) pixels count. Search over [-pi, pi)
    coarse_step_deg, then fine_step_deg around the best, then a parabola.
    """

    def __init__(self, reference: NormalMap, input_px: int = 64, coarse_step_deg: float = 6.0,
                 fine_step_deg: float = 1.0):
        self.input_px = int(input_px)
        self.coarse, self.fine = math.radians(coarse_step_deg), math.radians(fine_step_deg)
        self._ref = centre_on_contact(square_normals(reference.normals, self.input_px))
        self._self_score = float((self._ref[..., :2] ** 2).sum())

    def _score(self, target_xy: np.ndarray, g: float) -> float:
        return float((rotate_vector_field(self._ref, g)[..., :2] * target_xy).sum())

    def estimate(self, normal_map: NormalMap) -> YawEstimate:
        target = centre_on_contact(square_normals(normal_map.normals, self.input_px))[..., :2]
        grid = np.arange(-math.pi, math.pi, self.coarse)
        scores = np.array([self._score(target, g) for g in grid])
        best = float(grid[int(np.argmax(scores))])
        fine = best + np.arange(-self.coarse, self.coarse + 1e-9, self.fine)
        fs = np.array([self._score(target, g) for g in fine])
        i = int(np.argmax(fs))
        g = float(fine[i])
        if 0 < i < len(fs) - 1:
            denom = fs[i - 1] - 2 * fs[i] + fs[i + 1]
            if denom < 0:
                g += 0.5 * self.fine * (fs[i - 1] - fs[i + 1]) / denom
        norm = math.sqrt(max(self._self_score * float((target ** 2).sum()), 1e-12))
        return _estimate(float(wrap_to_pi(g)), float(fs[i]) / norm)
