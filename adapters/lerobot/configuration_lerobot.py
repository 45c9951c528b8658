"""LeRobotAdapterConfig: which actions to correct and where the tactile frame comes from."""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field

from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig


class LeRobotAdapterConfig(EquitacConfig):
    """Settings of EquitacLeRobotPolicy.

    layout: which action dims are the TCP pose (or joints) and the gripper.
    tactile_key: batch entry with the tactile image, used when the wrapper
        has no frame source (LeRobot image convention (B, 3, H, W) in [0, 1]).
    tactile_timestamp_key: batch entry (B,) with capture times (monotonic s), or None.
    correct_select_action / correct_predict_action_chunk: which outputs are
        corrected (both by default; False passes that method through untouched).
    reuse_unchanged_frames: reconstruct and estimate a frame once, however many
        calls see it (equitac_sdk.correction.frame_memo); results are identical.
    state_layout / proprioception / state_key: what the base policy sees of
        the robot (equitac_sdk.adapters.proprioception). With state_layout
        (where the measured TCP pose sits in batch[state_key]) and
        "correction_removed", the base policy gets T_tcp @ Rot_z(-alpha): the
        pose without the correction EquiTac applied; None or "as_measured"
        passes the state through.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    layout: ActionLayoutConfig = Field(default_factory=ActionLayoutConfig)
    tactile_key: str | None = None
    tactile_timestamp_key: str | None = None
    correct_select_action: bool = True
    correct_predict_action_chunk: bool = True
    reuse_unchanged_frames: bool = Field(
        default=True, description="Skip reconstruct + estimate when a call sees the same pixels as the last one "
                                  "(control loop faster than the sensor); the results are identical.")
    state_layout: ActionLayoutConfig | None = Field(
        default=None, description="Where the measured TCP pose sits in the state vector; None: state passed as is.")
    proprioception: Literal["correction_removed", "as_measured"] = Field(
        default="correction_removed",
        description="Present the TCP pose with the correction removed (T_tcp @ Rot_z(-alpha)) or as measured.")
    state_key: str = Field(default="observation.state", description="Batch entry with the robot state (B, S).")
