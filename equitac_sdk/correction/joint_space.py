"""Correcting joint-space chunks: FK -> correct -> IK, never sending a failed step.

A base policy that emits joint positions gets the same correction as a
Cartesian one: its chunk goes through forward kinematics to TCP poses, the
corrector rotates them about TCP z, and damped least-squares IK brings them
back, each step seeded from the previous one. If any step's IK fails or leaves
the joint limits, the joint chunk is returned unchanged, the corrector's state
is not advanced, and the failing steps are named.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from equitac_sdk.chunk import ActionChunk
from equitac_sdk.correction.corrector import CorrectionResult, TactileCorrector
from equitac_sdk.errors import ChunkError


@dataclass(frozen=True)
class JointCorrectionResult:
    """q: (m, nq) joint chunk to send (the input object itself when not applied).

    applied: the corrected joints are in q. correction: the Cartesian result.
    failed_steps: indices whose IK failed or left the limits. ik_results: per step.
    """

    q: np.ndarray
    applied: bool
    correction: CorrectionResult
    failed_steps: tuple
    ik_results: tuple
    message: str


def correct_joint_chunk(corrector: TactileCorrector, kinematics, q_chunk, tactile_frame, q_current,
                        gripper=None) -> JointCorrectionResult:
    """Correct a joint-space chunk (m, nq) rad, seeding IK from q_current (nq,) rad."""
    q_chunk_arr = np.asarray(q_chunk, dtype=np.float64)
    if q_chunk_arr.ndim != 2 or q_chunk_arr.shape[0] == 0:
        raise ChunkError(f"joint chunk has shape {q_chunk_arr.shape}; expected (m, nq) with m >= 1")
    chunk = ActionChunk.from_joint_positions(q_chunk_arr, kinematics, gripper)
    result = corrector.correct(chunk, tactile_frame, commit=False)
    if not result.applied:
        return JointCorrectionResult(q_chunk, False, result, (), (), f"not corrected: {result.message}")
    q_new, ik = result.chunk.to_joint_positions(kinematics, q_current)
    failed = tuple(i for i, r in enumerate(ik) if not (r.success and r.within_limits))
    if failed:
        reasons = "; ".join(f"step {i}: {ik[i].message}" for i in failed[:3])
        return JointCorrectionResult(q_chunk, False, result, failed, tuple(ik),
                                     f"IK refused {len(failed)} of {len(ik)} steps ({reasons}); joint chunk unchanged")
    corrector.commit(result)
    return JointCorrectionResult(q_new, True, result, (), tuple(ik), "applied")
