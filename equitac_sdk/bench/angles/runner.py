"""Run the angle protocol: train, export and evaluate every variant; baselines; one AnglesReport.

Why through ONNX: each learned variant is trained with train_estimator,
exported with export_estimator_onnx and evaluated frame by frame with
OnnxYawEstimator, the object users deploy, so the tables measure the runtime
path (preprocessing, exported graph, decoding) and not an eager escnn model.

Loop order is variant-major: a variant trains once per training object
(every Table I object; the Table II training screw, reused when it is also a
Table I object) and its model is evaluated on every test object that row
needs, then dropped. Progress lines go to `progress` throughout.
"""
from __future__ import annotations

import datetime as _dt
import os
import platform
import sys
import tempfile
import time
from pathlib import Path
from typing import Any, Callable, cast

import numpy as np

from equitac_sdk.bench.angles.data import (BACKGROUND_NOTE, ObjectData, load_object_data, make_reconstructor,
                                          make_renderer, reconstruction_quality)
from equitac_sdk.bench.metrics import error_summary, signed_angle_errors_deg
from equitac_sdk.bench.angles.protocol import VARIANTS, AngleProtocol, VariantSpec
from equitac_sdk.bench.angles.schema import (SCHEMA_VERSION, AnglesReport, ErrorStats, LatencyStats, MachineInfo,
                                            ObjectResult, ReconstructionQuality, ReconstructorInfo, ShiftColumn,
                                            ShiftRow, TrainingRecord, VariantResult)
from equitac_sdk.bench.angles.tables import build_table_i, build_table_ii
from equitac_sdk.bench.report import environment, load_average, time_call
from equitac_sdk.errors import ConfigError
from equitac_sdk.progress import progress_bar


class Progress:
    """Prints `[angles +elapsed s] message` (flushed), or nothing when disabled."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled = enabled
        self.stream = stream
        self.t0 = time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            print(f"[angles +{time.perf_counter() - self.t0:7.1f} s] {message}", file=self.stream or sys.stdout,
                  flush=True)


def variant_order(protocol: AngleProtocol) -> list[str]:
    """Union of both tables' variants, in VARIANTS order."""
    wanted = set(protocol.table_i_variants) | set(protocol.table_ii_variants)
    return [name for name in VARIANTS if name in wanted]


def evaluation_plan(protocol: AngleProtocol, variant: str) -> dict[str, list[str]]:
    """Training object -> test objects, for one variant (Table I: itself; Table II: all of Table II)."""
    plan: dict[str, list[str]] = {}
    if variant in protocol.table_i_variants:
        for obj in protocol.table_i_objects:
            plan.setdefault(obj, []).append(obj)
    if variant in protocol.table_ii_variants:
        tests = plan.setdefault(protocol.table_ii_training_object, [])
        tests.extend(o for o in protocol.table_ii_objects if o not in tests)
    return plan


def _train_config(spec: VariantSpec, protocol: AngleProtocol, training_object: str):
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig

    s = protocol.schedule_for(spec.name)
    # learned variants always set preset, network and augment (VariantSpec validates it)
    return EstimatorTrainConfig(preset=cast(str, spec.preset), architecture=protocol.architecture_for(spec.name),
                                variant=cast(Any, spec.network), input_kind="rgb" if spec.input == "rgb" else "normals",
                                augment=cast(bool, spec.augment), epochs=s.epochs, steps_per_epoch=s.steps_per_epoch,
                                batch_size=s.batch_size, lr=s.lr, seed=protocol.training_seed, threads=protocol.train_threads,
                                training_object=training_object)


def train_and_export(spec: VariantSpec, protocol: AngleProtocol, data: ObjectData, models_dir: Path,
                     progress: Callable[[str], None]):
    """Train a learned variant on an object's canonical frames, export it; (OnnxYawEstimator, TrainingRecord)."""
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.training.export_estimator import export_estimator_onnx
    from equitac_sdk.training.train_estimator import train_estimator

    cfg = _train_config(spec, protocol, data.name)
    fields = data.training_fields(spec.input)
    progress(f"train {spec.name} on {data.name}: {fields.shape[0]} canonical frames, "
             f"{protocol.schedule_for(spec.name).samples} samples, input {cfg.arch.input_px} px")
    model, log = train_estimator(fields, np.zeros(fields.shape[0]), cfg,
                                 progress=lambda line: progress(f"  {spec.name}/{data.name} {line}"),
                                 sweep_angles=protocol.sweep_angles_for(spec.name))
    t0 = time.perf_counter()
    path = export_estimator_onnx(model, models_dir / f"{spec.name}__{data.name}.onnx", cfg,
                                 training_object=data.name)
    export_s = time.perf_counter() - t0
    record = TrainingRecord(object=data.name, n_frames=log.n_frames, train_s=log.train_seconds, export_s=export_s,
                            final_loss=log.epochs[-1].loss, rotation_sweep_error_deg=log.rotation_sweep_error_deg,
                            parameter_count=log.parameter_count, model_file=path.name)
    return OnnxYawEstimator(path, intra_op_threads=1), record, cfg.arch


