"""Runtime estimator (equitac_sdk.estimation): preprocessing, OnnxYawEstimator, its checks, no torch."""
import subprocess
import sys

import numpy as np
import onnx
import pytest

from equitac_sdk.correction.protocols import YawEstimate, YawEstimator
from equitac_sdk.errors import (ConfigError, FrameDtypeError, FrameShapeError, ModelFileError,
                                ModelMetadataError, NonFiniteError)
from equitac_sdk.estimation import OnnxYawEstimator, decode_estimate, normals_to_input, rgb_to_input
from equitac_sdk.estimation.preprocess import center_square, square_normals
from equitac_sdk.geometry.so2 import encode_double_angle
from equitac_sdk.tactile import NormalMap
from estimator_synthetic import bump_normals

S = 32


@pytest.fixture(scope="module")
def models(tmp_path_factory):
    from equitac_sdk.training.estimator_config import EstimatorArchitecture, EstimatorTrainConfig
    from equitac_sdk.training.estimator_net import build_estimator_net
    from equitac_sdk.training.export_estimator import export_estimator_onnx

    arch = EstimatorArchitecture(input_px=S, widths=(2, 2, 2, 2), kernel_px=(3, 3, 3, 3))
    d = tmp_path_factory.mktemp("models")
    out = {}
    for kind in ("normals", "rgb"):
        cfg = EstimatorTrainConfig(architecture=arch, input_kind=kind)
        out[kind] = export_estimator_onnx(build_estimator_net(arch, "equivariant", kind, seed=0).eval(),
                                          d / f"{kind}.onnx", cfg)
    return out


def _edit_metadata(src, dst, **changes):
    proto = onnx.load(str(src))
    for p in proto.metadata_props:
        if p.key in changes:
            p.value = changes[p.key]
    onnx.save(proto, str(dst))
    return dst


def test_preprocess_crops_the_centre_resizes_renormalises_and_orders_channels():
    n = bump_normals(40, 60)
    before = n.copy()
    x = normals_to_input(n, 20)
    np.testing.assert_array_equal(n, before)
    assert x.shape == (3, 20, 20) and x.dtype == np.float32 and x.flags.c_contiguous
    np.testing.assert_allclose(np.linalg.norm(x, axis=0), 1.0, atol=1e-5)
    np.testing.assert_array_equal(center_square(n), n[:, 10:50])
    # Area averaging of the centred 40x40 crop by 2: the mean of 2x2 blocks, renormalised.
    blocks = n[:, 10:50].reshape(20, 2, 20, 2, 3).mean((1, 3))
    blocks /= np.linalg.norm(blocks, axis=-1, keepdims=True)
    np.testing.assert_allclose(x.transpose(1, 2, 0), blocks, atol=1e-5)
    same = square_normals(n[:, 10:50], 40)
    np.testing.assert_allclose(same, n[:, 10:50], atol=1e-6)
    zero = np.zeros((8, 8, 3), np.float32)
    np.testing.assert_array_equal(square_normals(zero, 8)[..., 2], 1.0)  # vanishing -> flat gel


def test_preprocess_rejects_bad_frames():
    with pytest.raises(FrameShapeError):
        normals_to_input(np.zeros((8, 8), np.float32), 8)
    with pytest.raises(FrameDtypeError):
        normals_to_input(np.zeros((8, 8, 3), np.uint8), 8)
    with pytest.raises(NonFiniteError):
        normals_to_input(np.full((8, 8, 3), np.inf, np.float32), 8)
    with pytest.raises(ConfigError):
        normals_to_input(np.zeros((8, 8, 3), np.float32), 0)
    rgb = rgb_to_input(np.full((10, 12, 3), 255, np.uint8), 5)
    assert rgb.shape == (3, 5, 5) and rgb.max() == pytest.approx(1.0)
    with pytest.raises(FrameDtypeError):
        rgb_to_input(np.zeros((10, 12, 3), np.float32), 5)


def test_estimator_implements_the_protocol_and_decodes(models):
    est = OnnxYawEstimator(models["normals"])
    assert isinstance(est, YawEstimator)
    assert est.input_px == S and est.input_kind == "normals"
    nm = NormalMap(bump_normals(48, 64), np.ones((48, 64), bool), 0.0634)
    out = est.estimate(nm)
    assert isinstance(out, YawEstimate) and out.double_angle.shape == (2,)
    raw = est.estimate_array(normals_to_input(nm.normals, S)[None])[0]
    np.testing.assert_allclose(out.double_angle, raw, atol=1e-7)
    assert -np.pi / 2 <= out.alpha_t_rad < np.pi / 2
    assert out.confidence == pytest.approx(min(1.0, float(np.linalg.norm(raw))), abs=1e-6)


def test_decode_estimate_clips_confidence():
    e = decode_estimate(1.5 * encode_double_angle(0.3))
    assert e.alpha_t_rad == pytest.approx(0.3) and e.confidence == 1.0
    assert decode_estimate([0.0, 0.0]).confidence == 0.0


def test_estimate_array_validates_its_input(models):
    est = OnnxYawEstimator(models["normals"])
    with pytest.raises(FrameShapeError, match=f"\\(B, 3, {S}, {S}\\)"):
        est.estimate_array(np.zeros((1, 3, S + 1, S), np.float32))
    with pytest.raises(FrameDtypeError, match="float32"):
        est.estimate_array(np.zeros((1, 3, S, S), np.float64))
    with pytest.raises(NonFiniteError):
        est.estimate_array(np.full((1, 3, S, S), np.nan, np.float32))
    with pytest.raises(FrameDtypeError):
        est.estimate(np.zeros((S, S, 3), np.float32))
    with pytest.raises(ConfigError, match="estimate_rgb"):
        OnnxYawEstimator(models["rgb"]).estimate(NormalMap(bump_normals(S, S), np.ones((S, S), bool), 0.1))
    with pytest.raises(ConfigError):
        est.estimate_rgb(np.zeros((S, S, 3), np.uint8))
    rgb = OnnxYawEstimator(models["rgb"]).estimate_rgb(np.full((40, 50, 3), 128, np.uint8))
    assert 0.0 <= rgb.confidence <= 1.0


def test_model_metadata_is_checked(models, tmp_path):
    with pytest.raises(ModelFileError, match="does not exist"):
        OnnxYawEstimator(tmp_path / "missing.onnx")
    broken = tmp_path / "broken.onnx"
    broken.write_bytes(b"not an onnx file")
    with pytest.raises(ModelFileError):
        OnnxYawEstimator(broken)
    with pytest.raises(ModelMetadataError, match="kind"):
        OnnxYawEstimator(_edit_metadata(models["normals"], tmp_path / "k.onnx", equitac_kind="normal_reconstructor"))
    with pytest.raises(ModelMetadataError, match="input_px"):
        OnnxYawEstimator(_edit_metadata(models["normals"], tmp_path / "px.onnx", input_px="64"))
    with pytest.raises(ModelMetadataError, match="input_kind"):
        OnnxYawEstimator(_edit_metadata(models["normals"], tmp_path / "ik.onnx", input_kind='"depth"'))
    with pytest.raises(ModelMetadataError, match="version"):
        OnnxYawEstimator(_edit_metadata(models["normals"], tmp_path / "v.onnx", equitac_format_version="0"))


def test_runtime_estimator_imports_neither_torch_nor_escnn():
    code = ("import sys, equitac_sdk.estimation, equitac_sdk.estimation.onnx_estimator; "
            "bad = [m for m in ('torch', 'escnn', 'equitac_sdk.training') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
