"""Typed configuration of the corrector (validated once, at construction).

Every limit is finite and bounded: a NaN, an Inf or an absurd value (a 1-hour
frame age, a 10-turn step) is a ConfigError, never a silently accepted limit.
"""
from __future__ import annotations

import math
from typing import Literal

from pydantic import ConfigDict, Field

from equitac_sdk.configuration import EquitacConfig


class CorrectorConfig(EquitacConfig):
    """How tactile yaw estimates turn into chunk corrections, and when they are refused.

    Refusal contract (docs/frames.md): a frame that cannot be trusted keeps the
    correction already applied; after `hold_s` without a trusted frame,
    `on_hold_expired` says what happens to it.
    """

    model_config = ConfigDict(frozen=True)

    enabled: bool = Field(  # True/False only (EquitacConfig's rule for every bool field)
        default=True, description="False: the corrector is out of the loop; every chunk passes through unchanged "
                                  "(status DISABLED) and alpha stays 0.")
    k_p: float = Field(default=0.5, gt=0.0, lt=1.0, description="Proportional gain K_p in (0, 1) of the paper's T_r.")
    reference_yaw_rad: float = Field(
        default=0.0, ge=-math.pi / 2, lt=math.pi / 2,
        description="Estimator output alpha_t (rad) that means 'object as in the demonstrations': "
                    "the label of the canonical training frames, 0 with the default training.",
    )
    yaw_sign: Literal[1, -1] = Field(
        default=1, description="+1 if the sensor z axis (out of the gel) is the TCP z axis, -1 if it points the "
                               "opposite way; maps the sensor-frame yaw to a rotation about TCP z.",
    )
    max_step_rad: float = Field(default=math.radians(10.0), gt=0.0, le=math.pi / 2,
                                description="Largest change of the correction per call (rad, <= pi/2).")
    max_rate_rad_s: float = Field(default=math.radians(120.0), gt=0.0, le=4 * math.pi,
                                  description="Largest rate of change of the correction (rad/s, <= 4 pi).")
    min_confidence: float = Field(default=0.5, ge=0.0, le=1.0,
                                  description="Estimates below this confidence are not applied.")
    min_contact_fraction: float = Field(
        default=0.005, ge=0.0, le=1.0,
        description="Fraction of pixels in contact below which the frame counts as no contact.")
    max_contact_fraction: float = Field(
        default=0.7, gt=0.0, le=1.0,
        description="Fraction of pixels in contact above which the frame is implausible (a background of another "
                    "sensor, a wrong colour order, a covered or flooded gel): status CONTACT_IMPLAUSIBLE.")
    max_frame_age_s: float = Field(default=0.1, gt=0.0, le=10.0,
                                   description="Frames older than this (s, monotonic clock) are stale.")
    hold_s: float = Field(
        default=0.5, ge=0.0, le=3600.0,
        description="How long (s) the correction is held unchanged while no frame can be trusted (no contact, "
                    "stale, low confidence, ...), counted from the last applied frame.")
    on_hold_expired: Literal["hold", "decay", "reset"] = Field(
        default="decay",
        description="After hold_s without a trusted frame: 'hold' keeps the correction, 'decay' turns it back to 0 "
                    "within max_step_rad / max_rate_rad_s (no jump), 'reset' drops it to 0 at once (the one "
                    "documented jump, for grippers that release the object).")