def reuse_model(spec: VariantSpec, data: ObjectData, models_dir: Path):
    """The exported model of spec.model_of on this training object (variant_order runs it first)."""
    from equitac_sdk.estimation import OnnxYawEstimator

    path = models_dir / f"{spec.model_of}__{data.name}.onnx"
    if not path.is_file():
        raise ConfigError(f"variant {spec.name!r} evaluates {spec.model_of!r}'s model on {data.name}, but {path} "
                          f"does not exist; run {spec.model_of!r} in the same benchmark first")
    return OnnxYawEstimator(path, intra_op_threads=1)


def quantized(spec: VariantSpec, data: ObjectData, models_dir: Path, calibration_turns: int = 24):
    """spec.model_of's model on this training object, quantized to int8 on its canonical frames only."""
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.training.augmentation import calibration_angles_rad
    from equitac_sdk.training.quantize_estimator import quantize_onnx, turned_inputs

    source = models_dir / f"{spec.model_of}__{data.name}.onnx"
    fields = data.training_fields(spec.input)
    x, _ = turned_inputs(fields, np.zeros(fields.shape[0]), calibration_angles_rad(calibration_turns),
                         OnnxYawEstimator(source).input_px)
    path = quantize_onnx(source, models_dir / f"{spec.name}__{data.name}.onnx", x)
    return OnnxYawEstimator(path, intra_op_threads=1)


def refined(estimator, spec: VariantSpec, data: ObjectData):
    """estimator followed by the registration refinement against the training object's canonical maps."""
    from equitac_sdk.estimation.refinement import RefinedYawEstimator

    return RefinedYawEstimator.on_references(estimator, data.training_fields(spec.input))


def make_baseline(spec: VariantSpec, data: ObjectData):
    """The non-learned estimator, referenced on the training object's first canonical frame."""
    from equitac_sdk.estimation.baselines import PrincipalAxisYawEstimator, RegistrationYawEstimator

    cls = PrincipalAxisYawEstimator if spec.baseline == "principal_axis" else RegistrationYawEstimator
    return cls(data.reference_normal_map(spec.input))


def _estimate_fn(spec: VariantSpec, estimator, data: ObjectData):
    """i -> YawEstimate of test frame i, through the variant's input path."""
    if spec.input == "rgb":
        return lambda i: estimator.estimate_rgb(data.test.frames[i])
    maps = data.test_normal_maps(spec.input)
    return lambda i: estimator.estimate(maps[i])


def evaluate(spec: VariantSpec, estimator, data: ObjectData, trained_on: str, n_frames: int) -> ObjectResult:
    """Estimate the first n_frames test frames of an object; errors and per-frame values."""
    fn = _estimate_fn(spec, estimator, data)
    bar = progress_bar(n_frames, "estimating", unit="frame")
    estimates = []
    for i in range(n_frames):
        estimates.append(fn(i))
        bar.update(1)
    bar.close()
    pred = np.array([e.alpha_t_rad for e in estimates])
    conf = np.array([e.confidence for e in estimates])
    yaws = np.asarray(data.test.yaws_rad[:n_frames], dtype=np.float64)
    signed = signed_angle_errors_deg(pred, yaws)
    err = np.abs(signed)
    return ObjectResult(object=data.name, trained_on=trained_on, errors=ErrorStats(**error_summary(err, signed)),
                        mean_confidence=float(np.clip(conf.mean(), 0.0, 1.0)),
                        true_in_hand_yaw_deg=np.degrees(yaws).tolist(), predicted_alpha_t_deg=np.degrees(pred).tolist(),
                        error_deg=err.tolist(), confidence=conf.tolist())


