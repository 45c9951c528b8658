"""Action layouts: raw action vectors <-> ActionChunks, and same type / dtype / device out."""
from __future__ import annotations

import typing

import numpy as np
import pytest

from equitac_sdk.adapters.action_layout import ActionLayout, ActionLayoutConfig
from equitac_sdk.adapters.action_layout.arrays import is_torch_tensor, replace_rows, to_float64_numpy
from equitac_sdk.adapters.action_layout.configuration_action_layout import PoseFormat, pose_width
from equitac_sdk.chunk import POSE_FORMATS, ActionChunk
from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame
from equitac_sdk.errors import ChunkError, ConfigError
from equitac_sdk.geometry import se3

RNG = np.random.default_rng(7)


def random_poses(m, angle_max=3.0):
    axis = RNG.normal(size=(m, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    R = se3.axis_angle_to_matrix(axis * RNG.uniform(0.1, angle_max, (m, 1)))
    return se3.homogeneous(R, RNG.uniform(-0.5, 0.5, (m, 3)))


def test_layout_formats_are_the_chunk_formats():
    assert set(typing.get_args(PoseFormat)) == set(POSE_FORMATS)
    assert pose_width("matrix") == 16 and pose_width("pos_axis_angle") == 6 and pose_width("pos_rot6d") == 9


@pytest.mark.parametrize("fmt", sorted(POSE_FORMATS))
def test_every_pose_format_reads_into_the_same_chunk(fmt):
    T = random_poses(5)
    width = pose_width(fmt)
    poses = ActionChunk.from_matrices(T).to_array(fmt).reshape(5, width)
    gripper = RNG.uniform(0, 1, 5)
    actions = np.concatenate([RNG.normal(size=(5, 2)), poses, gripper[:, None]], axis=1)  # 2 extra dims first
    layout = ActionLayout({"pose_format": fmt, "pose_start_index": 2, "gripper_index": 2 + width})
    chunk = layout.to_chunk(actions)
    np.testing.assert_allclose(chunk.T_world_tcp, T, atol=1e-9)
    np.testing.assert_array_equal(chunk.gripper, gripper)


def test_position_units_are_converted_to_metres_and_back():
    T = random_poses(3)
    mm = ActionChunk.from_matrices(T).to_pos_axis_angle()
    mm[:, :3] *= 1000.0
    layout = ActionLayout(ActionLayoutConfig(position_unit_m=0.001, gripper_index=None))
    chunk = layout.to_chunk(mm)
    np.testing.assert_allclose(chunk.T_world_tcp[:, :3, 3], T[:, :3, 3], atol=1e-12)
    values = layout.pose_values(chunk, mm)
    np.testing.assert_allclose(values, mm, atol=1e-9)


def test_quaternion_outputs_keep_the_base_policys_hemisphere():
    T = random_poses(6)
    q = ActionChunk.from_matrices(T).to_array("pos_quat_xyzw")
    q[::2, 3:] *= -1.0  # the base uses both signs (w < 0 on some steps)
    layout = ActionLayout({"pose_format": "pos_quat_xyzw", "gripper_index": None})
    turned = ActionChunk.from_matrices(apply_yaw_in_tcp_frame(T, 0.05))
    values = layout.pose_values(turned, q)
    assert np.all(np.sum(values[:, 3:] * q[:, 3:], axis=1) > 0)
    np.testing.assert_allclose(ActionChunk.from_array(values, "pos_quat_xyzw").T_world_tcp,
                               turned.T_world_tcp, atol=1e-12)


def test_axis_angle_outputs_do_not_jump_at_the_half_turn():
    # Every UR TCP pose pointing straight down is a half turn, |r| = pi, where r and -r are the
    # same rotation: turning it about TCP z can make the principal rotation vector jump by 2 pi.
    layout = ActionLayout({"gripper_index": None})
    naive_jumps = 0
    for phi in np.linspace(-np.pi, np.pi, 37):
        for sign in (-1.0, 1.0):
            r = sign * np.pi * np.array([np.cos(phi), np.sin(phi), 0.0])
            base = np.concatenate([[0.4, 0.0, 0.2], r])[None]
            T = ActionChunk.from_pos_axis_angle(base).T_world_tcp
            turned = ActionChunk.from_matrices(apply_yaw_in_tcp_frame(T, 0.03))
            naive_jumps += np.linalg.norm(turned.to_pos_axis_angle()[0, 3:] - r) > 1.0
            values = layout.pose_values(turned, base)
            assert np.linalg.norm(values[0, 3:] - r) < 0.1, (r, values)
            np.testing.assert_allclose(ActionChunk.from_pos_axis_angle(values).T_world_tcp, turned.T_world_tcp,
                                       atol=1e-9)
    assert naive_jumps > 0  # the principal vector does jump for some of these poses


def test_layout_config_is_checked():
    with pytest.raises(ConfigError, match="gripper_index 3 lies inside the pose dims"):
        ActionLayout({"gripper_index": 3})
    with pytest.raises(ConfigError, match="action_dim 5 is too small"):
        ActionLayout({"action_dim": 5})
    with pytest.raises(ConfigError, match="pose_format"):
        ActionLayout({"pose_format": "euler_xyz"})
    with pytest.raises(ConfigError, match="needs a kinematics object"):
        ActionLayout(ActionLayoutConfig.ur5_joints())
    layout = ActionLayout(ActionLayoutConfig.ur_rtde())
    with pytest.raises(ChunkError, match="width 6; expected at least 7"):
        layout.to_chunk(np.zeros((4, 6)))
    with pytest.raises(ChunkError, match="dtype int64"):
        layout.to_chunk(np.zeros((4, 7), dtype=np.int64))
    with pytest.raises(ChunkError, match=r"expected \(m, D\) or \(B, m, D\)"):
        layout.correct(np.zeros(7), [], [])


def test_numpy_rows_are_replaced_in_a_copy_of_the_same_dtype():
    a = RNG.normal(size=(2, 3, 7)).astype(np.float32)
    before = a.copy()
    out = replace_rows(a, [1], slice(3, 6), np.ones((1, 3, 3)), (2, 3, 7))
    np.testing.assert_array_equal(a, before)  # the input is never modified
    assert out.dtype == np.float32 and out.shape == a.shape
    np.testing.assert_array_equal(out[0], a[0])
    np.testing.assert_array_equal(out[1, :, 3:6], 1.0)
    np.testing.assert_array_equal(out[1, :, [0, 1, 2, 6]], a[1, :, [0, 1, 2, 6]])


def test_torch_tensors_keep_dtype_and_device_even_when_not_contiguous():
    torch = pytest.importorskip("torch")
    for dtype in (torch.float32, torch.float64, torch.bfloat16):
        base = torch.randn(7, 2, 3, dtype=torch.float64).to(dtype).permute(1, 2, 0)  # (2, 3, 7), not contiguous
        assert not base.is_contiguous() and is_torch_tensor(base)
        before = base.clone()
        np.testing.assert_array_equal(to_float64_numpy(base), base.double().numpy())
        out = replace_rows(base, [0], slice(0, 3), np.full((1, 3, 3), 2.0), (2, 3, 7))
        assert out.dtype == dtype and out.device == base.device and out.shape == base.shape
        assert torch.equal(base, before)
        assert torch.equal(out[1], base[1]) and torch.equal(out[0, :, 3:], base[0, :, 3:])
        assert torch.all(out[0, :, :3] == 2.0)
    assert not is_torch_tensor(np.zeros(3))
