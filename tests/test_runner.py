"""The two-rate runner: chunks at chunk rate, correct() at sensor rate, deadlines, bounded shutdown.

Real parts: the Taxim-simulated sensor (real GelSight calibration) at 60 Hz,
the shipped default bundle, and chunks from a fixed chunk of UR poses.
"""
from __future__ import annotations

import math
import threading
import time

import numpy as np
import pytest

pytest.importorskip("taxim", reason="the simulated sensor needs the sim extra (taxim + jax)")

from equitac_sdk import ActionChunk, TactileCorrector  # noqa: E402
from equitac_sdk.adapters.replay import ReplayTactileSensor, calibration_recording  # noqa: E402
from equitac_sdk.adapters.runner import DeadlineStats, RunnerConfig, TwoRateRunner  # noqa: E402
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor  # noqa: E402
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest  # noqa: E402
from equitac_sdk.errors import ConfigError, SensorError  # noqa: E402
from equitac_sdk.geometry import se3  # noqa: E402
from equitac_sdk.sim import DEMO_OBJECT  # noqa: E402

_, MANIFEST = read_manifest(DEFAULT_BUNDLE)
M_STEPS = 10


def base_chunk():
    R = se3.axis_angle_to_matrix(np.array([np.pi - 0.5, 0.0, 0.0]))
    p = np.array([0.4, 0.0, 0.2]) + np.linspace(0, 0.05, M_STEPS)[:, None] * np.array([1.0, 0.0, 0.0])
    return ActionChunk(se3.homogeneous(np.broadcast_to(R, (M_STEPS, 3, 3)), p), np.ones(M_STEPS))


@pytest.fixture(scope="module")
def sim():
    s = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": tuple(MANIFEST.frame_hw_px),
                               "render_hw_px": tuple(MANIFEST.frame_hw_px), "rate_hz": 60.0,
                               "yaw_grid_rad": math.radians(5.0), "initial_yaw_rad": math.radians(20.0)})
    s.start()
    yield s
    s.close()


def make_corrector(sim):
    """The shipped bundle, given the simulated sensor's own background (as the integration guide does)."""
    c = TactileCorrector.from_bundle()
    c.reconstructor.set_background(sim.render_clean(contact=False))
    return c


def test_runs_both_rates_and_reports_deadlines_and_stops_by_itself(sim):
    corrector = make_corrector(sim)
    sent = []
    chunk = base_chunk()
    runner = TwoRateRunner(lambda: chunk, sim, corrector, sink=sent.append,
                           config=RunnerConfig(chunk_rate_hz=5.0, sensor_rate_hz=60.0, duration_s=1.5,
                                               sensor_timeout_s=5.0))  # the first Taxim frame compiles
    t0 = time.monotonic()
    report = runner.run()
    wall = time.monotonic() - t0
    print(report.format())
    assert report.stopped_cleanly and "duration" in report.stop_reason
    assert wall < 1.5 + 2 * runner.config.join_timeout_s
    # 5 Hz for 1.5 s: a chunk at t = 0, 0.2, ..., 1.4
    assert abs(report.chunks.count - 1.5 * 5) <= 2
    # one correction per frame the consumer got: all 60 Hz frames minus those it dropped or got before a chunk
    # (a smoke check that correct() runs at sensor rate; latency figures live in the benches: on a busy
    # machine correct() takes longer than a 60 Hz period and the sensor drops frames, newest wins)
    assert report.corrections.count > 0.2 * 60 * 1.5
    assert report.corrections.count + report.frames_dropped + report.frames_without_chunk >= 0.6 * 60 * 1.5
    assert sum(report.statuses.values()) == report.corrections.count
    assert report.statuses.get("applied", 0) > 0, report.statuses
    lat = report.corrections
    assert lat.p50_ms <= lat.p90_ms <= lat.p99_ms <= lat.max_ms and lat.deadline_ms == pytest.approx(1000 / 60)
    assert 0 <= lat.missed <= lat.count
    # the sink got corrected remaining chunks: never longer than the base chunk, poses kept, only yaw changed
    assert len(sent) == report.corrections.count
    for res in sent[-5:]:
        assert 1 <= len(res.chunk) <= M_STEPS
        k = M_STEPS - len(res.chunk)
        np.testing.assert_allclose(res.chunk.T_world_tcp[:, :3, 3], chunk.T_world_tcp[k:, :3, 3], atol=1e-12)
    assert report.final_alpha_rad == corrector.alpha_rad != 0.0


