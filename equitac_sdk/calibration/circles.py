"""Automatic contact-circle detection for ball presses, with a doubt flag.

Per press (all in px of the press image):
1. m = |G_sigma * (press - background)| (L2 over RGB, uint8 levels);
2. coarse disc: m above far + threshold_fraction * (high - far) (far: median,
   high: 99.5th percentile), closed, largest component with holes filled; the
   largest inscribed circle (distance-transform maximum) gives centre and radius.
   Inscribed, because the ball's shadow sticks to one side of the disc;
3. edge points: along n_rays rays from the centre, the mid-point between the
   profile's peak (steepest gel slope is at the contact rim) and its steepest
   fall just outside;
4. robust fit: RANSAC over 3-point circles, then least squares on the inliers;
   steps 3-4 are repeated from the refined centre.
A fit is flagged doubtful (and skipped by the calibration) when few edge points
agree, the residual is large, the circle leaves the image, the radius is not a
plausible cap of the known ball, or the refined centre moved far from the coarse one.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import cast
from pathlib import Path

import cv2
import numpy as np
from pydantic import ConfigDict, Field
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.tactile import check_rgb_image


class CircleDetectionConfig(EquitacConfig):
    """Parameters of detect_contact_circle; sizes in px of the press images."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    blur_sigma_px: float = Field(default=2.0, gt=0.0)
    threshold_fraction: float = Field(default=0.3, gt=0.0, lt=1.0)
    n_rays: int = Field(default=180, ge=12)
    ransac_tolerance_px: float = Field(default=2.5, gt=0.0)
    ransac_iterations: int = Field(default=200, ge=10)
    refinements: int = Field(default=3, ge=1)
    min_inlier_fraction: float = Field(default=0.5, gt=0.0, le=1.0)
    max_rms_px: float = Field(default=2.0, gt=0.0)
    min_contrast_levels: float = Field(default=15.0, gt=0.0)
    seed: int = 0


@dataclass(frozen=True)
class CircleFit:
    """A detected contact circle: centre (x = column, y = row) and radius in px, plus its quality."""

    centre_xy_px: tuple
    radius_px: float
    inlier_fraction: float
    rms_px: float
    doubtful: bool
    reasons: tuple = field(default_factory=tuple)


