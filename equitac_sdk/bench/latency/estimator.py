"""`equitac bench estimator-latency`: yaw-estimator latency per preset, one CPU core.

For each preset: a seeded, randomly initialised C8 estimator (latency does not
depend on the weight values) is exported to ONNX exactly as training exports it
and timed in the same process:

- ort_net: OnnxYawEstimator.estimate_array on one (1, 3, S, S) input, 1 intra-op thread;
- ort_estimate: OnnxYawEstimator.estimate on a full NormalMap (default 240 x 320 px),
  i.e. crop + INTER_AREA resize + renormalise + network + decode;
- escnn_eager: the escnn module in eval mode under torch.no_grad, torch.set_num_threads(1);
- ratio: escnn_eager p50 / ort_net p50.

The three are timed interleaved (alternating rounds), so load from other processes
on a shared machine hits them alike; the load average is printed and saved.

--sweep also times the candidate architectures that the fast preset was chosen from
(network only, onnxruntime, 1 thread).
"""
from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import numpy as np

from equitac_sdk.bench.report import latency_stats_ms, print_table, write_json

# (input_px, widths, kernel_px): what docs/estimator.md "Choosing the fast preset" compares.
SWEEP_CANDIDATES = (
    (64, (4, 8, 16, 32), (5, 5, 5, 5)),
    (80, (4, 8, 16, 32), (5, 5, 5, 5)),
    (96, (4, 8, 16, 32), (5, 5, 5, 5)),
    (80, (4, 8, 16, 32), (5, 3, 3, 3)),
    (96, (4, 8, 16, 32), (5, 3, 3, 3)),
    (96, (4, 8, 16, 32), (7, 3, 3, 3)),
    (112, (4, 8, 16, 32), (5, 3, 3, 3)),
    (64, (8, 16, 32, 64), (5, 5, 5, 5)),
)


# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("train",)


def register(subparsers):
    p = subparsers.add_parser("estimator-latency", help="yaw estimator latency per preset (onnxruntime vs escnn)")
    p.add_argument("--presets", nargs="+", default=["fast", "reference"])
    p.add_argument("--repeats", type=int, default=200, help="timed onnxruntime calls per preset")
    p.add_argument("--eager-repeats", type=int, default=20, help="timed escnn eager calls (fast preset)")
    p.add_argument("--frame-hw", type=int, nargs=2, default=[240, 320], metavar=("H", "W"),
                   help="normal map size for ort_estimate, px")
    p.add_argument("--sweep", action="store_true", help="also time the fast-preset candidates")
    p.add_argument("--json", default=None, help="write the figures here")
    p.set_defaults(func=run)


def _export(model, cfg, path):
    from equitac_sdk.training.export_estimator import export_estimator_onnx

    return export_estimator_onnx(model, path, cfg, training_object="latency-bench (random weights)")


def _flat_bumpy_normals(h, w, rng):
    """A plausible normal map: smooth random relief, unit vectors (content does not change the timing)."""
    import cv2

    relief = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 6.0) * 40.0
    gy, gx = np.gradient(relief)
    n = np.stack([-gx, gy, np.ones_like(gx)], -1)
    return (n / np.linalg.norm(n, axis=-1, keepdims=True)).astype(np.float32)