def test_a_sensor_that_disconnects_stops_the_run_with_its_error(tmp_path):
    rec = calibration_recording("gelsight")
    from equitac_sdk.adapters.replay import write_frame_folder

    write_frame_folder(rec.frames_rgb[:5], tmp_path)
    sensor = ReplayTactileSensor({"path": str(tmp_path), "rate_hz": 60.0, "loop": False})
    corrector = TactileCorrector.from_bundle()
    with sensor:
        runner = TwoRateRunner(base_chunk, sensor, corrector, config={"duration_s": 5.0})
        t0 = time.monotonic()
        report = runner.run()
    assert time.monotonic() - t0 < 3.0  # stopped on the error, not at duration_s
    assert report.stop_reason == "sensor thread error" and report.stopped_cleanly
    assert any("SensorError" in e and "ended after 5 frames" in e for e in report.errors)


def test_a_stalled_sensor_is_a_reported_stall_not_a_hang():
    class Silent:
        """A sensor whose frames never come (read() blocks like a hung camera, then times out)."""

        frames_dropped = 0

        def read(self, timeout_s):
            time.sleep(timeout_s)
            raise SensorError(f"stalled: no new frame for {timeout_s:.3f} s")

    runner = TwoRateRunner(base_chunk, Silent(), TactileCorrector.from_bundle(),
                           config={"duration_s": 3.0, "sensor_timeout_s": 0.2})
    report = runner.run()
    assert report.stop_reason == "sensor thread error"
    assert any("stalled" in e for e in report.errors) and report.corrections.count == 0


def test_a_policy_that_returns_no_chunk_stops_the_run(sim):
    runner = TwoRateRunner(lambda: np.zeros((4, 7)), sim, make_corrector(sim), config={"duration_s": 3.0})
    report = runner.run()
    assert report.stop_reason == "policy thread error"
    assert any("ChunkError" in e and "expected an ActionChunk" in e for e in report.errors)


def test_a_slow_policy_misses_its_deadlines(sim):
    def slow():
        time.sleep(0.25)  # longer than the 0.2 s chunk period
        return base_chunk()

    report = TwoRateRunner(slow, sim, make_corrector(sim), config={"duration_s": 1.2}).run()
    assert report.chunks.count >= 3 and report.chunks.missed == report.chunks.count


def test_deadline_stats_are_numpys_percentiles_and_count_misses():
    rng = np.random.default_rng(0)
    lat = rng.exponential(0.01, 500)
    stats = DeadlineStats("x")
    flags = [stats.record(v, 0.02) for v in lat]
    s = stats.summary()
    assert s.count == 500 and s.missed == int(np.sum(lat > 0.02)) == sum(flags)
    np.testing.assert_allclose([s.p50_ms, s.p90_ms, s.p99_ms], np.percentile(lat * 1e3, [50, 90, 99]))
    assert s.max_ms == pytest.approx(lat.max() * 1e3) and "missed the 20.0 ms deadline" in s.format()
    assert DeadlineStats("empty").summary().count == 0


def test_bad_runner_settings_are_refused():
    with pytest.raises(ConfigError, match="chunk_fn"):
        TwoRateRunner(None, object(), None)
    with pytest.raises(ConfigError, match="read"):
        TwoRateRunner(base_chunk, object(), None)

    class Quiet:
        def read(self, timeout_s):
            raise SensorError("none")

    with pytest.raises(ConfigError, match="invalid RunnerConfig"):
        TwoRateRunner(base_chunk, Quiet(), None, config={"chunk_rate_hz": 0})
    with pytest.raises(ConfigError, match="duration_s"):
        TwoRateRunner(base_chunk, Quiet(), None).run(duration_s=0)


def test_stop_from_another_thread_ends_the_run_early(sim):
    runner = TwoRateRunner(base_chunk, sim, make_corrector(sim), config={"duration_s": 30.0})
    threading.Timer(0.5, runner.stop).start()
    t0 = time.monotonic()
    report = runner.run()
    assert time.monotonic() - t0 < 3.0 and report.stop_reason == "stop() called" and report.stopped_cleanly
    assert report.errors == ()


