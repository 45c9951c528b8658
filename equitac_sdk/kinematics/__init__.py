"""Robot kinematics (Pinocchio): TCP frames, FK, IK, joint limits.

`RobotKinematics.ur5(tcp)` loads the shipped kinematic-only UR5 URDF; the TCP
(GelSight sensor centre, z = finger normal) is added as an explicit frame at
T_tool0_tcp from a `TcpConfig`. Poses are T_world_tcp (4, 4) in metres with
world = the URDF root (base_link); joints are in rad. IK is damped least squares
seeded from the current joints and reports failure in `IKResult` rather than
raising. Runtime dependencies: numpy, pinocchio, pydantic. See docs/kinematics.md.
"""
from equitac_sdk.kinematics.ik import IKResult, damped_least_squares_ik
from equitac_sdk.kinematics.robot import TCP_FRAME_NAME, RobotKinematics, ur5_urdf_text
from equitac_sdk.kinematics.tcp import TcpConfig

__all__ = [
    "IKResult",
    "RobotKinematics",
    "TCP_FRAME_NAME",
    "TcpConfig",
    "damped_least_squares_ik",
    "ur5_urdf_text",
]
