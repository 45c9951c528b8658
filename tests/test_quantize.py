"""An int8 estimator ships only if it is as accurate as fp32 on frames it was not calibrated on.

Real parts: the shipped estimator, onnxruntime's own static quantization, the default bundle's stored
frames (Taxim renders of the key from the real GelSight calibration) through its reconstructor.
"""
from __future__ import annotations

import shutil

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle, read_manifest, write_bundle
from equitac_sdk.errors import ConfigError, ModelMetadataError
from equitac_sdk.estimation import OnnxYawEstimator
from equitac_sdk.estimation.precision import QuantizationGate, gate_reasons

pytest.importorskip("onnx", reason="quantization writes ONNX with the onnx package (train extra)")

from equitac_sdk.training.augmentation import calibration_angles_rad, held_out_angles_rad  # noqa: E402
from equitac_sdk.training.quantize_estimator import (add_int8_to_bundle, quantize_estimator,  # noqa: E402
                                                     turned_inputs)

FP32 = DEFAULT_BUNDLE / "estimator.onnx"


@pytest.fixture(scope="module")
def stored():
    """The default bundle's stored frames as normal maps and their labels (alpha_t = -yaw)."""
    corrector = load_bundle(precision="fp32")
    data = np.load(DEFAULT_BUNDLE / "demo_frames.npz")
    return corrector, data["frames"], -data["yaws_rad"]


@pytest.fixture(scope="module")
def split(stored):
    corrector, frames, alpha = stored
    fields = np.stack([corrector.reconstructor.reconstruct(f).normals for f in frames])
    s = corrector.estimator.input_px
    cal_x, _ = turned_inputs(fields[:8], alpha[:8], calibration_angles_rad(8), s)
    chk_x, chk_truth = turned_inputs(fields[8:], alpha[8:], held_out_angles_rad(8), s)
    return cal_x, chk_x, chk_truth


@given(st.floats(0, 5), st.floats(0, 5), st.floats(0, 5), st.floats(0, 5))
def test_the_gate_passes_exactly_when_all_three_bars_hold(fp32, int8, shift, equiv):
    gate = QuantizationGate()
    reasons = gate_reasons(fp32, int8, shift, equiv, gate)
    holds = (int8 <= fp32 + gate.max_mean_error_increase_deg and shift <= gate.max_frame_shift_deg
             and equiv <= gate.max_equivariance_error_deg)
    assert (reasons == []) == holds


def test_turning_an_input_a_quarter_turn_moves_its_label_by_minus_90_deg(split):
    _, chk_x, chk_truth = split
    from equitac_sdk.training.quantize_estimator import quarter_turned

    est = OnnxYawEstimator(FP32)
    from equitac_sdk.geometry.so2 import decode_double_angle, wrap_to_half_pi

    y = decode_double_angle(est.estimate_array(chk_x[:4]))
    t = decode_double_angle(est.estimate_array(quarter_turned(chk_x[:4])))
    assert np.degrees(np.abs(wrap_to_half_pi(t - (y - np.pi / 2)))).max() < 0.01  # C8 is exact on quarter turns
    assert np.degrees(np.abs(wrap_to_half_pi(y - chk_truth[:4]))).max() < 3.0


def test_the_shipped_estimator_quantizes_within_the_gate_on_frames_it_was_not_calibrated_on(split, tmp_path):
    cal_x, chk_x, chk_truth = split
    out = tmp_path / "e.int8.onnx"
    record = quantize_estimator(FP32, out, cal_x, chk_x, chk_truth, calibration_source="8 stored frames",
                                check_source="4 other stored frames", progress=None)
    assert record.passed, record.summary()
    assert record.int8_mean_error_deg <= record.fp32_mean_error_deg + 0.05 and record.max_shift_deg <= 1.0
    assert record.int8_equivariance_max_deg <= 0.5 and record.check_frames == len(chk_x)
    int8 = OnnxYawEstimator(out)
    assert int8.precision == "int8" and OnnxYawEstimator(FP32).precision == "fp32"
    from equitac_sdk.bundle_format import file_record

    assert int8.metadata["quantized_from_sha256"] == file_record(FP32).sha256
    assert int8.metadata["training_object"] == "key"


def test_a_badly_calibrated_int8_model_is_refused_and_not_written(split, tmp_path):
    """Activation ranges from a flat gel only: the quantized network saturates, and the gate says so."""
    _, chk_x, chk_truth = split
    flat = np.zeros((4, *chk_x.shape[1:]), np.float32)
    flat[:, 2] = 1.0
    out = tmp_path / "bad.int8.onnx"
    out.write_bytes(b"an int8 file of an earlier estimator")
    record = quantize_estimator(FP32, out, flat, chk_x, chk_truth, calibration_source="flat", check_source="stored",
                                progress=None)
    assert not record.passed and record.reasons and not out.exists()


