"""Run the slip protocol: render, reconstruct, estimate yaw and pad shift per frame; one SlipReport.

Per object: its canonical set (the references) and a test set at random yaws and slips, rendered
by Taxim (or loaded from the sim cache) and reconstructed by the shipped reconstructor; the yaw
estimator (the shipped bundle's, or one trained on the canonical frames and kept in models_dir);
PadShiftEstimator on the reconstructed canonical maps. Every test frame is estimated twice: with
the network's alpha_t (the pipeline) and with the rendered yaw (the registration alone).
"""
from __future__ import annotations

import datetime as _dt
import math
import os
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from equitac_sdk.bench.metrics import angle_errors_deg
from equitac_sdk.bench.report import environment, latency_stats_ms, load_average, machine_kind
from equitac_sdk.bench.slip.protocol import SlipProtocol
from equitac_sdk.bench.slip.schema import (SCHEMA_VERSION, FrameRecord, LatencyStats, MachineInfo, ObjectSlipResult,
                                           SlipReport, TranslationStats, YawStats)
from equitac_sdk.geometry.so2 import wrap_to_pi


class Progress:
    """Prints `[slip +elapsed s] message` (flushed), or nothing when disabled."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            print(f"[slip +{time.perf_counter() - self.t0:7.1f} s] {message}", file=sys.stderr, flush=True)


def slip_placements(protocol: SlipProtocol, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(yaws (n,) rad, slips (n, 2) mm) of an object's test frames: default_rng((test_seed, index of name))."""
    from equitac_sdk.sim.objects import OBJECTS

    rng = np.random.default_rng([protocol.test_seed, list(OBJECTS).index(name)])
    n = protocol.n_test_frames
    yaws = np.asarray(wrap_to_pi(rng.uniform(-protocol.max_yaw_rad, protocol.max_yaw_rad, n)))
    lo, hi = protocol.min_shift_mm ** 2, protocol.max_shift_mm ** 2  # uniform in area on the annulus
    r = np.sqrt(lo + (hi - lo) * rng.uniform(0.0, 1.0, n))
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    return yaws, np.stack([r * np.cos(a), r * np.sin(a)], -1)


def axis_errors(shift, true_shift_mm: np.ndarray) -> list[float | None]:
    """|estimate - truth| along each of a PadShift's axes, None where it is unobservable, mm."""
    u = np.stack([np.cos(shift.axes_rad), np.sin(shift.axes_rad)], -1)
    err = np.abs(shift.shift_along_axes_mm - u @ true_shift_mm)
    return [float(e) if ok else None for e, ok in zip(err, shift.observable)]


def translation_stats(errors: list[list[float | None]], true_components: list[np.ndarray],
                      vector_errors: list[float | None]) -> TranslationStats:
    """TranslationStats from per-frame axis errors (None: unobservable), |true component| per axis, 2-D errors."""
    flat = [e for row in errors for e in row]
    seen = np.array([e for e in flat if e is not None], dtype=np.float64)
    unseen = np.array([abs(float(c)) for row, comps in zip(errors, true_components) for e, c in zip(row, comps)
                       if e is None], dtype=np.float64)
    vec = np.array([v for v in vector_errors if v is not None], dtype=np.float64)
    return TranslationStats(
        n_directions=len(flat), observable_share=float(seen.size / len(flat)),
        error_mean_mm=float(seen.mean()) if seen.size else None,
        error_p95_mm=float(np.percentile(seen, 95)) if seen.size else None,
        error_max_mm=float(seen.max()) if seen.size else None,
        vector_error_mean_mm=float(vec.mean()) if vec.size else None,
        unobserved_true_slip_mean_mm=float(unseen.mean()) if unseen.size else None)


def _renderer(protocol: SlipProtocol):
    from equitac_sdk.sim.renderer import TaximRenderer

    return TaximRenderer(out_hw_px=protocol.render_out_hw_px, render_hw_px=protocol.render_hw_px)


