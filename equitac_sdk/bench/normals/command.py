"""`equitac bench normals`: held-out accuracy of a normal reconstructor on real ball presses.

Scores the model (default: the shipped GelSight calibration) on the presses
its metadata lists as held out, at 480x640 and 240x320: angular error of the
normals in the contact disc vs the analytic ball, depth and ball radius from
integrating the gradients, mask overlap. --taxim adds the Taxim cross-check,
--figure writes the review PNG (frame | normal map | mask).
"""
from __future__ import annotations

import sys


def register(subparsers):
    p = subparsers.add_parser("normals", help="held-out normal error, depth/radius from integration",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--model", help="ONNX reconstructor (default: the shipped GelSight calibration)")
    p.add_argument("--datapack", help="data pack it was calibrated on (default: taxim's gelsight dataPack.npz)")
    p.add_argument("--colour-order", choices=("BGR", "RGB"), default="BGR", help="channel order in the data pack")
    p.add_argument("--per-press", action="store_true", help="also print one row per press")
    p.add_argument("--taxim", action="store_true", help="cross-check on Taxim-rendered ball presses (sim extra)")
    p.add_argument("--figure", metavar="PNG", help="write frame | normal map | mask for held-out presses")
    p.add_argument("--cross-validate", type=int, metavar="K", default=0,
                   help="also retrain K times with the model's settings, each press held out once (slow, torch)")
    p.add_argument("--json", metavar="PATH", help="write the figures as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    from equitac_sdk.bench.report import print_table, write_json
    from equitac_sdk.calibration.holdout import evaluate_holdout, holdout_circles
    from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path
    from equitac_sdk.errors import EquitacError
    from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor, default_reconstructor_path

    try:
        model = args.model or str(default_reconstructor_path())
        probe = OnnxNormalReconstructor(model)
        cal = probe.metadata.get("calibration", {})
        datapack = args.datapack or str(taxim_datapack_path("gelsight"))
        presses = load_datapack(datapack, ball_radius_mm=float(cal.get("ball_radius_mm", 2.0)),
                                mm_per_px=probe.mm_per_px, colour_order=args.colour_order)
        hw = presses.hw_px
        print(f"model {model} (calibration {probe.calibration_id}), presses {datapack}")
        scores = evaluate_holdout(model, presses, (hw, (hw[0] // 2, hw[1] // 2)))
        rows = []
        for size, s in scores.items():
            m = s["summary"]
            rows.append([size, m["presses"], m["disc_mean_deg"], m["disc_median_deg"], m["disc_p90_deg"],
                         m["inner_mean_deg"], m["flat_mean_deg"], m["mask_iou"], m["mask_recall"]])
        idx = scores[next(iter(scores))]["presses"]
        print_table(f"normal error on held-out presses {[r['press'] for r in idx]} (deg, vs analytic ball)",
                    ["output", "presses", "disc mean", "disc median", "disc p90", "inner 80% mean", "flat mean",
                     "mask IoU", "mask recall"], rows)
        rows = []
        for size, s in scores.items():
            m = s["summary"]
            rows.append([size, m["depth_gt_mean_mm"], m["depth_mean_err_mm"], m["depth_mean_abs_err_mm"],
                         m["depth_mean_abs_err_pct"], m["radius_mean_err_mm"], m["radius_mean_abs_err_mm"],
                         m["radius_mean_abs_err_pct"], m["indentation_mean_mm"]])
        print_table("geometry from Frankot-Chellappa integration (mm; ball radius "
                    f"{presses.ball_radius_mm} mm)",
                    ["output", "cap depth gt", "depth err", "|depth err|", "|depth err| %", "radius err",
                     "|radius err|", "|radius err| %", "indentation (no gt)"], rows)
        if args.per_press:
            for size, s in scores.items():
                print_table(f"per press at {size}", ["press", "disc mean deg", "inner deg", "depth est mm",
                                                     "depth gt mm", "radius est mm", "mask IoU"],
                            [[r["press"], r["disc_mean_deg"], r["inner_mean_deg"], r["depth_est_mm"],
                              r["depth_gt_mm"], r["ball_radius_est_mm"], r["mask_iou"]] for r in s["presses"]])
        payload = {"model": model, "calibration_id": probe.calibration_id, "datapack": datapack, "holdout": scores}
        if args.taxim:
            from equitac_sdk.calibration.taxim_crosscheck import crosscheck

            print("\nTaxim cross-check (JAX renderer, gelsight calibration)")
            tax = {}
            for render_hw in (hw, (hw[0] // 2, hw[1] // 2)):
                for shadow in (False, True):
                    key = f"{render_hw[0]}x{render_hw[1]} {'shadow' if shadow else 'no shadow'}"
                    tax[key] = crosscheck(model, ball_radius_mm=presses.ball_radius_mm, mm_per_px=presses.mm_per_px,
                                          with_shadow=shadow, render_hw_px=render_hw, progress=print)
            print_table("Taxim-rendered ball presses: normal error (deg) vs the gel surface Taxim shaded",
                        ["render", "in exact contact", "in geometric disc", "mask recall", "R/B swapped contact",
                         "R/B swapped disc"],
                        [[k, v["rgb"]["contact_mean_deg"], v["rgb"]["disc_mean_deg"], v["rgb"]["mask_recall"],
                          v["bgr_swapped"]["contact_mean_deg"], v["bgr_swapped"]["disc_mean_deg"]]
                         for k, v in tax.items()])
            payload["taxim"] = tax
        if args.cross_validate:
            from equitac_sdk.calibration.config import CalibrationConfig
            from equitac_sdk.calibration.holdout import cross_validate

            config = CalibrationConfig(**{**cal.get("config", {}), "holdout_every": 0})
            cv = cross_validate(presses, config, args.cross_validate, (hw[0] // 2, hw[1] // 2), progress=print)
            m = cv["summary"]
            print_table(f"{args.cross_validate}-fold cross-validation over all {m['presses']} presses at "
                        f"{hw[0] // 2}x{hw[1] // 2} (hidden {list(config.hidden_sizes)})",
                        ["disc mean deg", "disc median deg", "inner 80% deg", "|depth err| mm", "|radius err| mm",
                         "presses > 8 deg"],
                        [[m["disc_mean_deg"], m["disc_median_deg"], m["inner_mean_deg"], m["depth_mean_abs_err_mm"],
                          m["radius_mean_abs_err_mm"], sum(r["disc_mean_deg"] > 8 for r in cv["presses"])]])
            payload["cross_validation"] = cv
        if args.figure:
            from equitac_sdk.calibration.figures import press_figure, save_rgb_png

            idx_all, centres, radii, _ = holdout_circles(probe, presses)
            rec = OnnxNormalReconstructor(model, background=presses.background, output_hw_px=(hw[0] // 2, hw[1] // 2))
            pick = idx_all[:: max(1, len(idx_all) // 4)][:4]
            print(f"wrote {save_rgb_png(args.figure, press_figure(rec, presses, pick, (centres, radii)))}")
        write_json(args.json, payload)
    except EquitacError as exc:
        print(f"equitac bench normals: {exc}", file=sys.stderr)
        return 1
    return 0
