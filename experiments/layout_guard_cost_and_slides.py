"""What the layout guard costs, and how far a slide at a fixed press depth keeps it (docs/gelsight_mini.md, "The
layout guard").

    python experiments/layout_guard_cost_and_slides.py [SCRATCH_DIR]

Cost: the simulated key bundled by `equitac bundle` from its 5 canonical frames and 8 grip presses (0.5-1.2 mm),
once with the layout guard and once without (--no-layout-guard), 300 correct() calls each, interleaved, on 12
re-rendered key frames at random yaws (all applied); then the same frames and grip presses bundled with
--no-signature, so that the layout guard itself decides, on coin frames (refused after its whole search), and the
first bundle on the same coin frames (the signature refuses them first). Prints the guard stage's p50 / p99.

Slides: a LayoutGuard on the key's, brush's and stem's 5 canonical frames, widened to 6.5 mm as SlipCorrector does,
on the object slid 2 / 4 / 5 / 6 mm in 4 directions at yaw 0.3 rad, pressed to its reference depth wherever it lies
(sim.dataset.render_object_set, not the closed loop's held grip): the lowest correlation per slide.
"""
from __future__ import annotations

import math
import os
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from equitac_sdk.bench.angles.data import make_reconstructor
from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.cli import main as cli
from equitac_sdk.geometry.so2 import wrap_to_half_pi_float
from equitac_sdk.guards import LayoutGuard
from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, canonical_set, grip_press_set, render_object_set

GRIP_DEPTHS_MM = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.1, 1.2)


def write_pngs(folder: Path, frames, prefix: str) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for k, rgb in enumerate(frames):
        cv2.imwrite(str(folder / f"{prefix}_{k}.png"), np.ascontiguousarray(rgb[..., ::-1]))


def guard_ms(corrector, frames, chunk, calls: int) -> tuple[list, set]:
    times, statuses = [], set()
    for i in range(calls):
        r = corrector.correct(chunk, frames[i % len(frames)], commit=False)
        statuses.add(r.status.value)
        times.append(r.timings_ms.get("guard", 0.0))
    return times, statuses


def cost(scratch: Path) -> None:
    canonical = canonical_set("key", n_frames=5, progress=False)
    write_pngs(scratch / "canon", canonical.frames, "key")
    cv2.imwrite(str(scratch / "canon" / "background.png"), np.ascontiguousarray(canonical.background[..., ::-1]))
    write_pngs(scratch / "grips", grip_press_set("key", list(GRIP_DEPTHS_MM), progress=False).frames, "grip")
    base = ["bundle", "--reconstructor", str(DEFAULT_BUNDLE / "reconstructor.onnx"), "--estimator",
            str(DEFAULT_BUNDLE / "estimator.onnx"), "--background", str(scratch / "canon" / "background.png"),
            "--canonical", str(scratch / "canon"), "--grip-presses", str(scratch / "grips")]
    for name, extra in (("with", []), ("without", ["--no-layout-guard"]), ("nosig", ["--no-signature"])):
        assert cli(base + ["--out", str(scratch / name)] + extra) == 0, name
    rng = np.random.default_rng(3)
    keys = render_object_set("key", rng.uniform(-math.pi / 2, math.pi / 2, 12), rng.uniform(-0.5, 0.5, (12, 2)),
                             seed=3, progress=False).frames
    coins = render_object_set("coin", np.radians([0.0, 40.0, 80.0]), np.zeros((3, 2)), seed=5, progress=False).frames
    chunk = ActionChunk.from_matrices(np.tile(np.eye(4), (16, 1, 1)))
    with_guard, without = load_bundle(scratch / "with"), load_bundle(scratch / "without")
    times = {"with": [], "without": []}
    statuses = {"with": set(), "without": set()}
    for i in range(310):  # interleaved: the same frame through both, the first 10 calls not counted
        for name, c in (("with", with_guard), ("without", without)):
            r = c.correct(chunk, keys[i % len(keys)], commit=False)
            statuses[name].add(r.status.value)
            if i >= 10:
                times[name].append(r.timings_ms.get("guard", 0.0))
    print(f"[cost] {os.uname().nodename}, load {os.getloadavg()}; 12 key frames (0.8 mm, random yaws), 300 calls each")
    for name in ("with", "without"):
        t = times[name]
        print(f"  key frames, layout guard {name:7s}: guard stage p50 {np.percentile(t, 50):.2f} ms, "
              f"p99 {np.percentile(t, 99):.2f} ({sorted(statuses[name])})")
    for name, c in (("no signature: the layout guard refuses", load_bundle(scratch / "nosig", min_confidence=0.0)),
                    ("signature first", load_bundle(scratch / "with", min_confidence=0.0))):
        t, st = guard_ms(c, coins, chunk, 60)
        print(f"  coin frames, {name}: guard stage p50 {np.percentile(t, 50):.2f} ms, p99 {np.percentile(t, 99):.2f} "
              f"({sorted(st)}; 60 calls)")


def slides() -> None:
    print("[slides] lowest correlation of 4 directions at yaw 0.3 rad, pressed to the reference depth; guard "
          "widened to 6.5 mm (threshold 0.75)")
    for obj in ("key", "brush", "stem"):
        canonical = canonical_set(obj, n_frames=5, progress=False)
        rec = make_reconstructor(canonical.background, None, SIM_CONTACT_THRESHOLD_RGB_LEVELS)
        guard = LayoutGuard(np.stack([rec.reconstruct(f).normals for f in canonical.frames]), canonical.mm_per_px,
                            trained_on=obj).widened(6.5)
        row = []
        for r in (2.0, 4.0, 5.0, 6.0):
            values, empty = [], 0
            for a in np.radians([0.0, 90.0, 200.0, 300.0]):
                frame = render_object_set(obj, [0.3], [(r * math.cos(a), r * math.sin(a))], progress=False,
                                          allow_partial=True).frames[0]
                nm = rec.reconstruct(frame)
                if nm.contact_mask.any():
                    values.append(guard.similarity(nm, wrap_to_half_pi_float(-0.3)))
                else:  # slid off the pad: the no-contact check's frame, not the guard's
                    empty += 1
            row.append(f"{r:g} mm {min(values):.2f}" + (f" ({empty} off the pad)" if empty else ""))
        print(f"  {obj:6s} " + ", ".join(row))


if __name__ == "__main__":
    t0 = time.time()
    cost(Path(sys.argv[1]) if len(sys.argv) > 1 else Path(tempfile.mkdtemp(prefix="layout-guard-cost-")))
    slides()
    print(f"({time.time() - t0:.0f} s)")
