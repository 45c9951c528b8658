"""The layout guard on the closed loop's own tactile frames (docs/gelsight_mini.md, "The layout guard").

    python experiments/layout_guard_closed_loop_frames.py [OBJECT ...]

Per closed-loop object: a LayoutGuard on its 5 canonical frames (hinge 0, the demonstrations' grasp, as the
closed loop's estimators are trained), then (a) the tactile cache's frames with sensor noise at hinge angles
-88..88 deg in 8 deg steps, each estimated at its true yaw and 3 deg either side (refused if any is), and (b)
frames slid 2 / 4 / 6 mm in three directions (Taxim renders, the grip's force held, as the Slip condition's),
with the guard widened to the closed loop's 6.5 mm search as SlipCorrector does. Prints the refused share:
what a user of these objects would see the guard refuse of their own grasps.
"""
from __future__ import annotations

import math
import sys

import numpy as np

from equitac_sdk.bench.closed_loop.estimator import _reconstructor
from equitac_sdk.bench.safety.unknown_object import layout_refuses_own
from equitac_sdk.guards import LayoutGuard
from equitac_sdk.sim.closed_loop.tactile_cache import canonical_frames, load_or_build
from equitac_sdk.sim.objects import CLOSED_LOOP_OBJECTS


def main(objects) -> None:
    rng = np.random.default_rng(0)
    for obj in objects:
        cache = load_or_build(obj, progress=False)
        rec, _ = _reconstructor(cache.background, None)
        maps = [rec.reconstruct(f) for f in canonical_frames(obj)]
        guard = LayoutGuard(np.stack([m.normals for m in maps]), maps[0].mm_per_px, trained_on=obj)
        wide = guard.widened(6.5)
        thetas = np.radians(np.arange(-88.0, 89.0, 8.0))
        grid = [layout_refuses_own(guard, rec.reconstruct(cache.frame(float(t), rng)), float(t), 3.0) for t in thetas]
        slid = {}
        for r in (2.0, 4.0, 6.0):
            hits = []
            for ang in np.radians([0.0, 120.0, 240.0]):
                t = float(rng.uniform(-0.5, 0.5))
                nm = rec.reconstruct(cache.slid_frame(t, (r * math.cos(ang), r * math.sin(ang))))
                hits.append(layout_refuses_own(wide, nm, t, 0.0))
            slid[r] = 100.0 * float(np.mean(hits))
        print(f"{obj:14s} hinge -88..88 deg ({len(thetas)} yaws, noise, +-3 deg): refused {100 * np.mean(grid):.1f} % | "
              "slid, guard widened to 6.5 mm: " + ", ".join(f"{r:g} mm {v:.0f} %" for r, v in slid.items()), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:] or list(CLOSED_LOOP_OBJECTS))
