"""The yaw registered with the shift on the closed loop's own frames (docs/slip.md, "The yaw registered with the shift").

    python experiments/slip_registered_yaw.py MODELS_DIR [--frames 45] [--seed 11]

MODELS_DIR: the models folder of an `equitac bench closed-loop ... --conditions ... slip ... --out-dir D` run
(D/models: one folder per task with bundle_normals/ and frames_normals/canonical_*.npy). Per task object:
frames of the env's tactile cache (Taxim renders, the grip's force held) at in-hand yaws uniform in +-34 deg
and slides uniform in 0-6 mm, reconstructed by the task's bundle; the task's network on the map recentred by
the slip estimated at its yaw (what RecentringEstimator does once the shift has converged) against that
yaw registered with the shift (PadShiftEstimator.register_yaw, the closed loop's SLIP_OPTIONS). Prints the
mean |yaw error| (deg) per slide range, the registration's p50 time, and how far the canonical contact sits off
the pad centre (PadShiftEstimator.reference_centroid_mm).
"""
from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np

from equitac_sdk.bench.closed_loop.runner import SLIP_OPTIONS
from equitac_sdk.correction.corrector import TactileCorrector
from equitac_sdk.correction.slip import recentred
from equitac_sdk.estimation.pad_shift import PadShiftEstimator
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.sim.closed_loop.tactile_cache import load_or_build
from equitac_sdk.sim.closed_loop.tasks import TASKS


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("models_dir")
    p.add_argument("--frames", type=int, default=45)
    p.add_argument("--seed", type=int, default=11)
    args = p.parse_args()
    print("per task: slide range, mean |yaw error| (deg) of the network (recentred) -> registered with the shift")
    for task_dir in sorted(Path(args.models_dir).iterdir()):
        task = TASKS.get(task_dir.name)
        if task is None or len(task.held_objects) != 1:
            continue
        obj = task.held_objects[0]
        corrector = TactileCorrector.from_bundle(task_dir / "bundle_normals", clock=lambda: 0.0)
        rec, est = corrector.reconstructor, corrector.estimator
        cache = load_or_build(obj, progress=False, grasp_offset_mm=tuple(1e3 * float(v) for v in task.grasp_offset_m))
        refs = np.stack([np.load(f) for f in sorted((task_dir / "frames_normals").glob("canonical_*.npy"))])
        shifter = PadShiftEstimator(refs, rec.reconstruct(cache.clean_frame(0.0)).mm_per_px,
                                    {**SLIP_OPTIONS["pad_shift"], "yaw_sign": corrector.config.yaw_sign})
        rng = np.random.default_rng(args.seed)
        rows, times = [], []
        for _ in range(args.frames):
            theta, r, a = rng.uniform(-0.6, 0.6), rng.uniform(0.0, 6.0), rng.uniform(-np.pi, np.pi)
            nm = rec.reconstruct(cache.slid_frame(theta, (r * math.cos(a), r * math.sin(a))))
            slip = shifter.estimate(nm, est.estimate(nm).alpha_t_rad)
            alpha = est.estimate(recentred(nm, slip.shift_sensor_mm)).alpha_t_rad
            t0 = time.perf_counter()
            registered = shifter.register_yaw(nm, alpha).alpha_t_rad
            times.append(time.perf_counter() - t0)
            rows.append([r] + [abs(math.degrees(float(wrap_to_half_pi(x + theta)))) for x in (alpha, registered)])
        rows_a = np.array(rows)
        off = float(np.hypot(*shifter.reference_centroid_mm))
        print(f"{task_dir.name} ({obj}), {args.frames} frames, register_yaw p50 {1e3 * np.median(times):.2f} ms; "
              f"the canonical contact {off:.2f} mm off the pad centre (max_registration_offset_mm: 1)")
        for lo, hi in ((0, 2), (2, 4), (4, 6)):
            m = (rows_a[:, 0] >= lo) & (rows_a[:, 0] < hi)
            if m.any():
                net, reg = rows_a[m, 1:].mean(axis=0)
                print(f"  {lo}-{hi} mm  {net:5.2f} -> {reg:5.2f}   ({int(m.sum())} frames)")


if __name__ == "__main__":
    main()
