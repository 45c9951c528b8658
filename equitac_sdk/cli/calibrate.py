"""`equitac calibrate`: train a normal reconstructor from ball presses and export it to ONNX.

    equitac calibrate --images DIR [--background background.png] \\
        --ball-radius-mm 2.0 --mm-per-px 0.0295 --out my_sensor.onnx
    equitac calibrate --datapack PATH/dataPack.npz --ball-radius-mm 2.0 --mm-per-px 0.0295 --out model.onnx

A folder holds one PNG per press plus a no-contact background frame; its
contact circles are detected (doubtful ones skipped; --review-dir writes one
plot per press). A taxim-style data pack brings labelled circles (used unless
--auto-circles). At the end the exported ONNX file is re-opened with the
runtime and scored on the held-out presses.
"""
from __future__ import annotations

import sys


def _hidden(text):
    try:
        return tuple(int(v) for v in text.split(","))
    except ValueError:
        import argparse

        raise argparse.ArgumentTypeError(f"--hidden {text!r}: expected comma-separated layer widths, e.g. 32,32")


# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("train",)


def register(subparsers):
    p = subparsers.add_parser("calibrate", help="train a normal reconstructor from ball presses (ONNX out)",
                              description=__doc__.split("\n\n")[0])
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--images", metavar="DIR", help="folder of PNG presses plus a background frame")
    src.add_argument("--datapack", metavar="NPZ",
                     help="taxim-style dataPack.npz (f0, imgs, touch_center, touch_radius)")
    p.add_argument("--background", default="background.png", help="background frame in DIR (default background.png)")
    p.add_argument("--ball-radius-mm", type=float, required=True, help="calibration ball radius, mm")
    p.add_argument("--mm-per-px", type=float, required=True, help="pixel pitch of the press images, mm/px")
    p.add_argument("--out", required=True, metavar="MODEL.onnx", help="output ONNX reconstructor")
    p.add_argument("--sensor-config", metavar="JSON", help="SensorModel JSON (crop applied to the images)")
    p.add_argument("--colour-order", choices=("BGR", "RGB"), default="BGR",
                   help="channel order inside the data pack (taxim packs: BGR)")
    p.add_argument("--auto-circles", action="store_true", help="detect circles even if the data pack has labels")
    p.add_argument("--review-dir", metavar="DIR", help="write one circle-review PNG per press")
    p.add_argument("--hidden", type=_hidden, default=None, help="hidden layer widths (default 32,32,32)")
    p.add_argument("--epochs", type=int, default=None)
    p.add_argument("--features", choices=("difference", "absolute"), default=None,
                   help="MLP inputs: colour difference to the background (default) or frame and background colours "
                        "side by side (see docs/normal_reconstruction.md)")
    p.add_argument("--position-scale", type=float, default=None,
                   help="factor on the MLP's pixel-position inputs U, V (dimensionless; below 1: smoother in "
                        "position, better where no press reached)")
    p.add_argument("--holdout-every", type=int, default=None, help="hold out every k-th press (0: none)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--threads", type=int, default=1, help="torch threads for training")
    p.add_argument("--no-background", action="store_true", help="do not store the background in the model")
    p.set_defaults(func=run)


def run(args) -> int:
    from equitac_sdk.bench.report import print_table
    from equitac_sdk.calibration.config import CalibrationConfig
    from equitac_sdk.calibration.pipeline import calibrate, detect_circles
    from equitac_sdk.calibration.presses import load_datapack, load_press_folder
    from equitac_sdk.errors import EquitacError

    try:
        sensor = None
        if args.sensor_config:
            from equitac_sdk.reconstruction.sensor import SensorModel

            sensor = SensorModel.from_json_file(args.sensor_config)
        if args.images:
            presses = load_press_folder(args.images, ball_radius_mm=args.ball_radius_mm, mm_per_px=args.mm_per_px,
                                        background=args.background, sensor=sensor)
        else:
            presses = load_datapack(args.datapack, ball_radius_mm=args.ball_radius_mm, mm_per_px=args.mm_per_px,
                                    colour_order=args.colour_order)
        print(f"{len(presses)} presses of {presses.hw_px[0]}x{presses.hw_px[1]} px from {presses.source}; "
              f"ball {presses.ball_radius_px:.1f} px")
        overrides = {k: v for k, v in (("hidden_sizes", args.hidden), ("epochs", args.epochs),
                                       ("holdout_every", args.holdout_every), ("features", args.features),
                                       ("position_scale", args.position_scale))
                     if v is not None}
        config = CalibrationConfig(seed=args.seed, threads=args.threads, use_labels=not args.auto_circles,
                                   **overrides)
        result = calibrate(presses, config, progress=print)
        fits = result.circle_fits
        if args.review_dir:
            from equitac_sdk.calibration.circles import save_review_images

            if not fits:
                fits = detect_circles(presses)
            paths = save_review_images(args.review_dir, presses, fits)
            print(f"wrote {len(paths)} circle reviews to {args.review_dir}")
        path = result.save_onnx(args.out, store_background=not args.no_background, sensor=sensor)
        print(f"wrote {path} (calibration id {result.calibration_id})")
        if result.holdout_indices:
            from equitac_sdk.calibration.holdout import evaluate_holdout

            hws = [presses.hw_px]
            if presses.hw_px[0] % 2 == 0 and presses.hw_px[1] % 2 == 0:
                hws.append((presses.hw_px[0] // 2, presses.hw_px[1] // 2))
            scores = evaluate_holdout(path, presses, hws)
            rows = []
            for size, s in scores.items():
                m = s["summary"]
                rows.append([size, m["presses"], m["disc_mean_deg"], m["inner_mean_deg"], m["flat_mean_deg"],
                             m["depth_mean_abs_err_mm"], m["radius_mean_abs_err_mm"]])
            source = next(iter(scores.values()))["circles"]
            print_table(f"held-out presses {result.holdout_indices}, scored against the {source} circles the model "
                        f"was trained on", ["output", "presses", "disc mean deg", "inner 80% deg", "flat deg",
                                            "|depth err| mm", "|radius err| mm"], rows)
            size, s = next(iter(scores.items()))
            print_table(f"per held-out press at {size} ({source} circles)",
                        ["press", "disc mean deg", "disc p90 deg", "inner 80% deg", "mask IoU", "depth err mm"],
                        [[r["press"], r["disc_mean_deg"], r["disc_p90_deg"], r["inner_mean_deg"], r["mask_iou"],
                          r["depth_est_mm"] - r["depth_gt_mm"]] for r in s["presses"]])
            if source == "detected" and presses.has_labels:
                other = evaluate_holdout(path, presses, hws[:1], circles="labels")
                m = next(iter(other.values()))["summary"]
                print(f"for comparison, against the data pack's own labels (not trained on): disc mean "
                      f"{m['disc_mean_deg']:.2f} deg; a large gap means the labels and the detected circles disagree")
    except EquitacError as exc:
        print(f"equitac calibrate: {exc}", file=sys.stderr)
        return 1
    return 0
