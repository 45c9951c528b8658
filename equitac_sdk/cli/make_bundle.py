"""`equitac make-bundle`: train an estimator on Taxim frames and write a corrector bundle.

    equitac make-bundle --object key --out equitac_sdk/assets/default_bundle

This is how the shipped default bundle is made: canonical frames of a sim
object are rendered with Taxim from the real GelSight calibration, turned into
normal maps by the shipped (real-data) normal reconstructor at the bundle's
reconstruction size, the C8 estimator is trained on them, exported to ONNX and
checked on re-rendered random in-hand yaws through the runtime path. A few of
those frames are stored with the bundle so the demo runs without Taxim. The
canonical normal maps also give the bundle its object signature (guards:
frames of other objects are refused as unknown_object).

The canonical frames are checked against the runtime's contact rule before
training (training.canonical_frames.check_canonical_frames), and a bundle
whose mean error on the re-rendered yaws exceeds --max-check-error-deg (or
whose median confidence there is below CorrectorConfig's min_confidence) is
not written (exit 1) unless --write-even-if-inaccurate is given. The estimator and
the manifest record the same canonical frames (sha256 of each rendered
frame), which the bundle's loader checks. Unless --no-int8, an int8 copy of the
estimator (training.quantize_estimator) is calibrated on the canonical frames,
checked on the same re-rendered yaws, and shipped and run only if it passes
the accuracy gate; the manifest records the figures either way.
"""
from __future__ import annotations

import shlex
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from equitac_sdk.cli.help_format import RealDefaultsHelpFormatter
from equitac_sdk.cli.train_estimator import DEFAULT_MAX_CHECK_ERROR_DEG, _config_default, check_failure

# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("sim", "train")


def register(subparsers):
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS
    from equitac_sdk.sim.objects import DEMO_OBJECT

    p = subparsers.add_parser("make-bundle", help="train on Taxim frames of a sim object and write a bundle",
                              description=__doc__.split("\n\n")[0], formatter_class=RealDefaultsHelpFormatter)
    p.add_argument("--object", default=DEMO_OBJECT, help="sim object name (equitac_sdk.sim.OBJECTS)")
    p.add_argument("--out", required=True, help="bundle folder to write")
    p.add_argument("--preset", default=_config_default("preset"), help="estimator preset (fast, reference)")
    p.add_argument("--frames", type=int, default=5, help="canonical training frames")
    p.add_argument("--eval-frames", type=int, default=100, help="random-yaw frames for the accuracy check")
    p.add_argument("--grip-depths", type=float, nargs="+", default=None, metavar="MM",
                   help="also fit the unknown-object signature on grip presses rendered at these depths (mm, "
                        "lightest first; bundle --grip-presses; default: none, the canonical press only)")
    p.add_argument("--demo-frames", type=int, default=12, help="frames stored with the bundle for the demo")
    p.add_argument("--frame-hw", type=int, nargs=2, default=(240, 320), metavar=("H", "W"),
                   help="size of the simulated sensor's frames, px")
    p.add_argument("--reconstruct-hw", type=int, nargs=2, default=(240, 320), metavar=("H", "W"),
                   help="normal reconstruction size at run time (smaller = faster)")
    p.add_argument("--contact-threshold", type=float, default=SIM_CONTACT_THRESHOLD_RGB_LEVELS,
                   help="contact-mask threshold in RGB levels for the simulated sensor "
                        "(equitac_sdk.sim.dataset.SIM_CONTACT_THRESHOLD_RGB_LEVELS)")
    p.add_argument("--seed", type=int, default=_config_default("seed"),
                   help="seed of the rendered frames, the training and the evaluation yaws")
    p.add_argument("--epochs", type=int, default=_config_default("epochs"), help="training epochs")
    p.add_argument("--steps-per-epoch", type=int, default=_config_default("steps_per_epoch"),
                   help="optimiser steps per epoch")
    p.add_argument("--batch-size", type=int, default=_config_default("batch_size"), help="samples per step")
    p.add_argument("--lr", type=float, default=_config_default("lr"), help="Adam learning rate, cosine-decayed")
    p.add_argument("--threads", type=int, default=_config_default("threads"), help="torch threads while training")
    p.add_argument("--max-check-error-deg", type=float, default=DEFAULT_MAX_CHECK_ERROR_DEG,
                   help="largest mean |error| on the --eval-frames re-rendered random yaws for which the bundle "
                        "is written (a median confidence below CorrectorConfig's min_confidence is refused too)")
    p.add_argument("--write-even-if-inaccurate", action="store_true",
                   help="write the bundle even when its mean error exceeds --max-check-error-deg")
    p.add_argument("--no-int8", action="store_true",
                   help="no int8 estimator (default: quantize on the canonical frames, check on the --eval-frames, "
                        "ship it and run it if it passes the accuracy gate, equitac_sdk.estimation.precision)")
    p.add_argument("--refine", action="store_true",
                   help="store the canonical normal maps and turn on the registration refinement of each "
                        "estimate (estimation.refinement; off when not given)")
    p.set_defaults(func=run)


