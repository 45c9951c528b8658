"""The frames of the angle benchmark: rendered sets and the normal maps each variant sees.

Why a module of its own: every variant of every table must see the same
frames (the paper keeps its 100 test orientations fixed across variants),
and the full pipeline must see what a user's pipeline sees, i.e. normal maps
RECONSTRUCTED from the Taxim RGB frames by the shipped, real-data-calibrated
reconstructor, not the renderer's ground truth. This module renders (or loads
from the sim cache) each object's canonical and random-yaw sets once,
reconstructs every frame once, and hands out per-source views:

  reconstructed_normals  OnnxNormalReconstructor on the RGB frame (the default pipeline)
  ground_truth_normals   the renderer's own gel normals (the oracle row)
  rgb                    the raw frame (the "no normal map" ablation)

The reconstructor subtracts the set's own no-contact frame (the real
calibration background plus the gel dome's shading, as rendered), which is
what a user does by capturing a frame with nothing on the sensor.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from equitac_sdk.bench.angles.protocol import AngleProtocol, InputSource
from equitac_sdk.errors import ConfigError
from equitac_sdk.sim.tactile_set import TactileSet
from equitac_sdk.tactile import NormalMap

BACKGROUND_NOTE = "TactileSet.background (rendered no-contact frame of the same simulated sensor)"


@dataclass(frozen=True)
class ObjectData:
    """One object's canonical (training) and random-yaw (test) frames, in every input form."""

    name: str
    canonical: TactileSet
    test: TactileSet
    canonical_reconstructed: tuple[NormalMap, ...]
    test_reconstructed: tuple[NormalMap, ...]
    slid: TactileSet | None = None  # the test yaws, slid on the pad (the shift column); None: not rendered
    slid_reconstructed: tuple[NormalMap, ...] = ()

    def test_normal_maps(self, source: InputSource) -> list[NormalMap]:
        """Test normal maps of a normals source (reconstructed or ground truth)."""
        if source == "reconstructed_normals":
            return list(self.test_reconstructed)
        if source == "ground_truth_normals":
            return [self.test.normal_map(i) for i in range(len(self.test))]
        raise ConfigError(f"source {source!r} has no normal maps; expected 'reconstructed_normals' or "
                          "'ground_truth_normals'")

    def reference_normal_map(self, source: InputSource) -> NormalMap:
        """The first canonical frame: the baselines' reference orientation."""
        if source == "reconstructed_normals":
            return self.canonical_reconstructed[0]
        return self.canonical.normal_map(0)

    def training_fields(self, source: InputSource) -> np.ndarray:
        """(n, H, W, 3) float32 canonical frames for train_estimator: normals, or RGB in [0, 1]."""
        if source == "reconstructed_normals":
            return np.stack([nm.normals for nm in self.canonical_reconstructed]).astype(np.float32)
        if source == "ground_truth_normals":
            return np.asarray(self.canonical.normals, dtype=np.float32)
        return self.canonical.frames.astype(np.float32) / np.float32(255.0)


def make_renderer(protocol: AngleProtocol):
    """The Taxim renderer of the protocol (compiled on first use)."""
    from equitac_sdk.sim.renderer import TaximRenderer

    return TaximRenderer(out_hw_px=protocol.render_out_hw_px, render_hw_px=protocol.render_hw_px)


def make_reconstructor(background: np.ndarray, model_path=None, contact_threshold_rgb_levels=None):
    """OnnxNormalReconstructor (default: the shipped GelSight calibration), 1 thread, given background.

    contact_threshold_rgb_levels: the simulated sensor's contact threshold (None: the model's own).
    """
    from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor, default_reconstructor_path

    path = Path(model_path) if model_path is not None else default_reconstructor_path()
    rec = OnnxNormalReconstructor(path, background=background, intra_op_threads=1)
    if contact_threshold_rgb_levels is None:
        return rec
    contact = rec.contact_config.model_copy(update={"threshold_rgb_levels": float(contact_threshold_rgb_levels)})
    return OnnxNormalReconstructor(path, background=background, intra_op_threads=1, contact_config=contact)


def load_object_data(name: str, protocol: AngleProtocol, renderer, reconstructor_path=None,
                     progress: Callable[[str], None] | None = print) -> ObjectData:
    """Render (or load from the sim cache) an object's sets and reconstruct every frame."""
    from equitac_sdk.sim.dataset import canonical_set, random_yaw_set

    show = progress is not None
    canonical = canonical_set(name, n_frames=protocol.n_canonical_frames,
                              max_offset_mm=protocol.canonical_max_offset_mm, seed=protocol.canonical_seed,
                              noise_std=protocol.noise_std, renderer=renderer, progress=show)
    test = random_yaw_set(name, n=protocol.n_test_frames, seed=protocol.test_seed,
                          max_offset_mm=protocol.test_max_offset_mm, noise_std=protocol.noise_std,
                          renderer=renderer, progress=show)
    rec = make_reconstructor(canonical.background, reconstructor_path, protocol.contact_threshold_rgb_levels)
    canon_rec = tuple(rec.reconstruct(f) for f in canonical.frames)
    test_rec = tuple(rec.reconstruct(f) for f in test.frames)
    slid, slid_rec = None, ()
    if protocol.shift_max_mm > 0:
        slid = slid_test_set(name, protocol, test, renderer, show)
        slid_rec = tuple(rec.reconstruct(f) for f in slid.frames)
    return ObjectData(name=name, canonical=canonical, test=test, canonical_reconstructed=canon_rec,
                      test_reconstructed=test_rec, slid=slid, slid_reconstructed=slid_rec)


def slid_test_set(name: str, protocol: AngleProtocol, test: TactileSet, renderer, show: bool) -> TactileSet:
    """The test set's yaws re-rendered with slips uniform in area on a disc of protocol.shift_max_mm (sensor x,
    y, mm; default_rng((test_seed, 23))); part of the object may leave the pad."""
    from equitac_sdk.sim.dataset import render_object_set

    rng = np.random.default_rng([protocol.test_seed, 23])
    n = len(test)
    r = protocol.shift_max_mm * np.sqrt(rng.uniform(0.0, 1.0, n))
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    return render_object_set(name, np.asarray(test.yaws_rad), np.stack([r * np.cos(a), r * np.sin(a)], -1),
                             noise_std=protocol.noise_std, seed=protocol.test_seed, renderer=renderer, progress=show,
                             allow_partial=True)


def reconstruction_quality(data: ObjectData) -> dict:
    """Mean normal angle error inside the true contact and mean mask IoU, reconstructed vs ground truth."""
    errs, ious = [], []
    for i, nm in enumerate(data.test_reconstructed):
        gt, mask = data.test.normals[i], data.test.contact_masks[i]
        cos = np.clip(np.einsum("ijk,ijk->ij", nm.normals.astype(np.float64), gt.astype(np.float64)), -1.0, 1.0)
        if mask.any():
            errs.append(float(np.degrees(np.arccos(cos[mask])).mean()))
        union = (nm.contact_mask | mask).sum()
        ious.append(float((nm.contact_mask & mask).sum() / union) if union else 1.0)
    return {"object": data.name, "contact_normal_error_mean_deg": float(np.mean(errs)) if errs else 0.0,
            "mask_iou": float(np.mean(ious))}