def run_variant(spec: VariantSpec, protocol: AngleProtocol, datas: dict[str, ObjectData], models_dir: Path,
                progress: Callable[[str], None]) -> VariantResult:
    """Train (learned) or reference (baseline) per training object, evaluate, time one estimate."""
    n_frames = protocol.n_test_frames_for(spec.name)
    objects, training, latency, arch = {}, {}, None, None
    for train_obj, tests in evaluation_plan(protocol, spec.name).items():
        if spec.model_of is not None:  # the model another variant trained and exported just before
            estimator = reuse_model(spec, datas[train_obj], models_dir)
            if spec.precision == "int8":
                estimator = quantized(spec, datas[train_obj], models_dir)
            arch = _train_config(VARIANTS[spec.model_of], protocol, train_obj).arch
        elif spec.kind == "learned":
            estimator, record, arch = train_and_export(spec, protocol, datas[train_obj], models_dir, progress)
            training[train_obj] = record
        else:
            estimator = make_baseline(spec, datas[train_obj])
        if spec.refine:
            estimator = refined(estimator, spec, datas[train_obj])
        for test_obj in tests:
            t0 = time.perf_counter()
            res = evaluate(spec, estimator, datas[test_obj], train_obj, n_frames)
            objects[test_obj] = res
            progress(f"{spec.name}: trained on {train_obj}, tested on {test_obj} ({n_frames} frames, "
                     f"{time.perf_counter() - t0:.1f} s): mean {res.errors.mean_deg:.2f} deg, "
                     f"median {res.errors.median_deg:.2f}, p95 {res.errors.p95_deg:.2f}, bias {res.errors.bias_deg:+.2f}")
        if latency is None:
            fn = _estimate_fn(spec, estimator, datas[tests[0]])
            reference = spec.preset == "reference"
            repeats = protocol.reference_latency_repeats if reference else protocol.latency_repeats
            latency = LatencyStats(**time_call(lambda: fn(0), repeats=repeats, warmup=1 if reference else 3))
            progress(f"{spec.name}: latency p50 {latency.p50_ms:.2f} ms ({repeats} calls, 1 thread)")
        del estimator
    return VariantResult(spec=spec, architecture=arch,
                         schedule=protocol.schedule_for(spec.name) if spec.kind == "learned" else None,
                         n_test_frames=n_frames, latency_ms=cast(Any, latency), training=training,
                         train_s_total=float(sum(r.train_s for r in training.values())), objects=objects)


def shift_column(protocol: AngleProtocol, result: VariantResult, datas: dict[str, ObjectData], models_dir: Path,
                 progress: Callable[[str], None]) -> ShiftColumn | None:
    """The shift column: protocol.shift_variant's exported models on each test object's slid frames, the network
    alone and with the yaw registered with the shift (PadShiftEstimator on the object's canonical maps: the
    references are the object's own, as in `bench slip`), then the shift at the registered yaw."""
    from equitac_sdk.bench.slip.runner import axis_errors
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.estimation.pad_shift import PadShiftConfig, PadShiftEstimator

    spec = VARIANTS[protocol.shift_variant]
    rows = {}
    for train_obj, tests in evaluation_plan(protocol, spec.name).items():
        path = models_dir / f"{spec.model_of or spec.name}__{train_obj}.onnx"  # as run_variant left it
        if spec.kind != "learned" or spec.precision != "fp32" or not path.is_file():
            raise ConfigError(f"shift_variant {spec.name!r}: expected a learned fp32 variant whose model {path} was "
                              "exported in this run")
        estimator = OnnxYawEstimator(path, intra_op_threads=1)
        if spec.refine:
            estimator = refined(estimator, spec, datas[train_obj])
        for test_obj in tests:
            data = datas[test_obj]
            if data.slid is None:
                continue
            refs = np.stack([nm.normals for nm in data.canonical_reconstructed])
            shifter = PadShiftEstimator(refs, data.canonical.mm_per_px,
                                        PadShiftConfig(yaw_window_deg=protocol.shift_yaw_window_deg))
            net, reg, shift_err, seen = [], [], [], []
            yaws = np.asarray(data.slid.yaws_rad, dtype=np.float64)
            slips = np.asarray(data.slid.offsets_mm, dtype=np.float64)
            for i, nm in enumerate(data.slid_reconstructed):
                alpha = float(estimator.estimate(nm).alpha_t_rad)
                registered = float(shifter.register_yaw(nm, alpha).alpha_t_rad)
                net.append(alpha)
                reg.append(registered)
                errors = axis_errors(shifter.estimate(nm, registered), slips[i])
                shift_err += [e for e in errors if e is not None]
                seen += [e is not None for e in errors]
            e_net = np.abs(signed_angle_errors_deg(np.array(net), yaws))
            e_reg = np.abs(signed_angle_errors_deg(np.array(reg), yaws))
            rows[test_obj] = ShiftRow(
                object=test_obj, trained_on=train_obj, n=len(net), in_place_mean_deg=result.objects[test_obj].errors.mean_deg,
                slid_mean_deg=float(e_net.mean()), slid_p95_deg=float(np.percentile(e_net, 95)),
                registered_mean_deg=float(e_reg.mean()), registered_p95_deg=float(np.percentile(e_reg, 95)),
                shift_error_mean_mm=float(np.mean(shift_err)) if shift_err else None,
                observable_share=float(np.mean(seen)), slid_error_deg=e_net.tolist(), registered_error_deg=e_reg.tolist(),
                true_shift_mm=[(float(x), float(y)) for x, y in slips])
            r = rows[test_obj]
            progress(f"shift column {spec.name}: {test_obj} slid <= {protocol.shift_max_mm:g} mm, {r.n} frames: "
                     f"mean {r.slid_mean_deg:.2f} deg (in place {r.in_place_mean_deg:.2f}), registered "
                     f"{r.registered_mean_deg:.2f}")
    if not rows:
        return None
    return ShiftColumn(variant=spec.name, max_shift_mm=protocol.shift_max_mm,
                       yaw_window_deg=protocol.shift_yaw_window_deg, rows=rows)


