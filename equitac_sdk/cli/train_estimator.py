"""`equitac train-estimator`: canonical frames -> trained C8 yaw estimator (.onnx).

    equitac train-estimator --frames DIR --out EST.onnx [--reconstructor R.onnx] [--object NAME] [--seed N]

DIR holds canonical frames: tactile .png frames (turned into normal maps by
the normal reconstructor, --reconstructor, default the shipped calibration;
an optional background.png in DIR is its no-contact frame) and/or .npy
(H, W, 3) float unit normals (sensor frame, y up). --labels JSON gives
alpha_t (rad) per file name, default 0. `--input rgb` trains the RGB-input
ablation on the .png frames themselves (no reconstruction).

Before training, every frame is checked against the runtime's own contact
rule (training.canonical_frames.check_canonical_frames): a frame the
corrector would refuse as `no_contact` or `contact_implausible`, or two
identical frames, stop the command (exit 1, one line naming the files and
their contact). After training, the self-check: with 3 frames or more the
last one (name order; --holdout-frames) is kept out of training and the
model is scored on it turned to --check-angles angles; with fewer, only the
training frames are turned (a self-consistency check, and the output says
so). A model whose check error exceeds --max-check-error-deg, or whose median
confidence on the checked frames is below CorrectorConfig's min_confidence
(the corrector would refuse its estimates), is not written (exit 1) unless
--write-even-if-inaccurate is given. The estimator's ONNX
metadata records the frames it was given (name and sha256), so `equitac
bundle` can check that its canonical frames are these.
Torch and escnn are imported only when the command runs.
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from equitac_sdk.cli.help_format import RealDefaultsHelpFormatter
from equitac_sdk.errors import ConfigError, EquitacError, EstimatorAccuracyError

T_START = time.perf_counter()  # the CLI imports this module when it starts: the command's own clock


# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("train",)

#: Default limit of the self-check's mean |error|, deg (--max-check-error-deg).
DEFAULT_MAX_CHECK_ERROR_DEG = 3.0
#: Default angles each checked frame is turned to (--check-angles).
DEFAULT_CHECK_ANGLES = 16
#: With at least this many frames, one is held out by default (--holdout-frames).
HOLDOUT_MIN_FRAMES = 3


def _config_default(name: str):
    """The EstimatorTrainConfig default of a field (pydantic only, no torch): what --help shows."""
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig

    return EstimatorTrainConfig.model_fields[name].default


def register(subparsers):
    p = subparsers.add_parser("train-estimator", help="train the C8 yaw estimator from canonical frames",
                              description=__doc__.split("\n\n")[0], formatter_class=RealDefaultsHelpFormatter)
    p.add_argument("--frames", required=True,
                   help="folder of canonical frames (.png tactile frames and/or .npy (H, W, 3) unit normals)")
    p.add_argument("--reconstructor", default=None,
                   help="normal reconstructor .onnx for .png frames (default: the shipped GelSight calibration, "
                        "equitac_sdk/assets/default_bundle/reconstructor.onnx)")
    p.add_argument("--reconstruct-hw", type=int, nargs=2, default=None, metavar=("H", "W"),
                   help="reconstruct .png frames at this size in px, as the bundle will at run time "
                        "(default: the frames' own size)")
    p.add_argument("--contact-threshold", type=float, default=None, metavar="LEVELS",
                   help="contact-mask threshold in RGB levels for this sensor's .png frames, recorded in the "
                        "model for `equitac bundle` (default: the reconstructor's own, stored in its file)")
    p.add_argument("--out", required=True, help="output .onnx path")
    p.add_argument("--labels", default=None,
                   help="JSON {file name: alpha_t_rad} (default: none; unlisted frames get 0)")
    p.add_argument("--preset", default=_config_default("preset"), help="architecture preset (fast, reference)")
    p.add_argument("--variant", default=_config_default("variant"), choices=["equivariant", "plain"],
                   help="network (plain = ablation)")
    p.add_argument("--input", default=_config_default("input_kind"), choices=["normals", "rgb"],
                   help="what the network sees: normal maps, or raw tactile RGB of the .png frames (ablation)")
    p.add_argument("--no-augment", action="store_true", help="ablation: no rotation augmentation")
    p.add_argument("--max-shift-px", type=int, default=_config_default("max_shift_px"), metavar="PX",
                   help="translation augmentation: each sample shifted by up to this many network-input px (the "
                        "fast preset's 96 px span the frame's centred square: 0.148 mm a px on a 240 x 320 "
                        "GelSight frame); raise it when the object slides on the pad in use")
    p.add_argument("--seed", type=int, default=_config_default("seed"),
                   help="seed of the network's initialisation and of the batches (same seed, same weights)")
    p.add_argument("--epochs", type=int, default=_config_default("epochs"), help="training epochs")
    p.add_argument("--steps-per-epoch", type=int, default=_config_default("steps_per_epoch"),
                   help="optimiser steps per epoch")
    p.add_argument("--batch-size", type=int, default=_config_default("batch_size"),
                   help="samples per step (drawn with replacement from the training frames, each turned and shifted)")
    p.add_argument("--lr", type=float, default=_config_default("lr"),
                   help="Adam learning rate, cosine-decayed")
    p.add_argument("--threads", type=int, default=_config_default("threads"), help="torch threads while training")
    p.add_argument("--object", default=_config_default("training_object"),
                   help="name of the training object (stored in the metadata; a bundle's signature must match it)")
    p.add_argument("--log", default=None, help="write the training log as JSON here (default: not written)")
    p.add_argument("--holdout-frames", type=int, default=None, metavar="K",
                   help=f"keep the last K frames (name order) out of training and score the model on them "
                        f"(default: 1 when there are {HOLDOUT_MIN_FRAMES} frames or more, else 0; 0 trains on "
                        "every frame and checks only the training frames)")
    p.add_argument("--check-angles", type=int, default=DEFAULT_CHECK_ANGLES,
                   help="angles each checked frame is turned to, 360/N deg apart")
    p.add_argument("--max-check-error-deg", type=float, default=DEFAULT_MAX_CHECK_ERROR_DEG,
                   help="largest mean |error| of the self-check (held-out frames if any, else the training "
                        "frames) for which the model is written; a median confidence below CorrectorConfig's "
                        "min_confidence (0.5) is refused too")
    p.add_argument("--int8", action="store_true",
                   help="also write OUT's int8 copy (OUT.int8.onnx), calibrated on the training frames and kept only "
                        "if it passes the accuracy gate on the held-out frames (a bundle quantizes again on its own "
                        "reconstruction: equitac bundle --int8)")
    p.add_argument("--write-even-if-inaccurate", action="store_true",
                   help="write the model even when its self-check fails (error over --max-check-error-deg, or "
                        "a confidence the runtime refuses): deliberately small models, e.g. a benchmark's quick run")
    p.set_defaults(func=run)


def _config(args):
    from pydantic import ValidationError

    from equitac_sdk.training.estimator_config import EstimatorTrainConfig

    try:
        return EstimatorTrainConfig(preset=args.preset, variant=args.variant, input_kind=args.input,
                                    augment=not args.no_augment, max_shift_px=args.max_shift_px, epochs=args.epochs,
                                    steps_per_epoch=args.steps_per_epoch, batch_size=args.batch_size, lr=args.lr,
                                    seed=args.seed, threads=args.threads, training_object=args.object)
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
    from equitac_sdk.bundle_format import read_png_rgb
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path

    background = None
    if (folder / BACKGROUND_FILE).is_file():
        background = read_png_rgb(folder / BACKGROUND_FILE)
    path = args.reconstructor or default_reconstructor_path()
    contact = None
    if args.contact_threshold is not None:
        contact = OnnxNormalReconstructor(path).contact_config.model_copy(
            update={"threshold_rgb_levels": float(args.contact_threshold)})
        contact = type(contact).model_validate(contact.model_dump())  # validated (ConfigError for a bad value)
    reconstructor = OnnxNormalReconstructor(path, background=background, contact_config=contact,
                                            output_hw_px=tuple(args.reconstruct_hw) if args.reconstruct_hw else None)
    print(f"reconstructing .png frames with {reconstructor.calibration_id}"
          f"{' and ' + str(folder / BACKGROUND_FILE) if background is not None else ' and its calibration background'}"
          f", contact threshold {reconstructor.contact_config.threshold_rgb_levels:g} levels")
    return (NpyNormalSource(), ReconstructedPngSource(reconstructor))


def contact_threshold_used(sources) -> float | None:
    """The contact threshold (RGB levels) the .png frames were masked with, if any were reconstructed."""
    for src in sources:
        rec = getattr(src, "reconstructor", None)
        if rec is not None:
            return float(rec.contact_config.threshold_rgb_levels)
    return None


def holdout_count(args, n_frames: int) -> int:
    """Frames to hold out: --holdout-frames, else 1 from HOLDOUT_MIN_FRAMES frames on, else 0."""
    k = args.holdout_frames
    if k is None:
        return 1 if n_frames >= HOLDOUT_MIN_FRAMES else 0
    if k < 0 or k >= n_frames:
        raise ConfigError(f"--holdout-frames {k} with {n_frames} frames; expected 0 to {n_frames - 1} "
                          "(at least one frame must train)")
    return int(k)


def _angles_text(n: int) -> str:
    from equitac_sdk.training.train_estimator import held_out_angles_rad

    a = np.degrees(held_out_angles_rad(n))
    return f"{n} angles {360 / n:g} deg apart from {a[0]:g} deg (none a multiple of 45 deg, where C8 is exact)"


def check_lines(log, names, held: list[int], check_angles: int) -> list[str]:
    """The lines saying what the self-check measured (log.check_error_deg, log.check_confidence_median)."""
    trained = [n for i, n in enumerate(names) if i not in held]
    lines = []
    if held:
        lines.append(f"self-check on held-out frames {[names[i] for i in held]} (not trained on), each turned to "
                     f"{_angles_text(check_angles)}: mean |error| {log.holdout_error_deg:.2f} deg, max "
                     f"{log.holdout_max_error_deg:.2f} deg; median confidence {log.holdout_confidence_median:.2f}")
        lines.append(f"  (self-consistency, not a test: the {len(trained)} training frames turned to {check_angles} "
                     f"angles: mean |error| {log.rotation_sweep_error_deg:.2f} deg)")
        return lines
    why = (f"fewer than {HOLDOUT_MIN_FRAMES} frames" if len(names) < HOLDOUT_MIN_FRAMES else "--holdout-frames 0")
    lines.append(f"self-check on the {len(trained)} training frames only ({why}: no frame held out), each turned to "
                 f"{check_angles} angles: mean |error| {log.rotation_sweep_error_deg:.2f} deg, median confidence "
                 f"{log.sweep_confidence_median:.2f}; a self-consistency check, not a test on frames the model has "
                 "not seen")
    return lines


def check_failure(check_deg: float, confidence: float, limit_deg: float, what: str = "the self-check") -> str | None:
    """Why a check fails (None: it passes): its mean error over the limit, or a median confidence the runtime
    refuses (below CorrectorConfig().min_confidence). what: the check's name, for the message."""
    from equitac_sdk.correction.config import CorrectorConfig

    min_confidence = CorrectorConfig().min_confidence
    if check_deg > limit_deg:
        return f"the mean |error| of {what}, {check_deg:.2f} deg, exceeds --max-check-error-deg {limit_deg:g}"
    if confidence < min_confidence:
        return (f"the median confidence of {what}, {confidence:.2f}, is below CorrectorConfig.min_confidence "
                f"{min_confidence:g}: the corrector would refuse most of its estimates as low_confidence")
    return None


