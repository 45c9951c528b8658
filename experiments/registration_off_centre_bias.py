"""The yaw registration's bias on a grasp off the pad centre (docs/slip.md, "An off-centre grasp").

    python experiments/registration_off_centre_bias.py [OBJECT ...]

Per object and grasp offset (0 / 1 / 2 / 4 mm along sensor x): the tactile cache rendered at that grasp
(5 deg grid, the grip's force held), 5 canonical frames there as references, and PadShiftEstimator.register_yaw
started from the true yaw at in-hand yaws of -30..30 deg: what it adds is its bias. The domed gel makes a
long contact turned about an off-centre point look different from the canonical field turned rigidly.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from equitac_sdk.bench.closed_loop.estimator import _reconstructor
from equitac_sdk.estimation.pad_shift import PadShiftConfig, PadShiftEstimator
from equitac_sdk.sim.closed_loop.tactile_cache import canonical_frames, load_or_build


def main(objects) -> None:
    for obj in objects:
        for px in (0.0, 1.0, 2.0, 4.0):
            grasp = (px, 0.0)
            cache = load_or_build(obj, 5.0, progress=False, grasp_offset_mm=grasp)
            rec, _ = _reconstructor(np.asarray(cache.background), None)
            refs = np.stack([rec.reconstruct(f).normals for f in canonical_frames(obj, 5, seed=0, grasp_offset_mm=grasp)])
            shifter = PadShiftEstimator(refs, rec.reconstruct(cache.clean_frame(0.0)).mm_per_px,
                                        PadShiftConfig(max_shift_mm=6.5, near_half_only=True, yaw_window_deg=4.5))
            errors = []
            for deg in (-30, -20, -10, 10, 20, 30):
                theta = math.radians(deg)
                registered = shifter.register_yaw(rec.reconstruct(cache.clean_frame(theta)), -theta).alpha_t_rad
                errors.append(math.degrees(registered + theta))
            print(f"{obj:14s} grasp {px:.0f} mm off centre: registered from the true yaw at -30..30 deg "
                  f"{np.round(errors, 2)} deg, mean |.| {np.mean(np.abs(errors)):.2f}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or ["brush", "stem", "teacup_handle"])
