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
disconnected or stalled sensor or a read() that returned no TactileFrame, an
exception from chunk_fn or the sink), when the watchdog finds a callback
blocked for longer than watchdog_timeout_s, or on stop().

Stopping is bounded: run() returns within duration_s + watchdog_timeout_s +
join_timeout_s whatever the callbacks do. A thread still stuck in a callback
is named in the report (blocked_threads) and can never reach the sink
afterwards: once the run stops, the sink is closed and `on_stop(report)` is
called exactly once. The robot still holds the last chunk it was sent (base
chunk turned by the held correction, see the corrector's refusal contract);
on_stop is where the robot side decides what to do next (stop, hold, hand
over to the bare policy).
"""
from __future__ import annotations

import contextlib
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field

from equitac_sdk.adapters.runner.configuration_runner import RunnerConfig
from equitac_sdk.adapters.runner.deadline_stats import DeadlineStats, DeadlineSummary
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.configuration import coerce_config
from equitac_sdk.correction.settling import Settler
from equitac_sdk.errors import ChunkError, ConfigError, SensorError
from equitac_sdk.tactile import TactileFrame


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
    blocked_threads: tuple = ()
    extra: dict = field(default_factory=dict)
    #: settling (RunnerConfig.settle): holds, settled_s, ended_at_bound
    settle: dict = field(default_factory=dict)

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
        if self.settle:
            lines.append(f"  settling: {self.settle.get('holds', 0)} hold(s), {self.settle.get('settled_s', 0.0):.3f} s "
                         f"held, {self.settle.get('ended_at_bound', 0)} ended at max_settle_s")
        lines += [f"  error: {e}" for e in self.errors]
        lines += [f"  blocked: {b}" for b in self.blocked_threads]
        return "\n".join(lines)



class TwoRateRunner:
    """Runs a base policy and a TactileCorrector at their own rates (see module docstring).

    chunk_fn: () -> ActionChunk, the base policy on the newest observation
        (wrap array-emitting policies with ActionLayout.to_chunk).
    sensor: a started TactileSensor (its read() blocks for the next frame).
    corrector: TactileCorrector; used only from the sensor thread.
    sink: (CorrectionResult) -> None, sends the corrected chunk to the robot;
        called from the sensor thread, must be quick. Default: keep the last.
    on_stop: (RunReport) -> None, called once when the run has stopped (from
        the thread that called run()), after which the sink is never called.
    clock: monotonic seconds, the clock of the frame timestamps.
    logger: an equitac_sdk.viz.RerunLogger (or anything with its log_result): every sensor-rate
        correction with its frame, normal map and the chunk's rest, queued from the sensor thread.
    Settling (config.settle): while `settler.holding`, chunk_fn is not called
    and the published chunk's progress stands still; `policy_time_s()` is the
    clock minus the time held, the base policy's own notion of time.
    """

    def __init__(self, chunk_fn, sensor, corrector, sink=None, config: RunnerConfig | dict | None = None,
                 clock=time.monotonic, on_stop=None, logger=None):
        if not callable(chunk_fn):
            raise ConfigError(f"chunk_fn is a {type(chunk_fn).__name__}; expected a callable returning an ActionChunk")
        if not callable(getattr(sensor, "read", None)):
            raise ConfigError(f"sensor is a {type(sensor).__name__}; expected a TactileSensor with read()")
        for name, fn in (("sink", sink), ("on_stop", on_stop)):
            if fn is not None and not callable(fn):
                raise ConfigError(f"{name} is a {type(fn).__name__}; expected a callable or None")
        if logger is not None and not callable(getattr(logger, "log_result", None)):
            raise ConfigError(f"logger is a {type(logger).__name__}; expected an equitac_sdk.viz.RerunLogger "
                              "(something with log_result) or None")
        self.chunk_fn, self.sensor, self.corrector = chunk_fn, sensor, corrector
        self.logger = logger
        self._tap = None
        if logger is not None:  # the logger draws each frame's normal map: keep it as correct() makes it
            from equitac_sdk.viz.rerun_logger import NormalMapTap

            self._tap = NormalMapTap.install(corrector)
        self.sink = sink
        self.on_stop = on_stop
        self.config = coerce_config(config, RunnerConfig)
        self._clock = clock
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._base: tuple | None = None   # (ActionChunk, time it was published)
        self.last_result = None
        self._errors: list = []
        self._stop_reason = ""
        self._sink_lock = threading.Lock()
        self._sink_open = False
        self._busy: dict = {}  # thread name -> (what, since monotonic s)
        self.settler = Settler(self.config.settle)
        self._chunk_paused_s = 0.0  # settler.paused_s when the current base chunk was published

    def policy_time_s(self) -> float:
        """The base policy's clock: the runner's clock minus the time its progress was held (s)."""
        return self._clock() - self.settler.paused_s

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
                if self.settler.holding:  # defer replanning while the correction settles
                    self._stop.wait(min(period, 0.005))
                    next_due = self._clock()
                    continue
                t0 = self._clock()
                with self._busy_in("policy thread", "chunk_fn()"):
                    chunk = self.chunk_fn()
                t1 = self._clock()
                if not isinstance(chunk, ActionChunk):
                    raise ChunkError(f"chunk_fn returned a {type(chunk).__name__}; expected an ActionChunk")
                with self._lock:
                    self._base = (chunk, t1)
                    self._chunk_paused_s = self.settler.paused_s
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
                with self._busy_in("sensor thread", "sensor.read()"):
                    frame = self.sensor.read(cfg.sensor_timeout_s)
                if not isinstance(frame, TactileFrame):
                    raise SensorError(f"sensor.read() returned a {type(frame).__name__}; expected a TactileFrame "
                                      "(RGB image + monotonic capture time)")
                t_recv = self._clock()
                with self._lock:
                    base, paused_at_publish = self._base, self._chunk_paused_s
                if base is None:
                    self.frames_without_chunk += 1
                    continue
                chunk, t_chunk = base
                step = cfg.step_period_s or cfg.chunk_period_s / len(chunk)
                held = self.settler.paused_s - paused_at_publish  # this chunk's progress held so far
                k = min(int(max(t_recv - t_chunk - held, 0.0) / step), len(chunk) - 1)
                remaining = chunk if k == 0 else chunk[k:]
                result = self.corrector.correct(remaining, frame)
                self.settler.observe(result)
                if self.logger is not None:  # queued: the sensor thread does not wait for the viewer
                    nm = self._tap.take() if self._tap is not None else None
                    self.logger.log_result(result, frame=frame, normal_map=nm, base_chunk=remaining)
                with self._sink_lock:
                    if not self._sink_open:
                        return  # the run stopped while this frame was corrected: never send after the stop
                    if self.sink is not None:
                        with self._busy_in("sensor thread", "sink()"):
                            self.sink(result)
                self.last_result = result
                t_done = self._clock()
                self.correction_stats.record(t_done - frame.timestamp_s, deadline)
                self.compute_stats.record(t_done - t_recv, deadline)
                self.statuses[result.status.value] += 1
        except Exception as exc:
            if not self._stop.is_set():
                self._fail("sensor thread", exc)

    @contextlib.contextmanager
    def _busy_in(self, thread: str, what: str) -> Iterator[None]:
        """Mark `thread` as inside callback `what` (the watchdog reads the marks)."""
        self._busy[thread] = (what, time.monotonic())
        try:
            yield
        finally:
            self._busy.pop(thread, None)

    def _watch(self, duration: float) -> None:
        """Wait for the stop, the end of the duration, or a callback blocked past the watchdog timeout."""
        t_end = time.monotonic() + duration
        limit = self.config.watchdog_timeout_s
        while not self._stop.wait(min(0.05, max(t_end - time.monotonic(), 0.0))):
            now = time.monotonic()
            if now >= t_end:
                self.stop(f"duration {duration:.2f} s reached")
                return
            for thread, (what, since) in list(self._busy.items()):
                if now - since > limit:
                    with self._lock:
                        self._errors.append(f"watchdog: {thread} blocked in {what} for {now - since:.2f} s "
                                            f"> watchdog_timeout_s {limit:.2f} s")
                    self.stop(f"watchdog: {what} blocked")
                    return

    # -- run -------------------------------------------------------------------------------
    def run(self, duration_s: float | None = None) -> RunReport:
        """Run both loops for duration_s (default config.duration_s), then stop and report."""
        duration = self.config.duration_s if duration_s is None else float(duration_s)
        if not duration > 0:
            raise ConfigError(f"duration_s = {duration}; expected > 0 s (the run must stop by itself)")
        self._stop.clear()
        self._errors, self._stop_reason, self._base = [], "", None
        self._busy = {}
        self._sink_open = True
        self.settler.reset()
        self._chunk_paused_s = 0.0
        self.chunk_stats = DeadlineStats("base policy (chunks)")
        self.correction_stats = DeadlineStats("correction (frame capture -> corrected chunk sent)")
        self.compute_stats = DeadlineStats("of which correct() + sink (frame received -> sent)")
        self.statuses: Counter[str] = Counter()
        self.frames_without_chunk = 0
        dropped0 = getattr(self.sensor, "frames_dropped", 0)
        threads = [threading.Thread(target=self._policy_loop, name="equitac-policy", daemon=True),
                   threading.Thread(target=self._sensor_loop, name="equitac-sensor", daemon=True)]
        t0 = time.monotonic()
        for t in threads:
            t.start()
        self._watch(duration)
        t_join = time.monotonic() + self.config.join_timeout_s
        for t in threads:
            t.join(max(t_join - time.monotonic(), 0.0))
        # Close the sink: a late thread checks this flag under the lock before sending. If the
        # sink itself is blocked (watchdog), the lock cannot be had; the flag is set anyway.
        acquired = self._sink_lock.acquire(timeout=self.config.join_timeout_s)
        self._sink_open = False
        if acquired:
            self._sink_lock.release()
        wall = time.monotonic() - t0
        alpha = getattr(self.corrector, "alpha_rad", float("nan"))
        busy = dict(self._busy)
        blocked = tuple(f"{t.name} still in {busy.get(name, ('its loop',))[0]}"
                        for t, name in zip(threads, ("policy thread", "sensor thread")) if t.is_alive())
        report = RunReport(
            wall_s=wall, chunks=self.chunk_stats.summary(), corrections=self.correction_stats.summary(),
            correction_compute=self.compute_stats.summary(),
            statuses=dict(self.statuses), frames_without_chunk=self.frames_without_chunk,
            frames_dropped=getattr(self.sensor, "frames_dropped", 0) - dropped0, errors=tuple(self._errors),
            stopped_cleanly=not blocked, final_alpha_rad=float(alpha),
            stop_reason=self._stop_reason, blocked_threads=blocked, settle=self.settler.summary())
        if self.on_stop is not None:
            self.on_stop(report)
        return report
