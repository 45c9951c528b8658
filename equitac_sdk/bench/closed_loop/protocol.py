"""What `equitac bench closed-loop` runs: the paper's manipulation protocol as data.

Table III: every task x condition x method, `episodes` seeded episodes per
cell, each policy trained on canonical demonstrations only (the paper's
counts: Draw 20, Flower 10, Straw 40, Pour 10). Table IV: EquiTac with the
normal-map estimator vs an estimator on raw tactile RGB, No Var. and Pert.
Sample efficiency (paper Fig. 6): FM w/T trained on 10 / 20 / 40 / 60
demonstrations that include reorientations vs EquiTac on 10 canonical ones,
Flower task. The proprioception study: EquiTac with the base policy seeing the
TCP pose with the correction removed (the adapters' default) vs as measured.

Two protocols ship: FULL_PROTOCOL (the documented run, 35 min on 2
cores) and QUICK_PROTOCOL (the CI smoke run: one task, two episodes, tiny
training; its success rates mean nothing, its structure is the full run's).
Seeds: episode i of a cell uses seed episode_seed + i, the same seeds for
every method, so methods meet the same initial yaws and pokes.
"""
from __future__ import annotations

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from equitac_sdk.errors import ConfigError

Task = Literal["draw", "flower", "straw", "pour"]
Condition = Literal["no_var", "var_init", "pert"]
Method = Literal["fm", "fm_tactile", "equitac", "equitac_rgb", "equitac_as_measured"]

TASKS: tuple[Task, ...] = ("draw", "flower", "straw", "pour")
CONDITIONS: tuple[Condition, ...] = ("no_var", "var_init", "pert")
CONDITION_LABELS = {"no_var": "No Var.", "var_init": "Var. Init.", "pert": "Pert."}
TASK_LABELS = {"draw": "Draw", "flower": "Flower", "straw": "Straw", "pour": "Pour"}
METHOD_LABELS = {
    "fm": "FM (scene state)",
    "fm_tactile": "FM w/T",
    "equitac": "EquiTac",
    "equitac_rgb": "EquiTac (RGB input)",
    "equitac_as_measured": "EquiTac, proprio. as measured",
}
#: the paper's demonstration counts (Table III header)
PAPER_DEMOS = {"draw": 20, "flower": 10, "straw": 40, "pour": 10}
DEMO_DISTURBANCE_M = {"draw": 0.002, "flower": 0.004, "straw": 0.004, "pour": 0.004}
EQUITAC_BASE: dict[str, Literal["fm", "fm_tactile"]] = {"draw": "fm", "flower": "fm", "straw": "fm_tactile", "pour": "fm"}


class PolicyTraining(BaseModel):
    """Flow-matching base policy: sizes and schedule (see FlowMatchingConfig)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    chunk_size: int = Field(default=16, ge=2, description="H, steps of dt_s per chunk")
    hidden_dim: int = Field(default=192, ge=8, description="velocity MLP width")
    n_layers: int = Field(default=3, ge=1, description="velocity MLP depth")
    n_euler_steps: int = Field(default=10, ge=1, description="Euler steps at sampling time")
    training_steps: int = Field(default=2000, ge=1, description="Adam steps")
    batch_size: int = Field(default=128, ge=1, description="minibatch of (observation, chunk) pairs")
    learning_rate: float = Field(default=2e-3, gt=0, description="Adam learning rate (cosine-decayed)")
    min_std: float = Field(default=0.01, ge=0.0,
                           description="normalisation std floor (FlowMatchingConfig.min_std): the TCP quaternion "
                                       "barely moves in canonical demonstrations (std ~1e-4)")
    orientation_min_std: float = Field(
        default=1.0, ge=0.0,
        description="std floor of the state's quaternion dims. The canonical demonstrations hold the orientation "
                    "fixed (std ~1e-4), so the network never learns what to do with it; while a correction turns "
                    "the wrist, the pose with the correction removed lags alpha by ~3 deg for 0.2 s, which at a "
                    "floor of 0.05 still failed 3-4 of 10 Flower Var. Init. episodes (10 / 10 with the orientation "
                    "input pinned to the demonstrated one). 1.0 scales such deviations to ~0.03: orientation is "
                    "as good as not an input, as it carries no information in these demonstrations")
    relative_dims: int = Field(
        default=8, ge=0, le=8,
        description="action dims predicted as offsets from the state (8: pose and gripper; 3, an absolute "
                    "orientation, failed No Var.: 0 / 6 Flower episodes vs 5 / 6)")
    tactile_feature_dim: int = Field(default=8, ge=1, description="FM w/T: PCA components of the tactile frame")
    sampling_noise_scale: float = Field(default=0.0, ge=0.0,
                                        description="x0 ~ N(0, (s sigma)^2 I) at sampling; 0 integrates from the mean")
    threads: int = Field(default=1, ge=1, description="torch threads while training and sampling")


class EstimatorTraining(BaseModel):
    """EquiTac's estimator: trained with `equitac train-estimator` on canonical frames of the task's object."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    canonical_frames: int = Field(default=5, ge=1, description="frames captured in the canonical grasp (paper: 5)")
    preset: Literal["fast", "reference"] = Field(default="fast", description="architecture preset")
    epochs: int = Field(default=8, ge=1, description="training epochs")
    steps_per_epoch: int = Field(default=15, ge=1, description="batches per epoch")
    batch_size: int = Field(default=16, ge=1, description="samples per batch (the documented runs' 16)")
    lr: float = Field(default=3e-3, gt=0, description="Adam learning rate (the documented runs' 3e-3)")
    reconstruct_hw_px: tuple[int, int] = Field(default=(240, 320), description="normal reconstruction size (H, W) px")


