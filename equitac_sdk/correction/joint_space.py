"""Correcting joint-space chunks: FK -> correct -> IK, never sending a doubtful step.

A base policy that emits joint positions gets the same correction as a
Cartesian one: its chunk goes through forward kinematics to TCP poses, the
corrector rotates them about TCP z, and damped least-squares IK brings them
back, each step seeded from the previous one. Every IK solution is checked
before anything is sent: it converged, lies within the joint limits,
reproduces the corrected pose (FK of the solution), stays within
|alpha| + branch_margin_rad of the base chunk's own joints (a TCP-z rotation
turns the wrist by about alpha; anything else is another IK branch), and
moves from one step to the next as the base chunk does, within
max_joint_step_rad (a branch flip between two steps is a jump of the joints
that the base chunk does not make).

When the new correction fails those checks, the correction already applied
is held (the same contract as a refused frame, see TactileCorrector): the
base chunk turned by the previous alpha is solved and checked the same way,
and the corrector's state is not advanced. If even that cannot be solved, no
safe joint chunk exists and IKError is raised: the robot loop must stop
rather than snap the wrist back.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from pydantic import ConfigDict, Field

from equitac_sdk.chunk import ActionChunk, as_float64_array
from equitac_sdk.configuration import EquitacConfig, coerce_config
from equitac_sdk.correction.corrector import CorrectionResult, TactileCorrector
from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame
from equitac_sdk.errors import ChunkError, IKError, JointLimitError
from equitac_sdk.geometry import se3


class JointSpaceConfig(EquitacConfig):
    """Checks every IK solution passes before a corrected joint chunk is sent."""

    model_config = ConfigDict(frozen=True)

    max_joint_step_rad: float = Field(
        default=0.5, gt=0.0, le=2 * np.pi,
        description="Largest difference, for any joint, between the corrected chunk's step-to-step change and "
                    "the base chunk's own (step k-1 -> k), rad: more is an IK branch jump.")
    branch_margin_rad: float = Field(
        default=0.2, gt=0.0, le=2 * np.pi,
        description="A corrected step may differ from the base step by at most |alpha| + this, per joint (rad).")
    pose_tolerance_m: float = Field(default=1e-4, gt=0.0, le=0.01,
                                    description="FK of a solution must reach the corrected position within this (m).")
    rotation_tolerance_rad: float = Field(default=1e-3, gt=0.0, le=0.1,
                                          description="... and the corrected orientation within this (rad).")


@dataclass(frozen=True)
class JointCorrectionResult:
    """q: (m, nq) joint chunk to send, rad (the input object itself when alpha_rad is 0 and nothing applied).

    applied: the new correction is in q. status: "applied", the corrector's
    refusal status, "ik_refused" (the new correction failed the IK checks; the
    previous one is held). alpha_rad: the correction contained in q.
    correction: the Cartesian result. failed_steps: indices that failed the
    IK checks (of the new correction). ik_results: per step, of the chunk sent.
    """

    q: np.ndarray
    applied: bool
    correction: CorrectionResult
    failed_steps: tuple
    ik_results: tuple
    message: str
    status: str = "applied"
    alpha_rad: float = 0.0


def _as_joint_array(q, name: str, ndim: int) -> np.ndarray:
    """Joint positions in rad as float64 (the chunk module's numeric rule), shape-checked, finite."""
    a = as_float64_array(q, name)
    if a.ndim != ndim or 0 in a.shape:
        want = "(m, nq) with m >= 1" if ndim == 2 else "(nq,)"
        raise ChunkError(f"{name} has shape {a.shape}; expected {want} joint positions in rad")
    se3.check_finite(name, a)
    return a


def solve_checked(kinematics, T_world_tcp, q_base, q_current, alpha_rad: float, config: JointSpaceConfig):
    """IK of (m, 4, 4) targets with every check of the module docstring.

    Returns (q (m, nq), ik_results, failed (indices), reasons (str per failed index)).
    """
    q, ik = ActionChunk(T_world_tcp, np.zeros(len(T_world_tcp))).to_joint_positions(kinematics, q_current)
    T_reached = kinematics.forward_kinematics_batch(q)
    # step-to-step change beyond the base chunk's own change (step 0: bounded by the branch check below)
    excess = np.vstack([np.zeros((1, q.shape[1])), np.diff(q, axis=0) - np.diff(q_base, axis=0)])
    failed, reasons = [], []
    for i, r in enumerate(ik):
        why = None
        if not (r.success and r.within_limits):
            why = r.message
        else:
            dp = float(np.linalg.norm(T_reached[i, :3, 3] - T_world_tcp[i, :3, 3]))
            drot = float(se3.rotation_angle(T_reached[i, :3, :3], T_world_tcp[i, :3, :3]))
            step = float(np.max(np.abs(excess[i])))
            dev = float(np.max(np.abs(q[i] - q_base[i])))
            if dp > config.pose_tolerance_m or drot > config.rotation_tolerance_rad:
                why = f"solution misses the corrected pose by {dp * 1e3:.3f} mm / {np.degrees(drot):.3f} deg"
            elif step > config.max_joint_step_rad:
                why = (f"a joint moves {step:.3f} rad more than the base chunk does from step {i - 1} > "
                       f"max_joint_step_rad {config.max_joint_step_rad:.3f} (IK branch jump)")
            elif dev > abs(alpha_rad) + config.branch_margin_rad:
                why = (f"a joint differs {dev:.3f} rad from the base chunk > |alpha| + branch_margin_rad = "
                       f"{abs(alpha_rad) + config.branch_margin_rad:.3f} (another IK branch)")
        if why is not None:
            failed.append(i)
            reasons.append(f"step {i}: {why}")
    return q, tuple(ik), tuple(failed), reasons


def correct_joint_chunk(corrector: TactileCorrector, kinematics, q_chunk, tactile_frame, q_current,
                        gripper=None, config: JointSpaceConfig | dict | None = None) -> JointCorrectionResult:
    """Correct a joint-space chunk (m, nq) rad, seeding IK from q_current (nq,) rad.

    Raises JointLimitError for a base chunk outside the joint limits while a
    correction is applied (it cannot be turned safely), IKError when not even
    the held correction can be solved. Inputs are not modified.
    """
    cfg = coerce_config(config, JointSpaceConfig, name="joint-space config")
    q_base = _as_joint_array(q_chunk, "joint chunk", 2)
    q_now = _as_joint_array(q_current, "q_current", 1)
    if q_base.shape[1] != kinematics.nq or q_now.shape[0] != kinematics.nq:
        raise ChunkError(f"joint chunk {q_base.shape} / q_current {q_now.shape} do not match the robot's "
                         f"{kinematics.nq} joints; expected (m, {kinematics.nq}) and ({kinematics.nq},)")
    chunk = ActionChunk.from_joint_positions(q_base, kinematics, gripper)
    with corrector.lock:
        result = corrector.correct(chunk, tactile_frame, commit=False)
        alpha_prev = corrector.alpha_rad
        if result.alpha_rad == 0.0 and result.chunk is chunk:
            corrector.commit(result)
            return JointCorrectionResult(q_chunk, False, result, (), (), f"not corrected: {result.message}",
                                         result.status.value, 0.0)
        outside = [i for i in range(len(q_base)) if not kinematics.within_joint_limits(q_base[i])]
        if outside:
            if alpha_prev != 0.0:
                raise JointLimitError(f"base joint chunk steps {outside[:5]} lie outside the joint limits while a "
                                      f"correction of {np.degrees(alpha_prev):+.2f} deg is applied: no safe "
                                      "corrected chunk; expected a base chunk within the limits")
            return JointCorrectionResult(q_chunk, False, result, tuple(outside), (),
                                         f"base joint chunk steps {outside[:5]} lie outside the joint limits; "
                                         "not corrected, chunk unchanged", "ik_refused", 0.0)
        q_new, ik, failed, reasons = solve_checked(kinematics, result.chunk.T_world_tcp, q_base, q_now,
                                                   result.alpha_rad, cfg)
        if not failed:
            corrector.commit(result)
            msg = "applied" if result.applied else f"not corrected: {result.message}"
            return JointCorrectionResult(q_new, result.applied, result, (), ik, msg, result.status.value,
                                         result.alpha_rad)
        summary = f"IK refused {len(failed)} of {len(ik)} steps ({'; '.join(reasons[:3])})"
        if alpha_prev == 0.0:
            return JointCorrectionResult(q_chunk, False, result, failed, ik, f"{summary}; joint chunk unchanged",
                                         "ik_refused", 0.0)
        T_held = apply_yaw_in_tcp_frame(chunk.T_world_tcp, alpha_prev)
        q_held, ik_held, failed_held, reasons_held = solve_checked(kinematics, T_held, q_base, q_now, alpha_prev, cfg)
        if failed_held:
            raise IKError(f"{summary}; holding the previous correction ({np.degrees(alpha_prev):+.2f} deg) fails too "
                          f"({'; '.join(reasons_held[:2])}): no safe joint chunk, stop the robot loop")
        return JointCorrectionResult(q_held, False, result, failed, ik_held,
                                     f"{summary}; previous correction {np.degrees(alpha_prev):+.2f} deg held",
                                     "ik_refused", alpha_prev)
