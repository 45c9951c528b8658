"""`equitac bundle`: reconstructor + estimator + background (+ canonical frames) -> a corrector bundle folder.

    equitac bundle --reconstructor R.onnx --estimator E.onnx --background frames/background.png \\
        --canonical frames/ --out my_bundle [--name stick] [--sensor-preset gelsight_mini_processed]

--int8 (with --canonical) adds an int8 copy of the estimator that passed the
accuracy gate (equitac quantize says how). --refine (with --canonical) stores the canonical normal maps and turns on the
registration refinement (estimation.refinement) of every estimate.

--canonical is the folder of canonical frames the estimator was trained on
(PNG tactile frames, as `equitac capture --frames` writes them; `.npy` normal
maps cannot be used here: the bundle's guards and its corrector run on what
the camera delivers, so the check below needs the frames themselves). Their
normal maps, turned over a full circle, become the bundle's object
signature, and correct() refuses frames unlike them as `unknown_object`.
Without it the bundle has no unknown-object guard (one line says so). With it
the bundle also runs the layout guard (guards.layout: each frame, turned back
by its yaw estimate, against the canonical normal maps and the grip presses;
--min-similarity, --no-layout-guard; --no-signature leaves the contact-feature
signature out, so the layout guard alone refuses other objects).

The object is the estimator's training object (its ONNX metadata); the
signature is made for it, and the frames must be those the estimator was
given (train-estimator records their sha256), else nothing is written
(ModelMetadataError, exit 1). The bundle is written to a temporary folder
first, loaded as `TactileCorrector.from_bundle(out)` will load it, and every
canonical frame is run through its corrector: a frame it does not apply
(no_contact, background_mismatch, unknown_object, ...) stops the command,
naming the frames and their status, and nothing is written to --out.
"""
from __future__ import annotations

import shlex
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

from equitac_sdk.cli.help_format import RealDefaultsHelpFormatter


def register(subparsers):
    from equitac_sdk.guards.layout import LayoutGuardConfig
    from equitac_sdk.guards.unknown_object import DEFAULT_THRESHOLD

    p = subparsers.add_parser("bundle", help="write a corrector bundle from your reconstructor, estimator, background",
                              description=__doc__.split("\n\n")[0], formatter_class=RealDefaultsHelpFormatter)
    p.add_argument("--reconstructor", required=True, help="normal reconstructor .onnx (calibrate / import-gs-sdk)")
    p.add_argument("--estimator", required=True, help="yaw estimator .onnx (train-estimator)")
    p.add_argument("--background", required=True, help="no-contact frame of this sensor (PNG, capture --background)")
    p.add_argument("--canonical", default=None, metavar="DIR",
                   help="the canonical frames the estimator was trained on (PNG): the unknown-object signature "
                        "(default: none, and the bundle has no unknown-object guard)")
    p.add_argument("--grip-presses", default=None, metavar="DIR",
                   help="frames of the object at the canonical yaw pressed from the lightest to the firmest grip "
                        "the task uses, in name order (PNG): the signature then holds over that grip range "
                        "(needs --canonical; default: none, the signature covers the canonical press only)")
    p.add_argument("--out", required=True, help="bundle folder to write")
    p.add_argument("--name", default=None, help="bundle name (default: the estimator's training object)")
    p.add_argument("--reconstruct-hw", type=int, nargs=2, default=None, metavar=("H", "W"),
                   help="reconstruct at this size at run time, as the estimator was trained "
                        "(default: the background's size)")
    p.add_argument("--contact-threshold", type=float, default=None, metavar="LEVELS",
                   help="contact-mask threshold in RGB levels, stored in the manifest (default: the one the "
                        "estimator was trained with, train-estimator --contact-threshold, else the reconstructor's own)")
    p.add_argument("--sensor-preset", default=None,
                   help="sensor preset checked against the calibration at load (gelsight_mini, "
                        "gelsight_mini_processed, digit; default: none, no sensor check)")
    p.add_argument("--signature-threshold", type=float, default=DEFAULT_THRESHOLD,
                   help="unknown-object score limit")
    p.add_argument("--min-similarity", type=float, default=LayoutGuardConfig().min_similarity,
                   help="layout guard: frames whose best correlation with the canonical maps and grip presses is "
                        "below this are refused (guards.layout; with --canonical)")
    p.add_argument("--no-layout-guard", action="store_true",
                   help="leave the layout guard out (the signature alone then tells objects apart)")
    p.add_argument("--no-signature", action="store_true",
                   help="no contact-feature signature: the layout guard alone refuses other objects (fewer false "
                        "refusals at other grip forces without --grip-presses; docs/gelsight_mini.md, \"The layout "
                        "guard\"; needs --canonical)")
    p.add_argument("--refine", action="store_true",
                   help="store the canonical frames' normal maps and turn on the registration refinement of "
                        "each estimate (estimation.refinement; needs --canonical; off when not given)")
    p.add_argument("--int8", action="store_true",
                   help="also quantize the estimator on the canonical frames (needs --canonical and the train extra); "
                        "shipped and run only if it passes the accuracy gate on the held-out frames (equitac quantize)")
    p.set_defaults(func=run)


