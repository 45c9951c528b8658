"""`equitac bench reconstructor-latency`: ONNX reconstructor latency on one core.

Times `OnnxNormalReconstructor.reconstruct` (check, resize, background
subtraction, contact mask, onnxruntime, gating) with intra-op threads = 1 on
a real ball press (a held-out press of the data pack) resized to each frame
size, in three forms:
* press: the default path, the graph runs on the mask's bounding box only;
* full-frame graph: the graph on every pixel (flatten_outside off), the cost
  of a contact that covers the whole gel;
* graph only: the bare onnxruntime call on a full frame of features.
"""
from __future__ import annotations

import sys

SIZES = (((240, 320), None), ((480, 640), None), ((240, 320), (120, 160)))


def register(subparsers):
    p = subparsers.add_parser("reconstructor-latency", help="ONNX reconstructor p50/p99 ms, one core",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--model", help="ONNX reconstructor (default: the shipped GelSight calibration)")
    p.add_argument("--datapack", help="data pack to take the press from (default: taxim gelsight)")
    p.add_argument("--press", type=int, default=None, help="press index (default: the first held-out one)")
    p.add_argument("--repeats", type=int, default=300)
    p.add_argument("--threads", type=int, default=1, help="onnxruntime intra-op threads")
    p.add_argument("--json", metavar="PATH")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from equitac_sdk.bench.report import print_table, time_call, write_json
    from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path
    from equitac_sdk.errors import EquitacError
    from equitac_sdk.onnx_model import load_onnx_model
    from equitac_sdk.reconstruction.onnx_reconstructor import (FEATURE_CHANNELS, MODEL_KIND, OnnxNormalReconstructor,
                                                               default_reconstructor_path)
    from equitac_sdk.reconstruction.resolution import resize_image

    try:
        model = args.model or str(default_reconstructor_path())
        probe = OnnxNormalReconstructor(model)
        presses = load_datapack(args.datapack or taxim_datapack_path("gelsight"), mm_per_px=probe.mm_per_px)
        held = probe.metadata.get("calibration", {}).get("holdout_indices") or [0]
        press = args.press if args.press is not None else held[0]
        session = load_onnx_model(model, MODEL_KIND, intra_op_threads=args.threads)  # graph-only rows
        rows, payload = [], []
        for frame_hw, out_hw in SIZES:
            frame = np.ascontiguousarray(resize_image(presses.images[press], frame_hw))
            bg = np.ascontiguousarray(resize_image(presses.background, frame_hw))
            rec = OnnxNormalReconstructor(model, background=bg, output_hw_px=out_hw, intra_op_threads=args.threads)
            full = OnnxNormalReconstructor(model, background=bg, output_hw_px=out_hw, intra_op_threads=args.threads,
                                           contact_config=rec.contact_config.model_copy(
                                               update={"flatten_outside": False}))
            nmap = rec.reconstruct(frame)
            hw = nmap.contact_mask.shape
            channels = FEATURE_CHANNELS[probe.features]  # 5 (difference) or 8 (absolute colours)
            feats = np.random.default_rng(0).uniform(-50, 50, (1, channels) + hw).astype(np.float32)
            label = f"{frame_hw[0]}x{frame_hw[1]}" + (f" -> {out_hw[0]}x{out_hw[1]}" if out_hw else "")
            for mode, fn in (("press (mask ROI)", lambda: rec.reconstruct(frame)),
                             ("full-frame graph", lambda: full.reconstruct(frame)),
                             ("graph only, full frame", lambda: session.run(feats))):
                s = time_call(fn, args.repeats, warmup=10)
                rows.append([label, mode, s["p50_ms"], s["p90_ms"], s["p99_ms"], s["mean_ms"]])
                payload.append({"frame_hw_px": list(frame_hw), "output_hw_px": list(hw), "mode": mode,
                                "contact_fraction": nmap.contact_fraction, **s})
        print_table(f"reconstructor latency, intra-op threads {args.threads}, press {press} "
                    f"(hidden {probe.metadata.get('calibration', {}).get('hidden_sizes')})",
                    ["frame", "mode", "p50 ms", "p90 ms", "p99 ms", "mean ms"], rows)
        write_json(args.json, {"model": model, "press": press, "threads": args.threads, "latency": payload})
    except EquitacError as exc:
        print(f"equitac bench reconstructor-latency: {exc}", file=sys.stderr)
        return 1
    return 0
