"""`equitac bench latency`: raw tactile frame in, corrected 16-step chunk out, one core.

Times `TactileCorrector.correct()` on the bundle's stored demo frames (real
contact, so every stage runs) with onnxruntime limited to one intra-op
thread and OpenCV to one thread, and breaks the time down by stage. With
--with-reference it also times the pipeline with a reference-preset
estimator (the paper's 240 px, 16/32/64/128 network; built untrained, since
latency does not depend on the weights) to show how far it is from real time.
It also times what the policy wrappers add around correct() for the base
policy's view (issue 19): settling and the sent-target history per correct()
call, the pose shown (the reached correction removed) and the tactile view
(contact and shading turned back) per base-policy call.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from equitac_sdk.bench.report import latency_stats_ms, print_table, write_json
from equitac_sdk.progress import progress_bar

#: issue 13's targets, one core: a raw 240x320 frame -> a corrected 16-step chunk, and a 480x640 frame
TARGET_P50_MS = 5.0
TARGET_P99_MS = 7.0
TARGET_LARGE_P50_MS = 6.0
TARGET_REFERENCE_RATIO = 300.0
STAGES = ("reconstruct", "guard", "estimate", "correct")
#: issue 19's aim: what the wrappers add per correct() call (settling + the sent-target history), ms p50
TARGET_VIEW_PER_CALL_MS = 0.3
#: issue 23's aim: the slip stage (estimation.pad_shift) beside the network, ms p50
TARGET_PAD_SHIFT_P50_MS = 1.0


def register(subparsers):
    p = subparsers.add_parser("latency", help="end-to-end correct() latency (raw 240x320 frame -> 16-step chunk)")
    p.add_argument("--bundle", default=None, help="bundle folder (default: the shipped one)")
    p.add_argument("--repeats", type=int, default=300)
    p.add_argument("--steps", type=int, default=16, help="chunk length")
    p.add_argument("--large-hw", type=int, nargs=2, default=(480, 640), metavar=("H", "W"),
                   help="also time frames delivered at this size (the demo frames resized; 0 0: skip)")
    p.add_argument("--with-reference", action="store_true",
                   help="also time a reference-preset estimator in the same pipeline (needs torch + escnn)")
    p.add_argument("--reference-repeats", type=int, default=10)
    p.add_argument("--busy-cores", type=int, default=0, metavar="N",
                   help="keep N other processes spinning while timing (a robot computer that also runs the "
                        "policy); 0: an idle machine")
    p.add_argument("--json", default=None)
    p.set_defaults(func=run)


def _chunk(steps):
    from equitac_sdk.chunk import ActionChunk
    from equitac_sdk.geometry.se3 import homogeneous, rot_z

    T = homogeneous(np.repeat(rot_z(0.3)[None], steps, 0), np.stack([np.linspace(0.4, 0.5, steps),
                                                                    np.zeros(steps), np.full(steps, 0.2)], -1))
    return ActionChunk.from_matrices(T, np.full(steps, 0.5))


def _sample_calls(corrector, frames, chunk, n, bar, first: int = 0) -> tuple[list, dict, dict]:
    """n timed correct() calls cycling through frames: (totals s, stage -> [ms], status -> count)."""
    from equitac_sdk.tactile import TactileFrame

    stages: dict[str, list[float]] = {k: [] for k in STAGES}
    totals: list[float] = []
    statuses: dict[str, int] = {}
    for i in range(first, first + n):
        bar.update(1)
        frame = TactileFrame(frames[i % len(frames)], time.monotonic())
        t0 = time.perf_counter()
        result = corrector.correct(chunk, frame)
        totals.append(time.perf_counter() - t0)
        statuses[result.status.value] = statuses.get(result.status.value, 0) + 1
        for k in stages:
            if k in result.timings_ms:
                stages[k].append(result.timings_ms[k])
    return totals, stages, statuses


def _stats(totals, stages, statuses) -> dict:
    out = latency_stats_ms(totals)
    out["stage_p50_ms"] = {k: float(np.median(v)) for k, v in stages.items() if v}
    out["statuses"] = statuses
    return out


def time_corrector(corrector, frames, chunk, repeats) -> dict:
    """Latency of correct() over `repeats` calls cycling through frames (after 5 warm-up calls), plus per-stage p50."""
    return time_correctors({"only": corrector}, frames, chunk, repeats, rounds=1)["only"]


def time_correctors(correctors: dict, frames, chunk, repeats, rounds: int = 5) -> dict:
    """time_corrector of several correctors on the same frames, interleaved in `rounds` blocks.

    Alternating blocks (fp32, int8, fp32, ...) spread load from other processes over all of them,
    so their ratio is meaningful on a shared machine.
    """
    bar = progress_bar(len(correctors) * (repeats + 5), "correct() latency", unit="call")
    acc: dict[str, tuple[list, dict[str, list], dict[str, int]]] = {
        name: ([], {k: [] for k in STAGES}, {}) for name in correctors}
    for name, c in correctors.items():
        _sample_calls(c, frames, chunk, 5, bar)  # warm-up
    sizes = [repeats // rounds + (1 if r < repeats % rounds else 0) for r in range(rounds)]
    done = 0
    for size in sizes:
        for name, c in correctors.items():
            totals, stages, statuses = _sample_calls(c, frames, chunk, size, bar, first=done)
            acc[name][0].extend(totals)
            for k, v in stages.items():
                acc[name][1][k].extend(v)
            for k, v in statuses.items():
                acc[name][2][k] = acc[name][2].get(k, 0) + v
        done += size
    bar.close()
    return {name: _stats(*acc[name]) for name in correctors}


def run(args) -> int:
    import cv2

    from equitac_sdk.bench.latency.busy_cores import busy_cores
    from equitac_sdk.bench.report import load_average, machine_kind
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.correction.corrector import TactileCorrector

    cv2.setNumThreads(1)
    folder = Path(args.bundle) if args.bundle else DEFAULT_BUNDLE
    corrector = load_bundle(folder, precision="fp32")
    correctors = {"fp32": corrector}
    if corrector.provenance.estimator_int8_file is not None:
        correctors["int8"] = load_bundle(folder, precision="int8")
    frames = np.load(folder / "demo_frames.npz")["frames"]
    chunk = _chunk(args.steps)
    preset = corrector.provenance.training.get("preset", "?")
    hw = tuple(frames.shape[1:3])
    rec_hw = tuple(corrector.provenance.runtime_reconstruct_hw_px)
    print(f"[latency] bundle {folder.name}: {len(frames)} frames {hw[0]}x{hw[1]} px, reconstructed at "
          f"{rec_hw[0]}x{rec_hw[1]} px, {args.steps}-step chunk, onnxruntime 1 thread, {args.repeats} calls; "
          f"{machine_kind()}, load average {load_average()}, {args.busy_cores} busy cores beside it; estimators "
          f"{', '.join(correctors)} (the bundle runs {corrector.provenance.estimator_precision})")
    with busy_cores(args.busy_cores):
        results = _time_all(args, correctors, frames, chunk, preset, hw, TactileCorrector)
    large = tuple(args.large_hw)
    main_p50 = results[f"{preset} fp32 {hw[0]}x{hw[1]}"]["p50_ms"]
    rows = []
    for name, r in results.items():
        s = r["stage_p50_ms"]
        rows.append([name, r["n"], r["p50_ms"], r["p99_ms"], *[s.get(k, float("nan")) for k in STAGES],
                     f"{r['p50_ms'] / main_p50:.1f}x"])
    print_table(f"end-to-end correct() latency, one core (ms); targets p50 <= {TARGET_P50_MS:g}, "
                f"p99 <= {TARGET_P99_MS:g}, {large[0]}x{large[1]} p50 <= {TARGET_LARGE_P50_MS:g}, reference / fast "
                f">= {TARGET_REFERENCE_RATIO:g}x",
                ["pipeline", "n", "p50", "p99", *[f"{k} p50" for k in STAGES], f"p50 / {preset} fp32"], rows)
    ratios = int8_ratios(results, preset)
    if ratios:
        print("int8 / fp32 p50 in the same run: " + ", ".join(
            f"{size} end to end {r['end_to_end']:.2f}, estimate stage {r['estimate']:.2f}" for size, r in ratios.items()))
    pad_shift = time_pad_shift(corrector, frames, args.repeats, folder)
    yaw_only = results[f"{preset} fp32 {hw[0]}x{hw[1]}"]
    print_table(f"the slip stage (estimation.pad_shift, issue 23) per frame, in the same run as the yaw-only "
                f"pipeline (ms); target p50 <= {TARGET_PAD_SHIFT_P50_MS:g}",
                ["stage", "n", "p50", "p99"],
                [[f"yaw-only correct() ({preset} fp32 {hw[0]}x{hw[1]})", yaw_only["n"], yaw_only["p50_ms"],
                  yaw_only["p99_ms"]],
                 ["pad shift (after the estimate stage)", pad_shift["n"], pad_shift["p50_ms"], pad_shift["p99_ms"]],
                 *[[name, r["n"], r["p50_ms"], r["p99_ms"]] for name, r in pad_shift["closed_loop"].items()]])
    view = time_base_policy_view(corrector, frames, chunk, args.repeats)
    print_table(f"added by the policy wrappers for the base policy's view (ms); target per correct() call p50 <= "
                f"{TARGET_VIEW_PER_CALL_MS:g}", ["stage", "runs", "n", "p50", "p99"],
                [[name, r["runs"], r["n"], r["p50_ms"], r["p99_ms"]] for name, r in view.items()])
    logging = time_rerun_logger(corrector, frames, chunk, args.repeats)
    if logging is not None:
        print_table("added by a rerun logger (equitac_sdk.viz, the [viz] extra) on the control loop's thread (ms)",
                    ["stage", "runs", "n", "p50", "p99"],
                    [[name, r["runs"], r["n"], r["p50_ms"], r["p99_ms"]] for name, r in logging.items()])
    else:
        print("rerun logger: not timed (the [viz] extra, rerun-sdk, is not installed)")
    write_json(args.json, {"bundle": str(folder), "steps": args.steps, "reconstruct_hw_px": list(rec_hw),
                           "base_policy_view": view, "pad_shift": pad_shift,
                           "target_pad_shift_p50_ms": TARGET_PAD_SHIFT_P50_MS,
                           "rerun_logger": logging, "target_view_per_call_ms": TARGET_VIEW_PER_CALL_MS,
                           "targets": {"p50_ms": TARGET_P50_MS, "p99_ms": TARGET_P99_MS,
                                       "large_p50_ms": TARGET_LARGE_P50_MS,
                                       "reference_ratio": TARGET_REFERENCE_RATIO},
                           "busy_cores": args.busy_cores, "load_average_end": load_average(), "results": results,
                           "machine": machine_kind(), "estimator_precision": corrector.provenance.estimator_precision,
                           "int8_over_fp32": ratios,
                           "quantization": (None if corrector.provenance.quantization is None
                                            else corrector.provenance.quantization.model_dump(mode="json"))})
    return 0


def time_rerun_logger(corrector, frames, chunk, repeats) -> dict | None:
    """p50 / p99 of RerunLogger.log_result per correct() call (the frame copied, the rest queued), ms; None without
    rerun. The worker thread writes a temporary .rrd meanwhile: its cost is on another thread (and core, if any)."""
    from equitac_sdk.bench.report import latency_stats_ms
    from equitac_sdk.tactile import TactileFrame

    try:
        from equitac_sdk.viz.rerun_logger import RerunLogger
        import rerun  # noqa: F401
    except ImportError:
        return None
    corrector.reset()
    results = [(corrector.correct(chunk, TactileFrame(frames[i % len(frames)], time.monotonic())),
                corrector.reconstructor.reconstruct(frames[i % len(frames)])) for i in range(len(frames))]
    corrector.reset()
    out = {}
    # back to back (the worker always busy: it shares the GIL with the caller), and at a 60 Hz sensor's pace
    for name, period_s, n in (("log_result, back to back", 0.0, repeats),
                              ("log_result, one per 60 Hz frame", 1.0 / 60.0, min(repeats, 120))):
        with tempfile.TemporaryDirectory() as tmp:
            logger = RerunLogger(Path(tmp) / "bench.rrd", max_queue=max(n, 1) + 8)
            times = []
            for i in range(n + 5):
                r, nm = results[i % len(results)]
                t0 = time.perf_counter()
                logger.log_result(r, frame=frames[i % len(frames)], normal_map=nm, base_chunk=chunk)
                dt = time.perf_counter() - t0
                if i >= 5:
                    times.append(dt)
                if period_s:
                    time.sleep(max(period_s - dt, 0.0))
            logger.close()
        out[name] = {"runs": "per correct() call", **latency_stats_ms(times), "dropped": logger.dropped}
    return out


def time_pad_shift(corrector, frames, repeats, folder=None) -> dict:
    """p50 / p99 of PadShiftEstimator.estimate() per frame (ms), on the bundle's frames and its estimator's alpha_t:
    the default config, and (under "closed_loop") the closed loop's (SLIP_OPTIONS) without and with the yaw
    registered before the shift.

    References: the bundle's refinement references when it has them, else its first demo frame reconstructed
    (a stand-in: the time depends on the grid, not on what the reference shows; its estimated yaw is taken as
    the reference yaw, so the registered yaw's search runs about the answer, as on canonical references). The
    frames are reconstructed and estimated once beforehand: only the added stage is timed.
    """
    from equitac_sdk.estimation.pad_shift import PadShiftEstimator
    from equitac_sdk.geometry.so2 import wrap_to_half_pi

    maps = [corrector.reconstructor.reconstruct(f) for f in frames]
    alphas = [float(corrector.estimator.estimate(nm).alpha_t_rad) for nm in maps]
    refs = np.stack([maps[0].normals])
    # the stand-in reference is demo frame 0, at its own yaw: the frames' alpha_t are read relative to it, so the
    # yaw search runs about the answer as it does on canonical references (not a second search past an edge)
    ref_yaw = float(wrap_to_half_pi(alphas[0]))
    if folder is not None and getattr(corrector.provenance, "refinement_file", None) is not None:
        from equitac_sdk.estimation.refinement import load_references

        refs = load_references(Path(folder) / corrector.provenance.refinement_file)
        ref_yaw = 0.0
    from equitac_sdk.bench.closed_loop.runner import SLIP_OPTIONS

    def timed(shifter, call) -> dict:
        times = []
        for i in range(repeats + 5):
            k = i % len(maps)
            t0 = time.perf_counter()
            call(shifter, maps[k], alphas[k])
            if i >= 5:
                times.append(time.perf_counter() - t0)
        return latency_stats_ms(times)

    def estimate(shifter, nm, alpha):
        shifter.estimate(nm, alpha)

    def registered(shifter, nm, alpha):  # what SlipCorrector(register_yaw=True) runs per applied frame
        shifter.estimate(nm, shifter.register_yaw(nm, alpha).alpha_t_rad)

    default = timed(PadShiftEstimator(refs, maps[0].mm_per_px, {"reference_yaw_rad": ref_yaw}), estimate)
    far = PadShiftEstimator(refs, maps[0].mm_per_px, {**SLIP_OPTIONS["pad_shift"], "reference_yaw_rad": ref_yaw})
    window = far.config.yaw_window_deg
    closed_loop = {f"pad shift, closed loop's {far.config.max_shift_mm:g} mm search": timed(far, estimate),
                   f"+ yaw registered (+-{window:g} deg, {len(far._yaw_offsets)} offsets) + pad shift":
                       timed(far, registered)}
    return {"runs": "per frame", **default, "closed_loop": closed_loop}


def time_base_policy_view(corrector, frames, chunk, repeats) -> dict:
    """p50 / p99 of the wrapper stages around correct(): per call, and per base-policy call (ms)."""
    from equitac_sdk.adapters.action_layout import ActionLayoutConfig
    from equitac_sdk.adapters.proprioception import CorrectionHistory, StatePresenter
    from equitac_sdk.adapters.tactile_view import canonical_tactile_batch
    from equitac_sdk.correction.settling import Settler
    from equitac_sdk.tactile import TactileFrame

    corrector.reset()
    results = [corrector.correct(chunk, TactileFrame(frames[i % len(frames)], time.monotonic())) for i in range(8)]
    corrector.reset()
    settler, history = Settler(), CorrectionHistory()
    layout = ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7, action_dim=9)
    presenter = StatePresenter(layout, "correction_reached")
    T = chunk.T_world_tcp[0]
    from equitac_sdk.geometry.se3 import matrix_to_quat_xyzw

    state = np.concatenate([T[:3, 3], matrix_to_quat_xyzw(T[:3, :3]), [1.0, 0.5]])[None]
    background = getattr(corrector.reconstructor, "background", None)
    normal_maps = [corrector.reconstructor.reconstruct(f) for f in frames]
    t_clock = [time.monotonic()]

    def per_call(i):
        r = results[i % len(results)]
        t_clock[0] += 0.01
        settler.update(t_clock[0], r.alpha_t_rad, r.alpha_rad)
        history.record(r)

    def pose(i):
        presenter.present({"observation.state": state}, [results[i % len(results)].alpha_rad or 0.1], [history])

    def tactile(i):
        k = i % len(frames)
        canonical_tactile_batch(frames[k][None], [0.3], backgrounds=[background], normal_maps=[normal_maps[k]])

    out = {}
    for name, runs, fn, n in (("settling + sent-target history", "per correct() call", per_call, repeats),
                              ("pose shown (reached correction removed)", "per base-policy call", pose, repeats),
                              ("tactile view (contact + shading turned)", "per base-policy call", tactile,
                               max(repeats // 3, 20))):
        times = []
        for i in range(n + 5):
            t0 = time.perf_counter()
            fn(i)
            if i >= 5:
                times.append(time.perf_counter() - t0)
        out[name] = {"runs": runs, **latency_stats_ms(times)}
    return out


def int8_ratios(results: dict, preset: str) -> dict:
    """Per frame size: int8 p50 / fp32 p50 end to end and of the estimate stage (rows of the same run)."""
    out = {}
    for name, r in results.items():
        if not name.startswith(f"{preset} int8 "):
            continue
        size = name.rsplit(" ", 1)[1]
        base = results.get(f"{preset} fp32 {size}")
        if base is None:
            continue
        out[size] = {"end_to_end": r["p50_ms"] / base["p50_ms"],
                     "estimate": r["stage_p50_ms"]["estimate"] / base["stage_p50_ms"]["estimate"]}
    return out


def _time_all(args, correctors, frames, chunk, preset, hw, TactileCorrector) -> dict:
    """Every pipeline the command times: fp32 and int8 on the bundle's frames and the large frames, the reference."""
    import cv2

    def named(timed: dict, size) -> dict:
        return {f"{preset} {prec} {size[0]}x{size[1]}": r for prec, r in timed.items()}

    results = named(time_correctors(correctors, frames, chunk, args.repeats), hw)
    large = tuple(args.large_hw)
    if min(large) > 0 and large != hw:
        big = np.stack([cv2.resize(f, (large[1], large[0]), interpolation=cv2.INTER_LINEAR) for f in frames])
        results.update(named(time_correctors(correctors, big, chunk, args.repeats), large))
    if args.with_reference:
        results[f"reference {hw[0]}x{hw[1]}"] = _reference(correctors["fp32"], frames, chunk, args.reference_repeats,
                                                           TactileCorrector)
    return results


def _reference(corrector, frames, chunk, repeats, TactileCorrector):
    """The same pipeline with an untrained reference-preset estimator (latency only)."""
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig
    from equitac_sdk.training.estimator_net import build_estimator_net
    from equitac_sdk.training.export_estimator import export_estimator_onnx

    cfg = EstimatorTrainConfig(preset="reference")
    model = build_estimator_net(cfg.arch, seed=0).eval()
    with tempfile.TemporaryDirectory() as tmp:
        path = export_estimator_onnx(model, Path(tmp) / "reference.onnx", cfg, training_object="untrained")
        # Confidence of an untrained net is arbitrary: accept every estimate so all stages run.
        ref = TactileCorrector(corrector.reconstructor, OnnxYawEstimator(path),
                               corrector.config.model_copy(update={"min_confidence": 0.0}), guard=corrector.guard)
        print(f"[latency] reference preset ({cfg.arch.input_px} px, widths {list(cfg.arch.widths)}), "
              f"{repeats} calls")
        return time_corrector(ref, frames, chunk, repeats)
