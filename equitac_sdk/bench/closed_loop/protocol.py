"""What `equitac bench closed-loop` runs: the paper's manipulation protocol as data.

Table III: every task x condition x method, `episodes` seeded episodes per
cell, each policy trained on canonical demonstrations only (the paper's
counts: Draw 20, Flower 10, Straw 40, Pour 10). Table IV: EquiTac with the
normal-map estimator vs an estimator on raw tactile RGB, No Var. and Pert.
Sample efficiency (paper Fig. 6): FM w/T trained on 10 / 20 / 40 / 60
demonstrations that include reorientations vs EquiTac on 10 canonical ones,
Flower task, and FM w/T against the reorienting operator's reaction time. The
ablations: EquiTac with one of its base-policy-view settings changed (no
settling, the commanded instead of the reached correction removed from the
pose, the pose as measured, the raw tactile image for a tactile base policy).

Two protocols ship: FULL_PROTOCOL (the documented run, 35 min on 2
cores) and QUICK_PROTOCOL (the CI smoke run: one task, two episodes, tiny
training; its success rates mean nothing, its structure is the full run's).
Seeds: episode i of a cell uses seed episode_seed + i, the same seeds for
every method, so methods meet the same initial yaws and pokes.
"""
from __future__ import annotations

import typing

from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from equitac_sdk.errors import ConfigError

Task = Literal["draw", "flower", "straw", "pour", "draw_off_centre"]
Condition = Literal["no_var", "var_init", "pert", "slip", "slip_turn"]
Method = Literal["fm", "fm_tactile", "equitac", "equitac_slip", "equitac_rgb", "equitac_as_measured", "equitac_no_settle",
                 "equitac_commanded", "equitac_raw_tactile"]
#: EquiTac's ablations: each changes one of the wrapper's base-policy-view settings (LeRobotAdapterConfig)
ABLATIONS: tuple[Method, ...] = ("equitac_no_settle", "equitac_commanded", "equitac_as_measured",
                                 "equitac_raw_tactile")

TASKS: tuple[Task, ...] = ("draw", "flower", "straw", "pour")
#: every task --tasks takes: the paper's, and Draw off-centre (issue 23: an off-centre grasp, its turn off the TCP)
KNOWN_TASKS: tuple[Task, ...] = typing.get_args(Task)
CONDITIONS: tuple[Condition, ...] = ("no_var", "var_init", "pert")
#: issue 23's in-hand slip conditions (not in the paper): a slide of 2-6 mm along the pad, alone or with a poke
SLIP_CONDITIONS: tuple[Condition, ...] = ("slip", "slip_turn")
#: slid canonical frames in a run with slips: the network then reads a slid stem's yaw 1.4 / 1.7 deg off at 2 / 4 mm
#: (3.3 / 4.8 trained on centred frames only; 40 frames each), 1.21 deg at random yaws in place (1.01)
SLIP_SLID_FRAMES = 10
CONDITION_LABELS = {"no_var": "No Var.", "var_init": "Var. Init.", "pert": "Pert.", "slip": "Slip",
                    "slip_turn": "Slip + turn"}
TASK_LABELS = {"draw": "Draw", "flower": "Flower", "straw": "Straw", "pour": "Pour",
               "draw_off_centre": "DrawOff"}  # 7 characters: the tables align on it
