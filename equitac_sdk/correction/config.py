"""Typed configuration of the corrector (validated once, at construction)."""
from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field


class CorrectorConfig(BaseModel):
    """How tactile yaw estimates turn into chunk corrections, and when they are refused."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    enabled: bool = Field(True, description="False passes every chunk through unchanged (status DISABLED).")
    k_p: float = Field(0.5, gt=0.0, lt=1.0, description="Proportional gain K_p in (0, 1) of the paper's T_r.")
    reference_yaw_rad: float = Field(
        0.0, ge=-math.pi / 2, lt=math.pi / 2,
        description="Estimator output alpha_t (rad) that means 'object as in the demonstrations': "
                    "the label of the canonical training frames, 0 with the default training.",
    )
    yaw_sign: Literal[1, -1] = Field(
        1, description="+1 if the sensor z axis (out of the gel) is the TCP z axis, -1 if it points the "
                       "opposite way; maps the sensor-frame yaw to a rotation about TCP z.",
    )
    max_step_rad: float = Field(math.radians(10.0), gt=0.0, description="Largest change of the correction per call (rad).")
    max_rate_rad_s: float = Field(math.radians(120.0), gt=0.0, description="Largest rate of change of the correction (rad/s).")
    min_confidence: float = Field(0.5, ge=0.0, le=1.0, description="Estimates below this confidence are not applied.")
    min_contact_fraction: float = Field(
        0.005, ge=0.0, le=1.0, description="Fraction of pixels in contact below which the frame counts as no contact."
    )
    max_frame_age_s: float = Field(0.1, gt=0.0, description="Frames older than this (s, monotonic clock) are stale.")
