"""The Taxim-simulated GelSight: turn the demo object in the hand and watch the corrector follow.

    python examples/sensor_taxim_sim.py

The simulated sensor renders the demo object with the real GelSight
calibration at 60 Hz; the script turns the object to a series of in-hand
yaws theta and runs TactileCorrector.correct() on the frames. The estimator
predicts alpha_t = -theta (the gripper turn that restores the
demonstrations' orientation, docs/frames.md), and the applied correction
alpha converges to it by the proportional update. Printed: target,
estimate, and alpha after 30 frames at each yaw.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from equitac_sdk import ActionChunk, TactileCorrector
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.sim import DEMO_OBJECT


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--yaws-deg", default="0,20,-30,45,-10")
    ap.add_argument("--frames-per-yaw", type=int, default=30)
    args = ap.parse_args(argv)
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sensor = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw, "rate_hz": 60.0})
    corrector = TactileCorrector.from_bundle()
    chunk = ActionChunk.from_pos_axis_angle([[0.4, 0.0, 0.2, math.pi - 0.5, 0.0, 0.0]])
    yaws = [math.radians(float(v)) for v in args.yaws_deg.split(",")]
    print(f"{sensor.name}: {hw[0]}x{hw[1]} px at {sensor.config.rate_hz:.0f} Hz, bundle {manifest.name!r}")
    errors = []
    with sensor:
        # nothing on the gel: this sensor's own background for the reconstructor
        corrector.reconstructor.set_background(sensor.capture_background_now())
        sensor.prerender(yaws)
        for yaw in yaws:
            sensor.set_in_hand_yaw(yaw)
            sensor.read_after_change()  # frames rendered before the turn are gone
            estimates = []
            for _ in range(args.frames_per_yaw):
                res = corrector.correct(chunk, sensor.read(1.0))
                if res.alpha_t_rad is not None:
                    estimates.append(res.alpha_t_rad)
            target = float(wrap_to_half_pi(-yaw * corrector.config.yaw_sign))
            est = float(np.median(estimates)) if estimates else float("nan")
            errors.append(abs(math.degrees(float(wrap_to_half_pi(est - target)))))
            print(f"  object at {math.degrees(yaw):+6.1f} deg: target alpha_t {math.degrees(target):+6.1f}, "
                  f"estimated {math.degrees(est):+6.1f} (median of {len(estimates)}), applied alpha "
                  f"{math.degrees(corrector.alpha_rad):+6.1f} deg, last status {res.status.value}")
    print(f"mean |estimate - target| = {np.mean(errors):.2f} deg over {len(yaws)} yaws; "
          f"frames dropped: {sensor.frames_dropped}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
