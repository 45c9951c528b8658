"""`equitac bench circles`: automatic contact-circle detection vs the data packs' labels.

For every press of taxim's real GelSight (48) and GelSight Mini (24) data packs
(or --datapack files): centre error (px) and radius error (px, detected minus
label), and how many fits the detector itself flags as doubtful.
--plots DIR writes one review PNG per press (detected circle green/red, label white).
"""
from __future__ import annotations

import sys


def register(subparsers):
    p = subparsers.add_parser("circles", help="automatic contact circles vs data-pack labels (px)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--datapack", action="append", metavar="NPZ",
                   help="data pack(s) to score (default: taxim gelsight and gelsight_mini)")
    p.add_argument("--ball-radius-mm", type=float, default=2.0)
    p.add_argument("--mm-per-px", type=float, default=0.0295)
    p.add_argument("--plots", metavar="DIR", help="write one review PNG per press under DIR/<pack>/")
    p.add_argument("--json", metavar="PATH")
    p.set_defaults(func=run)


def score(press_set, fits) -> dict:
    """Centre / radius errors (px) of detected circles against the labels, all presses and non-doubtful ones."""
    import numpy as np

    c = np.array([f.centre_xy_px for f in fits], dtype=np.float64)
    r = np.array([f.radius_px for f in fits], dtype=np.float64)
    d_c = np.hypot(*(c - press_set.centres_xy_px).T)
    d_r = r - press_set.radii_px
    ok = np.array([not f.doubtful for f in fits])

    def stats(sel):
        if not sel.any():
            return {"n": 0}
        return {"n": int(sel.sum()), "centre_mean_px": float(d_c[sel].mean()),
                "centre_median_px": float(np.median(d_c[sel])), "centre_max_px": float(d_c[sel].max()),
                "radius_mean_px": float(d_r[sel].mean()), "radius_mean_abs_px": float(np.abs(d_r[sel]).mean()),
                "radius_max_abs_px": float(np.abs(d_r[sel]).max())}

    return {"all": stats(np.ones(len(fits), bool)), "confident": stats(ok), "doubtful": int((~ok).sum()),
            "per_press": [{"press": i, "centre_err_px": float(d_c[i]), "radius_err_px": float(d_r[i]),
                           "doubtful": bool(fits[i].doubtful), "reasons": list(fits[i].reasons)}
                          for i in range(len(fits))]}


def run(args) -> int:
    from pathlib import Path

    from equitac_sdk.bench.report import print_table, write_json
    from equitac_sdk.calibration.circles import save_review_images
    from equitac_sdk.calibration.pipeline import detect_circles
    from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path
    from equitac_sdk.errors import EquitacError

    try:
        packs = args.datapack or [str(taxim_datapack_path("gelsight")), str(taxim_datapack_path("gelsight_mini"))]
        rows, payload = [], {}
        for pack in packs:
            ps = load_datapack(pack, ball_radius_mm=args.ball_radius_mm, mm_per_px=args.mm_per_px)
            if not ps.has_labels:
                print(f"{pack} has no labelled circles; skipped")
                continue
            name = Path(pack).parent.name
            print(f"detecting circles in {len(ps)} presses of {name}")
            fits = detect_circles(ps)
            s = score(ps, fits)
            payload[name] = s
            for subset in ("all", "confident"):
                m = s[subset]
                if m["n"]:
                    rows.append([name, subset, m["n"], m["centre_mean_px"], m["centre_median_px"],
                                 m["centre_max_px"], m["radius_mean_px"], m["radius_mean_abs_px"],
                                 m["radius_max_abs_px"]])
            flagged = [(p["press"], "; ".join(p["reasons"])) for p in s["per_press"] if p["doubtful"]]
            for i, why in flagged:
                print(f"  doubtful press {i}: {why}")
            if args.plots:
                out = Path(args.plots) / name
                print(f"  wrote {len(save_review_images(out, ps, fits))} review plots to {out}")
        print_table("automatic contact circles vs labels (px; radius error = detected - label)",
                    ["pack", "presses", "n", "centre mean", "centre median", "centre max", "radius mean",
                     "|radius| mean", "|radius| max"], rows)
        write_json(args.json, {"circles": payload})
    except EquitacError as exc:
        print(f"equitac bench circles: {exc}", file=sys.stderr)
        return 1
    return 0