def _yaw_estimator(protocol: SlipProtocol, trained_on: str, canonical_maps, models_dir: Path,
                   progress: Callable[[str], None]):
    """(OnnxYawEstimator, file): the shipped bundle's for the demo object (or every object when bundle_only),
    else trained on the canonical maps with EstimatorTrainConfig's defaults and kept in models_dir."""
    from equitac_sdk.bundle import DEFAULT_BUNDLE
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.sim.objects import DEMO_OBJECT

    if protocol.yaw_source == "bundle_only" or trained_on == DEMO_OBJECT:
        path = DEFAULT_BUNDLE / "estimator.onnx"
        return OnnxYawEstimator(path, intra_op_threads=1), f"default bundle {path.name}"
    slid = f"__slid{protocol.slid_training_frames}" if protocol.slid_training_frames else ""
    path = models_dir / f"slip_fast__{trained_on}{slid}__seed{protocol.training_seed}.onnx"
    if not path.is_file():
        from equitac_sdk.training.estimator_config import EstimatorTrainConfig
        from equitac_sdk.training.export_estimator import export_estimator_onnx
        from equitac_sdk.training.train_estimator import train_estimator

        cfg = EstimatorTrainConfig(preset="fast", seed=protocol.training_seed, threads=protocol.train_threads,
                                   training_object=trained_on)
        fields = np.stack([nm.normals for nm in canonical_maps]).astype(np.float32)
        progress(f"train the yaw estimator on {trained_on}: {len(fields)} frames "
                 f"({cfg.epochs} x {cfg.steps_per_epoch} x {cfg.batch_size})")
        model, _ = train_estimator(fields, np.zeros(len(fields)), cfg, progress=None, sweep_angles=0)
        models_dir.mkdir(parents=True, exist_ok=True)
        export_estimator_onnx(model, path, cfg, training_object=trained_on)
    else:
        progress(f"reuse {path}")
    return OnnxYawEstimator(path, intra_op_threads=1), path.name


def slid_training_set(protocol: SlipProtocol, name: str, renderer, show: bool):
    """The canonical grasp (yaw 0) slid 1.5-5 mm in random directions, slid_training_frames renders (Taxim)."""
    from equitac_sdk.sim.dataset import render_object_set
    from equitac_sdk.sim.objects import OBJECTS

    n = protocol.slid_training_frames
    rng = np.random.default_rng([protocol.canonical_seed, 7, list(OBJECTS).index(name)])
    r, a = rng.uniform(1.5, 5.0, n), rng.uniform(-np.pi, np.pi, n)
    return render_object_set(name, np.zeros(n), np.stack([r * np.cos(a), r * np.sin(a)], -1),
                             noise_std=protocol.noise_std, seed=protocol.canonical_seed, renderer=renderer,
                             progress=show, allow_partial=True)


