"""Before / after latency, paired: both trees' correctors in ONE process, calls alternated.

    .venv/bin/python experiments/perf_paired.py BEFORE_TREE [--repeats 300] [--json F]

The machine this project runs on has slow and fast spells of seconds to minutes (the same
call takes 4.3 or 6.3 ms depending on when it runs), so two benchmark runs one after the
other can disagree by more than the change being measured. Here the older tree's package is
copied under another name (equitac_before), both default bundles are loaded, and each frame
goes through before, then after, then before..., so both see the same spells. Printed: p50 /
p99 per tree and stage, and the median of the per-pair ratios (after / before).
"""
from __future__ import annotations

import argparse
import json
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

STAGES = ("reconstruct", "guard", "estimate", "correct", "total")


def import_renamed(tree: Path, name: str, workdir: Path):
    """Import tree/equitac_sdk as package `name` (its absolute imports rewritten)."""
    dst = workdir / name
    shutil.copytree(tree / "equitac_sdk", dst)
    for py in dst.rglob("*.py"):
        py.write_text(re.sub(r"\bequitac_sdk\b", name, py.read_text()))
    sys.path.insert(0, str(workdir))
    return __import__(name)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("before_tree")
    ap.add_argument("--repeats", type=int, default=300)
    ap.add_argument("--busy-cores", type=int, default=0, help="other processes spinning meanwhile (bench.busy_cores)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    from equitac_sdk.bench.latency.busy_cores import busy_cores
    from equitac_sdk.bench.latency.end_to_end import _chunk
    from equitac_sdk.bench.report import cpu_model, load_average
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.tactile import TactileFrame

    with tempfile.TemporaryDirectory() as tmp:
        old = import_renamed(Path(args.before_tree).resolve(), "equitac_before", Path(tmp))
        from equitac_before.bundle import DEFAULT_BUNDLE as OLD_BUNDLE, load_bundle as old_load  # type: ignore
        from equitac_before.tactile import TactileFrame as OldFrame  # type: ignore
        from equitac_before.chunk import ActionChunk as OldChunk  # type: ignore

        frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]
        big = np.stack([cv2.resize(f, (640, 480), interpolation=cv2.INTER_LINEAR) for f in frames])
        new_c, old_c = load_bundle(DEFAULT_BUNDLE), old_load(OLD_BUNDLE)
        chunk = _chunk(16)
        old_chunk = OldChunk(np.array(chunk.T_world_tcp), np.array(chunk.gripper))
        print(f"[paired] before {args.before_tree} ({old.__file__}), after this tree; {cpu_model()}, "
              f"load average {load_average()}; {args.repeats} alternated calls per frame size, "
              f"{args.busy_cores} busy cores beside it")
        out = {"busy_cores": args.busy_cores}
        with busy_cores(args.busy_cores):
            _pairs(args, frames, big, old_c, OldFrame, old_chunk, new_c, TactileFrame, chunk, out)
        out["load_average_end"] = load_average()
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


def _pairs(args, frames, big, old_c, OldFrame, old_chunk, new_c, TactileFrame, chunk, out) -> None:
    """Alternate before / after calls on both frame sizes; fills out[size] and prints the rows."""
    for label, fr in (("240x320", frames), ("480x640", big)):
        t = {"before": {k: [] for k in STAGES}, "after": {k: [] for k in STAGES}}
        for i in range(args.repeats + 5):
            for who, c, mk, ch in (("before", old_c, OldFrame, old_chunk), ("after", new_c, TactileFrame, chunk)):
                t0 = time.perf_counter()
                r = c.correct(ch, mk(fr[i % len(fr)], time.monotonic()))
                dt = (time.perf_counter() - t0) * 1e3
                if i < 5:
                    continue
                for k in STAGES[:-1]:
                    if k in r.timings_ms:
                        t[who][k].append(r.timings_ms[k])
                t[who]["total"].append(dt)
        ratio = np.array(t["after"]["total"]) / np.array(t["before"]["total"])
        res = {who: {k: {"p50_ms": float(np.median(v)), "p99_ms": float(np.percentile(v, 99))}
                     for k, v in d.items() if v} for who, d in t.items()}
        res["after_over_before_median"] = float(np.median(ratio))
        out[label] = res
        for who in ("before", "after"):
            cells = "  ".join(f"{k} {res[who][k]['p50_ms']:6.2f}" if k in res[who] else f"{k}    -  "
                              for k in STAGES)
            print(f"{label} {who:6s}: {cells}  (total p99 {res[who]['total']['p99_ms']:.2f})")
        print(f"{label} after / before, median of {len(ratio)} pairs: {res['after_over_before_median']:.3f}")


if __name__ == "__main__":
    raise SystemExit(main())