def canonical_pngs(folder) -> list[Path]:
    """Canonical frame PNGs in a folder, name order, without its background.png.

    InputError when there are none; a folder of `.npy` normal maps gets its own message (the bundle
    needs the frames as the camera delivers them, see the module docstring).
    """
    from equitac_sdk.errors import InputError
    from equitac_sdk.training.canonical_frames import BACKGROUND_FILE

    d = Path(folder)
    if not d.is_dir():
        raise InputError(f"--canonical {d} is not a folder; expected the folder of canonical .png frames the "
                         "estimator was trained on")
    files = sorted(p for p in d.glob("*.png") if p.name != BACKGROUND_FILE)
    if not files:
        npy = sorted(p.name for p in d.glob("*.npy"))
        if npy:
            raise InputError(f"{d} holds .npy normal maps ({', '.join(npy[:3])}{', ...' if len(npy) > 3 else ''}) "
                             "and no .png frames; equitac bundle needs the tactile frames themselves (PNG, as "
                             "`equitac capture --frames` writes them), because the bundle's contact mask, guards and "
                             "corrector run on camera frames: train and bundle on the .png frames "
                             "(docs/train_new_object.md, step 2)")
        raise InputError(f"{d} holds no canonical .png frames; expected the frames the estimator was trained on")
    return files


def read_manifest_precision(folder) -> str:
    """'int8 (passed the accuracy gate)' or 'fp32 (int8 refused)': what the written bundle runs."""
    from equitac_sdk.bundle_format import read_manifest

    manifest = read_manifest(folder)[1]
    return ("int8 (passed the accuracy gate)" if manifest.estimator_precision == "int8"
            else "fp32 (int8 refused by the accuracy gate)")


def contact_config(args, estimator_metadata: dict):
    """The bundle's ContactMaskConfig: --contact-threshold, else the estimator's training threshold, else None.

    None keeps the reconstructor's own. ConfigError when --contact-threshold differs from the threshold the
    estimator's frames were masked with (its normal maps would not be the ones it learned from).
    """
    from equitac_sdk.errors import ConfigError
    from equitac_sdk.reconstruction import OnnxNormalReconstructor

    trained = estimator_metadata.get("contact_threshold_rgb_levels")
    value = args.contact_threshold if args.contact_threshold is not None else trained
    if value is None:
        return None
    if trained is not None and abs(float(value) - float(trained)) > 1e-9:
        raise ConfigError(f"--contact-threshold {value:g} differs from the {float(trained):g} levels the estimator's "
                          "frames were masked with (train-estimator --contact-threshold); expected the same")
    base = OnnxNormalReconstructor(args.reconstructor).contact_config
    return type(base).model_validate({**base.model_dump(), "threshold_rgb_levels": float(value)})


