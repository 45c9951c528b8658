"""ActionLayout: a base policy's raw actions -> ActionChunks -> corrected raw actions.

The one place where raw action arrays meet the corrector. For each batch
element b, the actions (m, D) become an ActionChunk (TCP poses) or a joint
chunk, `TactileCorrector.correct` (or `correct_joint_chunk`) runs with that
element's frame, and whenever the correction is not 0 (applied now, or held
from before under a refused frame) the pose / joint dims are rewritten, in a
copy of the same type, dtype and device. While it is 0 for every element the
input object itself is returned: bit for bit the base policy's output.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from equitac_sdk.adapters.action_layout.arrays import replace_rows, to_float64_numpy
from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.configuration import coerce_config
from equitac_sdk.correction.corrector import CorrectionResult, TactileCorrector
from equitac_sdk.correction.joint_space import correct_joint_chunk
from equitac_sdk.errors import ChunkError, ConfigError


@dataclass(frozen=True)
class ActionCorrectionReport:
    """What happened to one batch element's actions.

    applied: a new estimate was applied. The output carries the correction
        (correction.alpha_rad) whenever it is not 0, applied or held: a
        refused frame keeps the correction already applied (docs/frames.md).
    status: a CorrectionStatus value ("applied", "disabled", "no_frame",
        "stale_frame", "no_contact", "contact_implausible", "low_confidence")
        or "ik_refused" (joint space: the new correction failed the IK checks;
        the previous one is held).
    correction: the corrector's CorrectionResult.
    failed_steps: joint space only, chunk steps whose IK was refused.
    message: one line for a log.
    """

    applied: bool
    status: str
    correction: CorrectionResult | None
    failed_steps: tuple
    message: str



def _closest_rotvec(r_new: np.ndarray, r_base: np.ndarray) -> np.ndarray:
    """Per step, the rotation vector of the same rotation closest to the base's.

    r and r (1 - 2 pi / |r|) are the same rotation; near a half turn (a UR TCP
    pointing down has |r| ~ pi) a small yaw can flip the principal vector, and a
    policy or controller that interpolates would see a jump. (m, 3) rad.
    """
    norm = np.linalg.norm(r_new, axis=-1, keepdims=True)
    safe = np.where(norm > 1e-12, norm, 1.0)
    alt = r_new * (1.0 - 2.0 * np.pi / safe)
    use_alt = (np.linalg.norm(alt - r_base, axis=-1) < np.linalg.norm(r_new - r_base, axis=-1)) & (norm[:, 0] > 1e-12)
    return np.where(use_alt[:, None], alt, r_new)


class ActionLayout:
    """Reads and rewrites the pose (or joint) dims of raw action arrays.

    config: ActionLayoutConfig (or a dict of its fields).
    kinematics: a RobotKinematics (equitac_sdk.kinematics) for joint-space
        actions; its nq must equal config.n_joints. Unused for TCP poses.
    """

    def __init__(self, config: ActionLayoutConfig | dict | None = None, kinematics=None):
        self.config = coerce_config(config, ActionLayoutConfig, name="layout")
        self.kinematics = kinematics
        if self.config.action_space == "joint_positions":
            if kinematics is None:
                raise ConfigError("action_space 'joint_positions' needs a kinematics object "
                                  "(e.g. equitac_sdk.kinematics.RobotKinematics.ur5()) for FK -> correct -> IK")
            nq = getattr(kinematics, "nq", None)
            if nq != self.config.n_joints:
                raise ConfigError(f"kinematics has nq = {nq}; expected n_joints = {self.config.n_joints} "
                                  "as in the action layout")

    # -- reading -----------------------------------------------------------------------------
    def _check_width(self, a: np.ndarray, name: str) -> None:
        cfg = self.config
        d = a.shape[-1]
        if cfg.action_dim is not None and d != cfg.action_dim:
            raise ChunkError(f"{name} have width {d}; expected action_dim = {cfg.action_dim} as in the layout")
        if d < cfg.min_action_dim:
            raise ChunkError(f"{name} have width {d}; expected at least {cfg.min_action_dim} for "
                             f"{cfg.action_space} dims {cfg.corrected_slice.start}..{cfg.corrected_slice.stop - 1}"
                             + ("" if cfg.gripper_index is None else f" and gripper dim {cfg.gripper_index}"))

    def _gripper(self, a2: np.ndarray) -> np.ndarray:
        g = self.config.gripper_index
        return np.zeros(a2.shape[0]) if g is None else a2[:, g]

    def to_chunk(self, actions_2d) -> ActionChunk:
        """(m, D) actions (numpy or torch) -> ActionChunk of T_world_tcp (m, 4, 4), m.

        For joint-space layouts the poses come from forward kinematics.
        """
        a = to_float64_numpy(actions_2d)
        if a.ndim != 2 or a.shape[0] == 0:
            raise ChunkError(f"actions have shape {a.shape}; expected (m, D) with m >= 1")
        self._check_width(a, "actions")
        cfg, s = self.config, self.config.corrected_slice
        if cfg.action_space == "joint_positions":
            return ActionChunk.from_joint_positions(a[:, s], self.kinematics, self._gripper(a))
        poses = a[:, s].copy()
        if cfg.pose_format == "matrix":
            poses = poses.reshape(-1, 4, 4)
        if cfg.pose_format == "matrix":
            poses[:, :3, 3] *= cfg.position_unit_m
        else:
            poses[:, :3] *= cfg.position_unit_m
        return ActionChunk.from_array(poses, cfg.pose_format, self._gripper(a))

    def pose_values(self, chunk: ActionChunk, base: np.ndarray) -> np.ndarray:
        """Corrected chunk -> (m, width) values for the pose dims, in the base's units and conventions."""
        cfg = self.config
        values = chunk.to_array(cfg.pose_format)
        if cfg.pose_format == "matrix":
            values[:, :3, 3] /= cfg.position_unit_m
            return values.reshape(len(chunk), 16)
        values[:, :3] /= cfg.position_unit_m
        if cfg.pose_format in ("pos_quat_xyzw", "pos_quat_wxyz"):
            # q and -q are the same rotation: keep the hemisphere the base policy used.
            flip = np.sum(values[:, 3:7] * base[:, 3:7], axis=-1) < 0
            values[flip, 3:7] *= -1.0
        elif cfg.pose_format == "pos_axis_angle":
            values[:, 3:6] = _closest_rotvec(values[:, 3:6], base[:, 3:6])
        return values

    # -- correcting ----------------------------------------------------------------------------
    def correct_one(self, corrector: TactileCorrector, actions_2d: np.ndarray, frame):
        """Correct one element's (m, D) float64 actions (frame None: no frame, the correction is held).

        Returns (values (m, width) float64 for the corrected dims, or None if
        nothing is to be written -- no correction applied so far and none now --,
        ActionCorrectionReport).
        """
        s = self.config.corrected_slice
        base = actions_2d[:, s]
        if self.config.action_space == "joint_positions":
            res = correct_joint_chunk(corrector, self.kinematics, base, frame, q_current=base[0],
                                      gripper=self._gripper(actions_2d))
            report = ActionCorrectionReport(res.applied, res.status, res.correction, tuple(res.failed_steps),
                                            res.message)
            return (None if res.q is base else np.asarray(res.q, dtype=np.float64)), report
        chunk = self.to_chunk(actions_2d)
        result = corrector.correct(chunk, frame)
        report = ActionCorrectionReport(result.applied, result.status.value, result, (), result.message)
        if result.chunk is chunk:
            return None, report
        return self.pose_values(result.chunk, base), report

    def correct(self, actions, correctors, frames, *, per_step: bool = False):
        """Correct a base policy's output; returns (output, [ActionCorrectionReport per element]).

        actions: numpy array or torch tensor, never modified:
            per_step=False: (m, D) one chunk, or (B, m, D) a batch of chunks;
            per_step=True:  (D,) one action, or (B, D) one action per element
            (what select_action returns), each corrected as a 1-step chunk.
        correctors / frames: one per batch element (sequences of length B; a
            single corrector and frame for unbatched input).
        output: `actions` itself when no element was corrected (bit for bit
            the base policy's), else a new array/tensor of the same type,
            shape, dtype and device with only the pose / joint dims changed.
        """
        a = to_float64_numpy(actions)
        batched = a.ndim == (2 if per_step else 3)
        if a.ndim not in ((1, 2) if per_step else (2, 3)) or 0 in a.shape:
            want = "(D,) or (B, D)" if per_step else "(m, D) or (B, m, D)"
            raise ChunkError(f"actions have shape {a.shape}; expected {want} with no empty axis")
        self._check_width(a, "actions")
        shape3 = (a.shape[0] if batched else 1, 1 if per_step else a.shape[-2], a.shape[-1])
        a3 = a.reshape(shape3)
        correctors = list(correctors) if batched else [correctors]
        frames = list(frames) if batched else [frames]
        if len(correctors) != shape3[0] or len(frames) != shape3[0]:
            raise ConfigError(f"a batch of {shape3[0]} needs {shape3[0]} correctors and frames (one per robot / "
                              f"sensor); got {len(correctors)} correctors and {len(frames)} frames")
        rows, values, reports = [], [], []
        for b in range(shape3[0]):
            v, report = self.correct_one(correctors[b], a3[b], frames[b])
            reports.append(report)
            if v is not None:
                rows.append(b)
                values.append(v)
        if not rows:
            return actions, reports
        return replace_rows(actions, rows, self.config.corrected_slice, np.stack(values), shape3), reports
