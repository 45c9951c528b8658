"""Why the int8 estimator uses 7-bit weights: full-range 8-bit weights saturate on CPUs without VNNI.

    .venv/bin/python experiments/int8_weight_range.py [--check-frames 40] [--json F]

Quantizes the default bundle's fp32 estimator three ways (8-bit weights with u8 activations, with s8
activations, and the shipped 7-bit `reduce_range`), each calibrated on the key's 5 canonical frames
turned to 24 angles, and scores them on re-rendered random yaws of the key the calibration never saw:
network ms (one thread), mean error against the truth, largest shift from fp32. Reproduces the table
of docs/performance.md, "int8, gated by accuracy" (numbers depend on the CPU: VNNI or not).
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check-frames", type=int, default=40)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from equitac_sdk.bench.report import machine_kind
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    import onnxruntime as ort
    from equitac_sdk.estimation.preprocess import normal_map_to_input
    from equitac_sdk.geometry.so2 import decode_double_angle, wrap_to_half_pi
    from equitac_sdk.sim.dataset import canonical_set, random_yaw_set
    from equitac_sdk.training.augmentation import calibration_angles_rad
    from equitac_sdk.training.quantize_estimator import turned_inputs

    corrector = load_bundle(precision="fp32")
    s = corrector.estimator.input_px
    fields = np.stack([corrector.reconstructor.reconstruct(f).normals for f in canonical_set("key", 5, seed=0).frames])
    cal, _ = turned_inputs(fields, np.zeros(len(fields)), calibration_angles_rad(24), s)
    test = random_yaw_set("key", n=args.check_frames, seed=101)
    x = np.stack([normal_map_to_input(corrector.reconstructor.reconstruct(f), s) for f in test.frames])
    truth = -np.asarray(test.yaws_rad)
    fp32_path = DEFAULT_BUNDLE / "estimator.onnx"

    def score(path):  # a bare session: quantize_static's own output carries no SDK metadata
        opts = ort.SessionOptions()
        opts.intra_op_num_threads, opts.inter_op_num_threads = 1, 1
        sess = ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
        name = sess.get_inputs()[0].name
        y, t = [], []
        for i in range(len(x)):
            t0 = time.perf_counter()
            y.append(sess.run(None, {name: x[i:i + 1]})[0][0])
            t.append(time.perf_counter() - t0)
        return decode_double_angle(np.stack(y)), float(np.median(t) * 1e3)

    y32, ms32 = score(fp32_path)
    e32 = float(np.degrees(np.abs(wrap_to_half_pi(y32 - truth))).mean())
    rows = [{"weights": "fp32", "ms": ms32, "mean_error_deg": e32, "max_shift_deg": 0.0}]
    with tempfile.TemporaryDirectory() as tmp:
        pre = Path(tmp) / "pre.onnx"
        quant_pre_process(str(fp32_path), str(pre))
        name = corrector.estimator._model.input_name
        for label, act, reduce in (("8-bit, u8 activations", QuantType.QUInt8, False),
                                   ("8-bit, s8 activations", QuantType.QInt8, False),
                                   ("7-bit (reduce_range), u8 activations: shipped", QuantType.QUInt8, True)):
            rows_iter = iter(range(len(cal)))

            class Reader(CalibrationDataReader):
                def get_next(self):
                    i = next(rows_iter, None)
                    return None if i is None else {name: cal[i:i + 1]}

            out = Path(tmp) / f"q{len(rows)}.onnx"
            quantize_static(str(pre), str(out), Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                            reduce_range=reduce, activation_type=act, weight_type=QuantType.QInt8)
            y8, ms8 = score(out)
            rows.append({"weights": label, "ms": ms8,
                         "mean_error_deg": float(np.degrees(np.abs(wrap_to_half_pi(y8 - truth))).mean()),
                         "max_shift_deg": float(np.degrees(np.abs(wrap_to_half_pi(y8 - y32))).max())})
    print(f"{machine_kind()}; {len(cal)} calibration inputs, {len(x)} check frames")
    for r in rows:
        print(f"  {r['weights']:48s} {r['ms']:5.2f} ms  mean error {r['mean_error_deg']:.3f} deg  "
              f"max shift {r['max_shift_deg']:.3f} deg")
    if args.json:
        Path(args.json).write_text(json.dumps({"machine": machine_kind(), "rows": rows}, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
