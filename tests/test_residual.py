"""The paper's residual T_r = Rot_z(K_p (alpha_t - alpha)), right-multiplied in the gripper frame."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.correction.residual import (ProportionalResidual, apply_yaw_in_tcp_frame, clamp_increment,
                                             residual_angle, residual_transform)
from equitac_sdk.errors import ConfigError
from equitac_sdk.geometry import se3
from equitac_sdk.geometry.so2 import decode_double_angle, encode_double_angle

half = st.floats(-math.pi / 2, math.pi / 2, exclude_max=True)
gain = st.floats(0.01, 0.99)


def random_poses(seed, m=8):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(m, 4))
    R = se3.quat_xyzw_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    return se3.homogeneous(R, rng.normal(size=(m, 3)))


@given(half, gain)
def test_identity_when_target_equals_current(a, k):
    np.testing.assert_array_equal(residual_transform(a, a, k), np.eye(4))


@given(half, half, gain)
def test_residual_is_a_pure_rotation_about_z(at, a, k):
    T = residual_transform(at, a, k)
    angle = k * (at - a)
    np.testing.assert_allclose(T[:3, :3], se3.rot_z(angle), atol=1e-12)
    np.testing.assert_array_equal(T[:3, 3], 0.0)
    np.testing.assert_array_equal(T[2, :3], [0, 0, 1])


@given(half, half, half, gain)
def test_successive_residuals_compose_and_invert(at, a1, a2, k):
    T1, T2 = residual_transform(at, a1, k), residual_transform(at, a2, k)
    np.testing.assert_allclose(T1 @ T2, se3.transform_rot_z(k * (2 * at - a1 - a2)), atol=1e-12)
    np.testing.assert_allclose(T1 @ residual_transform(a1, at, k), np.eye(4), atol=1e-12)


@given(st.integers(0, 1000), half, half, gain)
@settings(max_examples=50)
def test_right_multiplication_keeps_position_and_orthonormality(seed, at, a, k):
    T = random_poses(seed)
    out = T @ residual_transform(at, a, k)
    np.testing.assert_allclose(out[:, :3, 3], T[:, :3, 3], atol=0)  # rotation about the TCP origin
    assert np.all(se3.rotation_error(out[:, :3, :3]) < 1e-12)
    # the TCP z axis (finger normal) does not move: only the in-hand yaw changes
    np.testing.assert_allclose(out[:, :3, 2], T[:, :3, 2], atol=1e-12)


@given(st.integers(0, 1000), st.floats(-3, 3), st.floats(-3, 3))
@settings(max_examples=50)
def test_apply_yaw_composes_and_inverts(seed, a, b):
    T = random_poses(seed)
    np.testing.assert_allclose(apply_yaw_in_tcp_frame(apply_yaw_in_tcp_frame(T, a), b),
                               apply_yaw_in_tcp_frame(T, a + b), atol=1e-12)
    np.testing.assert_allclose(apply_yaw_in_tcp_frame(apply_yaw_in_tcp_frame(T, a), -a), T, atol=1e-12)


def test_wrap_around_at_plus_minus_half_pi():
    # Targets just either side of +-pi/2 are the same axis for a pi-symmetric object;
    # the decoding keeps alpha_t in [-pi/2, pi/2), so corrections never point inwards.
    eps = 1e-6
    just_below = float(decode_double_angle(encode_double_angle(math.pi / 2 - eps)))
    just_above = float(decode_double_angle(encode_double_angle(math.pi / 2 + eps)))
    assert math.isclose(just_below, math.pi / 2 - eps, abs_tol=1e-9)
    assert math.isclose(just_above, -math.pi / 2 + eps, abs_tol=1e-9)
    for at in (just_below, just_above):
        assert abs(residual_angle(at, 0.0, 0.99)) < math.pi / 2


def test_gain_outside_zero_one_is_rejected():
    for k in (0.0, 1.0, -0.1, 1.5):
        with pytest.raises(ConfigError, match=r"\(0, 1\)"):
            residual_angle(0.1, 0.0, k)


@given(st.floats(-5, 5), st.floats(0.01, 1.0), st.floats(0.1, 10.0), st.one_of(st.none(), st.floats(0.0, 1.0)))
def test_clamp_never_exceeds_either_bound(inc, step, rate, dt):
    out, limited = clamp_increment(inc, step, rate, dt)
    assert abs(out) <= step + 1e-15
    if dt is not None:
        assert abs(out) <= rate * dt + 1e-15
    assert limited == (out != inc)
    assert out == 0.0 or math.copysign(1, out) == math.copysign(1, inc)


def test_proportional_update_converges_geometrically_to_the_target():
    policy = ProportionalResidual(k_p=0.5, max_step_rad=10.0, max_rate_rad_s=1e6)
    alpha, target = 0.0, 0.6
    for i in range(1, 8):
        inc, limited = policy.increment(target, alpha, 0.01)
        alpha += inc
        assert not limited
        assert math.isclose(target - alpha, target * 0.5 ** i, rel_tol=1e-12)
