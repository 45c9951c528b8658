"""`equitac train-estimator`: canonical frames -> trained C8 yaw estimator (.onnx).

    equitac train-estimator --frames DIR --out EST.onnx [--preset fast] [--seed N] [--epochs N]

DIR holds canonical normal maps as .npy (H, W, 3) float unit normals (sensor
frame, y up); --labels JSON gives alpha_t (rad) per file name, default 0.
Torch and escnn are imported only when the command runs.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from equitac_sdk.errors import ConfigError, EquitacError


def register(subparsers):
    p = subparsers.add_parser("train-estimator", help="train the C8 yaw estimator from canonical frames",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--frames", required=True, help="folder of canonical frames (.npy (H, W, 3) unit normals)")
    p.add_argument("--out", required=True, help="output .onnx path")
    p.add_argument("--labels", default=None, help="JSON {file name: alpha_t_rad}; unlisted frames get 0")
    p.add_argument("--preset", default="fast", help="architecture preset (fast, reference)")
    p.add_argument("--variant", default="equivariant", choices=["equivariant", "plain"], help="network (plain = ablation)")
    p.add_argument("--no-augment", action="store_true", help="ablation: no rotation augmentation")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--epochs", type=int, default=None, help="default: the config's")
    p.add_argument("--steps-per-epoch", type=int, default=None)
    p.add_argument("--batch-size", type=int, default=None)
    p.add_argument("--lr", type=float, default=None)
    p.add_argument("--threads", type=int, default=1, help="torch threads while training")
    p.add_argument("--object", default="unnamed", help="name of the training object (stored in the metadata)")
    p.add_argument("--log", default=None, help="write the training log as JSON here")
    p.set_defaults(func=run)


def _config(args):
    from pydantic import ValidationError

    from equitac_sdk.training.estimator_config import EstimatorTrainConfig

    overrides = {k: v for k, v in {"epochs": args.epochs, "steps_per_epoch": args.steps_per_epoch,
                                   "batch_size": args.batch_size, "lr": args.lr}.items() if v is not None}
    try:
        return EstimatorTrainConfig(preset=args.preset, variant=args.variant, augment=not args.no_augment,
                                    seed=args.seed, threads=args.threads, training_object=args.object, **overrides)
    except ValidationError as exc:
        raise ConfigError(f"invalid training options: {exc}") from exc


def run(args) -> int:
    try:
        cfg = _config(args)
        from equitac_sdk.training.canonical_frames import load_canonical_frames
        from equitac_sdk.training.export_estimator import export_estimator_onnx
        from equitac_sdk.training.train_estimator import train_estimator

        frames = load_canonical_frames(args.frames, args.labels)
        print(f"{len(frames.names)} frames {frames.fields.shape[1]}x{frames.fields.shape[2]} px from {args.frames}; "
              f"preset {cfg.preset} ({cfg.arch.input_px} px, widths {list(cfg.arch.widths)}), variant {cfg.variant}, "
              f"augment {cfg.augment}, {cfg.epochs} epochs x {cfg.steps_per_epoch} steps x {cfg.batch_size}")
        model, log = train_estimator(frames.fields, frames.alpha_t_rad, cfg, progress=print)
        out = export_estimator_onnx(model, args.out, cfg)
    except EquitacError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"trained in {log.train_seconds:.1f} s ({log.parameter_count} parameters); wrote {out}")
    if args.log:
        Path(args.log).parent.mkdir(parents=True, exist_ok=True)
        Path(args.log).write_text(json.dumps(log.model_dump(mode="json"), indent=2))
        print(f"wrote {args.log}")
    return 0
