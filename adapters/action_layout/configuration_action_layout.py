"""ActionLayoutConfig: where the TCP pose (or the joints) and the gripper sit in an action vector.

A base policy emits action vectors of width D (the last axis). EquiTac only
needs to know which of those D numbers are the pose it corrects; every other
dimension (gripper, base velocity, extra arms) is passed through bit for bit.
"""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.chunk import POSE_FORMATS

#: Pose format names, as in equitac_sdk.chunk.POSE_FORMATS (a test checks they agree).
PoseFormat = Literal["matrix", "pos_quat_xyzw", "pos_quat_wxyz", "pos_axis_angle", "pos_rot6d"]


def pose_width(fmt: str) -> int:
    """Number of action dimensions a pose in `fmt` takes ("matrix": 16, row-major 4x4)."""
    width = 1
    for n in POSE_FORMATS[fmt]:
        width *= n
    return width


class ActionLayoutConfig(EquitacConfig):
    """Layout of one action vector (last axis of the base policy's output).

    action_space:
        "tcp_pose": dims [pose_start_index, pose_start_index + width) are a TCP
        pose T_world_tcp in `pose_format` (world = robot base frame, TCP =
        centre of the tactile pad, z = finger normal; see docs/frames.md).
        "joint_positions": dims [joint_start_index, joint_start_index + n_joints)
        are joint positions in rad; they are corrected through the kinematics
        (FK -> correct -> IK), and a step whose IK fails leaves the chunk unchanged.
    pose_format: one of equitac_sdk.chunk.POSE_FORMATS; UR / RTDE is
        "pos_axis_angle" ([x, y, z, rx, ry, rz]); "matrix" takes 16 dims, row-major.
    position_unit_m: metres per action unit of the position dims (1.0 for m,
        0.001 if the policy emits mm). Rotations are always rad (or unitless).
    gripper_index: dim of the gripper command (passed through untouched), or
        None if the action has none. Used only to fill ActionChunk.gripper.
    action_dim: expected D, or None to accept any D wide enough.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    action_space: Literal["tcp_pose", "joint_positions"] = Field(
        default="tcp_pose", description="'tcp_pose': the dims are a TCP pose T_world_tcp in pose_format; "
                                        "'joint_positions': joint positions (rad), corrected through FK -> IK.")
    pose_format: PoseFormat = "pos_axis_angle"
    pose_start_index: int = Field(default=0, ge=0, description="First action dim of the TCP pose.")
    position_unit_m: float = Field(default=1.0, gt=0.0, allow_inf_nan=False)
    joint_start_index: int = Field(default=0, ge=0, description="First action dim of the joint positions.")
    n_joints: int = Field(default=6, ge=1, description="Number of joint positions (the kinematics' nq).")
    gripper_index: int | None = Field(default=6, ge=0)
    action_dim: int | None = Field(default=None, ge=1)

    @property
    def corrected_slice(self) -> slice:
        """The action dims this layout may rewrite (the pose, or the joints)."""
        if self.action_space == "tcp_pose":
            return slice(self.pose_start_index, self.pose_start_index + pose_width(self.pose_format))
        return slice(self.joint_start_index, self.joint_start_index + self.n_joints)

    @property
    def min_action_dim(self) -> int:
        """Smallest action width D this layout fits in."""
        end = self.corrected_slice.stop
        return max(end, -1 if self.gripper_index is None else self.gripper_index + 1)

    @model_validator(mode="after")
    def _check_consistent(self):
        s = self.corrected_slice
        if self.gripper_index is not None and s.start <= self.gripper_index < s.stop:
            what = "pose" if self.action_space == "tcp_pose" else "joint"
            raise ValueError(f"gripper_index {self.gripper_index} lies inside the {what} dims [{s.start}, {s.stop}); "
                             "expected the gripper command in a dim of its own")
        if self.action_dim is not None and self.action_dim < self.min_action_dim:
            raise ValueError(f"action_dim {self.action_dim} is too small for this layout; expected >= {self.min_action_dim}")
        return self

    @classmethod
    def ur_rtde(cls, gripper_index: int | None = 6) -> "ActionLayoutConfig":
        """UR / RTDE TCP pose [x, y, z, rx, ry, rz] (m, rad) then the gripper: D = 7."""
        return cls(action_space="tcp_pose", pose_format="pos_axis_angle", pose_start_index=0,
                   gripper_index=gripper_index)

    @classmethod
    def ur5_joints(cls, gripper_index: int | None = 6) -> "ActionLayoutConfig":
        """UR5 joint positions q0..q5 (rad) then the gripper: D = 7."""
        return cls(action_space="joint_positions", joint_start_index=0, n_joints=6, gripper_index=gripper_index)
