"""SE(3) helpers: composition, inverse, conversions, and typed rejection of bad rotations."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.errors import NonFiniteError, RotationError
from equitac_sdk.geometry import se3

angle = st.floats(-10, 10, allow_nan=False)


def random_rotations(rng, n):
    q = rng.normal(size=(n, 4))
    return se3.quat_xyzw_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))


@given(angle, angle)
def test_rot_z_composes(a, b):
    np.testing.assert_allclose(se3.rot_z(a) @ se3.rot_z(b), se3.rot_z(a + b), atol=1e-12)


@given(st.integers(0, 10_000))
@settings(max_examples=50)
def test_transform_inverse(seed):
    rng = np.random.default_rng(seed)
    T = se3.homogeneous(random_rotations(rng, 5), rng.normal(size=(5, 3)))
    np.testing.assert_allclose(T @ se3.invert_transform(T), np.broadcast_to(np.eye(4), T.shape), atol=1e-12)


@given(st.integers(0, 10_000), angle)
@settings(max_examples=50)
def test_turning_about_local_z_is_right_multiplying_by_rot_z(seed, a):
    rng = np.random.default_rng(seed)
    T = se3.homogeneous(random_rotations(rng, 7), rng.normal(size=(7, 3)))
    before = T.copy()
    turned = se3.turn_about_local_z(T, a)
    np.testing.assert_allclose(turned, T @ se3.transform_rot_z(a), atol=1e-12)
    np.testing.assert_array_equal(T, before)  # a new array
    se3.check_transforms("turned", turned)


def test_conversions_round_trip_including_half_turns():
    rng = np.random.default_rng(0)
    R = random_rotations(rng, 500)
    # rotations by exactly pi and by ~0 are where naive formulas break
    axes = rng.normal(size=(50, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    R = np.concatenate([R, se3.axis_angle_to_matrix(axes * math.pi), se3.axis_angle_to_matrix(axes * 1e-13)])
    for there, back in [(se3.matrix_to_quat_xyzw, se3.quat_xyzw_to_matrix),
                        (se3.matrix_to_axis_angle, se3.axis_angle_to_matrix),
                        (se3.matrix_to_rot6d, se3.rot6d_to_matrix)]:
        np.testing.assert_allclose(back(there(R)), R, atol=1e-9)
    assert np.all(se3.matrix_to_quat_xyzw(R)[:, 3] >= 0)
    assert np.all(np.linalg.norm(se3.matrix_to_axis_angle(R), axis=1) <= math.pi + 1e-12)


def test_check_rotations_rejects_non_orthonormal_and_reflections():
    with pytest.raises(RotationError, match="not a rotation"):
        se3.check_rotations("R", np.diag([1.0, 1.0, 1.1]))
    with pytest.raises(RotationError, match="not a rotation"):
        se3.check_rotations("R", np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(NonFiniteError, match="NaN or Inf"):
        se3.check_rotations("R", np.full((3, 3), np.nan))
    bad = np.eye(4)
    bad[3, 0] = 1.0
    with pytest.raises(RotationError, match="bottom row"):
        se3.check_transforms("T", bad)


@given(st.floats(-3.1, 3.1), st.floats(0.0, 1.2), st.floats(-3.14, 3.14))
def test_twist_about_z_recovers_the_turn_about_the_normal_whatever_the_tilt(twist, tilt, tilt_axis_angle):
    """R = swing @ Rot_z(twist), swing a tilt about an axis in the xy plane: twist_about_z(R) = twist."""
    axis = np.array([np.cos(tilt_axis_angle), np.sin(tilt_axis_angle), 0.0])
    R = se3.axis_angle_to_matrix(tilt * axis) @ se3.rot_z(twist)
    assert abs(se3.twist_about_z(R) - twist) < 1e-9


@given(st.floats(-3.1, 3.1), st.integers(0, 10_000))
def test_rotation_angle_is_the_angle_of_the_relative_turn(angle, seed):
    R = se3.axis_angle_to_matrix(np.random.default_rng(seed).normal(size=3))
    assert abs(float(se3.rotation_angle(R, R @ se3.rot_z(angle))) - abs(angle)) < 1e-6