def run_object(protocol: SlipProtocol, name: str, renderer, reconstructor_path, models_dir: Path,
               estimators: dict, progress: Callable[[str], None]) -> ObjectSlipResult:
    """Render, reconstruct and estimate one object's test frames; its ObjectSlipResult."""
    from equitac_sdk.bench.angles.data import make_reconstructor
    from equitac_sdk.estimation.pad_shift import PadShiftEstimator
    from equitac_sdk.sim.dataset import canonical_set, render_object_set

    show = bool(getattr(progress, "enabled", True))  # Taxim's progress bars with ours
    canonical = canonical_set(name, n_frames=protocol.n_canonical_frames, max_offset_mm=protocol.canonical_max_offset_mm,
                              seed=protocol.canonical_seed, noise_std=protocol.noise_std, renderer=renderer,
                              progress=show)
    yaws, slips = slip_placements(protocol, name)
    test = render_object_set(name, yaws, slips, noise_std=protocol.noise_std, seed=protocol.test_seed,
                             renderer=renderer, progress=show, allow_partial=True)
    rec = make_reconstructor(canonical.background, reconstructor_path, protocol.contact_threshold_rgb_levels)
    canon_maps = [rec.reconstruct(f) for f in canonical.frames]
    test_maps = [rec.reconstruct(f) for f in test.frames]
    trained_on = protocol.trained_on(name)
    if trained_on not in estimators:
        if trained_on == name:
            maps = list(canon_maps)
        else:  # the training object's own canonical frames
            other = canonical_set(trained_on, n_frames=protocol.n_canonical_frames,
                                  max_offset_mm=protocol.canonical_max_offset_mm, seed=protocol.canonical_seed,
                                  noise_std=protocol.noise_std, renderer=renderer, progress=show)
            maps = [rec.reconstruct(f) for f in other.frames]
        if protocol.slid_training_frames and protocol.yaw_source == "network":
            maps += [rec.reconstruct(f) for f in slid_training_set(protocol, trained_on, renderer, show).frames]
        estimators[trained_on] = _yaw_estimator(protocol, trained_on, maps, models_dir, progress)
    yaw_estimator, model_file = estimators[trained_on]
    shifter = PadShiftEstimator(np.stack([nm.normals for nm in canon_maps]), canonical.mm_per_px, protocol.pad_shift)
    progress(f"{name}: {len(test_maps)} test frames, yaw estimator {model_file}")

    frames, times = [], []
    errs, errs_true, comps, comps_true, vec, vec_true = [], [], [], [], [], []
    alphas, registered, halves = [], [], []
    register = protocol.pad_shift.yaw_window_deg > 0
    for i, nm in enumerate(test_maps):
        alpha_t = float(yaw_estimator.estimate(nm).alpha_t_rad)
        t0 = time.perf_counter()
        # with the yaw registered, the shift at the registered yaw: what SlipCorrector(register_yaw=True) runs
        alpha_reg = float(shifter.register_yaw(nm, alpha_t).alpha_t_rad) if register else alpha_t
        shift = shifter.estimate(nm, alpha_reg)
        times.append(time.perf_counter() - t0)
        registered.append(alpha_reg)
        oracle = shifter.estimate(nm, -float(yaws[i]))  # alpha_t = -theta: the rendered yaw
        e, e_true = axis_errors(shift, slips[i]), axis_errors(oracle, slips[i])
        u = np.stack([np.cos(shift.axes_rad), np.sin(shift.axes_rad)], -1)
        errs.append(e)
        errs_true.append(e_true)
        comps.append(u @ slips[i])
        comps_true.append(np.stack([np.cos(oracle.axes_rad), np.sin(oracle.axes_rad)], -1) @ slips[i])
        both = bool(shift.observable.all())
        vec.append(float(np.linalg.norm(shift.shift_sensor_mm - slips[i])) if both else None)
        vec_true.append(float(np.linalg.norm(oracle.shift_sensor_mm - slips[i])) if oracle.observable.all() else None)
        alphas.append(alpha_t)
        halves.append(abs(float(wrap_to_pi(shift.in_hand_yaw_rad - yaws[i]))) < math.pi / 2)
        frames.append(FrameRecord(
            true_in_hand_yaw_deg=math.degrees(float(yaws[i])), true_shift_mm=(float(slips[i, 0]), float(slips[i, 1])),
            alpha_t_deg=math.degrees(alpha_t), registered_alpha_t_deg=math.degrees(alpha_reg) if register else None,
            in_hand_yaw_deg=math.degrees(shift.in_hand_yaw_rad),
            shift_sensor_mm=(float(shift.shift_sensor_mm[0]), float(shift.shift_sensor_mm[1])),
            axes_deg=(math.degrees(float(shift.axes_rad[0])), math.degrees(float(shift.axes_rad[1]))),
            observable=(bool(shift.observable[0]), bool(shift.observable[1])), axis_error_mm=(e[0], e[1]),
            match=float(shift.match), true_yaw_observable=(bool(oracle.observable[0]), bool(oracle.observable[1])),
            true_yaw_axis_error_mm=(e_true[0], e_true[1])))
    yaw_err = angle_errors_deg(np.array(alphas), yaws)
    reg_err = angle_errors_deg(np.array(registered), yaws) if register else None
    return ObjectSlipResult(
        object=name, trained_on=trained_on, yaw_estimator=model_file, n_frames=len(frames),
        translation=translation_stats(errs, comps, vec),
        translation_true_yaw=translation_stats(errs_true, comps_true, vec_true),
        yaw=YawStats(error_mean_deg=float(yaw_err.mean()), error_p95_deg=float(np.percentile(yaw_err, 95)),
                     half_correct_share=float(np.mean(halves)),
                     registered_error_mean_deg=None if reg_err is None else float(reg_err.mean()),
                     registered_error_p95_deg=None if reg_err is None else float(np.percentile(reg_err, 95))),
        latency_ms=LatencyStats(**latency_stats_ms(times)), frames=frames)


def run_slip_benchmark(protocol: SlipProtocol, models_dir=None, reconstructor_path=None,
                       progress: Callable[[str], None] | None = None, command: list[str] | None = None,
                       mode: str = "full") -> SlipReport:
    """Every object of the protocol; the SlipReport (nothing written)."""
    import tempfile

    import cv2

    from equitac_sdk.reconstruction.onnx_reconstructor import default_reconstructor_path

    cv2.setNumThreads(1)
    progress = progress or Progress()
    t0 = time.perf_counter()
    created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    load_start = load_average()
    renderer = _renderer(protocol)
    rec_path = Path(reconstructor_path) if reconstructor_path else default_reconstructor_path()
    estimators: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(models_dir) if models_dir else Path(tmp)
        results = {name: run_object(protocol, name, renderer, rec_path, folder, estimators, progress)
                   for name in protocol.objects}
    table_i = [results[o].translation.error_mean_mm for o in protocol.objects if o in protocol.table_i_objects]
    table_i_vals = [v for v in table_i if v is not None]
    mean_i = float(np.mean(table_i_vals)) if table_i_vals else None
    return SlipReport(
        schema_version=SCHEMA_VERSION, mode="quick" if mode == "quick" else "full", created_utc=created,
        wall_s=time.perf_counter() - t0, command=list(command or sys.argv), environment=environment(),
        machine=MachineInfo(cpu=machine_kind(), cpu_count=os.cpu_count() or 0, load_average_start=load_start,
                            load_average_end=load_average()),
        protocol=protocol, reconstructor_file=rec_path.name, objects=results, table_i_error_mean_mm=mean_i,
        aim_mean_error_mm=protocol.aim_mean_error_mm,
        aim_met=None if mean_i is None else bool(mean_i <= protocol.aim_mean_error_mm))
