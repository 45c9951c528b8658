"""What `equitac bench angles` runs: the paper's protocol, its variants and two sizes of it.

The paper (Table I) trains the estimator per object on a single canonical
orientation with rotation augmentation, and tests it on 100 random
orientations that are the same for every variant; Table II trains on one
screw and tests on four unseen ones. This module writes that protocol down
as data (pydantic, units in the names) so the runner, the JSON and the docs
all read the same settings, and so a reduced schedule (the reference preset
on a 2-core CPU) is a visible, recorded choice rather than a hidden one.

Two protocols ship: FULL_PROTOCOL (the documented run, tens of minutes) and
QUICK_PROTOCOL (a CI smoke run of a few seconds: one object, a few frames,
tiny stand-in architectures; its errors mean nothing, its structure is the
full run's).
"""
from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from equitac_sdk.errors import ConfigError
from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS
from equitac_sdk.sim.objects import OBJECTS, TABLE_I_OBJECTS, TABLE_II_OBJECTS
from equitac_sdk.training.estimator_config import EstimatorArchitecture

InputSource = Literal["reconstructed_normals", "ground_truth_normals", "rgb"]


class VariantSpec(BaseModel):
    """One row of the tables: a learned model configuration or a non-learned baseline.

    kind "learned": trained with train_estimator, exported to ONNX, evaluated with OnnxYawEstimator.
    kind "baseline": estimation.baselines, referenced on the training object's first canonical frame.
    input: what the estimator sees at train and test time.
    paper_row: key of PAPER_TABLE_I_DEG this row reproduces (None: no paper counterpart).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str
    label: str
    kind: Literal["learned", "baseline"]
    input: InputSource
    preset: Literal["fast", "reference"] | None = None
    network: Literal["equivariant", "plain"] | None = None
    augment: bool | None = None
    baseline: Literal["principal_axis", "registration"] | None = None
    paper_row: str | None = None
    model_of: str | None = Field(default=None, description="Evaluate the model this learned variant trained "
                                                           "(same schedule and seed) instead of training one.")
    refine: bool = Field(default=False, description="Follow each estimate by estimation.refinement's "
                                                    "registration against the training object's canonical maps.")
    precision: Literal["fp32", "int8"] = Field(
        default="fp32", description="int8: the model_of model quantized (training.quantize_estimator), activations "
                                    "calibrated on the training object's canonical frames (never on test frames).")

    @model_validator(mode="after")
    def _check(self):
        if self.kind == "learned" and (self.preset is None or self.network is None or self.augment is None):
            raise ConfigError(f"learned variant {self.name!r} needs preset, network and augment; got "
                              f"{self.preset!r}, {self.network!r}, {self.augment!r}")
        if self.model_of is not None and (self.kind != "learned" or self.model_of == self.name):
            raise ConfigError(f"variant {self.name!r}: model_of needs a learned variant other than itself")
        if self.precision == "int8" and self.model_of is None:
            raise ConfigError(f"variant {self.name!r}: precision int8 quantizes another variant's model; expected "
                              "model_of")
        if self.kind == "baseline" and self.baseline is None:
            raise ConfigError(f"baseline variant {self.name!r} needs baseline='principal_axis' or 'registration'")
        return self


#: Every variant the benchmark knows, in table order.
VARIANTS: dict[str, VariantSpec] = {v.name: v for v in (
    VariantSpec(name="full_fast", label="Full model (fast)", kind="learned", input="reconstructed_normals",
                preset="fast", network="equivariant", augment=True, paper_row="full"),
    VariantSpec(name="full_fast_refined", label="Full model (fast) + refinement", kind="learned",
                input="reconstructed_normals", preset="fast", network="equivariant", augment=True,
                model_of="full_fast", refine=True),
    VariantSpec(name="full_fast_int8", label="Full model (fast), int8", kind="learned",
                input="reconstructed_normals", preset="fast", network="equivariant", augment=True,
                model_of="full_fast", precision="int8"),
    VariantSpec(name="full_reference", label="Full model (reference)", kind="learned",
                input="reconstructed_normals", preset="reference", network="equivariant", augment=True,
                paper_row="full"),
    VariantSpec(name="oracle_fast", label="Oracle: ground-truth normals (fast)", kind="learned",
                input="ground_truth_normals", preset="fast", network="equivariant", augment=True),
    VariantSpec(name="no_normal_map", label="No normal map (RGB)", kind="learned", input="rgb", preset="fast",
                network="equivariant", augment=True, paper_row="no_normal_map"),
    VariantSpec(name="no_equivariance", label="No equivariance", kind="learned", input="reconstructed_normals",
                preset="fast", network="plain", augment=True, paper_row="no_equivariance"),
    VariantSpec(name="no_augmentation", label="No data augmentation", kind="learned",
                input="reconstructed_normals", preset="fast", network="equivariant", augment=False,
                paper_row="no_augmentation"),
    VariantSpec(name="principal_axis", label="Baseline: principal axis", kind="baseline",
                input="reconstructed_normals", baseline="principal_axis"),
    VariantSpec(name="registration", label="Baseline: registration", kind="baseline",
                input="reconstructed_normals", baseline="registration"),
)}


class TrainSchedule(BaseModel):
    """Training length of one preset: epochs x steps_per_epoch batches of batch_size samples, Adam at lr.

    lr belongs to the schedule (its default, 3e-3, is the rate of every run before 2026-12-17), so
    that a change of EstimatorTrainConfig's default does not silently change the benchmark.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    epochs: int = Field(gt=0)
    steps_per_epoch: int = Field(gt=0)
    batch_size: int = Field(gt=0)
    lr: float = Field(default=3e-3, gt=0)

    @property
    def samples(self) -> int:
        """Augmented samples seen in training."""
        return self.epochs * self.steps_per_epoch * self.batch_size


