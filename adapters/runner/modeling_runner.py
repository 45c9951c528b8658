"""TwoRateRunner: the base policy at chunk rate and the corrector at sensor rate, in two threads.

    policy thread  every 1 / chunk_rate_hz:  chunk = chunk_fn()          -> latest base chunk
    sensor thread  every frame:              frame = sensor.read()
                                             rest  = base chunk minus the steps already executed
                                             result = corrector.correct(rest, frame) -> sink(result)

The base chunk is always kept uncorrected (the corrector adds its own
alpha on top), so a new chunk never compounds an old correction. Deadlines:
a chunk is late if chunk_fn takes longer than chunk_deadline_s; a correction
is late if more than correction_deadline_s passes from the frame's capture
to the corrected chunk being handed to the sink. The run stops by itself
after duration_s, on the first error of either thread (a SensorError from a
disconnected or stalled sensor, an exception from chunk_fn or the sink), or
on stop(); threads are joined with a bounded timeout, and the report says if
one did not stop.
"""
from __future__ import annotations

import threading
import time
from collections import Counter
from dataclasses import dataclass, field

from equitac_sdk.adapters.runner.configuration_runner import RunnerConfig
from equitac_sdk.adapters.runner.deadline_stats import DeadlineStats, DeadlineSummary
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.configuration import coerce_config
from equitac_sdk.errors import ChunkError, ConfigError


@dataclass(frozen=True)
class RunReport:
    """What a run did. Latencies in ms; statuses: CorrectionStatus value -> count.

    corrections: frame capture -> corrected chunk handed to the sink (what the
    deadline is about); correction_compute: the part of it spent in correct()
    and the sink after the frame reached the sensor thread (the rest is the
    frame waiting for the thread, e.g. while it corrected the previous one).
    """

    wall_s: float
    chunks: DeadlineSummary
    corrections: DeadlineSummary
    correction_compute: DeadlineSummary
    statuses: dict
    frames_without_chunk: int
    frames_dropped: int
    errors: tuple
    stopped_cleanly: bool
    final_alpha_rad: float
    stop_reason: str = ""
    extra: dict = field(default_factory=dict)

    def format(self) -> str:
        lines = [
            f"ran {self.wall_s:.2f} s, stopped: {self.stop_reason}" + ("" if self.stopped_cleanly
                                                                       else " (a thread did NOT stop in time)"),
            "  " + self.chunks.format(),
            "  " + self.corrections.format(),
            "  " + self.correction_compute.format(),
            "  statuses: " + (", ".join(f"{k} {v}" for k, v in sorted(self.statuses.items())) or "none"),
            f"  frames before the first chunk: {self.frames_without_chunk}; frames dropped by the sensor "
            f"(consumer too slow): {self.frames_dropped}",
            f"  final correction alpha: {self.final_alpha_rad:+.4f} rad",
        ]
        lines += [f"  error: {e}" for e in self.errors]
        return "\n".join(lines)



