"""`equitac bench stage-split`: where the reconstruct, guard and estimate stages spend their time, step by step.

Times, on the bundle's stored frames (the key's real contact, ~20 % of the pad),
each step that `OnnxNormalReconstructor.reconstruct`, the unknown-object guard
and `OnnxYawEstimator.estimate` run, one at a time with one thread, beside the
whole stage as `correct()` runs it. The steps are the same public functions the
stages call (and the reconstructor's own feature gather), on the same inputs, so
"around the graph" (stage minus the graph call) is measured, not guessed, and
the masked graph's cost can be compared with `bench reconstructor-latency`'s
ball press (a contact about a sixth of the key's: the graph runs per contact pixel).
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from equitac_sdk.bench.report import machine_kind, print_table, time_call, write_json


def register(subparsers):
    p = subparsers.add_parser("stage-split", help="per-step time of the reconstruct, guard and estimate stages",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--bundle", default=None, help="bundle folder (default: the shipped one)")
    p.add_argument("--precision", default=None, choices=("fp32", "int8"),
                   help="estimator precision (default: the bundle's)")
    p.add_argument("--repeats", type=int, default=300, help="timed calls per step")
    p.add_argument("--json", metavar="PATH")
    p.set_defaults(func=run)


def _cycled(fn, items):
    """A no-argument callable running fn on the next item each call (every stored frame in turn)."""
    state = {"i": 0}

    def call():
        state["i"] += 1
        return fn(items[state["i"] % len(items)])
    return call


def _scatter(flat, pixels, inside, mask, mm):
    """The stage's last step: the flat map copied, the contact's normals scattered in, the NormalMap built."""
    from equitac_sdk.reconstruction.onnx_reconstructor import scatter_normals
    from equitac_sdk.tactile import NormalMap

    out = flat.copy()
    scatter_normals(out, pixels, inside)
    return NormalMap.flat_outside(out, mask, mm)


def reconstruct_steps(reconstructor, frames) -> dict:
    """name -> callable: reconstruct()'s steps in order, each on every frame in turn, and the stage itself."""
    from equitac_sdk.reconstruction.colour_order import check_colour_order
    from equitac_sdk.reconstruction.contact import contact_mask, difference_magnitude
    from equitac_sdk.reconstruction.resolution import mm_per_px_at, resize_image
    from equitac_sdk.tactile import MIN_FRAME_PX, check_rgb_image

    hw = reconstructor.output_hw_px or tuple(frames[0].shape[:2])
    consts = reconstructor._constants(hw)  # the per-size constants the stage reads from its cache
    mm = mm_per_px_at(hw, reconstructor.input_hw_px, reconstructor.mm_per_px)
    cfg = reconstructor.contact_config
    small = [resize_image(f, hw) for f in frames]
    diffs = [np.subtract(s, consts.bg_hwc, dtype=np.float32) for s in small]
    mags = [difference_magnitude(d) for d in diffs]
    masks = [contact_mask(m, cfg, mm) for m in mags]
    pixels = [np.flatnonzero(m) for m in masks]
    feats = [reconstructor._pixel_features(consts, s, d, p) for s, d, p in zip(small, diffs, pixels)]
    normals = [np.ascontiguousarray(reconstructor._model.run(x)[0].reshape(-1, 3)) for x in feats]
    idx = list(range(len(frames)))
    return {
        "whole stage (reconstruct())": _cycled(reconstructor.reconstruct, list(frames)),
        "frame check + resize": _cycled(lambda f: resize_image(check_rgb_image(f, min_px=MIN_FRAME_PX), hw),
                                        list(frames)),
        "colour-order check": _cycled(lambda s: check_colour_order(s, consts.bg_hwc,
                                                                   (consts.bg_grid, consts.bg_grid_swapped)), small),
        "difference to background": _cycled(lambda s: np.subtract(s, consts.bg_hwc, dtype=np.float32), small),
        "difference magnitude": _cycled(difference_magnitude, diffs),
        "contact mask (blur, open, area, erode)": _cycled(lambda m: contact_mask(m, cfg, mm), mags),
        "contact pixels + feature gather": _cycled(
            lambda i: reconstructor._pixel_features(consts, small[i], diffs[i], np.flatnonzero(masks[i])), idx),
        "graph (MLP on the contact's pixels)": _cycled(lambda x: reconstructor._model.run(x), feats),
        "flat map + scatter + NormalMap": _cycled(lambda i: _scatter(consts.flat, pixels[i], normals[i], masks[i], mm),
                                                  idx),
    }


