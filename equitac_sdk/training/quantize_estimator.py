"""An int8 copy of an exported yaw estimator, kept only if it is as accurate as fp32 (build side: onnx needed).

Static quantization with onnxruntime's own tools (quant_pre_process, then
quantize_static in QDQ form): per-channel int8 weights, uint8 activations whose
ranges are calibrated on the bundle's own canonical normal maps turned to many
angles (calibration_angles_rad), never on check or test frames.

Weights use the reduced 7-bit range (reduce_range): on x86 CPUs without VNNI
(AVX2, and AVX-512 without VNNI) onnxruntime multiplies u8 x s8 pairs with
vpmaddubsw, whose 16-bit sums saturate at full 8-bit range; on the shipped key
estimator that moved the yaw by up to 2.6 deg on an AMD EPYC (AVX2), and by
0.37 deg with the reduced range (docs/performance.md). VNNI machines lose
nothing measurable with it, so one file is right on every machine kind.

The check (check_quantized) runs the fp32 and the int8 model through the
runtime's OnnxYawEstimator on inputs the calibration never saw and scores both
against the truth; QuantizationGate decides. quantize_estimator writes the
int8 file only when the gate passes and returns the record either way.
"""
from __future__ import annotations

import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np

from equitac_sdk.errors import ConfigError, FrameShapeError, ModelFileError
from equitac_sdk.estimation.precision import QuantizationGate, QuantizationRecord, gate_reasons
from equitac_sdk.estimation.preprocess import square_normals
from equitac_sdk.geometry.so2 import decode_double_angle, wrap_to_half_pi
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns
from equitac_sdk.training.augmentation import augment_batch, rotate_label

SCHEME = "onnxruntime static QDQ: per-channel int8 weights (7-bit range), uint8 activations, MinMax calibration"
INT8_SUFFIX = ".int8.onnx"


def int8_path_for(fp32_path) -> Path:
    """Where the int8 copy of an estimator goes: estimator.onnx -> estimator.int8.onnx beside it."""
    p = Path(fp32_path)
    return p.with_name(p.name[:-len(".onnx")] + INT8_SUFFIX if p.name.endswith(".onnx") else p.name + INT8_SUFFIX)


def turned_inputs(fields, alpha_t_rad, angles_rad, input_px: int) -> tuple[np.ndarray, np.ndarray]:
    """Every normal map turned to every angle, as network inputs, with the turned labels.

    fields: (n, H, W, 3) normal maps (sensor frame, y up); alpha_t_rad: (n,) their labels, rad;
    angles_rad: (k,) turns. Returns x (n * k, 3, S, S) float32 and truth (n * k,) rad, frame-major.
    The turn is the training augmentation's (exact grid + vector rotation, flat fill).
    """
    f = np.asarray(fields)
    if f.ndim != 4 or f.shape[-1] != 3 or f.shape[0] < 1:
        raise FrameShapeError(f"fields have shape {f.shape}; expected (n, H, W, 3) normal maps with n >= 1")
    alpha = np.broadcast_to(np.asarray(alpha_t_rad, dtype=np.float64), (f.shape[0],))
    angles = np.asarray(angles_rad, dtype=np.float64).reshape(-1)
    k = len(angles)
    xs, truth = [], []
    for i in range(f.shape[0]):
        sq = square_normals(f[i], input_px)
        x, _ = augment_batch(np.repeat(sq[None], k, 0), np.full(k, alpha[i]), angles, np.zeros((k, 2), int))
        xs.append(x)
        truth.append(rotate_label(alpha[i], angles))
    return np.concatenate(xs).astype(np.float32), np.concatenate(truth)


def quarter_turned(x: np.ndarray) -> np.ndarray:
    """(B, 3, S, S) network inputs turned by +90 deg (grid and vectors): the yaw label moves by -90 deg."""
    return np.stack([rotate_field_quarter_turns(xi.transpose(1, 2, 0), 1).transpose(2, 0, 1) for xi in x])