def measure_preset(name, arch_override=None, repeats=200, eager_repeats=20, frame_hw=(240, 320), eager=True,
                   tmpdir=None, progress=print) -> dict:
    """Latency figures of one preset (or an explicit architecture); see the module docstring."""
    import torch

    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.tactile import NormalMap
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig
    from equitac_sdk.training.estimator_net import build_estimator_net, count_parameters

    cfg = EstimatorTrainConfig(preset=name if arch_override is None else "fast", architecture=arch_override)
    arch = cfg.arch
    torch.set_num_threads(1)
    t0 = time.perf_counter()
    model = build_estimator_net(arch, "equivariant", "normals", seed=0).eval()
    build_s = time.perf_counter() - t0
    path = _export(model, cfg, Path(tmpdir) / f"{name}.onnx")
    est = OnnxYawEstimator(path, intra_op_threads=1)
    rng = np.random.default_rng(0)
    x = rng.standard_normal((1, 3, arch.input_px, arch.input_px)).astype(np.float32)
    h, w = frame_hw
    nm = NormalMap(_flat_bumpy_normals(h, w, rng), np.ones((h, w), bool), 0.0634)
    xt = torch.from_numpy(x)
    calls = {"ort_net": (lambda: est.estimate_array(x), repeats),
             "ort_estimate": (lambda: est.estimate(nm), repeats)}
    if eager:
        calls["escnn_eager"] = (lambda: model(xt), eager_repeats)
    progress(f"[{name}] {arch.input_px} px widths {list(arch.widths)} kernels {list(arch.kernel_px)}: timing "
             + ", ".join(f"{k} x{n}" for k, (_, n) in calls.items()) + " (interleaved)")
    with torch.no_grad():
        stats = interleaved_latency(calls, rounds=max(1, eager_repeats if eager else 10))
    row = {"preset": name, "input_px": arch.input_px, "widths": list(arch.widths), "kernel_px": list(arch.kernel_px),
           "parameters": count_parameters(model), "onnx_kib": os.path.getsize(path) / 1024, "build_s": build_s,
           **stats}
    if eager:
        row["eager_over_ort_p50"] = row["escnn_eager"]["p50_ms"] / row["ort_net"]["p50_ms"]
    return row


def interleaved_latency(calls: dict, rounds: int, warmup: int = 3) -> dict:
    """Time several callables in alternating rounds, so a shared, fluctuating CPU load
    affects them alike (the eager / onnxruntime ratio stays meaningful).

    calls: name -> (fn, total timed calls). Returns name -> latency_stats_ms.
    """
    for fn, _ in calls.values():
        for _ in range(warmup):
            fn()
    samples: dict[str, list[float]] = {k: [] for k in calls}
    for r in range(rounds):
        for k, (fn, n) in calls.items():
            todo = n * (r + 1) // rounds - n * r // rounds
            for _ in range(todo):
                t0 = time.perf_counter()
                fn()
                samples[k].append(time.perf_counter() - t0)
    return {k: latency_stats_ms(v) for k, v in samples.items()}


def run(args) -> int:
    import cv2

    from equitac_sdk.training.estimator_config import EstimatorArchitecture

    cv2_threads = cv2.getNumThreads()
    cv2.setNumThreads(1)  # one core for the preprocessing too
    try:
        return _run(args, EstimatorArchitecture)
    finally:
        cv2.setNumThreads(cv2_threads)


def _run(args, EstimatorArchitecture) -> int:
    rows, sweep = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.presets:
            eager_n = args.eager_repeats if name != "reference" else max(3, args.eager_repeats // 4)
            ort_n = args.repeats if name != "reference" else max(10, args.repeats // 10)
            rows.append(measure_preset(name, None, ort_n, eager_n, tuple(args.frame_hw), True, tmp))
        if args.sweep:
            for i, (s, w, k) in enumerate(SWEEP_CANDIDATES):
                arch = EstimatorArchitecture(input_px=s, widths=w, kernel_px=k)
                sweep.append(measure_preset(f"candidate{i}", arch, args.repeats, 0, tuple(args.frame_hw), False, tmp))
    print_table(
        "yaw estimator latency, one CPU core (ms)",
        ["preset", "input px", "widths", "params", "ort net p50", "ort net p99", "estimate p50", "estimate p99",
         "escnn p50", "escnn/ort"],
        [[r["preset"], r["input_px"], "/".join(map(str, r["widths"])), r["parameters"], r["ort_net"]["p50_ms"],
          r["ort_net"]["p99_ms"], r["ort_estimate"]["p50_ms"], r["ort_estimate"]["p99_ms"],
          r["escnn_eager"]["p50_ms"], r["eager_over_ort_p50"]] for r in rows],
    )
    if sweep:
        print_table(
            "fast-preset candidates, onnxruntime network only, one core (ms)",
            ["input px", "widths", "kernels", "params", "p50", "p99"],
            [[r["input_px"], "/".join(map(str, r["widths"])), "/".join(map(str, r["kernel_px"])), r["parameters"],
              r["ort_net"]["p50_ms"], r["ort_net"]["p99_ms"]] for r in sweep],
        )
    print(f"\nload average during the run: {os.getloadavg()}")
    write_json(args.json, {"bench": "estimator-latency", "frame_hw": list(args.frame_hw), "presets": rows,
                           "sweep": sweep, "loadavg": list(os.getloadavg())})
    return 0