class TwoRateRunner:
    """Runs a base policy and a TactileCorrector at their own rates (see module docstring).

    chunk_fn: () -> ActionChunk, the base policy on the newest observation
        (wrap array-emitting policies with ActionLayout.to_chunk).
    sensor: a started TactileSensor (its read() blocks for the next frame).
    corrector: TactileCorrector; used only from the sensor thread.
    sink: (CorrectionResult) -> None, sends the corrected chunk to the robot;
        called from the sensor thread, must be quick. Default: keep the last.
    clock: monotonic seconds, the clock of the frame timestamps.
    """

    def __init__(self, chunk_fn, sensor, corrector, sink=None, config: RunnerConfig | dict | None = None,
                 clock=time.monotonic):
        if not callable(chunk_fn):
            raise ConfigError(f"chunk_fn is a {type(chunk_fn).__name__}; expected a callable returning an ActionChunk")
        if not hasattr(sensor, "read"):
            raise ConfigError(f"sensor is a {type(sensor).__name__}; expected a TactileSensor with read()")
        self.chunk_fn, self.sensor, self.corrector = chunk_fn, sensor, corrector
        self.sink = sink
        self.config = coerce_config(config, RunnerConfig)
        self._clock = clock
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._base: tuple | None = None   # (ActionChunk, time it was published)
        self.last_result = None
        self._errors: list = []
        self._stop_reason = ""

    def stop(self, reason: str = "stop() called") -> None:
        """Ask both threads to stop (returns at once; run() joins them)."""
        with self._lock:
            if not self._stop_reason:
                self._stop_reason = reason
        self._stop.set()

    def _fail(self, where: str, exc: BaseException) -> None:
        with self._lock:
            self._errors.append(f"{where}: {type(exc).__name__}: {exc}")
        self.stop(f"{where} error")

    # -- threads --------------------------------------------------------------------------
    def _policy_loop(self) -> None:
        cfg = self.config
        period, deadline = cfg.chunk_period_s, cfg.effective_chunk_deadline_s
        next_due = self._clock()
        try:
            while not self._stop.is_set():
                t0 = self._clock()
                chunk = self.chunk_fn()
                t1 = self._clock()
                if not isinstance(chunk, ActionChunk):
                    raise ChunkError(f"chunk_fn returned a {type(chunk).__name__}; expected an ActionChunk")
                with self._lock:
                    self._base = (chunk, t1)
                self.chunk_stats.record(t1 - t0, deadline)
                next_due += period
                now = self._clock()
                if next_due < now:  # a late chunk: start the next one now, do not try to catch up
                    next_due = now
                self._stop.wait(next_due - now)
        except Exception as exc:
            self._fail("policy thread", exc)

    def _sensor_loop(self) -> None:
        cfg = self.config
        deadline = cfg.effective_correction_deadline_s
        try:
            while not self._stop.is_set():
                frame = self.sensor.read(cfg.sensor_timeout_s)
                t_recv = self._clock()
                with self._lock:
                    base = self._base
                if base is None:
                    self.frames_without_chunk += 1
                    continue
                chunk, t_chunk = base
                step = cfg.step_period_s or cfg.chunk_period_s / len(chunk)
                k = min(int(max(t_recv - t_chunk, 0.0) / step), len(chunk) - 1)
                remaining = chunk if k == 0 else chunk[k:]
                result = self.corrector.correct(remaining, frame)
                if self.sink is not None:
                    self.sink(result)
                self.last_result = result
                t_done = self._clock()
                self.correction_stats.record(t_done - frame.timestamp_s, deadline)
                self.compute_stats.record(t_done - t_recv, deadline)
                self.statuses[result.status.value] += 1
        except Exception as exc:
            if not self._stop.is_set():
                self._fail("sensor thread", exc)

    # -- run -------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> RunReport:
        """Run both loops for duration_s (default config.duration_s), then stop and report."""
        duration = self.config.duration_s if duration_s is None else float(duration_s)
        if not duration > 0:
            raise ConfigError(f"duration_s = {duration}; expected > 0 s (the run must stop by itself)")
        self._stop.clear()
        self._errors, self._stop_reason, self._base = [], "", None
        self.chunk_stats = DeadlineStats("base policy (chunks)")
        self.correction_stats = DeadlineStats("correction (frame capture -> corrected chunk sent)")
        self.compute_stats = DeadlineStats("of which correct() + sink (frame received -> sent)")
        self.statuses = Counter()
        self.frames_without_chunk = 0
        dropped0 = getattr(self.sensor, "frames_dropped", 0)
        threads = [threading.Thread(target=self._policy_loop, name="equitac-policy", daemon=True),
                   threading.Thread(target=self._sensor_loop, name="equitac-sensor", daemon=True)]
        t0 = time.monotonic()
        for t in threads:
            t.start()
        if not self._stop.wait(duration):
            self.stop(f"duration {duration:.2f} s reached")
        for t in threads:
            t.join(self.config.join_timeout_s)
        wall = time.monotonic() - t0
        alpha = getattr(self.corrector, "alpha_rad", float("nan"))
        return RunReport(
            wall_s=wall, chunks=self.chunk_stats.summary(), corrections=self.correction_stats.summary(),
            correction_compute=self.compute_stats.summary(),
            statuses=dict(self.statuses), frames_without_chunk=self.frames_without_chunk,
            frames_dropped=getattr(self.sensor, "frames_dropped", 0) - dropped0, errors=tuple(self._errors),
            stopped_cleanly=not any(t.is_alive() for t in threads), final_alpha_rad=float(alpha),
            stop_reason=self._stop_reason)
