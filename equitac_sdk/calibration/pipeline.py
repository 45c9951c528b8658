"""Calibrate a normal reconstructor from ball presses, end to end (training side).

    result = calibrate(press_set, CalibrationConfig())   # circles, samples, training
    result.save_onnx("model.onnx")                        # ONNX + metadata + background
    OnnxNormalReconstructor("model.onnx")                 # the runtime, no torch

Whole presses are held out (CalibrationConfig.holdout_every) and never
trained on; their indices travel in the metadata so `equitac bench normals`
evaluates a model on exactly the presses it has not seen.
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from equitac_sdk.calibration.circles import CircleDetectionConfig, detect_contact_circle
from equitac_sdk.calibration.config import CalibrationConfig, holdout_indices
from equitac_sdk.calibration.presses import PressSet
from equitac_sdk.calibration.samples import press_grid, sample_presses
from equitac_sdk.errors import CalibrationError
from equitac_sdk.reconstruction.background import background_statistics, encode_background_png
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.reconstruction.onnx_reconstructor import (FEATURES_ABSOLUTE, FEATURES_DIFFERENCE, MODEL_KIND,
                                                          RECONSTRUCTOR_VERSION)

MIN_TRAIN_PRESSES = 2


def detect_circles(press_set: PressSet, config: CircleDetectionConfig | None = None, progress=None) -> list:
    """detect_contact_circle for every press (progress: callable for one line per press)."""
    fits = []
    for i in range(len(press_set)):
        fit = detect_contact_circle(press_set.images[i], press_set.background, press_set.ball_radius_px, config)
        fits.append(fit)
        if progress is not None:
            flag = "  DOUBTFUL: " + "; ".join(fit.reasons) if fit.doubtful else ""
            progress(f"  circle {i + 1:3d}/{len(press_set)} {press_set.names[i]}: centre ({fit.centre_xy_px[0]:.1f}, "
                     f"{fit.centre_xy_px[1]:.1f}) px, r {fit.radius_px:.1f} px{flag}")
    return fits


def contact_threshold_levels(press_set: PressSet, indices, centres, radii, scale: int = 2) -> float:
    """Contact threshold from the data: 1.25 x the 99.5th percentile of the blurred colour
    difference on gel far (> 2 contact radii) from every training press, floored at 10 levels."""
    import cv2

    from equitac_sdk.reconstruction.resolution import resize_image

    vals = []
    for i in indices:
        hw = (press_set.hw_px[0] // scale, press_set.hw_px[1] // scale)
        d = resize_image(press_set.images[i], hw).astype(np.float32) - resize_image(press_set.background, hw).astype(
            np.float32)
        sigma_px = ContactMaskConfig().blur_sigma_mm / (press_set.mm_per_px * scale)  # as the runtime blurs
        mag = cv2.GaussianBlur(np.linalg.norm(d, axis=2), (0, 0), sigma_px)
        g = press_grid(press_set.images[i], press_set.background, centres[i], float(radii[i]),
                       press_set.ball_radius_px, scale, flat_margin=2.0)
        vals.append(np.percentile(mag[g.flat], 99.5))
    return float(max(10.0, 1.25 * np.median(vals)))


@dataclass
class CalibrationResult:
    """A trained calibration: the torch MLP, its circles, split and summary (see save_onnx)."""

    model: object
    press_set: PressSet
    config: CalibrationConfig
    centres_xy_px: np.ndarray
    radii_px: np.ndarray
    circle_source: str
    circle_fits: list
    train_indices: list
    holdout_indices: list
    skipped_indices: list
    contact: ContactMaskConfig
    history: list = field(default_factory=list)
    coverage: dict = field(default_factory=dict)  # calibration.coverage.press_coverage of the training presses

    def layers(self):
        """[(weight (out, in), bias (out,))] float64, input scaling folded in."""
        return self.model.linear_layers()

    @property
    def calibration_id(self) -> str:
        """Short content hash of weights and data source: equal ids mean the same calibration."""
        h = hashlib.sha256()
        for w, b in self.layers():
            h.update(np.asarray(w, np.float32).tobytes())
            h.update(np.asarray(b, np.float32).tobytes())
        h.update(self.press_set.source.encode())
        return h.hexdigest()[:16]

    def metadata_values(self, store_background: bool = True, sensor=None) -> dict:
        ps = self.press_set
        values = {
            "reconstructor_version": RECONSTRUCTOR_VERSION,
            "features": FEATURES_ABSOLUTE if self.config.features == "absolute" else FEATURES_DIFFERENCE,
            "input_hw_px": list(ps.hw_px),
            "mm_per_px": ps.mm_per_px,
            "colour_order": "RGB",
            "calibration_id": self.calibration_id,
            "contact_mask": self.contact.model_dump(),
            "background_stats": background_statistics(ps.background),
            "calibration": {
                "source": ps.source.split("site-packages/")[-1],
                "date": time.strftime("%Y-%m-%d"),
                "ball_radius_mm": ps.ball_radius_mm,
                "presses": len(ps),
                "train_indices": self.train_indices,
                "holdout_indices": self.holdout_indices,
                "skipped_indices": self.skipped_indices,
                "circle_source": self.circle_source,
                "centres_xy_px": np.round(self.centres_xy_px, 2).tolist(),
                "radii_px": np.round(self.radii_px, 2).tolist(),
                "hidden_sizes": list(self.config.hidden_sizes),
                "config": self.config.model_dump(mode="json"),
                "final_train_loss": self.history[-1]["train_loss"] if self.history else None,
                "coverage": self.coverage,
            },
        }
        if sensor is not None:
            values["sensor"] = sensor.model_dump(mode="json")
        if store_background:
            values["background_png"] = encode_background_png(ps.background)
            values["background_hw_px"] = list(ps.hw_px)
        return values

    def save_onnx(self, path, *, store_background: bool = True, sensor=None):
        """Write the ONNX reconstructor (see calibration.export) with its metadata; returns the path."""
        from equitac_sdk.calibration.export import write_reconstructor_onnx

        return write_reconstructor_onnx(path, self.layers(), MODEL_KIND, self.metadata_values(store_background, sensor))


def calibrate(press_set: PressSet, config: CalibrationConfig | None = None, *, circle_config=None,
              holdout=None, progress=print) -> CalibrationResult:
    """Circles (labels or detection), hold-out split, samples, training. See module docstring.

    holdout: explicit indices of the presses to hold out (default: config.holdout_every).
    Presses whose detected circle is doubtful are skipped (listed in the result).
    Raises CalibrationError with fewer than MIN_TRAIN_PRESSES usable presses.
    """
    from equitac_sdk.calibration.mlp import train_gradient_mlp

    cfg = config or CalibrationConfig()
    say = progress or (lambda s: None)
    n = len(press_set)
    fits = []
    if cfg.use_labels and press_set.has_labels:
        centres, radii, source = (cast(np.ndarray, press_set.centres_xy_px).copy(),
                                  cast(np.ndarray, press_set.radii_px).copy(), "labels")  # has_labels
        say(f"using the labelled contact circles of {n} presses")
    else:
        say(f"detecting contact circles in {n} presses")
        fits = detect_circles(press_set, circle_config, progress)
        centres = np.array([f.centre_xy_px for f in fits], dtype=np.float64)
        radii = np.array([f.radius_px for f in fits], dtype=np.float64)
        source = "detected"
    rb = press_set.ball_radius_px
    skipped = [i for i in range(n) if (fits and fits[i].doubtful) or not 0 < radii[i] < rb]
    rule = holdout_indices(n, cfg.holdout_every) if holdout is None else sorted(int(i) for i in holdout)
    held = [i for i in rule if i not in skipped]
    train = [i for i in range(n) if i not in held and i not in skipped]
    if len(train) < MIN_TRAIN_PRESSES:
        raise CalibrationError(f"only {len(train)} usable training presses ({len(skipped)} skipped, {len(held)} "
                               f"held out); expected at least {MIN_TRAIN_PRESSES}")
    say(f"training on {len(train)} presses, holding out {held}, skipping {skipped}")
    from equitac_sdk.calibration.coverage import press_coverage, warn_if_sparse

    coverage = press_coverage(press_set.hw_px, centres, radii, train)
    say(f"training presses cover {coverage['covered']:.0%} of the gel ({coverage['grid'][0]}x{coverage['grid'][1]} cells)")
    sparse = warn_if_sparse(coverage)
    if sparse:
        say("WARNING: " + sparse)
    x, y = sample_presses(press_set, train, centres, radii, scales=cfg.scales,
                          contact_per_press=cfg.contact_samples_per_press, flat_per_press=cfg.flat_samples_per_press,
                          flat_margin=cfg.flat_margin, seed=cfg.seed, contact_target=cfg.contact_target,
                          features=cfg.features)
    validation = None
    if held:
        validation = sample_presses(press_set, held, centres, radii, scales=(max(cfg.scales),),
                                    contact_per_press=4000, flat_per_press=0, seed=cfg.seed + 1, features=cfg.features)
    say(f"{len(x)} training pixels; MLP 5 -> {' -> '.join(map(str, cfg.hidden_sizes))} -> 2, {cfg.epochs} epochs")
    model, history = train_gradient_mlp(x, y, cfg, validation=validation, progress=progress)
    contact = ContactMaskConfig(threshold_rgb_levels=round(contact_threshold_levels(press_set, train, centres, radii),
                                                           2))
    return CalibrationResult(model, press_set, cfg, centres, radii, source, fits, train, held, skipped, contact,
                             history, coverage)
