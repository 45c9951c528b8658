"""Per-node time of an ONNX model at one onnxruntime thread (p50 over the calls, ms).

    .venv/bin/python experiments/ort_node_profile.py equitac_sdk/assets/default_bundle/estimator.onnx [--calls 300]

Why: to see whether a network is compute-bound (time per node proportional to its multiply-adds)
before looking for a faster runtime setting; docs/performance.md quotes its figures.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import tempfile

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("model")
    ap.add_argument("--calls", type=int, default=300)
    args = ap.parse_args()
    import onnxruntime as ort

    with tempfile.TemporaryDirectory() as tmp:
        so = ort.SessionOptions()
        so.intra_op_num_threads = 1
        so.enable_profiling = True
        so.profile_file_prefix = os.path.join(tmp, "ort")
        sess = ort.InferenceSession(args.model, so, providers=["CPUExecutionProvider"])
        inp = sess.get_inputs()[0]
        shape = [d if isinstance(d, int) else 1 for d in inp.shape]
        x = np.random.default_rng(0).standard_normal(shape).astype(np.float32)
        for _ in range(args.calls):
            sess.run(None, {inp.name: x})
        with open(sess.end_profiling()) as f:
            events = json.load(f)
    per_node = collections.defaultdict(list)
    for e in events:
        if e.get("cat") == "Node" and e["name"].endswith("_kernel_time"):
            per_node[e["name"][: -len("_kernel_time")]].append(e["dur"] / 1e3)
    total = 0.0
    for name, durations in per_node.items():
        p50 = float(np.median(durations))
        total += p50
        print(f"{name:48s} {p50:7.3f} ms")
    print(f"{'sum of node p50s':48s} {total:7.3f} ms  ({args.model}, input {shape}, {args.calls} calls, 1 thread)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