class SampleEfficiency(BaseModel):
    """Paper Fig. 6: FM w/T on growing demonstration sets with reorientations vs EquiTac on canonical ones."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    task: Task = "flower"
    demo_counts: tuple[int, ...] = Field(default=(10, 20, 40, 60), min_length=1,
                                         description="FM w/T training set sizes")
    demo_condition: Condition = Field(default="pert", description="condition the reorientation demos are collected in")
    eval_condition: Condition = Field(default="pert", description="condition of the evaluation episodes")
    equitac_demos: int = Field(default=10, ge=1, description="canonical demos EquiTac's base policy gets")


class ClosedLoopProtocol(BaseModel):
    """One closed-loop benchmark run (see module docstring)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    mode: Literal["full", "quick"]
    tasks: tuple[Task, ...] = Field(default=TASKS, min_length=1)
    conditions: tuple[Condition, ...] = Field(default=CONDITIONS, min_length=1)
    methods: tuple[Method, ...] = Field(default=("fm", "fm_tactile", "equitac"), min_length=1,
                                        description="Table III rows")
    episodes: int = Field(default=20, ge=1, description="seeded episodes per cell")
    episode_seed: int = Field(default=1000, description="seed of episode 0 of every cell")
    demo_seed: int = Field(default=0, description="seed of the demonstration collection")
    demos: dict[str, int] = Field(default_factory=lambda: dict(PAPER_DEMOS),
                                  description="canonical demonstrations per task")
    replan_every_steps: int = Field(default=3, ge=1, description="base policy period in env steps (3 x 1/30 s = 10 Hz)")
    equitac_base: dict[str, Literal["fm", "fm_tactile"]] = Field(
        default_factory=lambda: dict(EQUITAC_BASE),
        description="base policy EquiTac wraps, per task: FM, except Straw, whose straw is known only by touch "
                    "(the paper's base policy sees tactile images)")
    disturbance_m: dict[str, float] = Field(
        default_factory=lambda: dict(DEMO_DISTURBANCE_M),
        description="amplitude of the arm pushes the operator corrects while demonstrating (DART, "
                    "expert.Disturbance), m per task; 0 disables. Draw is smaller: a 3 mm push already takes the "
                    "brush off the 6 mm line in most demonstrations")
    policy: PolicyTraining = Field(default_factory=PolicyTraining)
    estimator: EstimatorTraining = Field(default_factory=EstimatorTraining)
    table_iv_conditions: tuple[Condition, ...] = Field(default=("no_var", "pert"),
                                                       description="EquiTac normal vs RGB input (empty: skip)")
    proprioception_conditions: tuple[Condition, ...] = Field(
        default=("var_init", "pert"), description="EquiTac with proprioception as measured (empty: skip)")
    sample_efficiency: SampleEfficiency | None = Field(default_factory=SampleEfficiency)
    training_seed: int = Field(default=0, description="seed of every training run")

    @model_validator(mode="after")
    def _check(self):
        missing = [t for t in self.tasks if t not in self.demos]
        if missing:
            raise ConfigError(f"no demonstration count for tasks {missing}; expected demos[task] for every task")
        return self

    def with_selection(self, tasks=None, episodes=None) -> "ClosedLoopProtocol":
        """The same protocol on a subset of tasks and / or another episode count (CLI --tasks / --episodes)."""
        update: dict[str, Any] = {}
        if tasks:
            bad = [t for t in tasks if t not in TASKS]
            if bad:
                raise ConfigError(f"unknown tasks {bad}; expected some of {list(TASKS)}")
            update["tasks"] = tuple(tasks)
            if self.sample_efficiency is not None and self.sample_efficiency.task not in tasks:
                update["sample_efficiency"] = None
        if episodes is not None:
            if episodes < 1:
                raise ConfigError(f"--episodes {episodes}; expected >= 1")
            update["episodes"] = int(episodes)
        return self.model_copy(update=update) if update else self


FULL_PROTOCOL = ClosedLoopProtocol(mode="full")

QUICK_PROTOCOL = ClosedLoopProtocol(
    mode="quick", tasks=("flower",), conditions=("pert",), episodes=2,
    policy=PolicyTraining(hidden_dim=64, n_layers=2, training_steps=150, batch_size=128, tactile_feature_dim=4),
    estimator=EstimatorTraining(canonical_frames=2, epochs=2, steps_per_epoch=3),
    table_iv_conditions=("pert",), proprioception_conditions=("pert",),
    sample_efficiency=SampleEfficiency(demo_counts=(2,), equitac_demos=2),
    demos={"draw": 2, "flower": 2, "straw": 2, "pour": 2},
)
