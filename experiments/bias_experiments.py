"""Bias experiments on the fast estimator: what a change of the reconstructed input does to it.

    .venv/bin/python experiments/bias_experiments.py --object key --modes none,oracle,permean \
        [--reconstructor R.onnx] [--json F]

Why: docs/estimator.md ("Bias") traces the fast estimator's bias to the reconstructor's
sensor-fixed error; this re-runs the tests of that explanation on the angle benchmark's frames and
schedule (FULL_PROTOCOL: 5 canonical frames, 200 steps, seed 0, the same 100 test yaws). Modes
change the normals inside the contact, in training and test alike:

  none      the reconstructed maps as they are (the benchmark's full_fast row)
  oracle    minus the constant in-plane offset measured against the renderer's ground truth on
            the canonical frames (an upper bound on calibrating the offset out)
  permean   minus each frame's own mean in-plane normal (no ground truth needed)

--reconstructor swaps the shipped reconstructor (e.g. one from experiments/sim_calibration_pack.py);
the reconstruction error against ground truth is printed first.
"""
from __future__ import annotations

import argparse
import tempfile

import cv2
import numpy as np

MODES = ("none", "oracle", "permean")


def offset_removed(normal_map, offset_xy):
    """A copy of the map with offset_xy subtracted from (nx, ny) inside the contact, renormalised."""
    from equitac_sdk.tactile import NormalMap

    n = normal_map.normals.copy()
    m = normal_map.contact_mask
    xy = n[m, :2] - np.asarray(offset_xy, dtype=n.dtype)
    n[m, :2] = xy
    n[m, 2] = np.sqrt(np.clip(1.0 - (xy ** 2).sum(1), 1e-6, 1.0))
    return NormalMap(n, m, normal_map.mm_per_px, flat_outside_contact=normal_map.flat_outside_contact)


def own_mean(normal_map) -> np.ndarray:
    m = normal_map.contact_mask
    return normal_map.normals[m, :2].mean(0) if m.any() else np.zeros(2)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--object", default="key")
    ap.add_argument("--modes", default="none,oracle,permean")
    ap.add_argument("--reconstructor", default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    modes = args.modes.split(",")
    if not set(modes) <= set(MODES):
        raise SystemExit(f"--modes {args.modes!r}: expected a comma list of {MODES}")
    cv2.setNumThreads(1)
    from equitac_sdk.bench.angles.data import load_object_data, make_renderer, reconstruction_quality
    from equitac_sdk.bench.metrics import error_summary, signed_angle_errors_deg
    from equitac_sdk.bench.report import write_json
    from equitac_sdk.bench.angles.protocol import FULL_PROTOCOL
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig
    from equitac_sdk.training.export_estimator import export_estimator_onnx
    from equitac_sdk.training.train_estimator import train_estimator

    p = FULL_PROTOCOL
    d = load_object_data(args.object, p, make_renderer(p), reconstructor_path=args.reconstructor, progress=None)
    quality = reconstruction_quality(d)
    err = np.concatenate([nm.normals[nm.contact_mask & m, :2] - gt[nm.contact_mask & m, :2]
                          for nm, gt, m in zip(d.canonical_reconstructed, d.canonical.normals,
                                               d.canonical.contact_masks)])
    oracle = err.mean(0)
    print(f"[{args.object}] reconstruction: normal error in contact {quality['contact_normal_error_mean_deg']:.2f} deg, "
          f"mask IoU {quality['mask_iou']:.2f}; in-plane offset on the canonical frames ({oracle[0]:+.4f}, "
          f"{oracle[1]:+.4f})", flush=True)
    rows = []
    for mode in modes:
        if mode == "permean":
            train = [offset_removed(nm, own_mean(nm)) for nm in d.canonical_reconstructed]
            test = [offset_removed(nm, own_mean(nm)) for nm in d.test_reconstructed]
        else:
            c = oracle if mode == "oracle" else np.zeros(2)
            train = [offset_removed(nm, c) for nm in d.canonical_reconstructed]
            test = [offset_removed(nm, c) for nm in d.test_reconstructed]
        fields = np.stack([m.normals for m in train]).astype(np.float32)
        s = p.fast_schedule
        cfg = EstimatorTrainConfig(preset="fast", seed=p.training_seed, threads=1, training_object=args.object,
                                   epochs=s.epochs, steps_per_epoch=s.steps_per_epoch, batch_size=s.batch_size,
                                   lr=s.lr)
        model, log = train_estimator(fields, np.zeros(len(fields)), cfg, progress=lambda *_: None)
        with tempfile.TemporaryDirectory() as tmp:
            est = OnnxYawEstimator(export_estimator_onnx(model, f"{tmp}/e.onnx", cfg, training_object=args.object))
            pred = np.array([est.estimate(m).alpha_t_rad for m in test])
        signed = signed_angle_errors_deg(pred, np.asarray(d.test.yaws_rad))
        row = {"object": args.object, "mode": mode, **error_summary(np.abs(signed), signed),
               "train_s": log.train_seconds, "reconstruction": quality}
        rows.append(row)
        print(f"[{args.object}] {mode:8s}: mean {row['mean_deg']:.2f} p95 {row['p95_deg']:.2f} bias "
              f"{row['bias_deg']:+.2f} deg (trained in {log.train_seconds:.0f} s)", flush=True)
        write_json(args.json, {"modes": rows})  # after every mode: a long run keeps what it measured
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
