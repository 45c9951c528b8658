"""Candidate estimator presets: accuracy and network cost of (reconstruction size, architecture) pairs.

    .venv/bin/python experiments/explore_presets.py --object key --seed 0 \
        --candidate 240x320:96:4,8,16,32:5,3,3,3 --candidate 120x160:96:2,4,8,16:5,3,3,3 [--json F]

Why: issue 13's latency aim needs a cheaper estimator or a smaller reconstruction, kept only if
accuracy is unchanged. Each candidate is trained as `equitac make-bundle` trains (5 canonical Taxim
frames, the default 400-step schedule, seed), exported to ONNX and tested on the same 100 re-rendered
random yaws; the network alone is then timed at one onnxruntime thread (interleaving is not needed
for a ranking, but compare the ms column within one run only). docs/performance.md, "Smaller
networks and reconstructions", holds the measured table.
"""
from __future__ import annotations

import argparse
import tempfile
import time

import cv2
import numpy as np


def parse_candidate(text: str):
    """'HxW:S:w1,w2,..:k1,k2,..' -> ((H, W), EstimatorArchitecture)."""
    from equitac_sdk.training.estimator_config import EstimatorArchitecture

    try:
        hw, s, w, k = text.split(":")
        h, wd = (int(v) for v in hw.split("x"))
        arch = EstimatorArchitecture(input_px=int(s), widths=tuple(int(v) for v in w.split(",")),
                                     kernel_px=tuple(int(v) for v in k.split(",")))
    except ValueError as exc:
        raise SystemExit(f"candidate {text!r}: {exc}; expected HxW:S:w1,w2,..:k1,k2,.. (e.g. 120x160:96:4,8,16,32:5,3,3,3)")
    return (h, wd), arch


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--object", default="key")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--candidate", action="append", required=True)
    ap.add_argument("--epochs", type=int, default=None, help="training schedule (default: the config's)")
    ap.add_argument("--steps-per-epoch", type=int, default=None)
    ap.add_argument("--batch-size", type=int, default=None)
    ap.add_argument("--lr", type=float, default=None)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    schedule = {k: v for k, v in {"epochs": args.epochs, "steps_per_epoch": args.steps_per_epoch,
                                  "batch_size": args.batch_size, "lr": args.lr}.items() if v is not None}
    cv2.setNumThreads(1)
    from equitac_sdk.bench.metrics import error_summary, signed_angle_errors_deg
    from equitac_sdk.bench.report import write_json
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, canonical_set, default_renderer, random_yaw_set
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig
    from equitac_sdk.training.export_estimator import export_estimator_onnx
    from equitac_sdk.training.train_estimator import train_estimator

    candidates = [parse_candidate(c) for c in args.candidate]
    rec_path = default_reconstructor_path()
    background = default_renderer().background()
    contact = OnnxNormalReconstructor(rec_path).contact_config.model_copy(
        update={"threshold_rgb_levels": SIM_CONTACT_THRESHOLD_RGB_LEVELS})
    train = canonical_set(args.object, n_frames=5, seed=args.seed)
    test = random_yaw_set(args.object, n=100, seed=args.seed + 1)
    frame_hw = tuple(train.frames.shape[1:3])
    rows = []
    for hw, arch in candidates:
        rec = OnnxNormalReconstructor(rec_path, background=background, contact_config=contact,
                                      output_hw_px=None if hw == frame_hw else hw)
        fields = np.stack([rec.reconstruct(f).normals for f in train.frames])
        maps = [rec.reconstruct(f) for f in test.frames]
        cfg = EstimatorTrainConfig(architecture=arch, seed=args.seed, threads=1, training_object=args.object,
                                   **schedule)
        model, log = train_estimator(fields, np.zeros(len(fields)), cfg, progress=lambda *_: None)
        with tempfile.TemporaryDirectory() as tmp:
            est = OnnxYawEstimator(export_estimator_onnx(model, f"{tmp}/e.onnx", cfg, training_object=args.object,
                                                         trained_on_hw_px=hw))
            pred = np.array([est.estimate(m).alpha_t_rad for m in maps])
            x = np.random.default_rng(0).standard_normal((1, 3, arch.input_px, arch.input_px)).astype(np.float32)
            for _ in range(10):
                est.estimate_array(x)
            t = []
            for _ in range(200):
                t0 = time.perf_counter()
                est.estimate_array(x)
                t.append(time.perf_counter() - t0)
        signed = signed_angle_errors_deg(pred, test.yaws_rad)
        row = {"object": args.object, "seed": args.seed, "reconstruct_hw_px": list(hw), **arch.model_dump(),
               **error_summary(np.abs(signed), signed), "train_s": log.train_seconds,
               "schedule": {"epochs": cfg.epochs, "steps_per_epoch": cfg.steps_per_epoch,
                            "batch_size": cfg.batch_size, "lr": cfg.lr},
               "network_p50_ms": 1e3 * float(np.median(t))}
        rows.append(row)
        print(f"[{args.object} seed {args.seed}] reconstruct {hw[0]}x{hw[1]}, {arch.input_px} px "
              f"{list(arch.widths)} {list(arch.kernel_px)}: mean {row['mean_deg']:.2f} p95 {row['p95_deg']:.2f} "
              f"bias {row['bias_deg']:+.2f} deg; network p50 {row['network_p50_ms']:.2f} ms; trained "
              f"{cfg.epochs}x{cfg.steps_per_epoch}x{cfg.batch_size} lr {cfg.lr:g} in {log.train_seconds:.1f} s", flush=True)
        write_json(args.json, {"candidates": rows})  # after every candidate: a long run keeps what it measured
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
