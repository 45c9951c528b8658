"""JSON schema of `equitac bench closed-loop --json` (pydantic, versioned).

Same rules as the angle bench (equitac_sdk.bench.angles.schema): every model
forbids unknown keys, units are in the field names (_s, _rad, _deg, _m), and
SCHEMA_VERSION changes whenever a field is renamed, removed or changes
meaning. `ClosedLoopReport.model_validate_json(text)` checks a file.
Per-episode traces are sampled at the base policy's rate (every
`replan_every_steps` env steps) to keep files small.
"""
from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from equitac_sdk.bench.closed_loop.protocol import ClosedLoopProtocol, Condition, Method, Task

SCHEMA_VERSION = 2
#: version 2 (issue 19): the true metric (held object's world yaw error, the base policy's commanded
#: drift, traces of both), settling per episode, max_abs_world_yaw_error_deg renamed
#: max_abs_in_hand_residual_deg (it is |yaw + alpha|, what the corrector drives to zero), the
#: "proprioception" table generalised to "ablations", sample efficiency against operator lag.

_STRICT = ConfigDict(frozen=True, extra="forbid")


class EpisodeRecord(BaseModel):
    """One seeded episode of one method: outcome and traces."""

    model_config = _STRICT

    task: Task
    condition: Condition
    method: str = Field(description="method key (see ClosedLoopProtocol.methods; sample-efficiency runs add '@N')")
    episode: int = Field(ge=0, description="index within its cell")
    seed: int = Field(description="env.reset seed")
    success: bool
    failure_reason: str = Field(description="the env's reason ('' on success; 'time_limit' when truncated)")
    steps: int = Field(ge=0, description="env steps executed")
    sim_time_s: float = Field(ge=0, description="simulated time at the end")
    wall_s: float = Field(ge=0, description="wall time of the episode")
    final_task_error: float = Field(description="the task's error measure at the end (unit: docs per task)")
    initial_yaw_deg: float = Field(description="ground-truth in-hand yaw after reset")
    max_abs_yaw_deg: float = Field(ge=0, description="largest |in-hand yaw| during the episode")
    max_abs_in_hand_residual_deg: float = Field(
        ge=0, description="largest |in-hand yaw + alpha|: the corrector's own residual (it drives it to zero by "
                          "construction; not the object's world error)")
    max_abs_held_yaw_error_deg: float = Field(
        ge=0, description="largest |held object's world yaw - the demonstrations'| (sim state: the held body's "
                          "orientation against the canonical grasp's, Pour's planned tilt removed)")
    late_abs_held_yaw_error_deg: float = Field(
        ge=0, description="mean |held yaw error| over the second half of the episode: where the object sat while "
                          "the task was done")
    max_abs_base_drift_deg: float = Field(
        ge=0, description="largest |base policy's own commanded orientation - the demonstrations'| about TCP z")
    settle_holds: int = Field(ge=0, description="settling holds (the base chunk's progress held)")
    settled_s: float = Field(ge=0, description="total time held for settling (s)")
    settle_ended_at_bound: int = Field(ge=0, description="holds that ended at max_settle_s, not settled")
    statuses: dict[str, int] = Field(description="correction status -> count (empty for bare policies)")
    trace_time_s: list[float] = Field(description="sample times of the traces (s)")
    trace_yaw_rad: list[float] = Field(description="ground-truth in-hand yaw (rad)")
    trace_alpha_rad: list[float] = Field(description="correction alpha applied (rad; 0 for bare policies)")
    trace_task_error: list[float] = Field(description="the task's error measure")
    trace_held_yaw_error_rad: list[float] = Field(description="held object's world yaw error (rad, true metric)")
    trace_base_drift_rad: list[float] = Field(description="base policy's commanded orientation drift (rad)")
    trace_settling: list[bool] = Field(description="True while the base chunk's progress was held")
    max_abs_in_hand_shift_mm: float = Field(
        default=0.0, ge=0, description="largest |in-hand slide| of the object on the pad (sim state, mm)")
    late_abs_held_shift_error_mm: float = Field(
        default=0.0, ge=0, description="mean |in-hand slide - the corrector's commanded shift| over the second half "
                                       "of the episode (mm): how far from where the demonstrations held it the object "
                                       "sat in the world while the task was done (0 commanded for every method but "
                                       "EquiTac (slip + yaw))")
    slip_statuses: dict[str, int] = Field(default_factory=dict, description="the translation mode's status -> count "
                                          "over the per-step corrections (empty without it)")
    trace_shift_m: list[list[float]] = Field(default_factory=list, description="in-hand slide (TCP x, y, m)")
    trace_commanded_shift_m: list[list[float]] = Field(default_factory=list,
                                                       description="the commanded shift (TCP x, y, m; 0 without it)")


