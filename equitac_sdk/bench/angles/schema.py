"""JSON schema of `equitac bench angles --json` (pydantic), and its docs page.

Why a schema: the JSON is what later runs, plots and other projects read, so
its shape is a contract. Every model forbids unknown keys, units are in the
field names (_deg, _ms, _s, _px, _mm), and SCHEMA_VERSION changes whenever a
field is renamed, removed or changes meaning (adding an optional field keeps it).
`AnglesReport.model_validate_json(text)` checks a file.

docs/angles_schema.md is generated from these models:

    python -m equitac_sdk.bench.angles.schema > docs/angles_schema.md

and a test fails when the page and the models disagree.
"""
from __future__ import annotations

import types
import typing
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from equitac_sdk.bench.angles.protocol import (FULL_PROTOCOL, QUICK_PROTOCOL, VARIANTS, AngleProtocol,
                                              TrainSchedule, VariantSpec)
from equitac_sdk.training.estimator_config import EstimatorArchitecture

SCHEMA_VERSION: Literal[1] = 1

_STRICT = ConfigDict(frozen=True, extra="forbid")


class ErrorStats(BaseModel):
    """Absolute in-hand yaw errors of one variant on one object's test frames (deg, each in [0, 90])."""

    model_config = _STRICT

    n: int = Field(gt=0, description="test frames")
    mean_deg: float = Field(ge=0, le=90, description="mean absolute error (the paper's figure)")
    median_deg: float = Field(ge=0, le=90, description="median absolute error")
    p95_deg: float = Field(ge=0, le=90, description="95th percentile")
    max_deg: float = Field(ge=0, le=90, description="largest error")
    bias_deg: float | None = Field(default=None, ge=-90, le=90,
                                   description="mean signed error wrap_to_half_pi(alpha_t - true alpha_t) "
                                               "(systematic offset; None in files written before it existed)")


class LatencyStats(BaseModel):
    """Wall time of one call on one frame, one thread (ms)."""

    model_config = _STRICT

    n: int = Field(gt=0, description="timed calls (after warm-up)")
    p50_ms: float = Field(ge=0, description="median")
    p90_ms: float = Field(ge=0, description="90th percentile")
    p99_ms: float = Field(ge=0, description="99th percentile")
    mean_ms: float = Field(ge=0, description="mean")
    max_ms: float = Field(ge=0, description="slowest call")


class ObjectResult(BaseModel):
    """One variant on one test object: statistics and the per-frame values they come from."""

    model_config = _STRICT

    object: str = Field(description="test object (sim registry name)")
    trained_on: str = Field(description="object whose canonical frames trained (or referenced) the estimator")
    errors: ErrorStats = Field(description="error statistics over the test frames")
    mean_confidence: float = Field(ge=0, le=1, description="mean estimator confidence (0..1)")
    true_in_hand_yaw_deg: list[float] = Field(description="in-hand yaw theta of each test frame")
    predicted_alpha_t_deg: list[float] = Field(description="estimated target yaw alpha_t of each frame")
    error_deg: list[float] = Field(description="|wrap_to_half_pi(alpha_t - wrap_to_half_pi(-theta))| per frame")
    confidence: list[float] = Field(description="estimator confidence per frame")


class TrainingRecord(BaseModel):
    """One training run of a learned variant (one training object)."""

    model_config = _STRICT

    object: str = Field(description="training object")
    n_frames: int = Field(gt=0, description="canonical training frames")
    train_s: float = Field(ge=0, description="training wall time (train_estimator)")
    export_s: float = Field(ge=0, description="ONNX export wall time")
    final_loss: float = Field(description="mean loss of the last epoch")
    rotation_sweep_error_deg: float | None = Field(
        description="self-check: mean error on the training frames rotated to sweep_angles angles "
                    "(not a test set; None: skipped)")
    parameter_count: int = Field(gt=0, description="trainable parameters")
    model_file: str = Field(description="exported ONNX file name")