def test_check_frames_that_were_calibrated_on_are_refused(split, tmp_path):
    cal_x, _, _ = split
    with pytest.raises(ConfigError, match="calibration never saw"):
        quantize_estimator(FP32, tmp_path / "x.onnx", cal_x, cal_x[:3], np.zeros(3), calibration_source="a",
                           check_source="b", progress=None)


def _bundle_copy(tmp_path):
    folder = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, folder)
    return folder


def _add(folder, stored, gate=None):
    corrector, frames, alpha = stored
    names = [f"f{i:02d}" for i in range(len(frames))]
    return add_int8_to_bundle(folder, load_bundle(folder, precision="fp32"), names, list(frames), names[8:], None, "key",
                    keep_fp32=False, gate=gate, alpha_t_rad=alpha)


def test_a_quantized_model_failing_the_gate_is_not_shipped_in_a_bundle(tmp_path, stored):
    folder = _bundle_copy(tmp_path)
    strict = QuantizationGate(max_frame_shift_deg=1e-6)  # no int8 model holds every yaw to a micro-degree
    assert _add(folder, stored, strict) is False
    manifest = read_manifest(folder)[1]
    assert manifest.quantization is not None and not manifest.quantization.passed
    assert manifest.estimator_int8_file is None and manifest.estimator_precision == "fp32"
    assert not (folder / "estimator.int8.onnx").exists()
    assert load_bundle(folder).estimator.precision == "fp32"
    with pytest.raises(ConfigError, match="no int8 estimator.*refused"):
        load_bundle(folder, precision="int8")


def test_a_passing_int8_model_runs_by_default_and_fp32_stays_selectable(tmp_path, stored):
    folder = _bundle_copy(tmp_path)
    assert _add(folder, stored) is True
    manifest = read_manifest(folder)[1]
    assert manifest.estimator_precision == "int8" and manifest.quantization.passed
    assert manifest.quantization.check_source.startswith("4 held-out canonical frames")
    assert load_bundle(folder).estimator.precision == "int8"
    assert load_bundle(folder, precision="fp32").estimator.precision == "fp32"
    with pytest.raises(ConfigError, match="expected one of"):
        load_bundle(folder, precision="float16")
    corrector, frames, alpha = stored
    from equitac_sdk.chunk import ActionChunk
    from equitac_sdk.geometry.so2 import wrap_to_half_pi

    r = load_bundle(folder).correct(ActionChunk.from_matrices(np.eye(4)[None]), frames[0], commit=False)
    assert r.status.applied and abs(np.degrees(wrap_to_half_pi(r.alpha_t_rad - alpha[0]))) < 3.0


def test_an_int8_model_of_another_estimator_is_refused_at_load(tmp_path, stored):
    folder = _bundle_copy(tmp_path)
    assert _add(folder, stored) is True
    manifest = read_manifest(folder)[1]
    other = tmp_path / "other"
    other.mkdir()
    # the same int8 file beside a different fp32 estimator (its bytes changed: another sha256)
    fp32 = other / "estimator.onnx"
    import onnx

    model = onnx.load(str(folder / "estimator.onnx"))
    model.doc_string = "another estimator"
    onnx.save(model, str(fp32))
    with pytest.raises(ModelMetadataError, match="quantized from"):
        write_bundle(other / "bundle", manifest.model_copy(update={"files": {}}), folder / "reconstructor.onnx", fp32,
                     estimator_int8_path=folder / "estimator.int8.onnx")


def test_an_int8_file_without_a_passed_record_is_refused(tmp_path, stored):
    folder = _bundle_copy(tmp_path)
    assert _add(folder, stored) is True
    manifest = read_manifest(folder)[1]
    failed = manifest.quantization.model_copy(update={"passed": False, "reasons": ("tampered",)})
    with pytest.raises(ModelMetadataError, match="without a passed quantization record"):
        write_bundle(tmp_path / "b2", manifest.model_copy(update={"quantization": failed, "estimator_int8_file": None,
                                                                  "estimator_precision": "fp32"}),
                     folder / "reconstructor.onnx", folder / "estimator.onnx",
                     estimator_int8_path=folder / "estimator.int8.onnx")
    import json

    raw = json.loads((folder / "bundle.json").read_text())
    raw["quantization"]["passed"] = False
    (folder / "bundle.json").write_text(json.dumps(raw))
    with pytest.raises(ModelMetadataError, match="passed quantization record"):
        read_manifest(folder)