class CellResult(BaseModel):
    """Success over the seeded episodes of one (task, condition, method)."""

    model_config = _STRICT

    task: Task
    condition: Condition
    method: str
    n: int = Field(gt=0, description="episodes")
    successes: int = Field(ge=0)
    success_rate: float = Field(ge=0, le=1)
    wilson_low: float = Field(ge=0, le=1, description="Wilson 95 % interval, lower end")
    wilson_high: float = Field(ge=0, le=1, description="Wilson 95 % interval, upper end")
    failure_reasons: dict[str, int] = Field(description="failure reason -> episodes")
    paper_success_rate: float | None = Field(description="the paper's figure for this cell, None if none")
    mean_episode_wall_s: float = Field(ge=0)


class SampleEfficiencyPoint(BaseModel):
    """One point of the sample-efficiency figure."""

    model_config = _STRICT

    method: Method
    n_demos: int = Field(gt=0)
    demo_condition: Condition = Field(description="condition the training demonstrations were collected in")
    operator_lag_s: float | None = Field(
        description="FM w/T: the reorienting operator's reaction time (s); None for EquiTac")
    operator_error_deg: float | None = Field(
        description="FM w/T: the operator's yaw misjudgement, RMS (deg); None for EquiTac")
    cell: CellResult


class TrainingRecord(BaseModel):
    """One trained component."""

    model_config = _STRICT

    task: Task
    what: str = Field(description="'fm', 'fm_tactile', 'estimator_normals', 'estimator_rgb', 'fm_tactile@N'")
    n_demos: int | None = Field(description="demonstrations (policies)")
    n_frames: int | None = Field(description="canonical frames (estimators)")
    train_s: float = Field(ge=0, description="wall time")
    final_loss: float | None = Field(description="policies: mean loss of the last 100 steps")
    command: str | None = Field(description="estimators: the public CLI command that trained it")
    eval_mean_error_deg: float | None = Field(
        description="estimators: mean |alpha_t + yaw| on frames rendered at random in-hand yaws")


class MachineInfo(BaseModel):
    """Where it ran (timings are comparable only within one run)."""

    model_config = _STRICT

    cpu: str
    cores: int
    load_average_start: tuple[float, float, float]
    load_average_end: tuple[float, float, float]


class ClosedLoopReport(BaseModel):
    """Everything a run measured."""

    model_config = _STRICT

    schema_version: int = SCHEMA_VERSION
    mode: str
    protocol: ClosedLoopProtocol
    table_iii: list[CellResult]
    table_iv: list[CellResult]
    ablations: list[CellResult] = Field(description="EquiTac with one of its base-policy-view settings changed")
    sample_efficiency: list[SampleEfficiencyPoint]
    training: list[TrainingRecord]
    episodes: list[EpisodeRecord]
    env_notes: dict[str, str] = Field(description="per task: what the scene state holds, tolerances (from the env)")
    machine: MachineInfo
    wall_s: float = Field(ge=0)
    command: list[str]
    plots: list[str] = Field(default_factory=list, description="figures written (paths)")
    environment: dict = Field(default_factory=dict, description="package versions (added by write_json)")
