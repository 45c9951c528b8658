"""Settling: hold the base policy's progress while a correction is still turning the wrist.

Why: a chunked base policy replans from the pose it is shown. While the wrist
turns by a large correction, that pose lags the correction, and every replan
during the turn writes the lag into the base policy's own commanded
orientation (nothing undoes it later); a base chunk that keeps moving also
carries the object along its path while it still sits turned. Holding the base
chunk's progress (the robot keeps the current corrected target, the wrist keeps
turning), deferring replanning and pausing the base policy's notion of time
until |alpha_t - alpha| is small again lets the policy resume exactly where its
demonstrations would be, with the object back in the canonical grasp.

The hold is bounded: after `max_settle_s` the task goes on even if the gap is
still open (a frozen robot is worse than a slightly turned object), and a new
hold starts only once the gap has closed below `release_deg` in between.

`Settler` is a small state machine over (time, alpha_t, alpha); the runners
(`ClosedLoopRunner`, `TwoRateRunner`) and the LeRobot wrapper own one each.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from numbers import Real

from pydantic import ConfigDict, Field, model_validator

from equitac_sdk.configuration import EquitacConfig
from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.geometry.so2 import wrap_to_half_pi


class SettleConfig(EquitacConfig):
    """When the base policy's progress is held while the correction settles (degrees, seconds).

    enabled: settle at all (False: the base chunk always advances, the old behaviour).
    threshold_deg: a hold starts when |alpha_t - alpha| exceeds this (deg).
    release_deg: the hold ends when the gap is below this again (deg, <= threshold_deg).
    max_settle_s: longest single hold (s); after it the task goes on.
    """

    model_config = ConfigDict(frozen=True)

    enabled: bool = Field(default=True, description="Hold the base chunk's progress while a correction settles.")
    threshold_deg: float = Field(default=3.0, gt=0.0, le=90.0,
                                 description="|alpha_t - alpha| (deg) above which a hold starts.")
    release_deg: float = Field(default=1.0, gt=0.0, le=90.0,
                               description="|alpha_t - alpha| (deg) below which the hold ends.")
    max_settle_s: float = Field(default=1.0, gt=0.0, le=10.0,
                                description="Longest single hold (s); the task goes on after it.")

    @model_validator(mode="after")
    def _release_below_threshold(self):
        if self.release_deg > self.threshold_deg:
            raise ValueError(f"release_deg {self.release_deg} > threshold_deg {self.threshold_deg}; expected "
                             "release_deg <= threshold_deg (the hold ends below the gap that started it)")
        return self


@dataclass(frozen=True)
class SettleEvent:
    """One hold: when it started and how long it lasted (s, the caller's clock), and why it ended."""

    start_s: float
    duration_s: float
    ended: str  # "settled" (gap below release_deg) or "max_settle_s"


def correction_gap_rad(alpha_t_rad: float | None, alpha_rad: float) -> float:
    """|wrap_to_half_pi(alpha_t - alpha)| in rad; 0 when there is no estimate (nothing to wait for)."""
    if alpha_t_rad is None:
        return 0.0
    return abs(float(wrap_to_half_pi(float(alpha_t_rad) - float(alpha_rad))))


class Settler:
    """Decides, call by call, whether the base policy's progress is held (see module docstring).

    update(now_s, alpha_t_rad, alpha_rad) -> True while holding. alpha_t_rad is
    the newest trusted estimate, or None when the frame was refused: the
    correction is held then, so an open hold stays open (still bounded by
    max_settle_s) and none starts. `paused_s` is the total
    time held so far: subtract it from the base policy's clock. `events` lists
    the finished holds; `holding` says whether one is open.
    """

    def __init__(self, config: SettleConfig | dict | None = None):
        from equitac_sdk.configuration import coerce_config

        self.config = coerce_config(config, SettleConfig)
        self.reset()

    def reset(self) -> None:
        """New episode / grasp: no hold open, nothing paused."""
        self.events: list[SettleEvent] = []
        self._start: float | None = None
        self._last_s: float | None = None
        self._armed = True
        self._paused_closed_s = 0.0

    @property
    def holding(self) -> bool:
        return self._start is not None

    @property
    def paused_s(self) -> float:
        """Total time held (s), the open hold included up to the last update."""
        open_s = 0.0 if self._start is None or self._last_s is None else self._last_s - self._start
        return self._paused_closed_s + open_s

    def update(self, now_s: float, alpha_t_rad: float | None, alpha_rad: float) -> bool:
        """Feed one correction's outcome at time now_s (s); returns whether the progress is held now."""
        try:
            now = float(now_s)
        except (TypeError, ValueError):
            raise InputError(f"settle time {now_s!r:.40}; expected finite seconds") from None
        if not math.isfinite(now):
            raise InputError(f"settle time {now_s!r}; expected finite seconds")
        for name, value in (("alpha_t_rad", alpha_t_rad), ("alpha_rad", alpha_rad)):
            if value is None and name == "alpha_t_rad":
                continue
            if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(float(value)):
                raise InputError(f"{name} is {value!r:.40}; expected a finite angle in rad"
                                 + (" or None (no trusted estimate)" if name == "alpha_t_rad" else ""))
        if self._last_s is not None and now < self._last_s:
            raise InputError(f"settle time went back from {self._last_s:.6f} s to {now:.6f} s; expected a "
                             "monotonic clock")
        self._last_s = now
        cfg = self.config
        if not cfg.enabled:
            return False
        if self._start is not None and now - self._start >= cfg.max_settle_s:
            self._close(now, "max_settle_s")
            self._armed = False  # no new hold until the gap has closed once
            return False
        if alpha_t_rad is None:  # a refused frame: the correction is held; an open hold stays open (bounded)
            return self._start is not None
        gap_deg = math.degrees(correction_gap_rad(alpha_t_rad, alpha_rad))
        if gap_deg < cfg.release_deg:
            self._armed = True
            if self._start is not None:
                self._close(now, "settled")
            return False
        if self._start is None and self._armed and gap_deg > cfg.threshold_deg:
            self._start = now
        return self._start is not None

    def observe(self, result) -> bool:
        """update() from a CorrectionResult: its clock time, its alpha_t if applied (else None), its alpha."""
        if result is None or result.computed_at_s is None:
            return self.holding
        alpha_t = result.alpha_t_rad if result.applied else None
        return self.update(result.computed_at_s, alpha_t, result.alpha_rad)

    def _close(self, now: float, why: str) -> None:
        if self._start is None:
            raise ConfigError("internal: closing a hold that is not open")
        duration = now - self._start
        self._paused_closed_s += duration
        self.events.append(SettleEvent(self._start, duration, why))
        self._start = None

    def summary(self) -> dict:
        """{"holds": n, "settled_s": total, "ended_at_bound": n}, for reports."""
        closed = list(self.events)
        if self._start is not None and self._last_s is not None:
            closed.append(SettleEvent(self._start, self._last_s - self._start, "open"))
        return {"holds": len(closed), "settled_s": float(sum(e.duration_s for e in closed)),
                "ended_at_bound": sum(e.ended == "max_settle_s" for e in closed)}
