"""Ball presses rendered by the simulated sensor, as a taxim-style data pack for `equitac calibrate`.

    .venv/bin/python experiments/sim_calibration_pack.py --out out/simcal/pack.npz [--presses 40] [--seed 0]
    .venv/bin/equitac calibrate --datapack out/simcal/pack.npz --colour-order RGB \
        --ball-radius-mm 2.0 --mm-per-px <printed> --out out/simcal/reconstructor.onnx

Why: the benchmarks render frames with Taxim's GelSight calibration and read them with the
reconstructor calibrated on another, real GelSight; part of the reconstruction error is that
sensor-to-sensor mismatch (docs/estimator.md, "Bias"). A user calibrates the sensor they read,
so this renders what such a calibration would record on the simulated sensor: a ball of known
radius pressed at random places and depths, with the same renderer, output size and noise as the
angle benchmark, plus its no-contact frame. Labels (touch_center, touch_radius, output px) are
the circle of the contact Taxim made (area and centroid of its exact contact mask), not a
circle detection.

Measured (2026-12-17, docs/estimator.md "Bias"): the reconstructor `equitac calibrate` fits to
40 such presses reads the simulated objects WORSE than the shipped real-data one (mean normal
error in contact: coin 5.8 vs 3.0 deg, key 9.3 vs 3.6), because Taxim's gel is softer at the rim
than a ball's cap (steepest tilt 39 vs 60 deg at 1 mm), so the sphere labels are wrong there. A
calibration of the simulated sensor would need Taxim's own surface as labels.
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--presses", type=int, default=40)
    ap.add_argument("--ball-radius-mm", type=float, default=2.0)
    ap.add_argument("--depth-mm", type=float, nargs=2, default=(0.5, 1.2), metavar=("MIN", "MAX"))
    ap.add_argument("--noise-std", type=float, default=2.0, help="sensor noise, RGB levels (the benchmark's)")
    ap.add_argument("--min-contact-px", type=int, default=300, help="skip presses with a smaller contact (output px)")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    from equitac_sdk.calibration.taxim_crosscheck import ball_height_map
    from equitac_sdk.progress import progress_bar
    from equitac_sdk.sim.renderer import TaximRenderer

    renderer = TaximRenderer(out_hw_px=(240, 320))
    rh, rw = renderer.render_grid.shape_hw_px
    oh, ow = renderer.out_hw_px
    render_pitch, out_pitch = renderer.render_grid.mm_per_px, renderer.mm_per_px
    rb_px = args.ball_radius_mm / render_pitch
    rng = np.random.default_rng(args.seed)
    imgs, centres, radii = [], [], []
    bar = progress_bar(args.presses, "rendering ball presses", unit="press")
    while len(imgs) < args.presses:
        depth = float(rng.uniform(*args.depth_mm))
        a_mm = float(np.sqrt(args.ball_radius_mm ** 2 - (args.ball_radius_mm - depth) ** 2))
        margin = a_mm / render_pitch + 4
        cx, cy = rng.uniform(margin, rw - 1 - margin), rng.uniform(margin, rh - 1 - margin)
        dist = ball_height_map((rh, rw), (cx, cy), rb_px, render_pitch)  # distance to the gel, 0 at the apex
        hm = (dist.max() - dist).astype(np.float32)  # the renderer's convention: height above the floor, mm
        frame, truth = renderer.render_with_ground_truth(hm, depth, noise_std=args.noise_std, rng=rng)
        # The gel is a dome: away from its apex the ball goes in less deep than `depth`, so the
        # label circle is the contact Taxim actually made (its area and centroid), not the apex one.
        ys, xs = np.nonzero(truth.contact_mask)
        if len(xs) < args.min_contact_px:
            continue  # the dome's edge: the ball hardly touched
        imgs.append(frame)
        centres.append((float(xs.mean()), float(ys.mean())))
        radii.append(float(np.sqrt(len(xs) / np.pi)))
        bar.update(1)
    bar.close()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(out, f0=renderer.background(), imgs=np.stack(imgs), touch_center=np.array(centres),
                        touch_radius=np.array(radii))
    print(f"wrote {out}: {len(imgs)} presses {oh}x{ow} px (RGB), ball {args.ball_radius_mm} mm, "
          f"--mm-per-px {out_pitch:.6g}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
