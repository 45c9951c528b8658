"""ONNX export of the estimator: same numbers as escnn eager, SDK metadata."""
import numpy as np
import onnx
import pytest
import torch

from equitac_sdk import __version__
from equitac_sdk.errors import ConfigError
from equitac_sdk.estimation import OnnxYawEstimator
from equitac_sdk.training.estimator_config import EstimatorArchitecture, EstimatorTrainConfig
from equitac_sdk.training.estimator_net import build_estimator_net
from equitac_sdk.training.export_estimator import export_estimator_onnx
from equitac_sdk.training.train_estimator import train_estimator
from estimator_synthetic import bump_normals, canonical_frames

TINY = EstimatorArchitecture(input_px=32, widths=(2, 4, 4, 8), kernel_px=(5, 3, 3, 3))


def _inputs(n=3):
    rng = np.random.default_rng(0)
    return np.stack([bump_normals(32, 32, a).transpose(2, 0, 1) for a in rng.uniform(-3, 3, n)]).astype(np.float32)


@pytest.mark.parametrize("variant, kind", [("equivariant", "normals"), ("equivariant", "rgb"),
                                           ("plain", "normals")])
def test_onnx_matches_escnn_eager(tmp_path, variant, kind):
    cfg = EstimatorTrainConfig(architecture=TINY, variant=variant, input_kind=kind)
    model = build_estimator_net(TINY, variant, kind, seed=3).eval()
    path = export_estimator_onnx(model, tmp_path / "est.onnx", cfg)
    x = _inputs(3)
    with torch.no_grad():
        eager = model(torch.from_numpy(x)).numpy()
    onnx_out = OnnxYawEstimator(path).estimate_array(x)
    assert onnx_out.shape == (3, 2) and onnx_out.dtype == np.float32
    np.testing.assert_allclose(onnx_out, eager, atol=1e-4)
    assert np.abs(eager).max() > 1e-3


def test_trained_model_exports_with_its_batch_norm_statistics(tmp_path):
    cfg = EstimatorTrainConfig(architecture=TINY, epochs=2, steps_per_epoch=5, batch_size=4, training_object="bumps")
    model, _ = train_estimator(canonical_frames(3, 32, 32), np.zeros(3), cfg, progress=None, sweep_angles=0)
    path = export_estimator_onnx(model, tmp_path / "sub" / "est.onnx", cfg)
    x = _inputs(4)
    with torch.no_grad():
        eager = model(torch.from_numpy(x)).numpy()
    np.testing.assert_allclose(OnnxYawEstimator(path).estimate_array(x), eager, atol=1e-4)


def test_metadata_describes_the_model(tmp_path):
    cfg = EstimatorTrainConfig(architecture=TINY, variant="plain", augment=False, training_object="screw")
    path = export_estimator_onnx(build_estimator_net(TINY, "plain", seed=0).eval(), tmp_path / "e.onnx", cfg)
    props = {p.key: p.value for p in onnx.load(str(path)).metadata_props}
    assert props["equitac_kind"] == "yaw_estimator"
    meta = OnnxYawEstimator(path).metadata
    assert meta["preset"] == "custom" and meta["group_order"] == 8 and meta["input_px"] == 32
    assert meta["input_kind"] == "normals" and meta["channels"] == ["nx", "ny_up", "nz"]
    assert meta["variant"] == "plain" and meta["augment"] is False and meta["training_object"] == "screw"
    assert meta["sdk_version"] == __version__ and meta["created"].endswith("+00:00")
    fast = EstimatorTrainConfig(preset="fast")
    from equitac_sdk.training.export_estimator import estimator_metadata
    assert estimator_metadata(fast)["preset"] == "fast" and estimator_metadata(fast)["input_px"] == fast.arch.input_px


def test_export_refuses_a_config_of_another_architecture(tmp_path):
    model = build_estimator_net(TINY, seed=0).eval()
    with pytest.raises(ConfigError, match="does not match"):
        export_estimator_onnx(model, tmp_path / "e.onnx", EstimatorTrainConfig(preset="fast"))
