"""What a wrapped base policy sees of the robot once EquiTac has turned the gripper.

The corrector sends T_world_tcp @ Rot_z(alpha): the TCP the robot reports is
turned about its own z axis. The base policy was trained on poses without that
turn (canonical grasp), so the measured pose is a state it never saw, and a
policy that predicts offsets from the pose it is shown would add the turn again
on every chunk. The wrapper therefore hands the base policy the measured pose
with the correction taken out, T_world_tcp @ Rot_z(-a): the pose the robot would
have without EquiTac. Which a (the modes):

- "correction_reached" (recommended): the correction the wrist has actually
  reached. The wrist trails the commanded alpha (a servo lags its target), so
  the measured orientation is looked up in the recent history of sent targets
  (`CorrectionHistory`: the first pose of every corrected chunk and the alpha
  it carried): the alpha of the sent target nearest to the measured
  orientation, interpolated with its neighbour, is the part of the correction
  the measured pose holds. Under any tracking delay this removes the turn and
  keeps the policy's own (lagging) motion, which is what its demonstrations show.
- "correction_removed": the commanded alpha (the corrector's current one).
  While the wrist lags, the lag shows as an orientation error of the size of
  alpha's last steps, and a policy predicting offsets writes it into its own
  commands.
- "as_measured": the state is passed through.

States: a TCP pose (action_space "tcp_pose", any pose format) or joint
positions (action_space "joint_positions": the joints the robot would have
without the correction, by Pinocchio FK -> remove the turn -> IK seeded at the
measured joints; needs the wrapper's kinematics). The translation mode
(correction.slip.SlipCorrector) also sends T_world_tcp @ Rot_z(a) @ Trans(-delta): its
commanded shift delta (TCP x, y, m) is taken out as well, T_measured @ Trans(delta) @
Rot_z(-a) (remove_shift_and_turn; the commanded shift: a wrist follows a few mm of
translation within a step, so there is no reached/commanded distinction worth keeping for
it). With a = 0 and no shift (nothing corrected
yet, corrector disabled) the batch object itself is returned: the base policy
sees exactly what it would see unwrapped. The input batch and its arrays /
tensors are never modified.
"""
from __future__ import annotations

from collections import deque

import numpy as np

from equitac_sdk.adapters.action_layout.arrays import replace_rows, to_float64_numpy
from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.adapters.action_layout.modeling_action_layout import ActionLayout
from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame
from equitac_sdk.correction.slip import apply_shift_in_tcp_frame
from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.geometry.se3 import rotation_angle

PROPRIOCEPTION_MODES = ("correction_reached", "correction_removed", "as_measured")
#: sent targets remembered per element (at 30 Hz: 0.4 s, far more than a servo's lag)
HISTORY_LENGTH = 12


def remove_correction(T_world_tcp, alpha_rad):
    """(..., 4, 4) measured T_world_tcp -> T_world_tcp @ Rot_z(-alpha): the pose without the correction.

    alpha_rad: scalar or (...,) rad. Position is unchanged. New array.
    """
    return apply_yaw_in_tcp_frame(T_world_tcp, -np.asarray(alpha_rad, dtype=np.float64))


def remove_shift_and_turn(T_world_tcp, alpha_rad, shift_m):
    """(..., 4, 4) measured T_world_tcp sent as T_i @ Rot_z(alpha) @ Trans(-shift) -> T_i (m, rad). New array.

    shift_m: (2,) TCP x, y (m), the SlipCorrector's commanded shift.
    """
    return remove_correction(apply_shift_in_tcp_frame(T_world_tcp, -np.asarray(shift_m, dtype=np.float64)),
                             alpha_rad)


def reached_alpha_rad(R_measured, R_sent, alpha_sent, default: float) -> float:
    """The part of the correction a measured orientation holds, from the history of sent targets.

    R_measured: (3, 3) measured TCP orientation. R_sent: (n, 3, 3) orientations
    sent, oldest first; alpha_sent: (n,) the alpha each carried (rad). The entry
    nearest R_measured and the nearer of its neighbours bound the measured
    orientation on the sent path; alpha is interpolated between them by the
    angles to each. Empty history: default.
    """
    alphas = np.asarray(alpha_sent, dtype=np.float64)
    if alphas.size == 0:
        return float(default)
    d = rotation_angle(np.asarray(R_sent), np.asarray(R_measured)[None])
    j = int(np.argmin(d))
    neighbours = [k for k in (j - 1, j + 1) if 0 <= k < len(d)]
    if not neighbours:
        return float(alphas[j])
    k = min(neighbours, key=lambda i: d[i])
    total = d[j] + d[k]
    if total < 1e-12:
        return float(alphas[j])
    f = d[j] / total
    return float(alphas[j] + f * (alphas[k] - alphas[j]))


