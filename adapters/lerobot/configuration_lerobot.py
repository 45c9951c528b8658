"""LeRobotAdapterConfig: which actions to correct and where the tactile frame comes from."""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator

from equitac_sdk.configuration import EquitacConfig
from equitac_sdk.correction.settling import SettleConfig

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
        (where the measured TCP pose or joints sit in batch[state_key]) and
        "correction_reached" (default), the base policy gets T_tcp @
        Rot_z(-a) with a the correction the wrist has reached (joints: the
        joints of that pose, by IK); "correction_removed" uses the commanded
        alpha; "as_measured" passes the state through. state_layout None: the
        wrapper infers it where it can (see EquitacLeRobotPolicy) and warns
        once otherwise.
    tactile_view / tactile_view_key / tactile_view_input: what a
        tactile-conditioned base policy sees of the contact
        (equitac_sdk.adapters.tactile_view): "canonical" turns
        batch[tactile_view_key] (default: tactile_key), an RGB frame or a
        normal map, back by the current estimate about the pad centre; "raw"
        passes it through. The corrector always reads the raw frame.
    settle: while |alpha_t - alpha| is large, hold the base policy's progress
        (select_action repeats the last base action, predict_action_chunk
        returns the last base chunk, both re-corrected with the newest frame:
        the base policy is not called, so its queue and clock stand still),
        bounded by settle.max_settle_s (equitac_sdk.correction.settling).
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
        default=None, description="Where the measured TCP pose or joints sit in the state vector; None: inferred "
                                  "when the policy declares a state of the action's width, else the state is passed "
                                  "as is and the wrapper warns once (ProprioceptionWarning).")
    proprioception: Literal["correction_reached", "correction_removed", "as_measured"] = Field(
        default="correction_reached",
        description="What the base policy is shown of the TCP: the measured pose with the correction the wrist "
                    "has reached removed, with the commanded correction removed, or as measured "
                    "(equitac_sdk.adapters.proprioception).")
    state_key: str = Field(default="observation.state", description="Batch entry with the robot state (B, S).")
    tactile_view: Literal["raw", "canonical"] = Field(
        default="raw", description="'canonical': the base policy's tactile image turned back by the estimate.")
    tactile_view_key: str | None = Field(
        default=None, description="Batch entry of the base policy's tactile image (B, H, W, C) or (B, C, H, W); "
                                  "None: tactile_key.")
    tactile_view_input: Literal["rgb", "normals"] = Field(
        default="rgb", description="What tactile_view_key holds: 'rgb' frames (the contact and its shading are "
                                   "turned), or 'normals' maps in the sensor frame (grid and vectors turned).")
    settle: SettleConfig = Field(default_factory=SettleConfig,
                                 description="Hold the base policy's progress while a correction settles.")

    @model_validator(mode="after")
    def _tactile_view_has_a_key(self):
        if self.tactile_view == "canonical" and (self.tactile_view_key or self.tactile_key) is None:
            raise ValueError("tactile_view 'canonical' needs tactile_view_key (or tactile_key): the batch entry of "
                             "the base policy's tactile image")
        return self
