"""RunnerConfig: rates, deadlines and the bounded run time of the two-rate loop."""
from __future__ import annotations

from pydantic import ConfigDict, Field

from equitac_sdk.configuration import EquitacConfig
from equitac_sdk.correction.settling import SettleConfig


class RunnerConfig(EquitacConfig):
    """Rates (Hz), deadlines and durations (s) of TwoRateRunner.

    chunk_rate_hz: how often the base policy is asked for a new chunk (paper: low rate).
    sensor_rate_hz: the tactile sensor's nominal rate; one correct() per frame.
    chunk_deadline_s / correction_deadline_s: a chunk must be computed within
        this time, and a frame turned into a corrected chunk (capture -> sent)
        within this time; None: one period of the respective rate.
    step_period_s: time one chunk step takes on the robot, used to drop the
        steps already executed before correcting the rest (paper: the
        remaining base chunk); None: a chunk's steps span one chunk period.
    duration_s: the run stops by itself after this long (bounded examples/tests).
    sensor_timeout_s: a read() waiting longer than this is a sensor stall.
    join_timeout_s: how long shutdown waits for each thread.
    watchdog_timeout_s: a callback (chunk_fn, sensor.read, sink) busy longer
        than this stops the run ("watchdog"); the thread stuck in it is
        reported and can never reach the sink afterwards.
    settle: while |alpha_t - alpha| is large, the base chunk's progress is
        held (the steps already executed stop advancing, the robot keeps the
        current corrected target) and chunk_fn is not called; bounded by
        settle.max_settle_s (equitac_sdk.correction.settling).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    chunk_rate_hz: float = Field(default=5.0, gt=0.0)
    sensor_rate_hz: float = Field(default=60.0, gt=0.0)
    chunk_deadline_s: float | None = Field(default=None, gt=0.0)
    correction_deadline_s: float | None = Field(default=None, gt=0.0)
    step_period_s: float | None = Field(default=None, gt=0.0)
    duration_s: float = Field(default=3.0, gt=0.0, le=7 * 24 * 3600.0)
    sensor_timeout_s: float = Field(default=0.5, gt=0.0)
    join_timeout_s: float = Field(default=2.0, gt=0.0, le=60.0)
    watchdog_timeout_s: float = Field(default=2.0, gt=0.0, le=600.0)
    settle: SettleConfig = Field(default_factory=SettleConfig,
                                 description="Hold the base chunk's progress while a correction settles.")

    @property
    def chunk_period_s(self) -> float:
        return 1.0 / self.chunk_rate_hz

    @property
    def effective_chunk_deadline_s(self) -> float:
        return self.chunk_period_s if self.chunk_deadline_s is None else self.chunk_deadline_s

    @property
    def effective_correction_deadline_s(self) -> float:
        return 1.0 / self.sensor_rate_hz if self.correction_deadline_s is None else self.correction_deadline_s
