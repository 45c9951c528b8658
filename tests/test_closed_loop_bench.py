"""`equitac bench closed-loop` on the real MuJoCo envs: the quick run's JSON against the schema, and
an episode with the corrector disabled is bit for bit the bare policy's episode.

Real parts: the MuJoCo tasks with Taxim frames (equitac_sdk.sim.closed_loop), the scripted
expert's demonstrations, the reference flow-matching policy trained on them, estimators trained
with `equitac train-estimator`, the SDK's EquitacLeRobotPolicy and TactileCorrector.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("mujoco", reason="the closed-loop envs need the sim extra (mujoco, gymnasium)")
pytest.importorskip("gymnasium")
torch = pytest.importorskip("torch")
torch.set_num_threads(1)

from equitac_sdk.bench.closed_loop.protocol import QUICK_PROTOCOL  # noqa: E402
from equitac_sdk.bench.closed_loop.schema import SCHEMA_VERSION, ClosedLoopReport  # noqa: E402
from equitac_sdk.bench.stats import wilson_interval  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("closed_loop")
    rc = main(["bench", "closed-loop", "--quick", "--json", str(out / "q.json"), "--out-dir", str(out)])
    assert rc == 0
    return out, json.loads((out / "q.json").read_text())


def test_quick_run_json_validates_against_the_schema(quick):
    out, raw = quick
    report = ClosedLoopReport.model_validate(raw)
    p = QUICK_PROTOCOL
    assert report.schema_version == SCHEMA_VERSION and report.mode == "quick"
    assert {(c.task, c.condition, c.method) for c in report.table_iii} == {
        (t, c, m) for t in p.tasks for c in p.conditions for m in p.methods}
    assert {c.method for c in report.table_iv} == {"equitac", "equitac_rgb"}
    assert {c.method for c in report.ablations} == {"equitac", *p.ablations}
    se = p.sample_efficiency
    assert [(pt.n_demos, pt.operator_lag_s) for pt in report.sample_efficiency if pt.method == "fm_tactile"] == (
        [(n, se.operator_lag_s) for n in se.demo_counts] + [(se.lag_curve_demos, lag) for lag in se.lag_curve_s])
    # every cell is computed from its own episode records
    for cell in report.table_iii + report.table_iv + report.ablations:
        recs = [r for r in report.episodes if (r.task, r.condition, r.method) == (cell.task, cell.condition, cell.method)]
        assert len(recs) == cell.n == p.episodes
        assert [r.seed for r in recs] == [p.episode_seed + i for i in range(p.episodes)]
        assert cell.successes == sum(r.success for r in recs)
        assert (cell.wilson_low, cell.wilson_high) == pytest.approx(wilson_interval(cell.successes, cell.n))
        assert sum(cell.failure_reasons.values()) == cell.n - cell.successes
    for r in report.episodes:
        n = len(r.trace_time_s)
        assert n > 0 and len(r.trace_yaw_rad) == len(r.trace_alpha_rad) == len(r.trace_task_error) == n
        assert len(r.trace_held_yaw_error_rad) == len(r.trace_base_drift_rad) == len(r.trace_settling) == n
        # the true metric is the sim's, not yaw + alpha: for a bare policy it is the in-hand yaw plus its drift
        assert r.max_abs_held_yaw_error_deg >= 0 and r.late_abs_held_yaw_error_deg <= r.max_abs_held_yaw_error_deg
        if r.method.startswith("fm"):
            assert r.settle_holds == 0 and not any(r.trace_settling)
        assert r.success == (r.failure_reason == "")
        if r.method.startswith("fm"):
            assert r.statuses == {} and not any(r.trace_alpha_rad)
        else:
            assert sum(r.statuses.values()) == r.steps  # one correct() per env step
    # the estimators were trained by the public CLI
    commands = [t.command for t in report.training if t.what.startswith("estimator")]
    assert commands and all(c.startswith("equitac train-estimator --frames") for c in commands)
    assert any("--input rgb" in c for c in commands)
    for path in report.plots:
        assert (out / path.split("/")[-1]).is_file()


def test_saved_run_reprints_from_json(quick, capsys):
    out, _ = quick
    assert main(["bench", "closed-loop", "--from-json", str(out / "q.json"), "--no-plots"]) == 0
    text = capsys.readouterr().out
    assert "Table III" in text and "Table IV" in text and "Sample efficiency" in text


def test_disabled_corrector_episode_is_the_bare_policy_episode(quick):
    """FM wrapped by EquitacLeRobotPolicy with a disabled corrector replays the bare FM episode exactly."""
    from equitac_sdk.bench.closed_loop.runner import make_runner
    from equitac_sdk.bench.closed_loop.estimator import TaskBundle
    from equitac_sdk.bench.closed_loop.policies import train_task_policy
    from equitac_sdk.sim.closed_loop import make_env
    from equitac_sdk.sim.closed_loop.expert import collect_demonstrations

    out, _ = quick
    demos = collect_demonstrations("flower", 2, seed=0, condition="no_var")
    fm, _ = train_task_policy(demos, QUICK_PROTOCOL.policy, False, 0, ("vase_x_m", "vase_y_m", "rim_z_m"))
    bundle = TaskBundle(out / "models" / "flower" / "bundle_normals", "normals", "", 0, 0.0, "", 0.0)
    env = make_env("flower", "pert")
    bare = make_runner(env, fm, 3).run_episode(7)
    wrapped = make_runner(env, fm, 3, bundle, enabled=False).run_episode(7)
    env.close()
    assert wrapped.statuses == {"disabled": wrapped.steps}
    assert (bare.steps, bare.success, bare.failure_reason) == (wrapped.steps, wrapped.success, wrapped.failure_reason)
    for name in ("time_s", "yaw_rad", "task_error"):
        np.testing.assert_array_equal(getattr(bare, name), getattr(wrapped, name))
    assert not np.any(wrapped.alpha_rad)


def test_partial_log_rebuilds_the_finished_cells(quick):
    """A run cut short keeps its finished cells: --from-partial rebuilds the same tables from partial.jsonl."""
    out, raw = quick
    assert main(["bench", "closed-loop", "--quick", "--from-partial", str(out), "--json", str(out / "p.json"),
                 "--no-plots"]) == 0
    partial = ClosedLoopReport.model_validate_json((out / "p.json").read_text())
    full = ClosedLoopReport.model_validate(raw)
    key = lambda c: (c.task, c.condition, c.method)  # noqa: E731
    assert sorted(map(key, partial.table_iii)) == sorted(map(key, full.table_iii))
    assert {key(c): c.successes for c in partial.table_iii} == {key(c): c.successes for c in full.table_iii}
    assert len(partial.episodes) == len(full.episodes)
    assert len(partial.sample_efficiency) == len(full.sample_efficiency)


def test_settling_holds_the_base_chunk_and_the_policy_clock_and_resumes_within_the_bound(quick):
    """Var. Init.: the first large correction holds the base chunk (the same target position is re-sent,
    turned), no replan is made, the base policy's clock stands still, and the chunk resumes within
    max_settle_s."""
    import gymnasium

    from equitac_sdk.bench.closed_loop.estimator import TaskBundle
    from equitac_sdk.bench.closed_loop.features import scene_axes
    from equitac_sdk.bench.closed_loop.policies import ExpertChunkPolicy
    from equitac_sdk.bench.closed_loop.runner import EQUITAC_OPTIONS, make_runner
    from equitac_sdk.correction.settling import SettleConfig
    from equitac_sdk.geometry import se3
    from equitac_sdk.sim.closed_loop import make_env
    from equitac_sdk.sim.closed_loop.tasks import TASKS
    from equitac_sdk.sim.closed_loop.tasks.base import R_WORLD_TCP_CANONICAL

    class Recorder(gymnasium.Wrapper):
        def reset(self, **kw):
            self.actions = []
            return self.env.reset(**kw)

        def step(self, action):
            self.actions.append(np.array(action))
            return self.env.step(action)

    out, _ = quick
    bundle = TaskBundle(out / "models" / "flower" / "bundle_normals", "normals", "", 0, 0.0, "", 0.0)
    env = Recorder(make_env("flower", "var_init"))
    expert = ExpertChunkPolicy("flower", env, se3.matrix_to_quat_xyzw(R_WORLD_TCP_CANONICAL),
                               scene_axes(TASKS["flower"].scene_fields))
    times_seen = []
    act = expert.predict_action_chunk
    expert.predict_action_chunk = lambda batch: (times_seen.append(float(batch["obs"]["time_s"][0])), act(batch))[1]
    cfg = SettleConfig()
    # the quick run's estimator (2 frames, 6 steps) is unsure of itself: accept its estimates, the runner is tested
    o = make_runner(env, expert, 3, bundle, adapter_options={**EQUITAC_OPTIONS, "settle": cfg},
                    min_confidence=0.0).run_episode(1000)
    env.close()
    held = o.settling
    assert held.any() and o.settle["holds"] >= 1
    dt = 1.0 / 30.0
    assert o.settle["settled_s"] == pytest.approx(held.sum() * dt, abs=1e-6)
    actions = np.stack(env.actions)
    first = int(np.argmax(held))
    runs = np.split(np.arange(len(held)), np.flatnonzero(np.diff(held.astype(int))) + 1)
    for run in runs:
        if not held[run[0]]:
            continue
        assert len(run) * dt <= cfg.max_settle_s + dt + 1e-9  # bounded
        # while held, the robot keeps the same target position (only the turn about TCP z changes)
        np.testing.assert_array_equal(actions[run, :3], np.repeat(actions[run[:1], :3], len(run), 0))
    # and afterwards the base chunk moves on
    after = first + int(np.flatnonzero(~held[first:])[0])
    assert np.abs(actions[-1, :3] - actions[after, :3]).max() > 1e-3
    # the base policy's clock stood still: after the hold it is behind the env's time by the time held
    assert times_seen[-1] == pytest.approx(o.time_s[-1] - o.settle["settled_s"], abs=0.15)
