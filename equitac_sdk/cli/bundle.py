"""`equitac bundle`: reconstructor + estimator + background (+ canonical frames) -> a corrector bundle folder.

    equitac bundle --reconstructor R.onnx --estimator E.onnx --background frames/background.png \\
        --canonical frames/ --out my_bundle [--name stick] [--sensor-preset gelsight_mini_processed]

--refine (with --canonical) stores the canonical normal maps and turns on the
registration refinement (estimation.refinement) of every estimate.

--canonical is the folder of canonical frames the estimator was trained on
(PNG tactile frames, as `equitac capture --frames` writes them): their normal
maps, turned over a full circle, become the bundle's object signature, and
correct() refuses frames unlike them as `unknown_object`. Without it the
bundle has no unknown-object guard (a warning says so). The bundle is then
loaded once, as `TactileCorrector.from_bundle(out)` will, and its canonical
frames are run through it (status and estimate printed).
"""
from __future__ import annotations

import shlex
import sys
from pathlib import Path

import numpy as np


def register(subparsers):
    p = subparsers.add_parser("bundle", help="write a corrector bundle from your reconstructor, estimator, background",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--reconstructor", required=True, help="normal reconstructor .onnx (calibrate / import-gs-sdk)")
    p.add_argument("--estimator", required=True, help="yaw estimator .onnx (train-estimator)")
    p.add_argument("--background", required=True, help="no-contact frame of this sensor (PNG, capture --background)")
    p.add_argument("--canonical", default=None, metavar="DIR",
                   help="the canonical frames the estimator was trained on (PNG): the unknown-object signature")
    p.add_argument("--out", required=True, help="bundle folder to write")
    p.add_argument("--name", default=None, help="bundle / object name (default: the estimator's training object)")
    p.add_argument("--reconstruct-hw", type=int, nargs=2, default=None, metavar=("H", "W"),
                   help="reconstruct at this size at run time (as the estimator was trained)")
    p.add_argument("--sensor-preset", default=None, help="sensor preset checked against the calibration at load "
                                                         "(gelsight_mini, gelsight_mini_processed, digit)")
    p.add_argument("--signature-threshold", type=float, default=None, help="unknown-object score limit "
                                                                           "(default: the guard's)")
    p.add_argument("--refine", action="store_true",
                   help="store the canonical frames' normal maps and turn on the registration refinement of "
                        "each estimate (estimation.refinement; needs --canonical; off by default)")
    p.set_defaults(func=run)


def canonical_pngs(folder) -> list[Path]:
    """Canonical frame PNGs in a folder, name order, without its background.png."""
    from equitac_sdk.errors import InputError
    from equitac_sdk.training.canonical_frames import BACKGROUND_FILE

    d = Path(folder)
    files = sorted(p for p in d.glob("*.png") if p.name != BACKGROUND_FILE) if d.is_dir() else []
    if not files:
        raise InputError(f"{d} holds no canonical .png frames; expected the frames the estimator was trained on")
    return files


def run(args) -> int:
    import warnings

    from equitac_sdk.bundle import BundleManifest, load_bundle, read_png_rgb, write_bundle
    from equitac_sdk.correction.config import CorrectorConfig
    from equitac_sdk.errors import ConfigError, EquitacError
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.guards import fit_signature
    from equitac_sdk.reconstruction import OnnxNormalReconstructor
    from equitac_sdk.reconstruction.sensor import SENSOR_PRESETS

    try:
        sensor = None
        if args.sensor_preset:
            if args.sensor_preset not in SENSOR_PRESETS:
                raise ConfigError(f"unknown sensor preset {args.sensor_preset!r}; expected one of "
                                  f"{sorted(SENSOR_PRESETS)}")
            sensor = SENSOR_PRESETS[args.sensor_preset]()
        background = read_png_rgb(args.background)
        rec_hw = tuple(args.reconstruct_hw) if args.reconstruct_hw else None
        rec = OnnxNormalReconstructor(args.reconstructor, background=background, output_hw_px=rec_hw, sensor=sensor)
        estimator = OnnxYawEstimator(args.estimator)
        obj = args.name or str(estimator.metadata.get("training_object", "unnamed"))
        signature, frames, maps = None, [], []
        if args.refine and not args.canonical:
            raise ConfigError("--refine registers frames against the canonical ones; expected --canonical DIR too")
        if args.canonical:
            frames = canonical_pngs(args.canonical)
            maps = [rec.reconstruct(read_png_rgb(p)) for p in frames]
            extra = {} if args.signature_threshold is None else {"threshold": args.signature_threshold}
            signature = fit_signature(maps, trained_on=obj, **extra)
            print(f"object signature of {obj!r} from {len(maps)} canonical frames x {signature.rotations} turns "
                  f"(threshold {signature.threshold})")
        else:
            warnings.warn("no --canonical frames: the bundle has no unknown-object guard and will correct for any "
                          "object", UserWarning, stacklevel=1)
        manifest = BundleManifest(
            name=obj, frame_hw_px=(background.shape[0], background.shape[1]), reconstruct_hw_px=rec_hw,
            corrector=CorrectorConfig(), object_signature=signature, sensor=sensor,
            training={"object": obj, "estimator": Path(args.estimator).name,
                      "estimator_training": {k: estimator.metadata.get(k) for k in ("preset", "variant", "seed")
                                             if k in estimator.metadata},
                      "reconstructor": Path(args.reconstructor).name,
                      "reconstructor_calibration": rec.calibration_id,
                      "canonical_frames": [p.name for p in frames],
                      "command": "equitac bundle " + " ".join(shlex.quote(a) for a in sys.argv[2:]),
                      "background": Path(args.background).name})
        references = np.stack([m.normals for m in maps]) if args.refine else None
        folder = write_bundle(args.out, manifest, args.reconstructor, args.estimator, background=background,
                              refinement_references=references)
        corrector = load_bundle(folder)
        print(f"wrote {folder} ({manifest.name}); loaded back: reconstructor {rec.calibration_id}, "
              f"estimator {estimator.input_px} px" + (", registration refinement on" if args.refine else ""))
        if frames:
            from equitac_sdk.chunk import ActionChunk

            chunk = ActionChunk.from_matrices(np.eye(4)[None])
            for p in frames:
                r = corrector.correct(chunk, read_png_rgb(p), commit=False)
                yaw = "-" if r.alpha_t_rad is None else f"{np.degrees(r.alpha_t_rad):+.1f} deg"
                print(f"  {p.name}: {r.status.value}, alpha_t {yaw}")
    except EquitacError as exc:
        print(f"equitac bundle: {exc}", file=sys.stderr)
        return 1
    return 0
