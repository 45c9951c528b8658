"""`equitac bench batch`: many robots, one estimator session: frames per second vs batch size and threads.

A cell with several arms (or one arm with several sensors) can estimate all
of their yaws in one onnxruntime call (OnnxYawEstimator.estimate_batch)
instead of one call per frame. This bench reconstructs the bundle's demo
frames once, then times estimate_batch on B of them for each batch size and
onnxruntime thread count, and the whole path (reconstruct B frames, one
estimate_batch) at one reconstructor thread. It checks that every batched
estimate equals the single-frame one.
"""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from equitac_sdk.bench.report import cpu_model, load_average, print_table, write_json


def register(subparsers):
    p = subparsers.add_parser("batch", help="estimator throughput: frames/s vs batch size and onnxruntime threads")
    p.add_argument("--bundle", default=None, help="bundle folder (default: the shipped one)")
    p.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    p.add_argument("--threads", type=int, nargs="+", default=[1, 2], help="onnxruntime intra-op threads")
    p.add_argument("--repeats", type=int, default=50, help="timed calls per cell")
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def _median_s(fn, repeats: int) -> float:
    fn()  # warm-up (first call allocates)
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - t0)
    return float(np.median(samples))


def run(args) -> int:
    import cv2

    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.errors import ConfigError
    from equitac_sdk.estimation import OnnxYawEstimator

    if min(args.batch_sizes) < 1 or min(args.threads) < 1 or args.repeats < 1:
        raise ConfigError(f"--batch-sizes {args.batch_sizes}, --threads {args.threads}, --repeats {args.repeats}; "
                          "expected positive integers")
    cv2.setNumThreads(1)
    folder = Path(args.bundle) if args.bundle else DEFAULT_BUNDLE
    corrector = load_bundle(folder)
    manifest = corrector.provenance  # the manifest load_bundle read and verified
    frames = np.load(folder / "demo_frames.npz")["frames"]
    maps = [corrector.reconstructor.reconstruct(f) for f in frames]
    print(f"[batch] bundle {folder.name}: {len(frames)} demo frames; {cpu_model()}, load average {load_average()}")
    rows, cells = [], []
    for threads in args.threads:
        estimator = OnnxYawEstimator(folder / manifest.estimator_file, intra_op_threads=threads)
        single = [estimator.estimate(m) for m in maps]
        for b in args.batch_sizes:
            batch = [maps[i % len(maps)] for i in range(b)]
            got = estimator.estimate_batch(batch)
            worst = max(abs(g.alpha_t_rad - single[i % len(maps)].alpha_t_rad) for i, g in enumerate(got))
            t_est = _median_s(lambda: estimator.estimate_batch(batch), args.repeats)
            t_one = _median_s(lambda: [estimator.estimate(m) for m in batch], max(1, args.repeats // 2))
            raw = [frames[i % len(frames)] for i in range(b)]
            t_all = _median_s(lambda: estimator.estimate_batch([corrector.reconstructor.reconstruct(f) for f in raw]),
                              max(1, args.repeats // 2))
            cell = {"threads": threads, "batch": b, "estimate_batch_ms": t_est * 1e3,
                    "estimator_frames_per_s": b / t_est, "single_calls_frames_per_s": b / t_one,
                    "reconstruct_and_estimate_frames_per_s": b / t_all,
                    "max_batched_vs_single_diff_deg": float(np.degrees(worst))}
            cells.append(cell)
            rows.append([threads, b, cell["estimate_batch_ms"], cell["estimator_frames_per_s"],
                         cell["single_calls_frames_per_s"], cell["reconstruct_and_estimate_frames_per_s"],
                         cell["max_batched_vs_single_diff_deg"]])
    print_table("estimator throughput (frames/s); reconstruct at 1 thread",
                ["ort threads", "batch", "estimate_batch ms", "batched frames/s", "single calls frames/s",
                 "reconstruct + batch frames/s", "max |batched - single| deg"], rows)
    write_json(args.json, {"bundle": str(folder), "load_average_end": load_average(), "cells": cells})
    return 0