# -- faults (issue 11): blocked callbacks, bad frames, the sink told on stop ---------------------------
class ReplayFrames:
    """Real frames (the bundle's demo renderings) at 60 Hz; optionally blocks like a hung camera."""

    frames_dropped = 0

    def __init__(self, block_after=None, raw=False):
        self.n, self.block_after, self.raw = 0, block_after, raw
        self.frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]

    def read(self, timeout_s):
        self.n += 1
        if self.block_after is not None and self.n > self.block_after:
            time.sleep(20)
        time.sleep(1 / 60)
        img = self.frames[self.n % len(self.frames)]
        if self.raw:
            return img
        from equitac_sdk import TactileFrame

        return TactileFrame(img)


FAST_STOP = {"duration_s": 10.0, "watchdog_timeout_s": 0.5, "join_timeout_s": 0.5, "sensor_timeout_s": 0.5}


def test_a_blocking_read_stops_the_run_in_bounded_time_and_never_reaches_the_sink_afterwards():
    sent, stops = [], []
    runner = TwoRateRunner(base_chunk, ReplayFrames(block_after=10), TactileCorrector.from_bundle(),
                           sink=sent.append, on_stop=stops.append, config=FAST_STOP)
    t0 = time.monotonic()
    report = runner.run()
    assert time.monotonic() - t0 < 6.0
    assert report.stop_reason.startswith("watchdog") and not report.stopped_cleanly
    assert report.blocked_threads == ("equitac-sensor still in sensor.read()",)
    assert stops == [report]
    n = len(sent)
    time.sleep(0.2)
    assert len(sent) == n  # closed


def test_a_blocking_chunk_fn_is_caught_by_the_watchdog():
    def hung():
        time.sleep(20)
        return base_chunk()

    stops = []
    report = TwoRateRunner(hung, ReplayFrames(), TactileCorrector.from_bundle(), on_stop=stops.append,
                           config=FAST_STOP).run()
    assert "chunk_fn() blocked" in report.stop_reason and report.blocked_threads
    assert any("watchdog: policy thread blocked in chunk_fn()" in e for e in report.errors) and len(stops) == 1


def test_a_read_that_returns_a_raw_array_stops_the_run_before_the_sink_sees_anything():
    sent = []
    report = TwoRateRunner(base_chunk, ReplayFrames(raw=True), TactileCorrector.from_bundle(), sink=sent.append,
                           config=FAST_STOP).run()
    assert sent == [] and report.stop_reason == "sensor thread error"
    assert any("expected a TactileFrame" in e for e in report.errors)


def test_while_a_correction_settles_the_base_chunk_and_chunk_fn_are_held_and_resume_within_the_bound(sim):
    """Settling (RunnerConfig.settle): the first large correction (the object sits 20 deg off) holds the base
    chunk's progress and defers chunk_fn; both resume once the gap is closed, within max_settle_s."""
    corrector = make_corrector(sim)
    chunk = base_chunk()
    calls, sent = [], []

    def chunk_fn():
        calls.append(time.monotonic())
        return chunk

    cfg = RunnerConfig(chunk_rate_hz=20.0, sensor_rate_hz=60.0, duration_s=2.0, sensor_timeout_s=5.0,
                       step_period_s=0.05, settle={"threshold_deg": 3.0, "release_deg": 1.0, "max_settle_s": 0.8})
    runner = TwoRateRunner(chunk_fn, sim, corrector, config=cfg,
                           sink=lambda r: sent.append((runner.settler.holding, len(r.chunk))))
    report = runner.run()
    print(report.format())
    assert report.stopped_cleanly and report.settle["holds"] >= 1
    events = runner.settler.events
    assert events and all(e.duration_s <= cfg.settle.max_settle_s + 0.05 for e in events)
    assert report.settle["settled_s"] == pytest.approx(sum(e.duration_s for e in events), abs=0.2)
    for e in events:  # chunk_fn was not called inside a hold (20 ms margins for the two threads' race)
        assert not [t for t in calls if e.start_s + 0.02 < t < e.start_s + e.duration_s - 0.02]
    # while held, the remaining chunk does not shrink (at most the step in flight when the hold began)
    held_lengths = [n for holding, n in sent if holding]
    assert held_lengths and max(held_lengths) - min(held_lengths) <= 1
    assert any(not holding for holding, _ in sent[len(held_lengths):])  # and it resumed
    assert "settling:" in report.format()