METHOD_LABELS = {
    "fm": "FM (scene state)",
    "fm_tactile": "FM w/T",
    "equitac": "EquiTac",
    "equitac_slip": "EquiTac (slip + yaw)",
    "equitac_rgb": "EquiTac (RGB input)",
    "equitac_as_measured": "EquiTac, proprio. as measured",
    "equitac_no_settle": "EquiTac, no settling",
    "equitac_commanded": "EquiTac, commanded alpha removed",
    "equitac_raw_tactile": "EquiTac, raw tactile view",
}
#: human simple visual reaction time (s): 0.2-0.25 s in healthy adults (Woods et al. 2015, "Factors
#: influencing the latency of simple reaction time", Front. Hum. Neurosci. 9:131); a teleoperator also has
#: to judge the angle and move a SpaceMouse, so the default operator reacts after HUMAN_REACTION_S
HUMAN_REACTION_S = 0.25
#: the paper's demonstration counts (Table III header)
PAPER_DEMOS = {"draw": 20, "flower": 10, "straw": 40, "pour": 10}
DEMO_DISTURBANCE_M = {"draw": 0.002, "flower": 0.004, "straw": 0.004, "pour": 0.004}
EQUITAC_BASE: dict[str, Literal["fm", "fm_tactile"]] = {"draw": "fm", "flower": "fm", "straw": "fm_tactile", "pour": "fm"}
#: tasks beyond the paper's take another task's settings when selected (with_selection): Draw off-centre (issue 23's
#: off-centre grasp, whose in-hand turn pivots off the TCP) is Draw's
SETTINGS_OF = {"draw_off_centre": "draw"}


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
    tactile_min_std: float = Field(
        default=0.1, ge=0.0,
        description="FM w/T: std floor of the tactile features. In canonical demonstrations only the first "
                    "component varies (the object's identity: the two straws are 0.93 apart, std 0.40); the others "
                    "are sensor noise (std ~0.02), so a contact a few degrees off canonical (0.1 ~ 3 deg of raw turn, "
                    "or the residual of the tactile view) read as a 3-5 sigma input and sent the straw to the wrong "
                    "cup (2 of 10 Straw Var. Init. episodes with the view, 0 of 10 with the canonical frame itself)")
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
    slid_frames: int = Field(
        default=0, ge=0, description="further canonical-grasp frames captured with the object slid 1.5-5 mm along the "
                                     "pad in random directions (labelled yaw 0 like the others); a run with a slip "
                                     "condition takes SLIP_SLID_FRAMES for every EquiTac row")
    max_shift_px: int | None = Field(
        default=None, ge=0, description="train-estimator --max-shift-px (None: its default, 3 px = 0.44 mm). Not "
                                        "raised for the slip conditions: 41 px (6 mm) with 16 epochs read the slid "
                                        "stem better but every yaw worse (brush 1.71 deg against 0.58 at random yaws; "
                                        "Draw EquiTac 0.70 / 0.50 against 1.00 / 0.95 in Var. Init. / Pert.); "
                                        "EquiTac (slip + yaw) recentres the map instead (correction.slip)")


