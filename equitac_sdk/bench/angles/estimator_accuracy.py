"""`equitac bench estimator`: accuracy of both presets on the demo object, runtime path.

Train on canonical Taxim frames only (a few frames with small contact
offsets, normal maps reconstructed by the shipped real-data calibration),
test on random in-hand yaws in [-90, 90) deg that Taxim re-renders (the
object geometry is rotated, never the image), estimate through the exported
ONNX model with onnxruntime. The schedules and test-frame counts are the
angle benchmark's documented ones (equitac_sdk.bench.angles.protocol,
FULL_PROTOCOL): the reference preset gets a short schedule and fewer test
frames, because one of its forward passes costs ~0.75 s on this CPU.
"""
from __future__ import annotations

from pathlib import Path
import tempfile


# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("sim", "train")


def register(subparsers):
    p = subparsers.add_parser("estimator", help="accuracy of the fast and reference presets on the demo object")
    p.add_argument("--object", default=None, help="sim object (default: the demo object)")
    p.add_argument("--presets", nargs="+", default=["fast", "reference"], choices=["fast", "reference"])
    p.add_argument("--quick", action="store_true", help="tiny stand-in networks and few frames (smoke run)")
    p.add_argument("--refine", action="store_true",
                   help="also evaluate each model followed by the registration refinement (estimation.refinement), "
                        "referenced on the object's reconstructed canonical frames, and time both")
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def run(args) -> int:
    from equitac_sdk.bench.angles.data import load_object_data, make_renderer
    from equitac_sdk.bench.angles.protocol import FULL_PROTOCOL, QUICK_PROTOCOL, VARIANTS
    from equitac_sdk.bench.angles.runner import evaluate, train_and_export
    from equitac_sdk.bench.report import print_table, write_json
    from equitac_sdk.sim.objects import DEMO_OBJECT

    protocol = QUICK_PROTOCOL if args.quick else FULL_PROTOCOL
    name = args.object or DEMO_OBJECT
    data = load_object_data(name, protocol, make_renderer(protocol))
    rows, results = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for preset in args.presets:
            spec = VARIANTS[f"full_{preset}"]
            estimator, record, arch = train_and_export(spec, protocol, data, Path(tmp), print)
            n = protocol.n_test_frames_for(spec.name)
            res = evaluate(spec, estimator, data, name, n)
            e = res.errors
            sched = protocol.schedule_for(spec.name)
            rows.append([preset, f"{arch.input_px} px {list(arch.widths)}", f"{sched.samples}", f"{record.train_s:.0f}",
                         n, e.mean_deg, e.median_deg, e.p95_deg, e.max_deg, e.bias_deg])
            results[preset] = {"architecture": arch.model_dump(), "training_samples": sched.samples,
                               "train_s": record.train_s, "errors": e.model_dump(), "n_test_frames": n}
            if args.refine:
                refined, timing = _with_refinement(estimator, data)
                er = evaluate(spec, refined, data, name, n).errors
                rows.append([f"{preset} + refine", f"window {refined.refiner.config.window_deg} deg, "
                             f"{refined.refiner.config.input_px} px", "", "", n, er.mean_deg, er.median_deg,
                             er.p95_deg, er.max_deg, er.bias_deg])
                results[f"{preset}+refine"] = {"refinement": refined.refiner.config.model_dump(),
                                               "errors": er.model_dump(), "n_test_frames": n, "latency_ms": timing}
                print(f"{preset}: estimate p50 {timing['estimate_p50_ms']:.2f} ms, estimate + refine p50 "
                      f"{timing['refined_p50_ms']:.2f} ms (1 thread, interleaved, {timing['n']} calls each)")
    print_table(f"yaw estimator on {name}: trained on {protocol.n_canonical_frames} canonical frames, tested on "
                "re-rendered random yaws (deg)",
                ["preset", "network", "train samples", "train s", "n test", "mean", "median", "p95", "max", "bias"], rows)
    write_json(args.json, {"object": name, "protocol": protocol.mode, "results": results})
    return 0


def _with_refinement(estimator, data, repeats: int = 100):
    """(RefinedYawEstimator on the object's reconstructed canonical frames, p50 ms of both paths).

    The two paths are timed interleaved on the test frames (one call each in turn), so a busy
    machine slows both alike.
    """
    import time

    import cv2
    import numpy as np

    from equitac_sdk.estimation.refinement import RefinedYawEstimator

    cv2.setNumThreads(1)
    refs = np.stack([nm.normals for nm in data.canonical_reconstructed])
    refined = RefinedYawEstimator.on_references(estimator, refs)
    maps = data.test_reconstructed
    t_est, t_ref = [], []
    for i in range(repeats + 3):
        m = maps[i % len(maps)]
        t0 = time.perf_counter()
        estimator.estimate(m)
        t1 = time.perf_counter()
        refined.estimate(m)
        t2 = time.perf_counter()
        if i >= 3:
            t_est.append(t1 - t0)
            t_ref.append(t2 - t1)
    return refined, {"n": repeats, "estimate_p50_ms": 1e3 * float(np.median(t_est)),
                     "refined_p50_ms": 1e3 * float(np.median(t_ref))}