def quantize_onnx(fp32_path, out_path, calibration_x: np.ndarray) -> Path:
    """Write the int8 QDQ copy of an estimator ONNX, activations calibrated on calibration_x (B, 3, S, S).

    The SDK metadata is copied and marked: precision 'int8', the scheme, and the sha256 of the fp32
    file it was made from (the bundle loader checks that the two belong together).
    """
    import onnx
    from onnxruntime.quantization import CalibrationDataReader, QuantFormat, QuantType, quantize_static
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from equitac_sdk.bundle_format import file_record
    from equitac_sdk.onnx_model import encode_metadata

    src = Path(fp32_path)
    if not src.is_file():
        raise ModelFileError(f"estimator {src} does not exist; expected an fp32 ONNX from train-estimator")
    x = np.asarray(calibration_x, dtype=np.float32)
    if x.ndim != 4 or x.shape[0] < 1:
        raise FrameShapeError(f"calibration inputs have shape {x.shape}; expected (B, 3, S, S) with B >= 1")
    model = onnx.load(str(src))
    input_name = model.graph.input[0].name
    meta = {p.key: p.value for p in model.metadata_props}

    class _Reader(CalibrationDataReader):
        def __init__(self):
            self._rows = iter(range(x.shape[0]))

        def get_next(self):
            i = next(self._rows, None)
            return None if i is None else {input_name: x[i:i + 1]}

    out = Path(out_path)
    with tempfile.TemporaryDirectory() as tmp:
        pre = Path(tmp) / "pre.onnx"
        quant_pre_process(str(src), str(pre))
        q = Path(tmp) / "int8.onnx"
        quantize_static(str(pre), str(q), _Reader(), quant_format=QuantFormat.QDQ, per_channel=True,
                        reduce_range=True, activation_type=QuantType.QUInt8, weight_type=QuantType.QInt8)
        qmodel = onnx.load(str(q))
        values = {k: json.loads(v) for k, v in meta.items() if k not in ("equitac_kind", "equitac_format_version")}
        values.update({"precision": "int8", "quantization_scheme": SCHEME,
                       "quantized_from_sha256": file_record(src).sha256,
                       "calibration_inputs": int(x.shape[0])})
        del qmodel.metadata_props[:]
        for key, value in encode_metadata(meta.get("equitac_kind", "yaw_estimator"), values).items():
            qmodel.metadata_props.add(key=key, value=value)
        out.parent.mkdir(parents=True, exist_ok=True)
        onnx.save(qmodel, str(out))
    return out


def _record_in_metadata(path, record: QuantizationRecord) -> None:
    """Store the gate's record in the int8 model's own metadata (`quantization`), for a file used outside a bundle."""
    import onnx

    model = onnx.load(str(path))
    for entry in list(model.metadata_props):
        if entry.key == "quantization":
            model.metadata_props.remove(entry)
    model.metadata_props.add(key="quantization", value=record.model_dump_json())
    onnx.save(model, str(path))


def _yaws_and_ms(estimator, x: np.ndarray) -> tuple[np.ndarray, float]:
    """Decoded yaws (rad) of every input, one at a time as the runtime runs them, and the median call in ms."""
    vectors, times = [], []
    for i in range(x.shape[0]):
        t0 = time.perf_counter()
        vectors.append(estimator.estimate_array(x[i:i + 1])[0])
        times.append(time.perf_counter() - t0)
    return decode_double_angle(np.stack(vectors)), float(np.median(times[1:] or times) * 1e3)


def _deg(a) -> np.ndarray:
    return np.degrees(np.abs(wrap_to_half_pi(np.asarray(a, dtype=np.float64))))