class SampleEfficiency(BaseModel):
    """Paper Fig. 6: FM w/T on growing demonstration sets with reorientations vs EquiTac on canonical ones."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    task: Task = "flower"
    demo_counts: tuple[int, ...] = Field(default=(10, 20, 40, 60), min_length=1,
                                         description="FM w/T training set sizes")
    demo_condition: Condition = Field(default="pert", description="condition the reorientation demos are collected in")
    eval_condition: Condition = Field(default="pert", description="condition of the evaluation episodes")
    equitac_demos: int = Field(default=10, ge=1, description="canonical demos EquiTac's base policy gets")
    operator_lag_s: float = Field(
        default=HUMAN_REACTION_S, gt=0, le=2.0,
        description="the reorienting operator's reaction time (s): a change of the in-hand yaw is seen this late "
                    "(human simple visual reaction time, protocol.HUMAN_REACTION_S)")
    operator_error_deg: float = Field(
        default=3.0, ge=0, le=20.0,
        description="RMS of the operator's misjudgement of the yaw (deg; drawn once per episode). An assumption, "
                    "not a measurement: a few degrees is what a person sees of a held object's turn")
    lag_curve_s: tuple[float, ...] = Field(
        default=(0.0, 0.15, 0.5), description="further operator lags (s) for the curve, at lag_curve_demos")
    lag_curve_demos: int = Field(default=20, ge=1, description="demonstrations per point of the lag curve")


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
    ablations: tuple[Method, ...] = Field(default=ABLATIONS, description="EquiTac ablation rows (empty: skip); "
                                          "equitac_raw_tactile runs only where EquiTac wraps FM w/T")
    ablation_conditions: tuple[Condition, ...] = Field(
        default=("var_init", "pert"), description="conditions of the ablation rows")
    sample_efficiency: SampleEfficiency | None = Field(default_factory=SampleEfficiency)
    training_seed: int = Field(default=0, description="seed of every training run")

    @model_validator(mode="after")
    def _check(self):
        missing = [t for t in self.tasks if t not in self.demos]
        if missing:
            raise ConfigError(f"no demonstration count for tasks {missing}; expected demos[task] for every task")
        return self

    def with_selection(self, tasks=None, episodes=None, episode_seed=None, methods=None,
                       extras: bool = True, conditions=None) -> "ClosedLoopProtocol":
        """The same protocol on a subset (CLI --tasks / --episodes / --episode-seed / --methods / --no-extras).

        episode_seed: other seeds (a check on seeds the protocol was not tuned on); methods: Table III
        rows; extras False: no Table IV, ablations or sample efficiency; conditions: Table III columns
        (the paper's three and issue 23's slip and slip_turn).
        """
        update: dict[str, Any] = {}
        if conditions:
            known_conditions = (*CONDITIONS, *SLIP_CONDITIONS)
            bad = [c for c in conditions if c not in known_conditions]
            if bad:
                raise ConfigError(f"unknown conditions {bad}; expected some of {list(known_conditions)}")
            update["conditions"] = tuple(dict.fromkeys(conditions))
            if any(c in SLIP_CONDITIONS for c in conditions) and self.estimator.slid_frames == 0:
                update["estimator"] = self.estimator.model_copy(update={"slid_frames": SLIP_SLID_FRAMES})

        if tasks:
            bad = [t for t in tasks if t not in KNOWN_TASKS]
            if bad:
                raise ConfigError(f"unknown tasks {bad}; expected some of {list(KNOWN_TASKS)}")
            update["tasks"] = tuple(tasks)
            for name in ("demos", "equitac_base", "disturbance_m"):  # a non-paper task: its model task's settings
                table = dict(getattr(self, name))
                for t in tasks:
                    if t not in table and SETTINGS_OF.get(t) in table:
                        table[t] = table[SETTINGS_OF[t]]
                if table != getattr(self, name):
                    update[name] = table
            if self.sample_efficiency is not None and self.sample_efficiency.task not in tasks:
                update["sample_efficiency"] = None
        if episodes is not None:
            if episodes < 1:
                raise ConfigError(f"--episodes {episodes}; expected >= 1")
            update["episodes"] = int(episodes)
        if episode_seed is not None:
            update["episode_seed"] = int(episode_seed)
        if methods:
            known = ("fm", "fm_tactile", "equitac", "equitac_slip", "equitac_rgb", *ABLATIONS)
            bad = [m for m in methods if m not in known]
            if bad:
                raise ConfigError(f"unknown methods {bad}; expected some of {list(known)}")
            update["methods"] = tuple(methods)
        if not extras:
            update.update(table_iv_conditions=(), ablations=(), sample_efficiency=None)
        return self.model_copy(update=update) if update else self


FULL_PROTOCOL = ClosedLoopProtocol(mode="full")

QUICK_PROTOCOL = ClosedLoopProtocol(
    mode="quick", tasks=("flower",), conditions=("pert", "slip"), episodes=2,
    methods=("fm", "fm_tactile", "equitac", "equitac_slip"),
    policy=PolicyTraining(hidden_dim=64, n_layers=2, training_steps=150, batch_size=128, tactile_feature_dim=4),
    estimator=EstimatorTraining(canonical_frames=2, epochs=2, steps_per_epoch=3),
    table_iv_conditions=("pert",), ablation_conditions=("pert",), ablations=("equitac_no_settle",),
    sample_efficiency=SampleEfficiency(demo_counts=(2,), equitac_demos=2, lag_curve_s=(0.5,), lag_curve_demos=2),
    demos={"draw": 2, "flower": 2, "straw": 2, "pour": 2},
)