class VariantResult(BaseModel):
    """Everything measured for one table row."""

    model_config = _STRICT

    spec: VariantSpec = Field(description="the variant's definition (angles.protocol.VARIANTS)")
    architecture: EstimatorArchitecture | None = Field(description="network architecture (learned variants)")
    schedule: TrainSchedule | None = Field(description="training schedule (learned variants)")
    n_test_frames: int = Field(gt=0, description="test frames per object this variant was evaluated on")
    latency_ms: LatencyStats = Field(
        description="one estimate on one frame: preprocessing + onnxruntime (1 thread) + decode, or the baseline; "
                    "normal reconstruction excluded (see reconstructor.latency_ms)")
    training: dict[str, TrainingRecord] = Field(description="training runs by training object (empty: baseline)")
    train_s_total: float = Field(ge=0, description="sum of the training wall times")
    objects: dict[str, ObjectResult] = Field(description="results by test object")


class ReconstructionQuality(BaseModel):
    """Reconstructed vs ground-truth normals of one object's test frames (what the oracle row removes)."""

    model_config = _STRICT

    object: str = Field(description="test object")
    contact_normal_error_mean_deg: float = Field(ge=0, description="mean angle between normals, true contact")
    mask_iou: float = Field(ge=0, le=1, description="mean IoU of reconstructed vs true contact masks")


class ReconstructorInfo(BaseModel):
    """The normal reconstructor the full pipeline ran."""

    model_config = _STRICT

    model_file: str = Field(description="ONNX reconstructor path")
    calibration_id: str = Field(description="its calibration id")
    background: str = Field(description="which no-contact frame it subtracted")
    latency_ms: LatencyStats = Field(description="reconstruct() of one frame, onnxruntime 1 thread")
    quality: dict[str, ReconstructionQuality] = Field(description="by object")


class TableRow(BaseModel):
    """One printed row: the simulated mean error per column and the paper's (None: no counterpart)."""

    model_config = _STRICT

    variant: str = Field(description="key into AnglesReport.variants")
    label: str = Field(description="row label as printed")
    values_deg: dict[str, float] = Field(description="mean error by object (column)")
    mean_deg: float = Field(description="mean of values_deg")
    paper_values_deg: dict[str, float | None] = Field(description="the paper's figure by object, if any")
    paper_mean_deg: float | None = Field(description="the paper's mean column, if any")


class AngleTable(BaseModel):
    """Table I or Table II as printed."""

    model_config = _STRICT

    name: Literal["table_i", "table_ii"] = Field(description="which table")
    title: str = Field(description="printed title")
    objects: list[str] = Field(description="column objects, in order")
    column_labels: list[str] = Field(description="the paper's column names, in order")
    rows: list[TableRow] = Field(description="rows, in order")


class MachineInfo(BaseModel):
    """Where the run happened, beyond report.environment()."""

    model_config = _STRICT

    cpu_count: int = Field(description="os.cpu_count()")
    load_average_start: list[float] = Field(description="1/5/15 min load average at start")
    load_average_end: list[float] = Field(description="1/5/15 min load average at the end")
    torch: str = Field(description="torch version used for training")
    platform: str = Field(description="platform.platform()")


class ShiftRow(BaseModel):
    """One object of the shift column: the variant's model on the test yaws slid on the pad."""

    model_config = _STRICT

    object: str = Field(description="test object (sim registry name)")
    trained_on: str = Field(description="object whose canonical frames trained the model")
    n: int = Field(gt=0, description="slid test frames")
    in_place_mean_deg: float = Field(ge=0, le=90, description="the same model on the unslid test frames (Table I/II)")
    slid_mean_deg: float = Field(ge=0, le=90, description="mean absolute yaw error on the slid frames")
    slid_p95_deg: float = Field(ge=0, le=90, description="its 95th percentile")
    registered_mean_deg: float = Field(ge=0, le=90, description="with the yaw registered with the shift "
                                                                "(PadShiftEstimator.register_yaw)")
    registered_p95_deg: float = Field(ge=0, le=90, description="its 95th percentile")
    shift_error_mean_mm: float | None = Field(description="translation error on the directions reported observable "
                                                          "(PadShiftEstimator.estimate at the registered yaw); "
                                                          "None: none observable")
    observable_share: float = Field(ge=0, le=1, description="share of the contact's axes reported observable")
    slid_error_deg: list[float] = Field(description="per slid frame, the network's")
    registered_error_deg: list[float] = Field(description="per slid frame, registered")
    true_shift_mm: list[tuple[float, float]] = Field(description="per slid frame, the rendered slip (x, y up)")


class ShiftColumn(BaseModel):
    """The shift column (issue 23): yaw error with the object slid on the pad, per object."""

    model_config = _STRICT

    variant: str = Field(description="whose models (one per training object, as in Table I / II)")
    max_shift_mm: float = Field(gt=0, description="slips uniform in area on a disc of this radius")
    yaw_window_deg: float = Field(gt=0, description="register_yaw's search half-width")
    rows: dict[str, ShiftRow] = Field(description="by test object")