def check_quantized(fp32_path, int8_path, check_x: np.ndarray, check_truth_rad, *, calibration_inputs: int,
                    calibration_source: str, check_source: str,
                    gate: QuantizationGate | None = None) -> QuantizationRecord:
    """Score fp32 and int8 on check inputs (never calibrated on) against the truth and against each other."""
    from equitac_sdk.bench.report import machine_kind
    from equitac_sdk.estimation import OnnxYawEstimator

    gate = gate or QuantizationGate()
    x = np.asarray(check_x, dtype=np.float32)
    truth = np.asarray(check_truth_rad, dtype=np.float64).reshape(-1)
    if x.ndim != 4 or x.shape[0] < 1 or x.shape[0] != truth.shape[0]:
        raise FrameShapeError(f"check inputs {x.shape} with {truth.shape[0]} labels; expected (B, 3, S, S) and B "
                              "labels, B >= 1")
    fp32, int8 = OnnxYawEstimator(fp32_path), OnnxYawEstimator(int8_path)
    turned = quarter_turned(x)
    y32, ms32 = _yaws_and_ms(fp32, x)
    y8, ms8 = _yaws_and_ms(int8, x)
    t32, _ = _yaws_and_ms(fp32, turned)
    t8, _ = _yaws_and_ms(int8, turned)
    e32, e8, shift = _deg(y32 - truth), _deg(y8 - truth), _deg(y8 - y32)
    eq32, eq8 = _deg(t32 - (y32 - np.pi / 2)), _deg(t8 - (y8 - np.pi / 2))
    figures = {"fp32_mean_error_deg": float(e32.mean()), "int8_mean_error_deg": float(e8.mean()),
               "max_shift_deg": float(shift.max()), "int8_equivariance_max_deg": float(eq8.max())}
    reasons = gate_reasons(**figures, gate=gate)
    return QuantizationRecord(scheme=SCHEME, calibration_inputs=int(calibration_inputs),
                              calibration_source=calibration_source, check_frames=int(x.shape[0]),
                              check_source=check_source, **figures, mean_shift_deg=float(shift.mean()),
                              fp32_equivariance_max_deg=float(eq32.max()), fp32_ms=ms32, int8_ms=ms8,
                              machine=machine_kind(), gate=gate, passed=not reasons, reasons=tuple(reasons))


def quantize_estimator(fp32_path, out_path, calibration_x: np.ndarray, check_x: np.ndarray, check_truth_rad, *,
                       calibration_source: str, check_source: str, gate: QuantizationGate | None = None,
                       progress: Callable[[str], None] | None = print) -> QuantizationRecord:
    """Quantize, check, and write out_path only if the gate passes. Returns the record (passed or not).

    calibration_x must not contain the check inputs (ConfigError if any row is shared): a check on
    the calibration's own inputs could only pass.
    """
    cal = np.asarray(calibration_x, dtype=np.float32)
    chk = np.asarray(check_x, dtype=np.float32)
    if cal.shape[1:] != chk.shape[1:]:
        raise FrameShapeError(f"calibration inputs {cal.shape} and check inputs {chk.shape} differ in size; "
                              "expected both (B, 3, S, S) for the same estimator")
    shared = {r.tobytes() for r in cal} & {r.tobytes() for r in chk}
    if shared:
        raise ConfigError(f"{len(shared)} check inputs are also calibration inputs; expected frames the "
                          "calibration never saw")
    out = Path(out_path)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        staged = quantize_onnx(fp32_path, Path(tmp) / "int8.onnx", cal)
        record = check_quantized(fp32_path, staged, chk, check_truth_rad, calibration_inputs=cal.shape[0],
                                 calibration_source=calibration_source, check_source=check_source, gate=gate)
        if progress:
            progress(f"[int8] {record.summary()} ({time.perf_counter() - t0:.0f} s)")
        if record.passed:
            _record_in_metadata(staged, record)
            out.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(staged, out)
        elif out.exists():  # an int8 file of an earlier estimator must not ship beside this one
            os.remove(out)
            if progress:
                progress(f"[int8] removed {out}: it was quantized from an earlier estimator")
    return record