def run(args) -> int:
    try:
        cfg = _config(args)
        if args.check_angles < 1:
            raise ConfigError(f"--check-angles {args.check_angles}; expected >= 1")
        if not args.max_check_error_deg > 0:
            raise ConfigError(f"--max-check-error-deg {args.max_check_error_deg}; expected > 0 deg")
        from equitac_sdk.training.canonical_frames import check_canonical_frames, load_canonical_frames
        from equitac_sdk.training.export_estimator import export_estimator_onnx
        from equitac_sdk.training.train_estimator import CHECK_LINE_PREFIXES, train_estimator

        sources = frame_sources(args)
        frames = load_canonical_frames(args.frames, args.labels, sources=sources)
        for note in check_canonical_frames(frames.names, frames.fields, frames.contact_fractions,
                                           frames.contact_rules, where=str(args.frames)):
            print(note)
        n = len(frames.names)
        k = holdout_count(args, n)
        held = list(range(n - k, n))
        fr = frames.contact_fractions
        contact = ("" if fr is None or not np.isfinite(fr).any() else
                   f"; contact {np.nanmin(fr):.1%} to {np.nanmax(fr):.1%} of the pad")
        print(f"{n} frames {frames.fields.shape[1]}x{frames.fields.shape[2]} px from {args.frames}{contact}; "
              f"training on {n - k}, held out {k}; preset {cfg.preset} ({cfg.arch.input_px} px, widths "
              f"{list(cfg.arch.widths)}), variant {cfg.variant}, augment {cfg.augment}, {cfg.epochs} epochs x "
              f"{cfg.steps_per_epoch} steps x {cfg.batch_size}")
        def epochs_only(line: str) -> None:  # the checks are printed below, with what they measured
            if not line.startswith(CHECK_LINE_PREFIXES):
                print(line)

        model, log = train_estimator(frames.fields, frames.alpha_t_rad, cfg, progress=epochs_only,
                                     sweep_angles=args.check_angles, holdout=held)
        for line in check_lines(log, frames.names, held, args.check_angles):
            print(line)
        check, confidence = float(log.check_error_deg), float(log.check_confidence_median)
        if args.log:
            Path(args.log).parent.mkdir(parents=True, exist_ok=True)
            Path(args.log).write_text(json.dumps({**log.model_dump(mode="json"), "frames": list(frames.names)},
                                                 indent=2))
            print(f"wrote {args.log}")
        failure = check_failure(check, confidence, args.max_check_error_deg)
        if failure and not args.write_even_if_inaccurate:
            raise EstimatorAccuracyError(
                f"{failure}: {args.out} not written (more or more varied frames, a longer schedule, or "
                "--write-even-if-inaccurate to write it anyway)")
        hw = (int(frames.fields.shape[1]), int(frames.fields.shape[2]))
        threshold = contact_threshold_used(sources)
        extra = {"canonical_frames": frames.records(), "holdout_frames": [frames.names[i] for i in held],
                 **({} if threshold is None else {"contact_threshold_rgb_levels": threshold}),
                 "check": {"measured": "held_out" if held else "training_frames", "angles": args.check_angles,
                           "mean_error_deg": round(check, 4), "median_confidence": round(confidence, 4),
                           "limit_deg": args.max_check_error_deg, "written_even_if_inaccurate": failure is not None}}
        t_export = time.perf_counter()
        out = export_estimator_onnx(model, args.out, cfg, trained_on_hw_px=hw, extra_metadata=extra)
        export_s = time.perf_counter() - t_export
    except EquitacError as exc:
        print(f"equitac train-estimator: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    if failure:
        print(f"warning: {failure}; written anyway (--write-even-if-inaccurate)")
    print(f"trained in {log.train_seconds:.1f} s ({log.parameter_count} parameters); wrote {out}")
    if args.int8 and frames.fields is not None and cfg.input_kind == "normals":
        from equitac_sdk.training.quantize_estimator import int8_path_for, quantize_for_bundle

        int8 = int8_path_for(out)
        record = quantize_for_bundle(out, int8, frames.fields, frames.alpha_t_rad, holdout=tuple(held),
                                     object_name=str(cfg.training_object))
        print(f"wrote {int8} (int8, passed the accuracy gate)" if record.passed else
              f"no int8 copy: the accuracy gate refused it ({'; '.join(record.reasons)})")
    elif args.int8:
        print("no int8 copy: --int8 quantizes normal-map estimators (this one takes RGB)")
    print(f"command {time.perf_counter() - T_START:.1f} s since the CLI loaded: network build {log.build_seconds:.1f} s, "
          f"training {log.train_seconds:.1f} s, self-check {log.sweep_seconds:.1f} s, export {export_s:.1f} s, "
          "the rest is Python, torch and escnn imports and reading the frames")
    return 0
