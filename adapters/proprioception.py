"""What a wrapped base policy sees of the robot once EquiTac has turned the gripper.

The corrector sends T_world_tcp @ Rot_z(alpha): the TCP the robot reports is
turned by alpha about its own z axis. The base policy was trained on poses
without that turn (canonical grasp), so the measured pose is a state it never
saw. With `proprioception="correction_removed"` the wrapper hands the base
policy the measured pose with the correction taken out again,
T_world_tcp @ Rot_z(-alpha): the pose the robot would have without EquiTac,
i.e. the frame in which the base policy's own chunk lives. "as_measured"
passes the state through. Only TCP-pose states are supported; the pose sits
in the state vector as an action layout describes it (ActionLayoutConfig).

With alpha = 0 (nothing corrected yet, corrector disabled) the batch object
itself is returned: the base policy sees exactly what it would see unwrapped.
The input batch and its arrays / tensors are never modified.
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.adapters.action_layout.arrays import replace_rows, to_float64_numpy
from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.adapters.action_layout.modeling_action_layout import ActionLayout
from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame
from equitac_sdk.errors import ConfigError, InputError

PROPRIOCEPTION_MODES = ("correction_removed", "as_measured")


def remove_correction(T_world_tcp, alpha_rad):
    """(..., 4, 4) measured T_world_tcp -> T_world_tcp @ Rot_z(-alpha): the pose without the correction.

    alpha_rad: scalar or (...,) rad, the corrector's alpha when the pose was
    measured. Position is unchanged. New array.
    """
    return apply_yaw_in_tcp_frame(T_world_tcp, -np.asarray(alpha_rad, dtype=np.float64))


class StatePresenter:
    """Rewrites the TCP pose inside a batch's state entry (see module docstring).

    state_layout: where the pose (and gripper) sit in the state vector
        (B, S); only action_space "tcp_pose" is supported.
    mode: "correction_removed" or "as_measured".
    state_key: the batch entry holding the state (LeRobot: "observation.state").
    """

    def __init__(self, state_layout: ActionLayoutConfig | dict | None, mode: str = "correction_removed",
                 state_key: str = "observation.state"):
        if mode not in PROPRIOCEPTION_MODES:
            raise ConfigError(f"proprioception mode {mode!r}; expected one of {PROPRIOCEPTION_MODES}")
        self.layout = None if state_layout is None else ActionLayout(state_layout)
        if self.layout is not None and self.layout.config.action_space != "tcp_pose":
            raise ConfigError("state_layout must describe a TCP pose (action_space 'tcp_pose'); joint-space "
                              "states are passed to the base policy as measured")
        self.mode, self.state_key = mode, state_key

    @property
    def active(self) -> bool:
        return self.layout is not None and self.mode == "correction_removed"

    def present(self, batch, alphas_rad):
        """batch (dict with state (B, S) or (S,)) and one alpha per element -> the batch the base policy gets."""
        alphas = np.asarray(alphas_rad, dtype=np.float64).reshape(-1)
        if not self.active or not np.any(alphas != 0.0):
            return batch
        if not isinstance(batch, dict) or self.state_key not in batch:
            raise InputError(f"the batch has no {self.state_key!r} entry; expected the robot state there "
                             "(or set state_layout=None to pass proprioception through)")
        state = batch[self.state_key]
        s = to_float64_numpy(state, self.state_key)
        batched = s.ndim == 2
        s2 = s if batched else s[None]
        if s2.ndim != 2 or len(s2) != len(alphas):
            raise InputError(f"{self.state_key!r} has shape {s.shape}; expected (B, S) with B = {len(alphas)} "
                             "(one corrector per batch element)")
        rows, values = [], []
        for b, alpha in enumerate(alphas):
            if alpha == 0.0:
                continue
            step = self.layout.to_chunk(s2[b:b + 1])
            unturned = step.with_poses(remove_correction(step.T_world_tcp, alpha))
            rows.append(b)
            values.append(self.layout.pose_values(unturned, s2[b:b + 1, self.layout.config.corrected_slice]))
        shape3 = (len(s2), 1, s2.shape[-1])
        new_state = replace_rows(state, rows, self.layout.config.corrected_slice, np.stack(values), shape3)
        return {**batch, self.state_key: new_state}