def prepare_data(protocol: AngleProtocol, reconstructor_path, progress) -> dict[str, ObjectData]:
    """Render/load and reconstruct every object either table needs."""
    names = list(dict.fromkeys((*protocol.table_i_objects, *protocol.table_ii_objects)))
    renderer = make_renderer(protocol)
    datas = {}
    for name in names:
        t0 = time.perf_counter()
        datas[name] = load_object_data(name, protocol, renderer, reconstructor_path, progress)
        progress(f"data {name}: {len(datas[name].canonical)} canonical + {len(datas[name].test)} test frames "
                 f"rendered/loaded and reconstructed in {time.perf_counter() - t0:.1f} s")
    return datas


def reconstructor_info(datas: dict[str, ObjectData], reconstructor_path, protocol: AngleProtocol) -> ReconstructorInfo:
    """Which reconstructor ran, its single-frame latency, and its error against the ground truth per object."""
    from equitac_sdk.reconstruction.onnx_reconstructor import default_reconstructor_path

    first = next(iter(datas.values()))
    rec = make_reconstructor(first.canonical.background, reconstructor_path, protocol.contact_threshold_rgb_levels)
    frame = first.test.frames[0]
    lat = LatencyStats(**time_call(lambda: rec.reconstruct(frame), repeats=protocol.latency_repeats, warmup=3))
    quality = {name: ReconstructionQuality(**reconstruction_quality(d)) for name, d in datas.items()}
    return ReconstructorInfo(model_file=str(reconstructor_path or default_reconstructor_path()),
                             calibration_id=rec.calibration_id, background=BACKGROUND_NOTE, latency_ms=lat,
                             quality=quality)


def run_angle_benchmark(protocol: AngleProtocol, models_dir=None, reconstructor_path=None,
                        progress: Callable[[str], None] | None = None, command=None):
    """Run the whole protocol; returns (AnglesReport without plots, {object: ObjectData}).

    models_dir: where the ONNX models are written (None: a temporary folder, deleted afterwards).
    """
    import torch

    progress = progress or Progress()
    started = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
    load_start = load_average()
    t0 = time.perf_counter()
    progress(f"protocol {protocol.mode}: Table I {list(protocol.table_i_objects)}, Table II "
             f"{list(protocol.table_ii_objects)}, {protocol.n_test_frames} test frames per object")
    datas = prepare_data(protocol, reconstructor_path, progress)
    recon = reconstructor_info(datas, reconstructor_path, protocol)
    for q in recon.quality.values():
        progress(f"reconstruction {q.object}: normal error in contact {q.contact_normal_error_mean_deg:.2f} deg, "
                 f"mask IoU {q.mask_iou:.2f}")
    with tempfile.TemporaryDirectory(prefix="equitac-angles-") as tmp:
        out_models = Path(models_dir) if models_dir is not None else Path(tmp)
        out_models.mkdir(parents=True, exist_ok=True)
        variants = {}
        column = None
        for name in variant_order(protocol):
            variants[name] = run_variant(VARIANTS[name], protocol, datas, out_models, progress)
            if name == protocol.shift_variant and protocol.shift_max_mm > 0:
                column = shift_column(protocol, variants[name], datas, out_models, progress)
    report = AnglesReport(
        schema_version=SCHEMA_VERSION, mode=protocol.mode, created_utc=started, wall_s=time.perf_counter() - t0,
        command=list(command if command is not None else sys.argv), environment=environment(),
        machine=MachineInfo(cpu_count=os.cpu_count() or 0, load_average_start=load_start,
                            load_average_end=load_average(), torch=torch.__version__, platform=platform.platform()),
        protocol=protocol, reconstructor=recon, variants=variants,
        table_i=build_table_i(protocol, variants), table_ii=build_table_ii(protocol, variants), plots=[],
        shift_column=column)
    return report, datas