class AngleProtocol(BaseModel):
    """Every setting of one benchmark run (recorded verbatim in the JSON).

    table_i_objects: trained and tested per object (Table I columns).
    table_ii_objects: the first is the training object, all are tested with its model (Table II columns).
    n_test_frames: random orientations per object (yaws uniform in [-pi/2, pi/2), re-rendered).
    reference_n_test_frames: the reference preset is evaluated on the first k of those only
        (~0.7 s a frame on one core); the other variants on all n_test_frames.
    fast_architecture / reference_architecture: None = the named preset; set for tiny stand-ins (quick).
    render_out_hw_px / render_hw_px: Taxim output size and internal render size (None = calibration size).
    train_threads: torch intra-op threads for training (1 on a shared machine).
    sweep_angles / reference_sweep_angles: angles of train_estimator's rotation self-check per training
        frame (0 skips it; on the reference preset it costs as much as evaluating 80 frames).
    latency_repeats / reference_latency_repeats: timed single-frame estimates per variant.
    qualitative_frames_per_object: test frames per object in the Fig. 4-style figure.
    contact_threshold_rgb_levels: contact-mask threshold matched to the simulated sensor's noise
        (equitac_sdk.sim.dataset.SIM_CONTACT_THRESHOLD_RGB_LEVELS); None keeps the real-data default.
    shift_max_mm: the shift column (issue 23): the test yaws re-rendered with the object slid uniformly on a
        disc of this radius (mm; part of it may leave the pad), estimated by shift_variant's model, alone and
        with the yaw registered with the shift (estimation.pad_shift, shift_yaw_window_deg); 0: no column.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: Literal["full", "quick"]
    table_i_objects: tuple[str, ...] = Field(min_length=1)
    table_i_variants: tuple[str, ...] = Field(min_length=1)
    table_ii_objects: tuple[str, ...] = Field(min_length=2)
    table_ii_variants: tuple[str, ...] = Field(min_length=1)
    n_canonical_frames: int = Field(default=5, gt=0)
    canonical_max_offset_mm: float = Field(default=0.3, ge=0)
    canonical_seed: int = Field(default=0, ge=0)
    n_test_frames: int = Field(default=100, gt=0)
    test_seed: int = Field(default=1, ge=0)
    test_max_offset_mm: float = Field(default=0.3, ge=0)
    noise_std: float = Field(default=2.0, ge=0)
    render_out_hw_px: tuple[int, int] = (240, 320)
    render_hw_px: tuple[int, int] | None = None
    fast_architecture: EstimatorArchitecture | None = None
    reference_architecture: EstimatorArchitecture | None = None
    fast_schedule: TrainSchedule
    reference_schedule: TrainSchedule
    reference_n_test_frames: int = Field(gt=0)
    training_seed: int = Field(default=0, ge=0)
    train_threads: int = Field(default=1, gt=0)
    sweep_angles: int = Field(default=16, ge=0)
    reference_sweep_angles: int = Field(default=0, ge=0)
    latency_repeats: int = Field(default=50, gt=0)
    reference_latency_repeats: int = Field(default=5, gt=0)
    qualitative_frames_per_object: int = Field(default=3, ge=1)
    contact_threshold_rgb_levels: float | None = Field(
        default=SIM_CONTACT_THRESHOLD_RGB_LEVELS, gt=0,
        description="reconstructor contact-mask threshold for the simulated sensor (None: the model's own)")
    shift_max_mm: float = Field(default=3.0, ge=0, le=6.0)
    shift_variant: str = "full_fast"
    shift_yaw_window_deg: float = Field(default=4.5, gt=0, le=20)

    @model_validator(mode="after")
    def _check(self):
        for name in (*self.table_i_objects, *self.table_ii_objects):
            if name not in OBJECTS:
                raise ConfigError(f"object {name!r} is not in the sim registry; expected one of {sorted(OBJECTS)}")
        for name in (*self.table_i_variants, *self.table_ii_variants):
            if name not in VARIANTS:
                raise ConfigError(f"variant {name!r} is unknown; expected one of {list(VARIANTS)}")
        if self.reference_n_test_frames > self.n_test_frames:
            raise ConfigError(f"reference_n_test_frames {self.reference_n_test_frames} exceeds n_test_frames "
                              f"{self.n_test_frames}; expected a subset of the test frames")
        if VARIANTS.get(self.shift_variant) is None or VARIANTS[self.shift_variant].input != "reconstructed_normals":
            raise ConfigError(f"shift_variant {self.shift_variant!r}: expected a variant on reconstructed normals")
        if self.qualitative_frames_per_object > self.reference_n_test_frames:
            raise ConfigError(f"qualitative_frames_per_object {self.qualitative_frames_per_object} exceeds "
                              f"reference_n_test_frames {self.reference_n_test_frames}; expected frames every "
                              "variant was evaluated on")
        return self

    @property
    def table_ii_training_object(self) -> str:
        return self.table_ii_objects[0]

    def n_test_frames_for(self, variant: str) -> int:
        """How many of the test frames this variant is evaluated on."""
        return self.reference_n_test_frames if VARIANTS[variant].preset == "reference" else self.n_test_frames

    def schedule_for(self, variant: str) -> TrainSchedule:
        return self.reference_schedule if VARIANTS[variant].preset == "reference" else self.fast_schedule

    def sweep_angles_for(self, variant: str) -> int:
        return self.reference_sweep_angles if VARIANTS[variant].preset == "reference" else self.sweep_angles

    def architecture_for(self, variant: str) -> EstimatorArchitecture | None:
        """Override architecture of a learned variant (None = its preset's)."""
        return self.reference_architecture if VARIANTS[variant].preset == "reference" else self.fast_architecture


TABLE_I_VARIANTS = ("full_fast", "full_fast_refined", "full_fast_int8", "full_reference", "oracle_fast", "no_normal_map", "no_equivariance",
                    "no_augmentation", "principal_axis", "registration")
TABLE_II_VARIANTS = ("full_fast", "full_fast_refined", "full_fast_int8", "full_reference", "oracle_fast", "principal_axis", "registration")

#: The documented run (docs/angle_tables.md). Every fast-preset variant trains with one shared
#: schedule, 10 x 20 x 16 at lr 3e-3 (3,200 samples; the loss has flattened by epoch 4): the
#: estimator's newer default (8 x 15 x 8 at 1e-2, `bench angles --fast-schedule default`) suits
#: the C8 network but not the plain-CNN ablation, which fails to train at that rate (28.1 deg
#: mean, docs/angle_tables.md), so the tables keep the schedule all rows train under. The
#: reference preset gets a short
#: schedule (72 samples) evaluated on 20 of the 100 test frames: at ~2.5 s a training sample and
#: ~0.75 s a test frame on one shared core, its default schedule (6,400 samples) would take 4-5
#: hours per object. Together that keeps the whole run at about half an hour on 2 cores.
FULL_PROTOCOL = AngleProtocol(
    mode="full",
    table_i_objects=TABLE_I_OBJECTS,
    table_i_variants=TABLE_I_VARIANTS,
    table_ii_objects=TABLE_II_OBJECTS,
    table_ii_variants=TABLE_II_VARIANTS,
    fast_schedule=TrainSchedule(epochs=10, steps_per_epoch=20, batch_size=16),
    reference_schedule=TrainSchedule(epochs=3, steps_per_epoch=6, batch_size=4),
    reference_n_test_frames=20,
)

#: CI smoke run: the structure of the full run at toy size (seconds, numbers meaningless).
QUICK_PROTOCOL = AngleProtocol(
    mode="quick",
    table_i_objects=("screw_train",),
    table_i_variants=TABLE_I_VARIANTS,
    table_ii_objects=TABLE_II_OBJECTS,
    table_ii_variants=TABLE_II_VARIANTS,
    n_canonical_frames=2,
    n_test_frames=6,
    render_hw_px=(240, 320),  # direct render: ~4x faster than the calibration's 480x640
    fast_architecture=EstimatorArchitecture(input_px=32, widths=(2, 4), kernel_px=(5, 3)),
    reference_architecture=EstimatorArchitecture(input_px=48, widths=(2, 4, 4), kernel_px=(5, 3, 3)),
    fast_schedule=TrainSchedule(epochs=2, steps_per_epoch=3, batch_size=4),
    reference_schedule=TrainSchedule(epochs=1, steps_per_epoch=2, batch_size=2),
    reference_n_test_frames=4,
    latency_repeats=5,
    reference_latency_repeats=2,
    qualitative_frames_per_object=2,
)