def angle_errors_deg(alpha_t_rad, true_in_hand_yaw_rad) -> np.ndarray:
    """|alpha_t - (-theta)| wrapped to the double-angle period, deg."""
    from equitac_sdk.geometry.so2 import wrap_to_half_pi

    return np.degrees(np.abs(wrap_to_half_pi(np.asarray(alpha_t_rad) + np.asarray(true_in_hand_yaw_rad))))


def run(args) -> int:
    from equitac_sdk.errors import EquitacError

    try:
        return _run(args)
    except EquitacError as exc:
        print(f"equitac make-bundle: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1


def _run(args) -> int:
    from equitac_sdk.bundle import BundleManifest, write_bundle
    from equitac_sdk.bundle_format import CanonicalFrameRecord
    from equitac_sdk.correction.config import CorrectorConfig
    from equitac_sdk.errors import ConfigError, EstimatorAccuracyError
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.guards import fit_signature
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path
    from equitac_sdk.sim.dataset import canonical_set, grip_press_set, random_yaw_set
    from equitac_sdk.training.canonical_frames import array_sha256, check_canonical_frames
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig
    from equitac_sdk.training.export_estimator import export_estimator_onnx
    from equitac_sdk.training.train_estimator import train_estimator

    if not args.max_check_error_deg > 0:
        raise ConfigError(f"--max-check-error-deg {args.max_check_error_deg}; expected > 0 deg")
    t_start = time.perf_counter()
    name = args.object
    frame_hw, rec_hw = tuple(args.frame_hw), tuple(args.reconstruct_hw)
    rec_path = default_reconstructor_path()
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, default_renderer

    # The sensor's own no-contact frame, as a user captures it at start-up, and a contact
    # threshold matched to its noise (the shipped model's is the real GelSight's).
    background = default_renderer().background()
    threshold = SIM_CONTACT_THRESHOLD_RGB_LEVELS if args.contact_threshold is None else args.contact_threshold
    contact = OnnxNormalReconstructor(rec_path).contact_config.model_copy(update={"threshold_rgb_levels": threshold})
    reconstructor = OnnxNormalReconstructor(rec_path, background=background, contact_config=contact,
                                            output_hw_px=None if rec_hw == frame_hw else rec_hw)
    print(f"[make-bundle] object {name}, preset {args.preset}; reconstructor {reconstructor.calibration_id} "
          f"at {rec_hw[0]}x{rec_hw[1]} px")
    train = canonical_set(name, n_frames=args.frames, seed=args.seed)
    if tuple(train.frames.shape[1:3]) != frame_hw:
        print(f"error: sim frames are {train.frames.shape[1:3]} px, expected {frame_hw}", file=sys.stderr)
        return 1
    train_maps = [reconstructor.reconstruct(f) for f in train.frames]
    grip_maps = []
    if args.grip_depths:
        grip_frames = grip_press_set(name, args.grip_depths, seed=args.seed).frames
        grip_maps = [reconstructor.reconstruct(f) for f in grip_frames]
        print(f"[make-bundle] {len(grip_maps)} grip presses at {list(args.grip_depths)} mm for the signature")
    fields = np.stack([m.normals for m in train_maps])
    frame_names = [f"{name}_canonical_{i:02d}" for i in range(len(fields))]
    for note in check_canonical_frames(frame_names, fields, [m.contact_fraction for m in train_maps],
                                       ["the reconstructor's contact mask"] * len(fields)):
        print(f"[make-bundle] {note}")
    records = [CanonicalFrameRecord(name=n, sha256=array_sha256(f)) for n, f in zip(frame_names, train.frames)]
    cfg = EstimatorTrainConfig(preset=args.preset, seed=args.seed, threads=args.threads, training_object=name,
                               epochs=args.epochs, steps_per_epoch=args.steps_per_epoch, batch_size=args.batch_size,
                               lr=args.lr)
    model, log = train_estimator(fields, np.zeros(len(fields)), cfg, progress=print)
    with tempfile.TemporaryDirectory() as tmp:
        est_path = export_estimator_onnx(model, Path(tmp) / "estimator.onnx", cfg, training_object=name,
                                         trained_on_hw_px=(int(fields.shape[1]), int(fields.shape[2])),
                                         extra_metadata={"canonical_frames": [r.model_dump() for r in records],
                                                         "holdout_frames": []})
        estimator = OnnxYawEstimator(est_path)
        test = random_yaw_set(name, n=args.eval_frames, seed=args.seed + 1)
        test_maps = [reconstructor.reconstruct(f) for f in test.frames]
        estimates = [estimator.estimate(m) for m in test_maps]
        pred = np.array([e.alpha_t_rad for e in estimates])
        confidence = float(np.median([e.confidence for e in estimates]))
        err = angle_errors_deg(pred, test.yaws_rad)
        print(f"[make-bundle] {len(err)} re-rendered random yaws: mean {err.mean():.2f} deg, "
              f"median {np.median(err):.2f}, p95 {np.percentile(err, 95):.2f}, max {err.max():.2f}; "
              f"median confidence {confidence:.2f}")
        failure = check_failure(float(err.mean()), confidence, args.max_check_error_deg,
                                what=f"the {len(err)} re-rendered random yaws")
        if failure and not args.write_even_if_inaccurate:
            raise EstimatorAccuracyError(
                f"{failure}: {args.out} not written (a longer schedule, more --frames, or --write-even-if-inaccurate "
                "to write it anyway)")
        refined_eval: dict[str, float] = {}
        if args.refine:  # the same frames through the refinement the bundle will run
            from equitac_sdk.estimation.refinement import RefinedYawEstimator

            refined = RefinedYawEstimator.on_references(estimator, fields)
            err_r = angle_errors_deg(np.array([refined.estimate(m).alpha_t_rad for m in test_maps]), test.yaws_rad)
            print(f"[make-bundle] with the refinement: mean {err_r.mean():.2f} deg, median {np.median(err_r):.2f}, "
                  f"p95 {np.percentile(err_r, 95):.2f}, max {err_r.max():.2f}")
            refined_eval = {"eval_refined_mean_error_deg": float(err_r.mean()),
                            "eval_refined_p95_error_deg": float(np.percentile(err_r, 95))}
        quantization, int8_path = None, None
        if not args.no_int8:  # calibrated on the canonical maps, checked on the re-rendered yaws above
            from equitac_sdk.estimation.preprocess import normal_map_to_input
            from equitac_sdk.training.quantize_estimator import quantize_for_bundle

            check_x = np.stack([normal_map_to_input(m, estimator.input_px) for m in test_maps])
            quantization = quantize_for_bundle(
                est_path, Path(tmp) / "estimator.int8.onnx", fields, np.zeros(len(fields)), object_name=name,
                check=(check_x, -np.asarray(test.yaws_rad), f"{len(test_maps)} re-rendered random yaws of {name}"))
            int8_path = Path(tmp) / "estimator.int8.onnx" if quantization.passed else None
        manifest = BundleManifest(
            name=f"{name}-{args.preset}",
            quantization=quantization,
            estimator_int8_file="estimator.int8.onnx" if int8_path is not None else None,
            estimator_precision="int8" if int8_path is not None else "fp32",
            frame_hw_px=frame_hw,
            reconstruct_hw_px=rec_hw,
            contact_mask=contact,
            corrector=CorrectorConfig(),
            object_signature=fit_signature(train_maps, trained_on=name, grip_maps=grip_maps),
            canonical_frames=tuple(records),
            training={
                "object": name, "preset": args.preset, "seed": args.seed, "canonical_frames": args.frames,
                "epochs": cfg.epochs, "steps_per_epoch": cfg.steps_per_epoch, "batch_size": cfg.batch_size,
                "lr": cfg.lr, "train_seconds": log.train_seconds,
                "reconstructor": rec_path.name, "reconstructor_calibration": reconstructor.calibration_id,
                "eval_frames": int(len(err)), "eval_mean_error_deg": float(err.mean()),
                "eval_p95_error_deg": float(np.percentile(err, 95)), **refined_eval,
                "command": "equitac make-bundle " + " ".join(shlex.quote(a) for a in sys.argv[2:]),
                "sim": "Taxim (JAX), real GelSight calibration (taxim 1.4.1 calib/gelsight)",
                "background": "the simulated sensor's no-contact frame (TaximRenderer.background())",
            },
        )
        # A private copy: the shipped calibration lives in the default bundle, which may be the output.
        rec_copy = shutil.copyfile(rec_path, Path(tmp) / "reconstructor.onnx")
        folder = write_bundle(args.out, manifest, rec_copy, est_path, background=background,
                              refinement_references=fields if args.refine else None, estimator_int8_path=int8_path)
    k = min(args.demo_frames, len(test.frames))
    np.savez_compressed(folder / "demo_frames.npz", frames=test.frames[:k], yaws_rad=test.yaws_rad[:k])
    print(f"[make-bundle] wrote {folder} ({k} demo frames) in {time.perf_counter() - t_start:.0f} s")
    return 0
