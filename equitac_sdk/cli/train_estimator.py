"""`equitac train-estimator`: canonical frames -> trained C8 yaw estimator (.onnx).

    equitac train-estimator --frames DIR --out EST.onnx [--preset fast] [--seed N] [--epochs N]

DIR holds canonical frames: tactile .png frames (turned into normal maps by
the normal reconstructor, --reconstructor, default the shipped calibration;
an optional background.png in DIR is its no-contact frame) and/or .npy
(H, W, 3) float unit normals (sensor frame, y up). --labels JSON gives
alpha_t (rad) per file name, default 0. `--input rgb` trains the RGB-input
ablation on the .png frames themselves (no reconstruction).
Torch and escnn are imported only when the command runs.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from equitac_sdk.errors import ConfigError, EquitacError

T_START = time.perf_counter()  # the CLI imports this module when it starts: the command's own clock


# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("train",)


def register(subparsers):
    p = subparsers.add_parser("train-estimator", help="train the C8 yaw estimator from canonical frames",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--frames", required=True,
                   help="folder of canonical frames (.png tactile frames and/or .npy (H, W, 3) unit normals)")
    p.add_argument("--reconstructor", default=None,
                   help="normal reconstructor .onnx for .png frames (default: the shipped GelSight calibration)")
    p.add_argument("--reconstruct-hw", type=int, nargs=2, default=None, metavar=("H", "W"),
                   help="reconstruct .png frames at this size in px (as the bundle will at run time)")
    p.add_argument("--out", required=True, help="output .onnx path")
    p.add_argument("--labels", default=None, help="JSON {file name: alpha_t_rad}; unlisted frames get 0")
    p.add_argument("--preset", default="fast", help="architecture preset (fast, reference)")
    p.add_argument("--variant", default="equivariant", choices=["equivariant", "plain"], help="network (plain = ablation)")
    p.add_argument("--input", default="normals", choices=["normals", "rgb"],
                   help="what the network sees: normal maps, or raw tactile RGB of the .png frames (ablation)")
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
        return EstimatorTrainConfig(preset=args.preset, variant=args.variant, input_kind=args.input,
                                    augment=not args.no_augment,
                                    seed=args.seed, threads=args.threads, training_object=args.object, **overrides)
    except ValidationError as exc:
        raise ConfigError(f"invalid training options: {exc}") from exc


def frame_sources(args):
    """The .npy source, plus .png through a normal reconstructor when the folder has PNGs."""
    from equitac_sdk.training.canonical_frames import (BACKGROUND_FILE, NpyNormalSource,
                                                       ReconstructedPngSource)

    folder = Path(args.frames)
    if args.input == "rgb":
        from equitac_sdk.training.canonical_frames import RgbPngSource

        return (RgbPngSource(),)
    if not any(p.suffix.lower() == ".png" and p.name != BACKGROUND_FILE for p in folder.glob("*")):
        return (NpyNormalSource(),)
    import cv2

    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path

    background = None
    if (folder / BACKGROUND_FILE).is_file():
        background = np.ascontiguousarray(cv2.imread(str(folder / BACKGROUND_FILE), cv2.IMREAD_COLOR)[..., ::-1])
    reconstructor = OnnxNormalReconstructor(args.reconstructor or default_reconstructor_path(),
                                            background=background,
                                            output_hw_px=tuple(args.reconstruct_hw) if args.reconstruct_hw else None)
    print(f"reconstructing .png frames with {reconstructor.calibration_id}"
          f"{' and ' + BACKGROUND_FILE if background is not None else ' and its calibration background'}")
    return (NpyNormalSource(), ReconstructedPngSource(reconstructor))


def run(args) -> int:
    try:
        cfg = _config(args)
        from equitac_sdk.training.canonical_frames import load_canonical_frames
        from equitac_sdk.training.export_estimator import export_estimator_onnx
        from equitac_sdk.training.train_estimator import train_estimator

        frames = load_canonical_frames(args.frames, args.labels, sources=frame_sources(args))
        print(f"{len(frames.names)} frames {frames.fields.shape[1]}x{frames.fields.shape[2]} px from {args.frames}; "
              f"preset {cfg.preset} ({cfg.arch.input_px} px, widths {list(cfg.arch.widths)}), variant {cfg.variant}, "
              f"augment {cfg.augment}, {cfg.epochs} epochs x {cfg.steps_per_epoch} steps x {cfg.batch_size}")
        model, log = train_estimator(frames.fields, frames.alpha_t_rad, cfg, progress=print)
        hw = (int(frames.fields.shape[1]), int(frames.fields.shape[2]))
        t_export = time.perf_counter()
        out = export_estimator_onnx(model, args.out, cfg, trained_on_hw_px=hw)
        export_s = time.perf_counter() - t_export
    except EquitacError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"trained in {log.train_seconds:.1f} s ({log.parameter_count} parameters); wrote {out}")
    print(f"command {time.perf_counter() - T_START:.1f} s since the CLI loaded: network build {log.build_seconds:.1f} s, "
          f"training {log.train_seconds:.1f} s, rotation self-check {log.sweep_seconds:.1f} s, export {export_s:.1f} s, "
          "the rest is Python, torch and escnn imports and reading the frames")
    if args.log:
        Path(args.log).parent.mkdir(parents=True, exist_ok=True)
        Path(args.log).write_text(json.dumps(log.model_dump(mode="json"), indent=2))
        print(f"wrote {args.log}")
    return 0
