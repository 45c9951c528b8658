"""`equitac bench estimator`: accuracy of both presets on the demo object, runtime path.

Train on canonical Taxim frames only (a few frames with small contact
offsets, normal maps reconstructed by the shipped real-data calibration),
test on random in-hand yaws in [-90, 90) deg that Taxim re-renders (the
object geometry is rotated, never the image), estimate through the exported
ONNX model with onnxruntime. The schedules and test-frame counts are the
angle benchmark's documented ones (equitac_sdk.bench.angle_protocol,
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
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def run(args) -> int:
    from equitac_sdk.bench.angle_data import load_object_data, make_renderer
    from equitac_sdk.bench.angle_protocol import FULL_PROTOCOL, QUICK_PROTOCOL, VARIANTS
    from equitac_sdk.bench.angle_runner import evaluate, train_and_export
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
    print_table(f"yaw estimator on {name}: trained on {protocol.n_canonical_frames} canonical frames, tested on "
                "re-rendered random yaws (deg)",
                ["preset", "network", "train samples", "train s", "n test", "mean", "median", "p95", "max", "bias"], rows)
    write_json(args.json, {"object": name, "protocol": protocol.mode, "results": results})
    return 0
