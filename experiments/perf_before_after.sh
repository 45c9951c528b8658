#!/usr/bin/env bash
# The before/after latency figures of docs/performance.md, one machine, one session, one bench at a time.
#   experiments/perf_before_after.sh BEFORE_TREE [OUT]
# BEFORE_TREE: a checkout of the older commit with its own .venv (e.g. a git worktree at da3ad85);
# EXTRA_BUNDLES: optional space-separated bundle folders timed with the new tree too;
# ROUNDS (default 2): before and after alternate this many times (this machine has slow and fast
#   spells of tens of seconds: alternating puts both trees in both; every round is kept);
# OUT (default out/perf): where the JSON and printed tables go. Run on an idle machine.
set -euo pipefail
before=$(cd "$1" && pwd); out=$(mkdir -p "${2:-out/perf}" && cd "${2:-out/perf}" && pwd)
here=$(pwd)
uptime
for r in $(seq "${ROUNDS:-2}"); do
    (cd "$before" && .venv/bin/equitac bench latency --with-reference --json "$out/latency_before_r$r.json") \
        > "$out/latency_before_r$r.txt" 2>&1
    # the older bench has no 480x640 row: the same timing loop on the demo frames resized to 480x640
    (cd "$before" && .venv/bin/python -c "
import json, cv2, numpy as np
from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.bench.latency.end_to_end import _chunk, time_corrector
cv2.setNumThreads(1)
frames = np.load(DEFAULT_BUNDLE / 'demo_frames.npz')['frames']
big = np.stack([cv2.resize(f, (640, 480), interpolation=cv2.INTER_LINEAR) for f in frames])
print(json.dumps(time_corrector(load_bundle(), big, _chunk(16), 300)))") > "$out/latency_before_480_r$r.json" 2>/dev/null
    cd "$here"
    .venv/bin/equitac bench latency --with-reference --json "$out/latency_after_r$r.json" \
        > "$out/latency_after_r$r.txt" 2>&1
    for b in ${EXTRA_BUNDLES:-}; do   # space-separated bundle folders to time as well
        .venv/bin/equitac bench latency --bundle "$b" --json "$out/latency_$(basename "$b")_r$r.json" \
            > "$out/latency_$(basename "$b")_r$r.txt" 2>&1
    done
done
.venv/bin/equitac bench batch --json "$out/batch.json" > "$out/batch.txt" 2>&1
uptime
tail -n 7 "$out"/latency_*.txt
