"""Markdown rows of docs/performance.md's before/after table from experiments/perf_before_after.sh's JSON files.

    .venv/bin/python experiments/perf_table.py out/perf
Every round is a row (the machine has slow and fast spells: all of them are shown).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

STAGES = ("reconstruct", "guard", "estimate", "correct")


def row(label: str, r: dict, ratio: str = "") -> str:
    s = r.get("stage_p50_ms", {})
    cells = [f"{s[k]:.2f}" if k in s else "(not timed)" for k in STAGES]
    return f"| {label} | {r['p50_ms']:.2f} | {r['p99_ms']:.2f} | " + " | ".join(cells) + f" | {ratio} |"


def main(folder: str) -> None:
    d = Path(folder)
    print("| pipeline | p50 ms | p99 ms | " + " | ".join(STAGES) + " | reference / fast |")
    print("|---|---|---|---|---|---|---|---|")
    for rnd in sorted({p.stem.rsplit("_r", 1)[1] for p in d.glob("latency_after_r*.json")}):
        before = json.loads((d / f"latency_before_r{rnd}.json").read_text())["results"]
        after = json.loads((d / f"latency_after_r{rnd}.json").read_text())["results"]
        fast_b, ref_b = before["fast"], before["reference"]
        print(row(f"round {rnd} before, 240x320", fast_b))
        big = d / f"latency_before_480_r{rnd}.json"
        if big.is_file() and big.read_text().strip():
            print(row(f"round {rnd} before, 480x640", json.loads(big.read_text())))
        print(row(f"round {rnd} before, reference", ref_b, f"{ref_b['p50_ms'] / fast_b['p50_ms']:.0f}x"))
        fast_a = after.get("fast 240x320") or after["fast fp32 240x320"]  # rows named by precision since issue 24
        print(row(f"round {rnd} **after, 240x320**", fast_a))
        big_a = after.get("fast 480x640") or after.get("fast fp32 480x640")
        if big_a:
            print(row(f"round {rnd} **after, 480x640**", big_a))
        ref_a = after["reference 240x320"]
        print(row(f"round {rnd} after, reference", ref_a, f"{ref_a['p50_ms'] / fast_a['p50_ms']:.0f}x"))
        for extra in sorted(d.glob(f"latency_*_r{rnd}.json")):
            name = extra.stem.rsplit("_r", 1)[0].removeprefix("latency_")
            if name in ("before", "after", "before_480"):
                continue
            res = json.loads(extra.read_text())["results"]
            for k, v in res.items():
                print(row(f"round {rnd} option {name}, {k.split()[-1]}", v))


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "out/perf")