def fit_circle_least_squares(points_xy: np.ndarray) -> tuple[float, float, float]:
    """Algebraic (Kasa) circle fit to (N, 2) points, N >= 3 -> (cx, cy, r).

    Solves x^2 + y^2 = 2 cx x + 2 cy y + c linearly: exact for points on a circle,
    and the right refinement once RANSAC has removed outliers.
    """
    p = np.asarray(points_xy, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    a = np.stack([x, y, np.ones_like(x)], axis=1)
    s = np.linalg.lstsq(a, x * x + y * y, rcond=None)[0]
    cx, cy = s[0] / 2.0, s[1] / 2.0
    return float(cx), float(cy), float(np.sqrt(max(s[2] + cx * cx + cy * cy, 0.0)))


def fit_circle_ransac(points_xy, tolerance_px: float, iterations: int, seed: int = 0):
    """Robust circle fit -> (cx, cy, r, inlier_mask (N,) bool, rms of inliers in px)."""
    p = np.asarray(points_xy, dtype=np.float64)
    if len(p) < 3:
        return np.nan, np.nan, np.nan, np.zeros(len(p), bool), np.inf
    rng = np.random.default_rng(seed)
    best: np.ndarray | None = None
    for _ in range(iterations):
        cx, cy, r = fit_circle_least_squares(p[rng.choice(len(p), 3, replace=False)])
        inl = np.abs(np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r) < tolerance_px
        if best is None or inl.sum() > np.sum(best):
            best = inl
    inl = cast(np.ndarray, best)  # iterations >= 1
    for _ in range(5):
        if inl.sum() < 3:
            break
        cx, cy, r = fit_circle_least_squares(p[inl])
        inl = np.abs(np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r) < tolerance_px
    res = np.abs(np.hypot(p[:, 0] - cx, p[:, 1] - cy) - r)
    rms = float(np.sqrt(np.mean(res[inl] ** 2))) if inl.any() else np.inf
    return cx, cy, r, inl, rms


def difference_magnitude_image(press_rgb, background_rgb, blur_sigma_px: float) -> np.ndarray:
    """(H, W) float32 L2 colour difference (uint8 levels) of the blurred press - background."""
    diff = press_rgb.astype(np.float32) - background_rgb.astype(np.float32)
    return np.linalg.norm(cv2.GaussianBlur(diff, (0, 0), blur_sigma_px), axis=2)


def _coarse_disc(mag, threshold_fraction):
    far, high = float(np.median(mag)), float(np.percentile(mag, 99.5))
    m = (mag > far + threshold_fraction * (high - far)).astype(np.uint8)
    m = cv2.morphologyEx(m, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (9, 9)))
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m)
    if n < 2:
        return None, high - far
    comp = (lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)
    contours, _ = cv2.findContours(comp, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(comp, contours, -1, 1, thickness=cv2.FILLED)
    dt = cv2.distanceTransform(comp, cv2.DIST_L2, 5)
    cy, cx = np.unravel_index(int(np.argmax(dt)), dt.shape)
    return (float(cx), float(cy), float(dt.max())), high - far


def _edge_points(mag, cx, cy, r0, n_rays):
    h, w = mag.shape
    th = np.linspace(0.0, 2.0 * np.pi, n_rays, endpoint=False)
    rs = np.arange(0.5 * r0, 1.6 * r0, 0.5)
    xs = cx + np.cos(th)[:, None] * rs
    ys = cy + np.sin(th)[:, None] * rs
    prof = cv2.remap(mag, xs.astype(np.float32), ys.astype(np.float32), cv2.INTER_LINEAR,
                     borderMode=cv2.BORDER_REPLICATE)
    jp = np.argmax(prof[:, :max(1, np.searchsorted(rs, 1.3 * r0))], axis=1)
    slope = np.gradient(prof, axis=1)
    js = np.array([jp[a] + int(np.argmin(slope[a, jp[a]:])) for a in range(n_rays)])
    rr = 0.5 * (rs[jp] + rs[js])
    px, py = cx + np.cos(th) * rr, cy + np.sin(th) * rr
    ok = (px > 2) & (px < w - 3) & (py > 2) & (py < h - 3)
    return np.stack([px, py], axis=1)[ok], float(ok.mean())


def detect_contact_circle(press_rgb, background_rgb, ball_radius_px: float,
                          config: CircleDetectionConfig | None = None) -> CircleFit:
    """Detect the contact circle of one ball press (see the module docstring).

    press_rgb, background_rgb: (H, W, 3) uint8 RGB of the same size (not modified).
    ball_radius_px: the ball radius at this resolution (bounds plausible radii).
    """
    cfg = config or CircleDetectionConfig()
    check_rgb_image(press_rgb, name="press")
    check_rgb_image(background_rgb, expected_hw=press_rgb.shape[:2], name="background")
    h, w = press_rgb.shape[:2]
    mag = difference_magnitude_image(press_rgb, background_rgb, cfg.blur_sigma_px)
    coarse, contrast = _coarse_disc(mag, cfg.threshold_fraction)
    if coarse is None or contrast < cfg.min_contrast_levels:
        return CircleFit((np.nan, np.nan), np.nan, 0.0, np.inf, True,
                         (f"no contact found (contrast {contrast:.1f} levels)",))
    cx, cy, r = coarse
    inlier_fraction, rms = 0.0, np.inf
    for it in range(cfg.refinements):
        pts, _ = _edge_points(mag, cx, cy, max(r, 3.0), cfg.n_rays)
        ncx, ncy, nr, inl, rms = fit_circle_ransac(pts, cfg.ransac_tolerance_px, cfg.ransac_iterations, cfg.seed + it)
        if not np.isfinite(nr):
            break
        cx, cy, r = ncx, ncy, nr
        inlier_fraction = float(inl.sum()) / cfg.n_rays
    reasons = []
    if inlier_fraction < cfg.min_inlier_fraction:
        reasons.append(f"only {inlier_fraction:.0%} of the rays agree (< {cfg.min_inlier_fraction:.0%})")
    if rms > cfg.max_rms_px:
        reasons.append(f"edge rms {rms:.2f} px > {cfg.max_rms_px} px")
    if not np.isfinite(r) or cx - r < 0 or cy - r < 0 or cx + r > w - 1 or cy + r > h - 1:
        reasons.append("circle leaves the image")
    if not np.isfinite(r) or r >= 0.97 * ball_radius_px or r < 0.1 * ball_radius_px:
        reasons.append(f"radius {r:.1f} px is not a plausible cap of a {ball_radius_px:.1f} px ball")
    if np.hypot(cx - coarse[0], cy - coarse[1]) > 0.5 * coarse[2]:
        reasons.append("refined centre far from the coarse disc")
    return CircleFit((float(cx), float(cy)), float(r), inlier_fraction, float(rms), bool(reasons), tuple(reasons))


def review_image(press_rgb, fit: CircleFit, label=None, title: str = "") -> np.ndarray:
    """(H, W, 3) uint8 RGB review plot: detected circle in green (red if doubtful), label in white."""
    img = np.array(press_rgb, copy=True)
    colour = (255, 60, 60) if fit.doubtful else (40, 255, 40)
    if np.isfinite(fit.radius_px):
        c = (int(round(fit.centre_xy_px[0])), int(round(fit.centre_xy_px[1])))
        cv2.circle(img, c, int(round(fit.radius_px)), colour, 1, cv2.LINE_AA)
        cv2.drawMarker(img, c, colour, cv2.MARKER_CROSS, 10, 1)
    if label is not None:
        (lx, ly), lr = label
        cv2.circle(img, (int(round(lx)), int(round(ly))), int(round(lr)), (255, 255, 255), 1, cv2.LINE_AA)
    lines = [title, f"auto r={fit.radius_px:.1f}px inl={fit.inlier_fraction:.0%} rms={fit.rms_px:.2f}px"]
    if label is not None:
        d_centre = np.hypot(fit.centre_xy_px[0] - label[0][0], fit.centre_xy_px[1] - label[0][1])
        lines.append(f"label r={label[1]:.1f}px  d_centre={d_centre:.1f}px")
    lines += ["DOUBTFUL: " + s for s in fit.reasons]
    for k, text in enumerate(t for t in lines if t):
        cv2.putText(img, text, (6, 18 + 16 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (0, 0, 0), 3, cv2.LINE_AA)
        cv2.putText(img, text, (6, 18 + 16 * k), cv2.FONT_HERSHEY_SIMPLEX, 0.45, colour if "DOUBT" in text
                    else (255, 255, 255), 1, cv2.LINE_AA)
    return img


def save_review_images(directory, press_set, fits) -> list:
    """Write one review PNG per press into `directory`; returns the paths."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, fit in enumerate(fits):
        label = None
        if press_set.has_labels:
            label = (tuple(press_set.centres_xy_px[i]), float(press_set.radii_px[i]))
        img = review_image(press_set.images[i], fit, label, title=f"{i:02d} {press_set.names[i]}")
        path = d / f"circle_{i:02d}.png"
        cv2.imwrite(str(path), img[..., ::-1])
        paths.append(path)
    return paths
