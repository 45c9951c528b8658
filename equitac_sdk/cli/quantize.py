"""`equitac quantize`: add an accuracy-gated int8 estimator to an existing bundle.

    equitac quantize my_bundle --canonical frames/        # your object: its canonical PNG frames
    equitac quantize my_bundle --sim-object key           # a sim object: frames re-rendered with Taxim

The int8 copy's activation ranges are calibrated on the bundle's own canonical
frames (through the bundle's reconstructor, turned to 24 angles), never on the
check frames: the canonical frames the estimator held out (train-estimator
--holdout-frames, its metadata), or with --sim-object re-rendered random yaws.
The gate (estimation.precision.QuantizationGate): int8 mean error within
0.05 deg of fp32, no frame moved by more than 1 deg, a 90 deg turn within
0.5 deg. Passed: the int8 file is added and runs by default (from_bundle(
precision="fp32") or --keep-fp32 keep fp32); refused: exit 1, the bundle keeps
running fp32 and its manifest records why. make-bundle and `equitac bundle
--int8` run the same step.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from equitac_sdk.cli.help_format import RealDefaultsHelpFormatter

# Checked by the CLI before the command runs: onnx and onnxruntime's quantization tools come with the train extra.
REQUIRES_EXTRAS = ("train",)


def register(subparsers):
    p = subparsers.add_parser("quantize", help="add an accuracy-gated int8 estimator to a bundle",
                              description=__doc__.split("\n\n")[0], formatter_class=RealDefaultsHelpFormatter)
    p.add_argument("bundle", help="bundle folder (changed in place unless --out is given)")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--canonical", metavar="DIR", help="the bundle's canonical frames (PNG), as given to equitac bundle")
    src.add_argument("--sim-object", metavar="NAME", help="re-render the canonical frames of this sim object (Taxim)")
    p.add_argument("--check-frames", type=int, default=100,
                   help="re-rendered random yaws the int8 model is checked on (--sim-object only)")
    p.add_argument("--out", default=None, help="write the quantized bundle here instead of changing BUNDLE")
    p.add_argument("--keep-fp32", action="store_true", help="add the int8 file but keep fp32 as the one that runs")
    p.set_defaults(func=run)


def _canonical_from_pngs(folder, manifest) -> tuple[list[str], list[np.ndarray]]:
    from equitac_sdk.bundle_format import file_record, read_png_rgb
    from equitac_sdk.cli.bundle import canonical_pngs
    from equitac_sdk.errors import InputError

    files = canonical_pngs(folder)
    if manifest.canonical_frames is not None:
        want = {r.sha256: r.name for r in manifest.canonical_frames}
        have = {file_record(p).sha256: p.name for p in files}
        if set(want) != set(have):
            raise InputError(f"the frames in {folder} are not the bundle's canonical frames (manifest "
                             f"canonical_frames, by sha256): missing {sorted(want[h] for h in set(want) - set(have))}, "
                             f"not the bundle's {sorted(have[h] for h in set(have) - set(want))}; expected the "
                             "folder given to equitac bundle --canonical")
    else:
        print(f"warning: the bundle records no canonical_frames; calibrating on {folder} as given", file=sys.stderr)
    return [p.name for p in files], [read_png_rgb(p) for p in files]


def run(args) -> int:
    from equitac_sdk.bundle import load_bundle
    from equitac_sdk.errors import ConfigError, EquitacError
    from equitac_sdk.training.quantize_estimator import add_int8_to_bundle

    try:
        if args.check_frames < 1:
            raise ConfigError(f"--check-frames {args.check_frames}; expected >= 1")
        corrector = load_bundle(args.bundle, precision="fp32")
        manifest = corrector.provenance
        network: Any = corrector.estimator  # the bundle's OnnxYawEstimator (fp32: not refined, see load above)
        holdout = [str(n) for n in network.metadata.get("holdout_frames", [])]
        check = None
        if args.sim_object:
            from equitac_sdk.estimation.preprocess import normal_map_to_input
            from equitac_sdk.sim.dataset import canonical_set, random_yaw_set

            seed = int(manifest.training.get("seed", 0))
            n = int(manifest.training.get("canonical_frames", 5))
            canonical = canonical_set(args.sim_object, n_frames=n, seed=seed)
            frames = list(canonical.frames)
            names = [f"{args.sim_object}_canonical_{i:02d}" for i in range(len(frames))]
            test = random_yaw_set(args.sim_object, n=args.check_frames, seed=seed + 1)
            s = int(network.input_px)
            check = (np.stack([normal_map_to_input(corrector.reconstructor.reconstruct(f), s) for f in test.frames]),
                     -np.asarray(test.yaws_rad), f"{len(test.frames)} re-rendered random yaws of {args.sim_object}")
            obj = args.sim_object
        else:
            names, frames = _canonical_from_pngs(args.canonical, manifest)
            obj = str(manifest.training.get("object", manifest.name))
        target = Path(args.bundle)
        with tempfile.TemporaryDirectory() as tmp:
            staged = Path(tmp) / "bundle"
            shutil.copytree(args.bundle, staged)
            passed = add_int8_to_bundle(staged, corrector, names, frames, holdout, check, obj, args.keep_fp32)
            load_bundle(staged)  # what was written loads, with the precision it names
            if args.out:
                target = Path(args.out)
                shutil.copytree(staged, target, dirs_exist_ok=True)
            else:
                from equitac_sdk.bundle_format import MANIFEST_NAME

                for p in sorted(staged.iterdir(), key=lambda p: p.name == MANIFEST_NAME):  # the manifest last
                    shutil.copyfile(p, target / p.name)
                if not passed:
                    stale = target / (manifest.estimator_int8_file or "estimator.int8.onnx")
                    if stale.exists() and not (staged / stale.name).exists():
                        stale.unlink()
    except EquitacError as exc:
        print(f"equitac quantize: error: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    print(f"wrote {target}: " + ("int8 estimator added" + (", fp32 runs (--keep-fp32)" if args.keep_fp32 else
                                                            ", it runs by default")
                                 if passed else "int8 refused by the gate, fp32 runs (manifest quantization says why)"))
    return 0 if passed else 1
