"""Wrap any callable base policy with EquiTac: numpy in, numpy out; joint space through the UR5 kinematics.

    python examples/generic_callable.py

Part 1: a scripted policy function returns UR / RTDE chunks (m, 7) float32
[x, y, z, rx, ry, rz, gripper]; EquitacCallablePolicy calls it the same way
and returns the same kind of array with only the rotation dims corrected.
Part 2: a policy emitting UR5 joint chunks (m, 7) [q0..q5, gripper] is
corrected through the kinematics (FK -> correct -> IK); a chunk whose IK
would leave the joint limits is reported and left unchanged.
Tactile frames: the Taxim-simulated GelSight holding the demo object at 20 deg.
"""
from __future__ import annotations

import argparse
import math

import numpy as np

from equitac_sdk import ActionChunk, TactileCorrector
from equitac_sdk.adapters.action_layout import ActionLayoutConfig
from equitac_sdk.adapters.generic import EquitacCallablePolicy, GenericAdapterConfig
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
from equitac_sdk.geometry import se3
from equitac_sdk.kinematics.robot import RobotKinematics
from equitac_sdk.kinematics.tcp import TcpConfig
from equitac_sdk.sim import DEMO_OBJECT


def scripted_policy(t_s: float, m: int = 8) -> np.ndarray:
    """A base policy: the next m UR poses of a slow line, brush tilted 30 deg, gripper closed."""
    p = np.array([0.40 + 0.02 * t_s, 0.0, 0.12]) + np.linspace(0, 0.01, m)[:, None] * np.array([1.0, 0.0, 0.0])
    r = np.broadcast_to([math.pi - math.radians(30.0), 0.0, 0.0], (m, 3))
    return np.concatenate([p, r, np.ones((m, 1))], axis=1).astype(np.float32)


def joint_policy(q_wrist3: float, m: int = 6) -> np.ndarray:
    """A base policy in joint space: UR5 q (rad) + gripper."""
    q = np.array([0.1, -1.4, 1.6, -1.8, -1.57, q_wrist3])[None] + np.linspace(0, 0.05, m)[:, None] * 0.2
    q[:, 5] = q_wrist3
    return np.concatenate([q, np.full((m, 1), 0.8)], axis=1)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--calls", type=int, default=8)
    args = ap.parse_args(argv)
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sensor = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw,
                                    "initial_yaw_rad": math.radians(20.0)})
    with sensor:
        background = sensor.capture_background_now()  # nothing on the gel: this sensor's own background
        sensor.read_after_change()

        def bundle_corrector():
            c = TactileCorrector.from_bundle()
            c.reconstructor.set_background(background)
            return c

        print("part 1: TCP poses (UR / RTDE), numpy float32")
        corrector = bundle_corrector()
        policy = EquitacCallablePolicy(scripted_policy, corrector, GenericAdapterConfig(layout=ActionLayoutConfig.ur_rtde()),
                                       frame_source=sensor)
        for k in range(args.calls):
            base = scripted_policy(0.1 * k)
            out = policy(0.1 * k)
            r = policy.last_reports[0]
            R_rel = (se3.axis_angle_to_matrix(base[:, 3:6].astype(np.float64)).transpose(0, 2, 1)
                     @ se3.axis_angle_to_matrix(out[:, 3:6].astype(np.float64)))
            turn = np.degrees(np.arccos(np.clip((np.trace(R_rel, axis1=1, axis2=2) - 1) / 2, -1, 1)).max())
            print(f"  call {k}: {type(out).__name__} {out.shape} {out.dtype} status={r.status:<14} "
                  f"alpha={math.degrees(corrector.alpha_rad):+6.2f} deg, poses turned by {turn:5.2f} deg, "
                  f"positions+gripper unchanged: {np.array_equal(out[:, [0, 1, 2, 6]], base[:, [0, 1, 2, 6]])}")
            sensor.read(1.0)

        print("part 2: UR5 joint positions through FK -> correct -> IK (TCP on the flange)")
        kin = RobotKinematics.ur5(TcpConfig.identity())
        layout = ActionLayoutConfig.ur5_joints()
        for label, q5 in (("mid-range wrist", 0.3), ("wrist 3 at its limit", None)):
            c = bundle_corrector()
            if q5 is None:  # put wrist 3 on the limit the correction would have to cross
                alpha = c.correct(ActionChunk.from_joint_positions(joint_policy(0.0)[:, :6], kin),
                                  sensor.latest(), commit=False).alpha_rad
                q5 = kin.upper_limits_rad[5] if alpha > 0 else kin.lower_limits_rad[5]
            base = joint_policy(q5)
            jp = EquitacCallablePolicy(lambda: base, c, GenericAdapterConfig(layout=layout),
                                       frame_source=sensor, kinematics=kin)
            out = jp()
            r = jp.last_reports[0]
            T_b, T_o = kin.forward_kinematics_batch(base[:, :6]), kin.forward_kinematics_batch(out[:, :6])
            yaw = np.degrees(np.arctan2(np.einsum("mi,mi->m", T_b[:, :3, 1], T_o[:, :3, 0]),
                                        np.einsum("mi,mi->m", T_b[:, :3, 0], T_o[:, :3, 0])))
            print(f"  {label}: status={r.status}, returned the input object: {out is base}, "
                  f"TCP turned about its z by {yaw.mean():+.2f} deg (alpha {math.degrees(c.alpha_rad):+.2f}), max position change "
                  f"{np.abs(T_o[:, :3, 3] - T_b[:, :3, 3]).max() * 1e3:.4f} mm; {r.message[:90]}")
            sensor.read(1.0)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
