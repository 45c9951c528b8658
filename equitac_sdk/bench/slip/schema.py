"""JSON schema of `equitac bench slip --json` (pydantic); `SlipReport.model_validate_json(text)` checks a file.

Every model forbids unknown keys, units are in the field names (_mm, _deg, _ms, _s), and SCHEMA_VERSION
changes whenever a field is renamed, removed or changes meaning (adding an optional field keeps it).
`python -m equitac_sdk.bench.slip.schema` prints the JSON Schema.
"""
from __future__ import annotations

import json
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from equitac_sdk.bench.angles.schema import LatencyStats  # one call on one frame, one thread (ms)
from equitac_sdk.bench.slip.protocol import SlipProtocol

SCHEMA_VERSION: Literal[1] = 1

_STRICT = ConfigDict(frozen=True, extra="forbid")


class TranslationStats(BaseModel):
    """Translation errors of one object's test frames, along the directions reported observable."""

    model_config = _STRICT

    n_directions: int = Field(gt=0, description="test frames x 2 (the contact's two principal axes per frame)")
    observable_share: float = Field(ge=0, le=1, description="share of the directions reported observable")
    error_mean_mm: float | None = Field(ge=0, description="mean |estimate - truth| along observable directions "
                                                          "(None: no direction observable)")
    error_p95_mm: float | None = Field(ge=0, description="95th percentile of the same")
    error_max_mm: float | None = Field(ge=0, description="largest of the same")
    vector_error_mean_mm: float | None = Field(
        ge=0, description="mean |d_estimate - d_true| (2-D) over frames with both directions observable (None: none)")
    unobserved_true_slip_mean_mm: float | None = Field(
        ge=0, description="mean |true slip component| along the directions reported unobservable (reported 0, "
                          "not corrected; None: every direction observable)")


class YawStats(BaseModel):
    """The yaw estimator's alpha_t on the test frames (mod pi), and the half the registration chose."""

    model_config = _STRICT

    error_mean_deg: float = Field(ge=0, le=90, description="mean |wrap_to_half_pi(alpha_t - true alpha_t)|")
    error_p95_deg: float = Field(ge=0, le=90, description="95th percentile")
    half_correct_share: float = Field(ge=0, le=1, description="share of frames whose full-circle yaw from the "
                                                              "registration is within 90 deg of the truth")
    registered_error_mean_deg: float | None = Field(
        default=None, ge=0, le=90, description="mean error of alpha_t registered with the shift "
                                               "(PadShiftEstimator.register_yaw); None: the protocol's pad_shift "
                                               "has no yaw search (yaw_window_deg 0)")
    registered_error_p95_deg: float | None = Field(default=None, ge=0, le=90, description="its 95th percentile")


class FrameRecord(BaseModel):
    """One test frame: the truth and what the pipeline reported."""

    model_config = _STRICT

    true_in_hand_yaw_deg: float = Field(description="rendered in-hand yaw, CCW about sensor z")
    true_shift_mm: tuple[float, float] = Field(description="rendered slip (x, y up), sensor frame")
    alpha_t_deg: float = Field(description="the yaw estimator's alpha_t")
    registered_alpha_t_deg: float | None = Field(default=None, description="alpha_t registered with the shift, "
                                                                           "which the shift was then estimated at")
    in_hand_yaw_deg: float = Field(description="the full-circle yaw whose half registered better")
    shift_sensor_mm: tuple[float, float] = Field(description="estimated slip, observable directions only")
    axes_deg: tuple[float, float] = Field(description="the contact's principal axes (major, minor), sensor frame")
    observable: tuple[bool, bool] = Field(description="per axis")
    axis_error_mm: tuple[float | None, float | None] = Field(
        description="|estimate - truth| along each axis (None: unobservable, not estimated)")
    match: float = Field(description="1 - E / P at the registration's peak (PadShift.match)")
    true_yaw_observable: tuple[bool, bool] = Field(description="per axis, with the true yaw instead of alpha_t")
    true_yaw_axis_error_mm: tuple[float | None, float | None] = Field(
        description="as axis_error_mm, with the true yaw")


class ObjectSlipResult(BaseModel):
    """One object of the table."""

    model_config = _STRICT

    object: str
    trained_on: str = Field(description="object whose canonical frames trained the yaw estimator")
    yaw_estimator: str = Field(description="ONNX file of the yaw estimator")
    n_frames: int = Field(gt=0)
    translation: TranslationStats = Field(description="with the estimator's yaw: the pipeline")
    translation_true_yaw: TranslationStats = Field(description="with the rendered yaw: the registration alone")
    yaw: YawStats
    latency_ms: LatencyStats = Field(description="PadShiftEstimator.estimate() per frame, timed during the run")
    frames: list[FrameRecord]


class MachineInfo(BaseModel):
    """Where the run happened, beyond report.environment()."""

    model_config = _STRICT

    cpu: str = Field(description="bench.report.machine_kind()")
    cpu_count: int
    load_average_start: list[float]
    load_average_end: list[float]


class SlipReport(BaseModel):
    """Top level of the JSON file."""

    model_config = _STRICT

    schema_version: Literal[1] = Field(description="bumped on any incompatible change")
    mode: Literal["full", "quick"]
    created_utc: str = Field(description="start of the run, ISO 8601")
    wall_s: float = Field(ge=0, description="whole run, rendering and training included")
    command: list[str]
    environment: dict[str, str] = Field(default_factory=dict, description="bench.report.environment() (write_json)")
    machine: MachineInfo
    protocol: SlipProtocol
    reconstructor_file: str
    objects: dict[str, ObjectSlipResult]
    table_i_error_mean_mm: float | None = Field(
        ge=0, description="mean over the Table I objects run of translation.error_mean_mm (None: none run)")
    aim_mean_error_mm: float = Field(description="issue 23's aim for table_i_error_mean_mm")
    aim_met: bool | None = Field(description="table_i_error_mean_mm <= aim (None: no Table I object run)")


if __name__ == "__main__":
    print(json.dumps(SlipReport.model_json_schema(), indent=2))