class CorrectionHistory:
    """The last HISTORY_LENGTH sent targets of one batch element: orientation (3, 3) and the alpha it carried."""

    def __init__(self, length: int = HISTORY_LENGTH):
        self._items: deque = deque(maxlen=int(length))

    def clear(self) -> None:
        self._items.clear()

    def record(self, result) -> None:
        """Remember what a CorrectionResult sends next: its chunk's first pose and its alpha."""
        if result is None:
            return
        self._items.append((np.array(result.chunk.T_world_tcp[0, :3, :3]), float(result.alpha_rad)))

    def reached(self, R_measured, default: float) -> float:
        if not self._items:
            return float(default)
        R = np.stack([r for r, _ in self._items])
        a = np.array([alpha for _, alpha in self._items])
        return reached_alpha_rad(R_measured, R, a, default)


class StatePresenter:
    """Rewrites the TCP pose (or the joints) inside a batch's state entry (see module docstring).

    state_layout: where the pose / joints (and gripper) sit in the state vector (B, S).
    mode: one of PROPRIOCEPTION_MODES.
    state_key: the batch entry holding the state (LeRobot: "observation.state").
    kinematics: RobotKinematics, needed for joint-space states.
    """

    def __init__(self, state_layout: ActionLayoutConfig | dict | None, mode: str = "correction_reached",
                 state_key: str = "observation.state", kinematics=None):
        if mode not in PROPRIOCEPTION_MODES:
            raise ConfigError(f"proprioception mode {mode!r}; expected one of {PROPRIOCEPTION_MODES}")
        self.layout = None if state_layout is None else ActionLayout(state_layout, kinematics)
        self.mode, self.state_key = mode, state_key

    @property
    def active(self) -> bool:
        return self.layout is not None and self.mode != "as_measured"

    def present(self, batch, alphas_rad, histories=None, shifts_m=None):
        """batch (dict with state (B, S) or (S,)), one commanded alpha per element, (mode
        "correction_reached") one CorrectionHistory per element, and (translation mode) one commanded shift
        (2,) m or None per element -> the batch the base policy gets."""
        alphas = np.asarray(alphas_rad, dtype=np.float64).reshape(-1)
        shifts = [None] * len(alphas) if shifts_m is None else list(shifts_m)
        if len(shifts) != len(alphas):
            raise InputError(f"{len(shifts)} shifts for a batch of {len(alphas)}; expected one per batch element")
        for s in shifts:
            if s is not None and (np.shape(s) != (2,) or not np.all(np.isfinite(np.asarray(s, dtype=np.float64)))):
                raise InputError(f"a commanded shift is {s!r}; expected None or finite (x, y) in m, TCP frame")
        shifted = [s is not None and bool(np.any(np.asarray(s) != 0.0)) for s in shifts]
        layout = self.layout
        if layout is None or self.mode == "as_measured" or not (np.any(alphas != 0.0) or any(shifted)):
            return batch
        if not isinstance(batch, dict) or self.state_key not in batch:
            raise InputError(f"the batch has no {self.state_key!r} entry; expected the robot state there "
                             "(or set state_layout=None to pass proprioception through)")
        state = batch[self.state_key]
        s = to_float64_numpy(state, self.state_key)
        s2 = s if s.ndim == 2 else s[None]
        if s2.ndim != 2 or len(s2) != len(alphas):
            raise InputError(f"{self.state_key!r} has shape {s.shape}; expected (B, S) with B = {len(alphas)} "
                             "(one corrector per batch element)")
        if histories is not None and len(histories) != len(alphas):
            raise InputError(f"{len(histories)} correction histories for a batch of {len(alphas)}; expected one "
                             "per batch element")
        sl = layout.config.corrected_slice
        rows, values = [], []
        for b, alpha in enumerate(alphas):
            if alpha == 0.0 and not shifted[b]:
                continue
            step = layout.to_chunk(s2[b:b + 1])
            T = step.T_world_tcp
            if self.mode == "correction_reached" and histories is not None:
                alpha = histories[b].reached(T[0, :3, :3], alpha)
            unturned = remove_shift_and_turn(T, alpha, shifts[b]) if shifted[b] else remove_correction(T, alpha)
            rows.append(b)
            if layout.config.action_space == "joint_positions":
                values.append(self._joints_without(unturned[0], s2[b, sl])[None])
            else:
                values.append(layout.pose_values(step.with_poses(unturned), s2[b:b + 1, sl]))
        if not rows:
            return batch
        shape3 = (len(s2), 1, s2.shape[-1])
        new_state = replace_rows(state, rows, sl, np.stack(values), shape3)
        return {**batch, self.state_key: new_state}

    def _joints_without(self, T_world_tcp: np.ndarray, q_measured: np.ndarray) -> np.ndarray:
        """Joints (nq,) that put the TCP at T_world_tcp, seeded at the measured joints (the same branch)."""
        kin = self.layout.kinematics if self.layout is not None else None
        if kin is None:
            raise ConfigError("a joint-space state_layout needs the wrapper's kinematics (RobotKinematics) for FK / IK")
        res = kin.inverse_kinematics(T_world_tcp, q_measured, position_tol_m=1e-9, rotation_tol_rad=1e-9)
        if not res.success:
            raise InputError(f"joint-space proprioception: the pose without the correction has no IK solution "
                             f"near the measured joints ({res.message})")
        return np.asarray(res.q, dtype=np.float64)
