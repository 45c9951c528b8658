"""The paper's three evaluation conditions, with their ranges (stored in results).

no_var     the canonical in-hand yaw of the demonstrations, with small noise
var_init   an unseen initial in-hand yaw: |theta_0| uniform in the range, random sign
pert       canonical start, then a poke (a torque pulse on the in-hand hinge) during
           execution, sized to turn the object by |delta| uniform in the range, random sign,
           at a time uniform in the task's poke window (before its critical phase)
slip       canonical start, then a push (a force pulse on the in-hand slides, issue 23) that slides
           the object by |d| uniform in the range along the pad, in a uniformly random direction,
           at a time uniform in the poke window
slip_turn  canonical start, then the slip push and a poke together: the object slides and turns

Angles in deg in the config (readable in JSON), rad where the env uses them.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from equitac_sdk.errors import ConfigError

#: the paper's three conditions (Table III)
CONDITION_NAMES = ("no_var", "var_init", "pert")
#: the in-hand slip conditions (issue 23): not in the paper
SLIP_CONDITION_NAMES = ("slip", "slip_turn")
ALL_CONDITION_NAMES = CONDITION_NAMES + SLIP_CONDITION_NAMES


class ConditionConfig(BaseModel):
    """Ranges of one condition (deg, s)."""

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field(default="no_var", description="no_var, var_init, pert, slip or slip_turn")
    initial_yaw_noise_deg: float = Field(default=2.0, ge=0.0, description="no_var / pert: theta_0 uniform in +-this, deg")
    initial_yaw_abs_range_deg: tuple[float, float] = Field(
        default=(15.0, 40.0), description="var_init: |theta_0| uniform in this range, random sign, deg")
    poke_yaw_abs_range_deg: tuple[float, float] = Field(
        default=(15.0, 35.0), description="pert: the poke is sized to turn the object by |delta| in this range, deg")
    poke_torque_friction_multiple: float = Field(
        default=2.0, gt=1.0, description="pert: the poke torque as a multiple of the hinge's dry friction")
    poke_push_fraction: float = Field(
        default=0.65, gt=0.0, le=1.0,
        description="pert: the torque acts until the object has turned this fraction of |delta|, then it coasts "
                    "(calibrated so that the realised turn matches |delta|, EquitacTaskEnv._poke_torque)")
    poke_max_push_s: float = Field(default=0.3, gt=0.0, description="pert: longest push, s")
    slip_abs_range_mm: tuple[float, float] = Field(
        default=(2.0, 6.0), description="slip / slip_turn: the push is sized to slide the object by |d| in this "
                                        "range along the pad, mm")
    slip_force_friction_multiple: float = Field(
        default=2.0, gt=1.0, description="slip: the push force as a multiple of the slides' dry friction")
    slip_push_fraction: float = Field(
        default=0.8, gt=0.0, le=1.0,
        description="slip: the force acts until the object has slid this fraction of |d|, then it coasts "
                    "(EquitacTaskEnv._slip_force; calibrated: realised / intended |d| 1.03 on Flower, 1.00 on Pour over "
                    "12 seeds; the realised slide is measured and recorded)")
    slip_max_push_s: float = Field(default=0.2, gt=0.0, description="slip: longest push, s")


def condition_config(name: str, **overrides) -> ConditionConfig:
    """The config of a named condition (ranges can be overridden for studies)."""
    if name not in ALL_CONDITION_NAMES:
        raise ConfigError(f"condition {name!r} is unknown; expected one of {ALL_CONDITION_NAMES}")
    try:
        return ConditionConfig(name=name, **overrides)
    except (ValidationError, TypeError) as exc:
        raise ConfigError(f"invalid condition options {overrides}: {exc}") from exc


def initial_yaw_rad(cfg: ConditionConfig, rng: np.random.Generator) -> float:
    """theta_0 (rad) for one episode."""
    if cfg.name == "var_init":
        lo, hi = cfg.initial_yaw_abs_range_deg
        return math.radians(float(rng.uniform(lo, hi)) * (1.0 if rng.random() < 0.5 else -1.0))
    n = cfg.initial_yaw_noise_deg
    return math.radians(float(rng.uniform(-n, n)))


def poke_plan(cfg: ConditionConfig, window_s: tuple[float, float], rng: np.random.Generator):
    """(start time s, intended yaw change rad) of the poke, or None outside pert."""
    if cfg.name not in ("pert", "slip_turn"):
        return None
    lo, hi = cfg.poke_yaw_abs_range_deg
    delta = math.radians(float(rng.uniform(lo, hi))) * (1.0 if rng.random() < 0.5 else -1.0)
    return float(rng.uniform(*window_s)), delta


def slip_plan(cfg: ConditionConfig, window_s: tuple[float, float], rng: np.random.Generator,
              start_s: float | None = None):
    """(start time s, intended slide (2,) m in TCP x, y) of the slip push, or None outside slip / slip_turn.

    start_s: slip_turn passes the poke's start, so the object slides and turns in one disturbance.
    Drawn from its own generator (the env's default_rng([seed, 3])), so adding the slip changes no
    other draw of a seed.
    """
    if cfg.name not in SLIP_CONDITION_NAMES:
        return None
    lo, hi = cfg.slip_abs_range_mm
    size_m = float(rng.uniform(lo, hi)) * 1e-3
    direction = float(rng.uniform(-math.pi, math.pi))
    t = float(rng.uniform(*window_s)) if start_s is None else float(start_s)
    return t, size_m * np.array([math.cos(direction), math.sin(direction)])
