"""The estimator network: field types, eager equivariance, configuration (equitac_sdk.training.estimator_net)."""
import numpy as np
import pytest
import torch
from equitac_sdk.errors import ConfigError

from equitac_sdk.errors import ConfigError
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns
from equitac_sdk.training.estimator_config import (ESTIMATOR_PRESETS, EstimatorArchitecture, EstimatorTrainConfig,
                                                   architecture_for)
from equitac_sdk.training.estimator_net import (EstimatorFieldTypes, build_estimator_net, count_parameters)
from estimator_synthetic import bump_normals

TINY = EstimatorArchitecture(input_px=32, widths=(2, 2, 4, 4), kernel_px=(5, 3, 3, 3))


def _x(n=2, s=32, seed=0):
    fields = [bump_normals(s, s, a) for a in np.random.default_rng(seed).uniform(-np.pi, np.pi, n)]
    return np.stack([f.transpose(2, 0, 1) for f in fields]).astype(np.float32)


def _rot90_input(x, k):
    return np.stack([rotate_field_quarter_turns(xi.transpose(1, 2, 0), k).transpose(2, 0, 1) for xi in x])


def test_field_types_are_vector_plus_scalar_in_regular_hidden_and_irrep2_out():
    ft = EstimatorFieldTypes.build(TINY, "normals")
    assert ft.gspace.fibergroup.order() == 8
    assert [r.name for r in ft.input.representations] == ["irrep_1", "irrep_0"]
    assert ft.input.size == 3
    assert [t.size for t in ft.blocks] == [16, 16, 32, 32]
    assert all(r.name == "regular" for t in ft.blocks for r in t.representations)
    assert [r.name for r in ft.head.representations] == ["irrep_2"] and ft.head.size == 2
    rgb = EstimatorFieldTypes.build(TINY, "rgb")
    assert [r.name for r in rgb.input.representations] == ["irrep_0"] * 3


@pytest.mark.parametrize("k", [1, 2, 3])
def test_escnn_rotation_of_the_input_type_is_the_sdk_field_rotation(k):
    """The axis convention: escnn's action of a 90k deg rotation on [irrep(1), trivial] equals
    geometry.vector_field.rotate_field_quarter_turns on (nx, ny_up, nz) (y up)."""
    from escnn import nn as enn

    ft = EstimatorFieldTypes.build(TINY, "normals")
    x = _x(1)
    g = ft.gspace.fibergroup.element(2 * k)  # C8 element 2k = rotation by 90k deg
    escnn_rotated = enn.GeometricTensor(torch.from_numpy(x), ft.input).transform(g).tensor.numpy()
    np.testing.assert_allclose(escnn_rotated, _rot90_input(x, k), atol=1e-6)


def test_eager_network_turns_its_output_by_twice_a_quarter_turn():
    net = build_estimator_net(TINY, seed=1).eval()
    x = _x(3)
    with torch.no_grad():
        y = net(torch.from_numpy(x)).numpy()
        y1 = net(torch.from_numpy(_rot90_input(x, 1))).numpy()
    assert np.abs(y).max() > 1e-3  # not trivially zero
    np.testing.assert_allclose(y1, -y, atol=1e-5)  # R(180 deg)


def test_flat_gel_gives_a_zero_vector():
    net = build_estimator_net(TINY, seed=2).eval()
    flat = np.zeros((1, 3, 32, 32), np.float32)
    flat[:, 2] = 1.0
    with torch.no_grad():
        assert np.abs(net(torch.from_numpy(flat)).numpy()).max() < 1e-6


def test_plain_variant_keeps_the_channel_count_and_is_not_equivariant():
    eq = build_estimator_net(TINY, "equivariant", seed=0)
    plain = build_estimator_net(TINY, "plain", seed=0).eval()
    convs = [m for m in plain.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [c.out_channels for c in convs] == [16, 16, 32, 32, 2]
    assert count_parameters(plain) > 4 * count_parameters(eq)
    x = _x(3)
    with torch.no_grad():
        y = plain(torch.from_numpy(x)).numpy()
        y1 = plain(torch.from_numpy(_rot90_input(x, 1))).numpy()
    assert np.abs(y1 + y).max() > 10 * 1e-5 and np.abs(y1 + y).max() > 0.05 * np.abs(y).max()


def test_export_gives_plain_torch_and_needs_eval_mode():
    net = build_estimator_net(TINY, seed=0)
    with pytest.raises(ConfigError, match="eval"):
        net.export()
    exported = net.eval().export()
    assert not any(type(m).__module__.startswith("escnn") for m in exported.modules())
    x = torch.from_numpy(_x(2))
    with torch.no_grad():
        np.testing.assert_allclose(exported(x).numpy(), net(x).numpy(), atol=1e-5)


def test_same_seed_same_initial_weights():
    a = build_estimator_net(TINY, seed=5).state_dict()
    b = build_estimator_net(TINY, seed=5).state_dict()
    c = build_estimator_net(TINY, seed=6).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a if a[k].dtype.is_floating_point)


def test_presets_are_data_and_keep_quarter_turns_exact():
    assert ESTIMATOR_PRESETS["reference"].input_px == 240
    assert ESTIMATOR_PRESETS["reference"].widths == (16, 32, 64, 128)
    for arch in ESTIMATOR_PRESETS.values():
        assert arch.input_px % 2 ** len(arch.widths) == 0
        assert all(k % 2 == 1 for k in arch.kernel_px)
    with pytest.raises(ConfigError, match="unknown estimator preset"):
        architecture_for("tiny")


@pytest.mark.parametrize("kwargs, message", [
    (dict(input_px=40, widths=(2, 2, 2, 2), kernel_px=(3, 3, 3, 3)), "multiple of 16"),
    (dict(input_px=32, widths=(2, 2, 2, 2), kernel_px=(4, 3, 3, 3)), "even"),
    (dict(input_px=32, widths=(2, 2, 2), kernel_px=(3, 3, 3, 3)), "one kernel per block"),
])
def test_bad_architectures_are_rejected_with_a_reason(kwargs, message):
    with pytest.raises(ConfigError, match=message):
        EstimatorArchitecture(**kwargs)


def test_train_config_rejects_unknown_presets_and_variants():
    with pytest.raises(ConfigError, match="unknown estimator preset"):
        EstimatorTrainConfig(preset="nope")
    with pytest.raises(ConfigError):
        EstimatorTrainConfig(variant="resnet")
    with pytest.raises(ConfigError):
        build_estimator_net(TINY, "resnet")