def quantize_for_bundle(fp32_path, out_path, canonical_fields, canonical_alpha_rad, *, holdout: tuple[int, ...] = (),
                        check: tuple[np.ndarray, np.ndarray, str] | None = None, object_name: str = "the object",
                        gate: QuantizationGate | None = None, calibration_turns: int = 24, check_turns: int = 16,
                        progress: Callable[[str], None] | None = print) -> QuantizationRecord:
    """Quantize a bundle's estimator on its own canonical normal maps; check it on frames never calibrated on.

    canonical_fields: (n, H, W, 3) the canonical frames' normal maps at the bundle's reconstruction size;
    canonical_alpha_rad: (n,) their labels. holdout: indices of canonical frames the estimator was not
    trained on; they are left out of the calibration too and are the check, each turned to check_turns
    angles (held_out_angles_rad), unless `check` = (x, truth_rad, source) gives other frames (make-bundle's
    re-rendered random yaws). Without either, the calibration frames at other angles are the check
    (a weaker one; its source says so).
    """
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.training.augmentation import calibration_angles_rad, held_out_angles_rad

    fields = np.asarray(canonical_fields)
    n = fields.shape[0]
    alpha = np.broadcast_to(np.asarray(canonical_alpha_rad, dtype=np.float64), (n,))
    held = sorted({int(i) for i in holdout})
    used = [i for i in range(n) if i not in held]
    if not used:
        raise ConfigError(f"all {n} canonical frames are held out; expected at least one to calibrate on")
    s = OnnxYawEstimator(fp32_path).input_px
    cal_x, _ = turned_inputs(fields[used], alpha[used], calibration_angles_rad(calibration_turns), s)
    cal_source = f"{len(used)} canonical frames of {object_name} x {calibration_turns} turns"
    if check is not None:
        chk_x, chk_truth, chk_source = check
    else:
        rows = held or used
        chk_x, chk_truth = turned_inputs(fields[rows], alpha[rows], held_out_angles_rad(check_turns), s)
        chk_source = (f"{len(rows)} held-out canonical frames x {check_turns} other turns" if held else
                      f"the {len(rows)} calibration frames at {check_turns} other turns (no held-out frame)")
    return quantize_estimator(fp32_path, out_path, cal_x, chk_x, chk_truth, calibration_source=cal_source,
                              check_source=chk_source, gate=gate, progress=progress)


def bundle_maps(corrector, frames) -> np.ndarray:
    """(n, H, W, 3) normal maps of raw frames through the bundle's own reconstructor (its size, mask, background)."""
    return np.stack([corrector.reconstructor.reconstruct(f).normals for f in frames])


def add_int8_to_bundle(folder: Path, corrector, names, frames, holdout_names, check, object_name: str,
             keep_fp32: bool, gate=None, alpha_t_rad=None) -> bool:
    """Quantize the bundle in `folder` on its canonical frames and record the outcome in its manifest.

    corrector: the bundle loaded at fp32; frames: raw canonical frames (labels alpha_t_rad, default 0);
    check: None (the held-out frames) or (x, truth_rad, source). True when the int8 model passed and was added.
    """
    from equitac_sdk.bundle_format import bundle_file, rehash_bundle

    manifest = corrector.provenance
    fp32 = bundle_file(folder, manifest.estimator_file, "estimator_file")
    int8_name = manifest.estimator_int8_file or "estimator.int8.onnx"
    holdout = tuple(i for i, n in enumerate(names) if n in set(holdout_names))
    alpha = np.zeros(len(frames)) if alpha_t_rad is None else np.asarray(alpha_t_rad, dtype=np.float64)
    record = quantize_for_bundle(fp32, folder / int8_name, bundle_maps(corrector, frames), alpha,
                                 holdout=holdout, check=check, object_name=object_name, gate=gate)
    update = {"quantization": record, "estimator_int8_file": int8_name if record.passed else None,
              "estimator_precision": "int8" if record.passed and not keep_fp32 else "fp32"}
    rehash_bundle(folder, manifest.model_copy(update=update))
    return record.passed
