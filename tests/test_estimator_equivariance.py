"""The paper's claim, on the EXPORTED ONNX model: rotating the normal field by g rotates
the double-angle output by 2g (alpha_t -> alpha_t - g).

Exact for quarter turns (rotate_field_quarter_turns permutes the grid; the network
has odd kernels, symmetric padding and even sizes at every pooling): 90 deg -> 180 deg
to 1e-4. For 45 deg the rotated field is resampled and C8 kernels are sampled on a
square grid, so the claim holds only approximately; the error is printed (pytest -s)
and bounded loosely, for a briefly trained model (the loose bounds in docs/estimator.md):
relative vector error |phi(g.N) - R(2g) phi(N)| / |phi(N)| < 0.5 and decoded angle error < 10 deg.
(A randomly initialised net's output is a near-cancelling mean, |phi| << 1, so its
relative 45 deg error is reported but not bounded.)
The plain CNN must fail the same 90 deg test: the test can fail.
"""
import numpy as np
import pytest

from equitac_sdk.estimation import OnnxYawEstimator, normals_to_input
from equitac_sdk.geometry.so2 import decode_double_angle, rot2, wrap_to_half_pi
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns, rotate_vector_field
from equitac_sdk.tactile import NormalMap
from equitac_sdk.training.augmentation import augment_normals, rotate_label
from equitac_sdk.training.estimator_config import EstimatorArchitecture, EstimatorTrainConfig
from equitac_sdk.training.estimator_net import build_estimator_net
from equitac_sdk.training.export_estimator import export_estimator_onnx
from equitac_sdk.training.train_estimator import train_estimator
from estimator_synthetic import bump_normals, canonical_frames

S = 32
ARCH = EstimatorArchitecture(input_px=S, widths=(2, 4, 4, 8), kernel_px=(5, 3, 3, 3))
TOL_90 = 1e-4
BOUND_45_REL = 0.5
BOUND_45_DEG = 10.0


@pytest.fixture(scope="module")
def onnx_models(tmp_path_factory):
    d = tmp_path_factory.mktemp("equivariance")
    out = {}
    for variant in ("equivariant", "plain"):
        cfg = EstimatorTrainConfig(architecture=ARCH, variant=variant)
        out[f"{variant}-random"] = OnnxYawEstimator(export_estimator_onnx(
            build_estimator_net(ARCH, variant, seed=11).eval(), d / f"{variant}-random.onnx", cfg))
    cfg = EstimatorTrainConfig(architecture=ARCH, epochs=6, steps_per_epoch=10, batch_size=8, lr=1e-2, seed=0)
    model, _ = train_estimator(canonical_frames(3, 48, 64), np.zeros(3), cfg, progress=None, sweep_angles=0)
    out["equivariant-trained"] = OnnxYawEstimator(export_estimator_onnx(model, d / "trained.onnx", cfg))
    return out


def _fields(n=4, seed=0):
    rng = np.random.default_rng(seed)
    return [normals_to_input(bump_normals(48, 64, a, tuple(rng.uniform(-2, 2, 2))), S).transpose(1, 2, 0)
            for a in rng.uniform(-np.pi, np.pi, n)]


def _run(est, fields):
    return est.estimate_array(np.stack([f.transpose(2, 0, 1) for f in fields]).astype(np.float32))


@pytest.mark.parametrize("name", ["equivariant-random", "equivariant-trained"])
@pytest.mark.parametrize("k", [1, 2, 3])
def test_quarter_turn_of_the_field_turns_the_output_by_twice_as_much(onnx_models, name, k):
    est = onnx_models[name]
    fields = _fields()
    y = _run(est, fields)
    y_rot = _run(est, [rotate_field_quarter_turns(f, k) for f in fields])
    expected = y @ rot2(2 * k * np.pi / 2).T
    err = np.abs(y_rot - expected).max()
    print(f"\n{name}: {90 * k} deg input -> max |phi(gN) - R({180 * k} deg) phi(N)| = {err:.2e} (|phi| ~ "
          f"{np.linalg.norm(y, axis=1).mean():.3f})")
    assert np.linalg.norm(y, axis=1).min() > 1e-3  # the output is not trivially zero
    assert err < TOL_90


def test_plain_cnn_is_not_equivariant(onnx_models):
    est = onnx_models["plain-random"]
    fields = _fields()
    y = _run(est, fields)
    y_rot = _run(est, [rotate_field_quarter_turns(f, 1) for f in fields])
    rel = np.linalg.norm(y_rot + y, axis=1) / np.linalg.norm(y, axis=1)
    print(f"\nplain CNN: 90 deg input -> mean |phi(gN) - R(180 deg) phi(N)| / |phi(N)| = {rel.mean():.3f}")
    # the equivariant nets give ~1e-5 relative (random init) and ~1e-6 (trained)
    assert rel.mean() > 0.1


def test_45_degrees_is_approximately_equivariant(onnx_models):
    fields = _fields(8, seed=3)
    g = np.pi / 4
    report = {}
    for name in ("equivariant-random", "equivariant-trained", "plain-random"):
        est = onnx_models[name]
        y = _run(est, fields)
        y_rot = _run(est, [rotate_vector_field(f, g) for f in fields])
        rel = np.linalg.norm(y_rot - y @ rot2(2 * g).T, axis=1) / np.linalg.norm(y, axis=1)
        deg = np.degrees(np.abs(wrap_to_half_pi(decode_double_angle(y_rot) - rotate_label(decode_double_angle(y), g))))
        report[name] = (float(rel.mean()), float(deg.mean()))
        print(f"\n{name}: 45 deg input -> mean relative error {rel.mean():.3f}, mean angle error {deg.mean():.2f} deg")
    rel, deg = report["equivariant-trained"]
    assert rel < BOUND_45_REL and deg < BOUND_45_DEG, report


def test_estimate_on_a_rotated_normal_map_follows_the_label_transform(onnx_models):
    """Field transform, label transform and network agree: estimate(g.N) = rotate_label(estimate(N), g)."""
    est = onnx_models["equivariant-trained"]
    n = bump_normals(S, S, 0.4)
    mask = np.ones((S, S), bool)
    base = est.estimate(NormalMap(n, mask, 0.1))
    for k in (1, 2, 3):
        g = k * np.pi / 2
        turned = est.estimate(NormalMap(augment_normals(n, g), mask, 0.1))
        assert abs(wrap_to_half_pi(turned.alpha_t_rad - rotate_label(base.alpha_t_rad, g))) < 1e-4
        assert turned.confidence == pytest.approx(base.confidence, abs=1e-4)
    assert base.confidence > 0.5
    # and the trained estimator gets the analytic answer: object turned by 0.4 rad -> alpha_t = -0.4
    assert abs(np.degrees(wrap_to_half_pi(base.alpha_t_rad + 0.4))) < 10.0


def test_flat_gel_has_zero_confidence(onnx_models):
    flat = np.zeros((S, S, 3), np.float32)
    flat[..., 2] = 1.0
    for name in ("equivariant-random", "equivariant-trained"):
        out = onnx_models[name].estimate(NormalMap(flat, np.zeros((S, S), bool), 0.1))
        assert out.confidence < 1e-5
