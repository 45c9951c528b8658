"""The tool centre point (TCP): where the tactile sensor sits on the gripper.

EquiTac corrects a pose by a rotation about the TCP z axis (T_world_tcp @ Rot_z),
so the TCP must be the centre of the GelSight sensor with z along the finger
(contact) normal, as the paper defines it. A wrong TCP turns the in-hand yaw
correction into a swing of the whole gripper about some other axis.

The TCP is a fixed offset T_parent_tcp from a frame of the robot model
(`parent_frame`, usually the flange `tool0`), given as a translation in metres
and URDF roll-pitch-yaw angles in radians, both expressed in the parent frame:
R = Rz(yaw) @ Ry(pitch) @ Rx(roll), the same convention as a URDF <origin>.
"""
from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
from pydantic import ConfigDict, Field, FiniteFloat
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.errors import ConfigError
from equitac_sdk.geometry import se3

# Nominal GelSight Mini centre on a Robotiq 2F-85 gripper (see TcpConfig).
_DEFAULT_TRANSLATION_M = (0.0, 0.0, 0.15)
_DEFAULT_RPY_RAD = (math.pi / 2, 0.0, 0.0)


class TcpConfig(EquitacConfig):
    """Where the TCP (sensor centre, z = finger normal) sits relative to a model frame.

    parent_frame: name of a frame of the robot model (URDF link or joint name).
    translation_m: (3,) position of the TCP origin in the parent frame, m.
    rpy_rad: (3,) URDF roll, pitch, yaw of the TCP axes in the parent frame, rad.

    The defaults assume a Robotiq 2F-85 on the UR flange whose fingers close
    along tool0's y axis, with a GelSight Mini as the pad of the finger on the
    -y side (its gel faces +y, its camera sits behind the gel at -y). The TCP
    lies on the flange axis between the pads (the paper's "centre of the
    gripper fingertips"), nominally 0.15 m out along tool0 z.
    TCP z is the finger normal oriented like the sensor frame's z (from the gel
    toward the sensor's camera, docs/frames.md), i.e. tool0 -y, so that
    CorrectorConfig.yaw_sign = +1 holds: rpy (pi/2, 0, 0) gives TCP x = tool0 x,
    TCP y = tool0 z (toward the fingertips), TCP z = tool0 -y. 0.15 m is a
    rounded nominal figure, not a measurement: measure your own mount (e.g. the
    UR pendant's TCP wizard) before running on a robot.

    `TcpConfig.identity()` puts the TCP on the flange (T_tool0_tcp = I), which is
    what a pose stream in UR tool0 coordinates needs. Invalid fields raise
    pydantic's ValidationError (a ValueError); `RobotKinematics` also accepts a
    plain mapping and reports it as ConfigError.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    parent_frame: str = Field(default="tool0", min_length=1)
    translation_m: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = _DEFAULT_TRANSLATION_M
    rpy_rad: tuple[FiniteFloat, FiniteFloat, FiniteFloat] = _DEFAULT_RPY_RAD

    @classmethod
    def identity(cls, parent_frame: str = "tool0") -> "TcpConfig":
        """TCP coincident with `parent_frame` (no offset, no rotation)."""
        return cls(parent_frame=parent_frame, translation_m=(0.0, 0.0, 0.0), rpy_rad=(0.0, 0.0, 0.0))

    @classmethod
    def robotiq_2f85_gelsight_mini(cls) -> "TcpConfig":
        """The documented default (nominal; measure your own mount)."""
        return cls()

    @classmethod
    def from_transform(cls, T_parent_tcp, parent_frame: str = "tool0") -> "TcpConfig":
        """Build from a measured (4, 4) rigid transform T_parent_tcp (m, rad).

        Raises RotationError / NonFiniteError if T_parent_tcp is not a rigid transform.
        """
        T = np.array(T_parent_tcp, dtype=np.float64)
        if T.shape != (4, 4):
            raise ConfigError(f"T_parent_tcp has shape {T.shape}; expected (4, 4)")
        se3.check_transforms("T_parent_tcp", T)
        rpy = pin.rpy.matrixToRpy(T[:3, :3])
        return cls(
            parent_frame=parent_frame,
            translation_m=(float(T[0, 3]), float(T[1, 3]), float(T[2, 3])),
            rpy_rad=(float(rpy[0]), float(rpy[1]), float(rpy[2])),
        )

    @property
    def T_parent_tcp(self) -> np.ndarray:
        """(4, 4) float64 new array: the TCP pose in the parent frame (m)."""
        R = pin.rpy.rpyToMatrix(*(float(v) for v in self.rpy_rad))
        return se3.homogeneous(np.asarray(R), np.asarray(self.translation_m, dtype=np.float64))