class AnglesReport(BaseModel):
    """Top level of the JSON file."""

    model_config = _STRICT

    schema_version: Literal[1] = Field(description="bumped on any incompatible change")
    mode: Literal["full", "quick"] = Field(description="which protocol ran")
    created_utc: str = Field(description="start of the run, ISO 8601")
    wall_s: float = Field(ge=0, description="whole run, rendering included")
    command: list[str] = Field(description="argv of the run")
    environment: dict[str, str] = Field(description="bench.report.environment()")
    machine: MachineInfo = Field(description="cores and load")
    protocol: AngleProtocol = Field(description="every setting of the run")
    reconstructor: ReconstructorInfo = Field(description="normal reconstruction used by the full pipeline")
    variants: dict[str, VariantResult] = Field(description="results by variant name")
    table_i: AngleTable = Field(description="Table I (per-object training)")
    table_ii: AngleTable = Field(description="Table II (trained on one screw, tested on unseen screws)")
    plots: list[str] = Field(description="PNG files written")
    shift_column: ShiftColumn | None = Field(default=None, description="yaw with the object slid on the pad "
                                                                       "(None: not run, or a file from before it)")


#: Models in the order the docs page lists them.
SCHEMA_MODELS = (AnglesReport, MachineInfo, ReconstructorInfo, ReconstructionQuality, VariantResult, VariantSpec,
                 TrainSchedule, TrainingRecord, ObjectResult, ErrorStats, LatencyStats, AngleTable, TableRow,
                 ShiftColumn, ShiftRow)


def _type_name(annotation) -> str:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if origin is Literal:
        return " \\| ".join(repr(a) for a in args)
    if origin in (typing.Union, types.UnionType):
        return " \\| ".join(_type_name(a) for a in args)
    if origin is not None:
        inner = ", ".join("..." if a is Ellipsis else _type_name(a) for a in args)
        return f"{getattr(origin, '__name__', str(origin))}[{inner}]"
    if annotation is type(None):
        return "None"
    return getattr(annotation, "__name__", str(annotation))


def _first_paragraph(doc: str | None) -> str:
    return " ".join((doc or "").strip().split("\n\n")[0].split())


def schema_markdown() -> str:
    """The docs page (docs/angles_schema.md), generated from the models above."""
    lines = [
        "# `equitac bench angles` JSON schema",
        "",
        "<!-- generated: python -m equitac_sdk.bench.angles.schema > docs/angles_schema.md -->",
        "",
        f"`schema_version` = **{SCHEMA_VERSION}**. Pydantic models in `equitac_sdk/bench/angles/schema.py`; "
        "validate a file with `AnglesReport.model_validate_json(text)`. Every model forbids unknown keys. "
        "The version changes whenever a field is renamed, removed or changes meaning.",
        "",
        "Variant names (keys of `variants`, `TableRow.variant`): "
        + ", ".join(f"`{n}`" for n in VARIANTS) + ".",
        "",
    ]
    for model in SCHEMA_MODELS:
        lines += [f"## {model.__name__}", "", _first_paragraph(model.__doc__), "",
                  "| field | type | meaning |", "|---|---|---|"]
        for name, info in model.model_fields.items():
            lines.append(f"| `{name}` | {_type_name(info.annotation)} | {info.description or ''} |")
        lines.append("")
    lines += ["## AngleProtocol", "", _first_paragraph(AngleProtocol.__doc__), "",
              "| field | type | full | quick |", "|---|---|---|---|"]
    for name, info in AngleProtocol.model_fields.items():
        full, quick = getattr(FULL_PROTOCOL, name), getattr(QUICK_PROTOCOL, name)
        lines.append(f"| `{name}` | {_type_name(info.annotation)} | {_value(full)} | {_value(quick)} |")
    lines.append("")
    return "\n".join(lines)


def _value(v) -> str:
    if isinstance(v, BaseModel):
        return ", ".join(f"{k}={_value(x)}" for k, x in v.model_dump().items())
    if isinstance(v, (tuple, list)):
        return "(" + ", ".join(_value(x) for x in v) + ")"
    return str(v)


if __name__ == "__main__":
    print(schema_markdown(), end="")
