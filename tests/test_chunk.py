"""ActionChunk: every format round-trips losslessly, bad chunks raise typed errors, nothing aliases."""
import math

import numpy as np
import pytest

from equitac_sdk.chunk import POSE_FORMATS, ActionChunk
from equitac_sdk.errors import ChunkError, NonFiniteError, RotationError, UnknownFormatError
from equitac_sdk.geometry import se3


def random_chunk(seed=0, m=16):
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(m, 4))
    R = se3.quat_xyzw_to_matrix(q / np.linalg.norm(q, axis=1, keepdims=True))
    # include the hard cases: identity and half turns
    R[0] = np.eye(3)
    R[1] = se3.axis_angle_to_matrix(np.array([0.0, 0.0, math.pi]))
    R[2] = se3.axis_angle_to_matrix(np.array([1.0, 1.0, 0.0]) / math.sqrt(2) * math.pi)
    return ActionChunk(se3.homogeneous(R, rng.uniform(-1, 1, size=(m, 3))), rng.uniform(0, 1, size=m))


@pytest.mark.parametrize("fmt", sorted(POSE_FORMATS))
def test_every_format_round_trips_to_1e9(fmt):
    chunk = random_chunk()
    again = ActionChunk.from_array(chunk.to_array(fmt), fmt, chunk.gripper)
    np.testing.assert_allclose(again.T_world_tcp, chunk.T_world_tcp, atol=1e-9, rtol=0)
    # and format -> matrix -> format gives the same numbers (canonical forms: w >= 0, angle <= pi)
    np.testing.assert_allclose(again.to_array(fmt), chunk.to_array(fmt), atol=1e-9, rtol=0)


def test_named_constructors_match_the_generic_one():
    chunk = random_chunk(1)
    p, q = chunk.to_pos_quat("wxyz")
    assert ActionChunk.from_pos_quat(p, q, "wxyz").to_matrices() == pytest.approx(chunk.to_matrices(), abs=1e-9)
    p, q = chunk.to_pos_quat("xyzw")
    assert ActionChunk.from_pos_quat(p, q, "xyzw").to_matrices() == pytest.approx(chunk.to_matrices(), abs=1e-9)
    ur = chunk.to_pos_axis_angle()
    assert ActionChunk.from_pos_axis_angle(ur).to_matrices() == pytest.approx(chunk.to_matrices(), abs=1e-9)
    p, r6 = chunk.to_pos_rot6d()
    assert ActionChunk.from_pos_rot6d(p, r6).to_matrices() == pytest.approx(chunk.to_matrices(), abs=1e-9)


def test_quaternion_orders_are_not_confused():
    # 90 deg about z: xyzw = (0, 0, s, c)
    s = math.sqrt(0.5)
    c_xyzw = ActionChunk.from_pos_quat(np.zeros((1, 3)), np.array([[0, 0, s, s]]), "xyzw")
    np.testing.assert_allclose(c_xyzw.T_world_tcp[0, :3, :3], se3.rot_z(math.pi / 2), atol=1e-12)
    c_wxyz = ActionChunk.from_pos_quat(np.zeros((1, 3)), np.array([[s, 0, 0, s]]), "wxyz")
    np.testing.assert_allclose(c_wxyz.T_world_tcp[0, :3, :3], se3.rot_z(math.pi / 2), atol=1e-12)


def test_inputs_are_copied_and_outputs_are_read_only():
    T = random_chunk().to_matrices()
    g = np.ones(len(T))
    chunk = ActionChunk.from_matrices(T, g)
    T[0, 0, 3] += 1.0
    g[0] = 5.0
    assert chunk.T_world_tcp[0, 0, 3] != T[0, 0, 3] and chunk.gripper[0] == 1.0
    with pytest.raises(ValueError):
        chunk.T_world_tcp[0, 0, 3] = 0.0
    out = chunk.to_matrices()
    out[0, 0, 3] = 42.0
    assert chunk.T_world_tcp[0, 0, 3] != 42.0


def test_slicing_gives_the_remaining_steps():
    chunk = random_chunk(m=10)
    rest = chunk[4:]
    assert len(rest) == 6 and np.array_equal(rest.T_world_tcp, chunk.T_world_tcp[4:])
    assert np.array_equal(chunk[-1].T_world_tcp, chunk.T_world_tcp[-1:])


def test_bad_chunks_raise_typed_errors():
    good = random_chunk().to_matrices()
    with pytest.raises(ChunkError, match="m >= 1"):
        ActionChunk.from_matrices(np.zeros((0, 4, 4)))
    with pytest.raises(ChunkError, match=r"\(m, 6\)"):
        ActionChunk.from_pos_axis_angle(np.zeros((3, 7)))
    with pytest.raises(ChunkError, match="gripper"):
        ActionChunk.from_matrices(good, np.zeros(3))
    nan = good.copy()
    nan[3, 1, 3] = np.nan
    with pytest.raises(NonFiniteError, match="NaN"):
        ActionChunk.from_matrices(nan)
    skew = good.copy()
    skew[2, :3, :3] *= 1.01
    with pytest.raises(RotationError, match="not a rotation"):
        ActionChunk.from_matrices(skew)
    with pytest.raises(RotationError, match="unit quaternions"):
        ActionChunk.from_pos_quat(np.zeros((1, 3)), np.array([[0, 0, 0, 2.0]]))
    with pytest.raises(UnknownFormatError, match="expected one of"):
        ActionChunk.from_array(good, "euler_zyx")
    with pytest.raises(UnknownFormatError, match="xyzw"):
        ActionChunk.from_pos_quat(np.zeros((1, 3)), np.array([[0, 0, 0, 1.0]]), order="zyxw")
    with pytest.raises(NonFiniteError):
        ActionChunk.from_matrices(good, np.full(len(good), np.inf))


def test_joint_chunks_round_trip_through_real_ur5_kinematics():
    from equitac_sdk.kinematics import RobotKinematics

    kin = RobotKinematics.ur5()
    q0 = np.array([0.1, -1.8, 1.7, -1.5, -1.6, 0.2])
    q = q0 + np.linspace(0, 0.2, 12)[:, None] * np.array([1, 0.5, -0.5, 0.3, 0.2, -0.4])
    chunk = ActionChunk.from_joint_positions(q, kin)
    np.testing.assert_allclose(chunk.T_world_tcp[3], kin.forward_kinematics(q[3]), atol=1e-12)
    q_back, reports = chunk.to_joint_positions(kin, q0)
    assert all(r.success and r.within_limits for r in reports)
    # IK converges to 1e-7 m / rad (its tolerance), far inside the 1e-5 m / 1e-4 rad requirement
    np.testing.assert_allclose(ActionChunk.from_joint_positions(q_back, kin).T_world_tcp, chunk.T_world_tcp, atol=1e-6)
    np.testing.assert_allclose(q_back, q, atol=1e-6)  # same branch: seeded from the previous step


def test_a_chunk_turned_about_tcp_z_is_the_validated_product_and_read_only():
    chunk = random_chunk(3)
    turned = chunk.turned_about_tcp_z(0.3)
    expected = chunk.with_poses(chunk.T_world_tcp @ se3.transform_rot_z(0.3))
    np.testing.assert_allclose(turned.T_world_tcp, expected.T_world_tcp, atol=1e-12)
    np.testing.assert_array_equal(turned.gripper, chunk.gripper)
    assert not turned.T_world_tcp.flags.writeable and not turned.gripper.flags.writeable
    assert isinstance(turned, ActionChunk) and turned.T_world_tcp is not chunk.T_world_tcp
    se3.check_transforms("turned", turned.T_world_tcp)
