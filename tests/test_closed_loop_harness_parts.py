"""The closed-loop harness's pure parts: Wilson intervals, proprioception without the correction,
quaternion hemispheres, the tactile PCA encoder, the RGB-input stages, the protocol and schema.

The episode runner, the trained policies and the CLI run on the real MuJoCo envs in
tests/test_closed_loop_bench.py.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk.adapters.action_layout import ActionLayoutConfig
from equitac_sdk.adapters.proprioception import StatePresenter, remove_correction
from equitac_sdk.bench.closed_loop.features import (TactilePCAEncoder, align_quaternions,
                                                    normalize_action_quaternions, state_vector, tactile_thumbnail)
from equitac_sdk.bench.closed_loop.protocol import FULL_PROTOCOL, QUICK_PROTOCOL
from equitac_sdk.bench.stats import wilson_interval
from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame
from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.geometry import se3

STATE_LAYOUT = ActionLayoutConfig(pose_format="pos_quat_xyzw", gripper_index=7, action_dim=9)
angles = st.floats(-math.pi, math.pi, allow_nan=False)


# -- Wilson ---------------------------------------------------------------------------------------
@given(st.integers(1, 200).flatmap(lambda n: st.tuples(st.integers(0, n), st.just(n))))
def test_wilson_interval_contains_the_rate_and_stays_in_unit_interval(kn):
    k, n = kn
    lo, hi = wilson_interval(k, n)
    assert 0.0 <= lo <= k / n <= hi <= 1.0


def test_wilson_interval_known_values():
    # 20 / 20 successes: the interval is [0.839, 1] (textbook value), 0 / 20: [0, 0.161]
    assert wilson_interval(20, 20) == pytest.approx((0.8389, 1.0), abs=1e-4)
    assert wilson_interval(0, 20) == pytest.approx((0.0, 0.1611), abs=1e-4)
    assert wilson_interval(10, 20) == pytest.approx((0.2993, 0.7007), abs=1e-4)


@given(st.integers(2, 100))
def test_wilson_interval_narrows_with_more_episodes(n):
    lo1, hi1 = wilson_interval(n // 2, n)
    lo2, hi2 = wilson_interval(2 * (n // 2), 2 * n)
    assert hi2 - lo2 < hi1 - lo1


def test_wilson_interval_rejects_bad_counts():
    with pytest.raises(InputError):
        wilson_interval(3, 2)
    with pytest.raises(InputError):
        wilson_interval(0, 0)


# -- proprioception --------------------------------------------------------------------------------
def _pose(rotvec, pos):
    return se3.homogeneous(se3.axis_angle_to_matrix(np.asarray(rotvec, float)[None]), np.asarray(pos, float)[None])


@settings(max_examples=50, deadline=None)
@given(st.tuples(angles, angles, angles), angles)
def test_removing_the_correction_undoes_it(rv, alpha):
    T = _pose(np.asarray(rv) * 0.5, [0.4, -0.1, 0.3])
    back = remove_correction(apply_yaw_in_tcp_frame(T, alpha), alpha)
    np.testing.assert_allclose(back, T, atol=1e-12)


def _state_of(T, gripper=0.7, t=1.5):
    return state_vector(np.concatenate([T[0, :3, 3], se3.matrix_to_quat_xyzw(T[0, :3, :3])]), [gripper], [t],
                        [1.0, 0.0, 0.0, 0.0])


@settings(max_examples=30, deadline=None)
@given(angles, st.floats(-1.2, 1.2, allow_nan=False))
def test_presenter_shows_the_pose_without_the_correction(yaw0, alpha):
    """The robot went to base @ Rot_z(alpha); the base policy is shown base again (gripper, time untouched)."""
    T_base = \
        apply_yaw_in_tcp_frame(_pose([math.pi, 0.0, 0.0], [0.45, 0.05, 0.2]), yaw0)
    measured = _state_of(apply_yaw_in_tcp_frame(T_base, alpha))[None]
    batch = {"observation.state": measured, "other": np.ones(2)}
    frozen = measured.copy()
    out = StatePresenter(STATE_LAYOUT).present(batch, [alpha])
    np.testing.assert_array_equal(measured, frozen)  # input never modified
    shown = out["observation.state"][0]
    T_shown = se3.homogeneous(se3.quat_xyzw_to_matrix(shown[3:7][None]), shown[None, :3])
    np.testing.assert_allclose(T_shown, T_base, atol=1e-9)
    np.testing.assert_array_equal(shown[7:], measured[0, 7:])
    assert out["other"] is batch["other"]


def test_presenter_returns_the_batch_itself_while_alpha_is_zero_or_mode_as_measured():
    batch = {"observation.state": _state_of(_pose([math.pi, 0, 0], [0.4, 0, 0.2]))[None]}
    assert StatePresenter(STATE_LAYOUT).present(batch, [0.0]) is batch
    assert StatePresenter(STATE_LAYOUT, "as_measured").present(batch, [0.3]) is batch
    assert StatePresenter(None).present(batch, [0.3]) is batch


def test_presenter_keeps_torch_tensors_and_dtype():
    torch = pytest.importorskip("torch")
    s = torch.tensor(_state_of(_pose([math.pi, 0, 0], [0.4, 0, 0.2]))[None], dtype=torch.float32)
    out = StatePresenter(STATE_LAYOUT).present({"observation.state": s}, [0.2])["observation.state"]
    assert isinstance(out, torch.Tensor) and out.dtype == torch.float32 and out.shape == s.shape
    assert not torch.equal(out[:, 3:7], s[:, 3:7]) and torch.equal(out[:, :3], s[:, :3])


def test_presenter_rejects_joint_layouts_bad_modes_and_missing_state():
    with pytest.raises(ConfigError):
        StatePresenter(ActionLayoutConfig.ur5_joints())
    with pytest.raises(ConfigError):
        StatePresenter(STATE_LAYOUT, "sideways")
    with pytest.raises(InputError):
        StatePresenter(STATE_LAYOUT).present({"obs": np.zeros((1, 9))}, [0.1])
    with pytest.raises(InputError):
        StatePresenter(STATE_LAYOUT).present({"observation.state": np.zeros((2, 9))}, [0.1])


# -- features ----------------------------------------------------------------------------------------
@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(-1, 1, allow_nan=False), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 0.1))
def test_aligned_quaternions_are_the_same_rotation_in_the_reference_hemisphere(v):
    q = np.asarray(v) / np.linalg.norm(v)
    ref = np.array([1.0, 0.0, 0.0, 0.0])
    a = align_quaternions(q, ref)
    assert a @ ref >= 0
    np.testing.assert_allclose(se3.quat_xyzw_to_matrix(a), se3.quat_xyzw_to_matrix(q), atol=1e-12)


def test_normalized_action_quaternions_are_unit_and_input_untouched():
    a = np.array([[0.1, 0.2, 0.3, 0.0, 0.0, 0.0, 2.0, 1.0]])
    out = normalize_action_quaternions(a)
    np.testing.assert_allclose(out[0, 3:7], [0, 0, 0, 1])
    assert a[0, 6] == 2.0
    with pytest.raises(InputError):
        normalize_action_quaternions(np.zeros((1, 8)))


def test_pca_encoder_separates_rotated_contacts_and_needs_fitting():
    rng = np.random.default_rng(0)
    frames = np.full((40, 48, 64, 3), 120, np.uint8)
    for i in range(40):  # a bar whose angle changes: the first component must follow it
        ang = i / 40 * math.pi / 2
        yy, xx = np.mgrid[:48, :64]
        d = np.abs((xx - 32) * math.sin(ang) - (yy - 24) * math.cos(ang))
        frames[i][d < 3] = 200
    frames = np.clip(frames + rng.integers(-3, 4, frames.shape), 0, 255).astype(np.uint8)
    thumbs = tactile_thumbnail(frames, factor=4)
    assert thumbs.shape == (40, 12, 16, 3) and thumbs.dtype == np.uint8
    np.testing.assert_allclose(thumbs[3, 0, 0], frames[3, :4, :4].reshape(-1, 3).mean(0), atol=0.5)
    with pytest.raises(InputError):
        TactilePCAEncoder(4).transform(thumbs)
    enc = TactilePCAEncoder(4).fit(thumbs)
    z = enc.transform(thumbs)
    assert z.shape == (40, 4)
    # the features follow the bar's angle: neighbouring angles are closer than far ones
    assert np.linalg.norm(z[0] - z[1]) < np.linalg.norm(z[0] - z[20])


# -- protocol ------------------------------------------------------------------------------------------
def test_protocols_match_the_paper_and_selection_is_checked():
    assert FULL_PROTOCOL.episodes == 20 and FULL_PROTOCOL.demos == {"draw": 20, "flower": 10, "straw": 40, "pour": 10}
    assert FULL_PROTOCOL.conditions == ("no_var", "var_init", "pert")
    assert FULL_PROTOCOL.sample_efficiency.demo_counts == (10, 20, 40, 60)
    assert QUICK_PROTOCOL.episodes == 2 and len(QUICK_PROTOCOL.tasks) == 1
    p = FULL_PROTOCOL.with_selection(["pour"], 3)
    assert p.tasks == ("pour",) and p.episodes == 3 and p.sample_efficiency is None
    with pytest.raises(ConfigError):
        FULL_PROTOCOL.with_selection(["juggle"])
    with pytest.raises(ConfigError):
        FULL_PROTOCOL.with_selection(None, 0)


def test_wrapped_policy_sees_the_pose_without_the_correction():
    """EquitacLeRobotPolicy with a state layout: the real FM base policy is given T_tcp @ Rot_z(-alpha)."""
    pytest.importorskip("torch")
    from equitac_sdk import TactileCorrector
    from equitac_sdk.adapters.flow_matching import FlowMatchingConfig, FlowMatchingPolicy
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy
    from equitac_sdk.bench.closed_loop.runner import adapter_config
    from equitac_sdk.bench.closed_loop.policies import TaskFlowPolicy

    model = FlowMatchingPolicy(FlowMatchingConfig(state_dim=9, action_dim=8, chunk_size=4, image_feature_dim=3,
                                                  relative_dims=8, n_action_steps=2, hidden_dim=16))
    q_ref = np.array([1.0, 0.0, 0.0, 0.0])
    base = TaskFlowPolicy(model, q_ref, (0, 1, 2))
    T = apply_yaw_in_tcp_frame(_pose([math.pi, 0, 0], [0.4, 0.0, 0.2]), 0.3)
    batch = {"observation.state": _state_of(T)[None], "observation.image_features": np.zeros((1, 3))}
    outs = {}
    for mode in ("correction_removed", "as_measured"):
        corrector = TactileCorrector.from_bundle()
        corrector.reset(alpha_rad=0.3)
        wrapped = EquitacLeRobotPolicy(base, corrector, adapter_config(mode), frame_source=lambda: None)
        base.set_seed(1)
        held = wrapped.predict_action_chunk(batch)
        # no frame: the correction (0.3 rad) is held on the output; the base chunk is kept as it came
        assert wrapped.last_reports[0].status == "no_frame" and held is not wrapped.last_base_actions
        outs[mode] = wrapped.last_base_actions
    base.set_seed(1)
    expected = base.predict_action_chunk(StatePresenter(STATE_LAYOUT).present(batch, [0.3]))
    base.set_seed(1)
    raw = base.predict_action_chunk(batch)
    np.testing.assert_array_equal(outs["correction_removed"], expected)
    np.testing.assert_array_equal(outs["as_measured"], raw)
    assert not np.array_equal(expected, raw)


def test_rgb_stages_carry_the_frame_and_refuse_normal_models():
    from equitac_sdk import TactileCorrector
    from equitac_sdk.estimation.rgb_input import RgbCarryingReconstructor, RgbYawEstimator

    c = TactileCorrector.from_bundle()
    from equitac_sdk.bundle import DEFAULT_BUNDLE

    frame = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][0]
    nm = RgbCarryingReconstructor(c.reconstructor).reconstruct(frame)
    assert nm.image is frame and nm.contact_fraction == c.reconstructor.reconstruct(frame).contact_fraction
    with pytest.raises(ConfigError):
        RgbYawEstimator(c.estimator)  # a normal-map model


def test_scene_is_given_relative_to_the_tcp_by_field_name():
    from equitac_sdk.bench.closed_loop.features import scene_axes, scene_relative_to_tcp

    axes = scene_axes(("cup_a_x_m", "cup_a_y_m", "cup_b_x_m", "cup_b_y_m", "rim_z_m"))
    assert axes == (0, 1, 0, 1, 2)
    scene = np.array([0.5, 0.1, 0.4, -0.1, 0.09])
    rel = scene_relative_to_tcp(scene, [0.45, 0.0, 0.3], axes)
    np.testing.assert_allclose(rel, [0.05, 0.1, -0.05, -0.1, -0.21])
    assert scene[0] == 0.5
    with pytest.raises(InputError):
        scene_axes(("colour",))
    with pytest.raises(InputError):
        scene_relative_to_tcp(scene, [0, 0, 0], axes[:2])
