"""Accuracy of a reconstructor on ball presses it was not trained on.

For each press, at a chosen output size, the runtime NormalMap (contact mask
and all) is compared with the analytic cap of the labelled circle:
* angular error of the normals inside the contact disc (and its inner 80 %,
  away from the rim where the gel does not follow the ball exactly), and on
  the flat gel farther than 1.5 contact radii;
* the press depth and ball radius recovered by integrating the normals'
  gradients (Frankot-Chellappa) and fitting a sphere to the height. The depth
  is the cap's: apex height over the height on the labelled contact circle,
  compared with R - sqrt(R^2 - a^2). The apex height over the far gel (the
  indentation, which also counts the gel sinking around the ball) has no
  ground truth here and is only reported;
* the intersection-over-union of the contact mask with the disc, and the
  fraction of the disc inside the mask (recall).
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.calibration.integration import fit_sphere, frankot_chellappa
from equitac_sdk.calibration.sphere import pixel_centres_full_res, sphere_gradients, sphere_height
from equitac_sdk.errors import FrameShapeError
from equitac_sdk.reconstruction.gradients import angular_error_deg, gradients_to_normals, normals_to_gradients


def evaluate_press(reconstructor, image_rgb, centre_xy_px, radius_px: float, ball_radius_px: float,
                   mm_per_px_full: float, output_hw_px) -> dict:
    """Metrics of one press (centre, radii in full-resolution px of image_rgb); see module docstring."""
    h_full = image_rgb.shape[0]
    hw = tuple(int(v) for v in output_hw_px)
    scale = h_full / hw[0]
    produced = reconstructor.output_hw_px or tuple(image_rgb.shape[:2])
    if tuple(produced) != hw:
        raise FrameShapeError(f"the reconstructor returns {produced} px maps; asked to score at {hw} px")
    nmap = reconstructor.reconstruct(image_rgb)
    x, y = pixel_centres_full_res(hw, scale)
    gx, gy, disc = sphere_gradients(x, y, centre_xy_px, radius_px, ball_radius_px)
    err = angular_error_deg(nmap.normals, gradients_to_normals(gx, gy))
    r = np.hypot(x - centre_xy_px[0], y - centre_xy_px[1])
    inner, flat = r < 0.8 * radius_px, r > 1.5 * radius_px
    iou = float((nmap.contact_mask & disc).sum() / max((nmap.contact_mask | disc).sum(), 1))
    recall = float((nmap.contact_mask & disc).sum() / max(disc.sum(), 1))

    pgx, pgy = normals_to_gradients(nmap.normals)
    z_px = frankot_chellappa(pgx, pgy) * scale  # height in full-res px (gradients are px/px)
    apex = r < 0.15 * radius_px
    rim = np.abs(r - radius_px) < max(1.0, scale)
    gt_z = sphere_height(x, y, centre_xy_px, radius_px, ball_radius_px)
    z_apex = float(z_px[apex].mean())
    depth_est = (z_apex - float(z_px[rim].mean())) * mm_per_px_full
    depth_gt = float(gt_z[apex].mean()) * mm_per_px_full
    indentation = (z_apex - float(np.median(z_px[flat]))) * mm_per_px_full if flat.any() else float("nan")
    fit_px = r < 0.9 * radius_px
    _, radius_est_px = fit_sphere(x[fit_px], y[fit_px], z_px[fit_px])
    return {
        "disc_mean_deg": float(err[disc].mean()),
        "disc_median_deg": float(np.median(err[disc])),
        "disc_p90_deg": float(np.percentile(err[disc], 90)),
        "inner_mean_deg": float(err[inner].mean()),
        "flat_mean_deg": float(err[flat].mean()) if flat.any() else float("nan"),
        "mask_iou": iou,
        "mask_recall": recall,
        "depth_est_mm": depth_est,
        "depth_gt_mm": depth_gt,
        "indentation_est_mm": indentation,
        "ball_radius_est_mm": radius_est_px * mm_per_px_full,
        "ball_radius_mm": ball_radius_px * mm_per_px_full,
        "n_disc_px": int(disc.sum()),
    }


def summarise(rows: list) -> dict:
    """Means over presses plus depth/radius error statistics (mm and %)."""
    if not rows:
        return {}
    def col(k):
        return np.array([r[k] for r in rows], dtype=np.float64)
    depth_err = col("depth_est_mm") - col("depth_gt_mm")
    radius_err = col("ball_radius_est_mm") - col("ball_radius_mm")
    return {
        "presses": len(rows),
        "disc_mean_deg": float(col("disc_mean_deg").mean()),
        "disc_median_deg": float(col("disc_median_deg").mean()),
        "disc_p90_deg": float(col("disc_p90_deg").mean()),
        "inner_mean_deg": float(col("inner_mean_deg").mean()),
        "flat_mean_deg": float(np.nanmean(col("flat_mean_deg"))),
        "mask_iou": float(col("mask_iou").mean()),
        "mask_recall": float(col("mask_recall").mean()),
        "depth_mean_abs_err_mm": float(np.abs(depth_err).mean()),
        "depth_mean_err_mm": float(depth_err.mean()),
        "depth_mean_abs_err_pct": float((np.abs(depth_err) / col("depth_gt_mm")).mean() * 100),
        "depth_gt_mean_mm": float(col("depth_gt_mm").mean()),
        "indentation_mean_mm": float(np.nanmean(col("indentation_est_mm"))),
        "radius_mean_abs_err_mm": float(np.abs(radius_err).mean()),
        "radius_mean_err_mm": float(radius_err.mean()),
        "radius_mean_abs_err_pct": float((np.abs(radius_err) / col("ball_radius_mm")).mean() * 100),
    }