def guard_steps(guard, maps) -> dict:
    from equitac_sdk.guards.contact_features import contact_features

    steps = {"whole stage (guard.check())": _cycled(guard.check, maps)}
    for g in getattr(guard, "guards", ()):
        steps[f"  {type(g).__name__}"] = _cycled(g.check, maps)
    steps["  contact features (of the unknown-object guard)"] = _cycled(
        lambda m: contact_features(m.normals, m.contact_mask, m.mm_per_px), maps)
    return steps


def estimate_steps(estimator, maps) -> dict:
    from equitac_sdk.estimation.preprocess import normal_map_to_input

    network = getattr(estimator, "estimator", estimator)  # the network under a refinement
    s = network.input_px
    xs = [normal_map_to_input(m, s)[None] for m in maps]
    return {"whole stage (estimate())": _cycled(estimator.estimate, maps),
            "crop + area resize + renormalise": _cycled(lambda m: normal_map_to_input(m, s), maps),
            f"network ({network.precision})": _cycled(network.estimate_array, xs)}


def run(args) -> int:
    import cv2

    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.errors import EquitacError

    cv2.setNumThreads(1)
    try:
        folder = Path(args.bundle) if args.bundle else DEFAULT_BUNDLE
        corrector = load_bundle(folder, precision=args.precision)
        frames = np.load(folder / "demo_frames.npz")["frames"]
        maps = [corrector.reconstructor.reconstruct(f) for f in frames]
        fraction = float(np.mean([m.contact_fraction for m in maps]))
        print(f"[stage-split] bundle {folder.name}, {len(frames)} stored frames {frames.shape[1]}x{frames.shape[2]} "
              f"px (contact {fraction:.1%} of the pad on average), {args.repeats} calls per step, one thread; "
              f"{machine_kind()}")
        payload: dict[str, dict] = {}
        rows: list[list] = []
        for stage, steps in (("reconstruct", reconstruct_steps(corrector.reconstructor, frames)),
                             ("guard", guard_steps(corrector.guard, maps)),
                             ("estimate", estimate_steps(corrector.estimator, maps))):
            payload[stage] = {}
            for name, fn in steps.items():
                s = time_call(fn, args.repeats, warmup=10)
                payload[stage][name.strip()] = s
                rows.append([stage, name, s["p50_ms"], s["p99_ms"]])
            whole = next(iter(payload[stage].values()))["p50_ms"]
            parts = sum(v["p50_ms"] for k, v in list(payload[stage].items())[1:] if not k.startswith("contact features")
                        and k not in ("WholeFrameContactGuard", "BackgroundCheckGuard", "UnknownObjectGuard"))
            if stage != "guard":
                rows.append([stage, "sum of the steps above", parts, float("nan")])
                payload[stage]["sum of the steps"] = {"p50_ms": parts, "whole_p50_ms": whole}
        print_table("per-step latency, ms (p50 over the stored frames in turn)", ["stage", "step", "p50", "p99"], rows)
        write_json(args.json, {"bundle": str(folder), "machine": machine_kind(), "contact_fraction_mean": fraction,
                               "estimator_precision": corrector.estimator.precision
                               if hasattr(corrector.estimator, "precision") else None,
                               "stages": payload})
    except EquitacError as exc:
        print(f"equitac bench stage-split: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    return 0