def run(args) -> int:
    from equitac_sdk.bundle import BundleManifest, load_bundle, read_png_rgb, write_bundle
    from equitac_sdk.bundle_format import CanonicalFrameRecord, file_record
    from equitac_sdk.chunk import ActionChunk
    from equitac_sdk.correction.config import CorrectorConfig
    from equitac_sdk.errors import CanonicalFrameError, ConfigError, EquitacError
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.guards import LayoutGuardConfig, fit_signature
    from equitac_sdk.reconstruction import OnnxNormalReconstructor
    from equitac_sdk.reconstruction.sensor import SENSOR_PRESETS
    from equitac_sdk.training.canonical_frames import check_canonical_frames

    try:
        sensor = None
        if args.sensor_preset:
            if args.sensor_preset not in SENSOR_PRESETS:
                raise ConfigError(f"unknown sensor preset {args.sensor_preset!r}; expected one of "
                                  f"{sorted(SENSOR_PRESETS)}")
            sensor = SENSOR_PRESETS[args.sensor_preset]()
        if args.int8 and not args.canonical:
            raise ConfigError("--int8 calibrates on the canonical frames; expected --canonical DIR too")
        if args.int8:
            from equitac_sdk.cli.extras import missing_extras_message
            from equitac_sdk.errors import MissingDependencyError

            missing = missing_extras_message("bundle --int8", ("train",))
            if missing:
                raise MissingDependencyError(missing)
        if args.grip_presses and not args.canonical:
            raise ConfigError("--grip-presses extends the signature of the canonical frames; expected --canonical "
                              "DIR too")
        if args.no_signature and (args.no_layout_guard or not args.canonical):
            raise ConfigError("--no-signature leaves the layout guard as the only unknown-object guard; expected "
                              "--canonical DIR and no --no-layout-guard")
        if args.refine and not args.canonical:
            raise ConfigError("--refine registers frames against the canonical ones; expected --canonical DIR too")
        background = read_png_rgb(args.background)
        rec_hw = tuple(args.reconstruct_hw) if args.reconstruct_hw else None
        estimator = OnnxYawEstimator(args.estimator)
        contact = contact_config(args, estimator.metadata)
        rec = OnnxNormalReconstructor(args.reconstructor, background=background, output_hw_px=rec_hw, sensor=sensor,
                                      contact_config=contact)
        obj = str(estimator.metadata.get("training_object", "unnamed"))
        name = args.name or obj
        signature, frames, maps, records, grip_maps = None, [], [], None, []
        if args.canonical:
            frames = canonical_pngs(args.canonical)
            maps = [rec.reconstruct(read_png_rgb(p)) for p in frames]
            check_canonical_frames([p.name for p in frames], np.stack([m.normals for m in maps]),
                                   [m.contact_fraction for m in maps],
                                   ["the reconstructor's contact mask"] * len(maps), where=str(args.canonical))
            if args.grip_presses:
                grip_files = canonical_pngs(args.grip_presses)
                grip_maps = [rec.reconstruct(read_png_rgb(p)) for p in grip_files]
                check_canonical_frames([p.name for p in grip_files], np.stack([m.normals for m in grip_maps]),
                                       [m.contact_fraction for m in grip_maps],
                                       ["the reconstructor's contact mask"] * len(grip_maps),
                                       where=str(args.grip_presses))
            records = tuple(CanonicalFrameRecord(name=p.name, sha256=file_record(p).sha256) for p in frames)
            grip_note = f" and {len(grip_maps)} grip presses" if grip_maps else ""
            if args.no_signature:
                print(f"no object signature (--no-signature): the layout guard alone tells {obj!r} from other "
                      f"objects, on {len(maps)} canonical frames{grip_note}")
            else:
                signature = fit_signature(maps, trained_on=obj, threshold=args.signature_threshold,
                                          grip_maps=grip_maps)
                print(f"object signature of {obj!r} from {len(maps)} canonical frames{grip_note} x "
                      f"{signature.rotations} turns (threshold {signature.threshold})")
        else:
            print("warning: no --canonical frames: the bundle has no unknown-object guard and will correct for any "
                  "object (give --canonical DIR, the frames the estimator was trained on)", file=sys.stderr)
        manifest = BundleManifest(
            name=name, frame_hw_px=(background.shape[0], background.shape[1]), reconstruct_hw_px=rec_hw,
            contact_mask=contact,
            corrector=CorrectorConfig(), object_signature=signature, sensor=sensor, canonical_frames=records,
            refinement_file=("refinement.npz" if args.refine else "canonical_normals.npz") if maps else None,
            layout_guard=(LayoutGuardConfig(min_similarity=args.min_similarity)
                          if maps and not args.no_layout_guard else None),
            training={"object": obj, "estimator": Path(args.estimator).name,
                      "estimator_training": {k: estimator.metadata.get(k)
                                             for k in ("preset", "variant", "seed", "check")
                                             if k in estimator.metadata},
                      "reconstructor": Path(args.reconstructor).name,
                      "reconstructor_calibration": rec.calibration_id,
                      "canonical_frames": [p.name for p in frames],
                      "command": "equitac bundle " + " ".join(shlex.quote(a) for a in sys.argv[2:]),
                      "background": Path(args.background).name})
        # the canonical maps are stored whenever there are canonical frames: the refinement's references with
        # --refine, and always the slip stage's (SlipCorrector.from_bundle)
        references = np.stack([m.normals for m in maps]) if maps else None
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
            staged = write_bundle(Path(tmp) / "bundle", manifest, args.reconstructor, args.estimator,
                                  background=background, refinement_references=references, refine=bool(args.refine),
                                  grip_press_references=np.stack([m.normals for m in grip_maps]) if grip_maps else None)
            if args.int8:
                from equitac_sdk.training.quantize_estimator import add_int8_to_bundle

                held = [str(n) for n in estimator.metadata.get("holdout_frames", [])]
                if not add_int8_to_bundle(staged, load_bundle(staged, precision="fp32"), [p.name for p in frames],
                                [read_png_rgb(p) for p in frames], held, None, obj, keep_fp32=False):
                    print("warning: the int8 estimator failed the accuracy gate; the bundle runs fp32 (its manifest "
                          "records why)", file=sys.stderr)
            corrector = load_bundle(staged)
            chunk = ActionChunk.from_matrices(np.eye(4)[None])
            refused = []
            for p in frames:
                r = corrector.correct(chunk, read_png_rgb(p), commit=False)
                yaw = "-" if r.alpha_t_rad is None else f"{np.degrees(r.alpha_t_rad):+.1f} deg"
                print(f"  {p.name}: {r.status.value}, alpha_t {yaw}")
                if not r.status.applied:
                    refused.append(f"{p.name}: {r.status.value} ({r.message})")
            if refused:
                raise CanonicalFrameError(
                    f"{len(refused)} of {len(frames)} canonical frames are not applied by this bundle's own "
                    f"corrector, so it would not correct for them either: {'; '.join(refused)}. {out} not written; "
                    "expected every canonical frame applied (capture them again, or leave them out and retrain)")
            shutil.copytree(staged, out, dirs_exist_ok=True)
        if args.int8:
            print(f"estimator: runs {read_manifest_precision(out)}")
        print(f"wrote {out} ({manifest.name}): reconstructor {rec.calibration_id}, estimator {estimator.input_px} px"
              + (", registration refinement on" if args.refine else "")

              + (f"; all {len(frames)} canonical frames applied by its corrector" if frames else ""))
    except EquitacError as exc:
        print(f"equitac bundle: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    return 0
