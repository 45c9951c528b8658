"""Runs the closed-loop protocol: demonstrations -> policies and correctors -> seeded episodes -> report.

Per task: collect the canonical demonstrations with the scripted expert,
train FM and FM w/T on them, train and bundle EquiTac's estimator(s) with
the public CLI, then run every cell (condition x method) on the same seeds.
EquiTac is FM wrapped by the SDK's EquitacLeRobotPolicy (the adapter a real
robot uses) with the task's TactileCorrector and the adapter's recommended
settings (EQUITAC_OPTIONS); the ablations change one setting each
(ABLATION_OPTIONS).
Progress lines go to `progress` throughout, with a rough time left.
"""
from __future__ import annotations

import os
import platform
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np

from equitac_sdk.bench.closed_loop.protocol import ClosedLoopProtocol
from equitac_sdk.bench.closed_loop.schema import (SCHEMA_VERSION, CellResult, ClosedLoopReport, EpisodeRecord,
                                                  MachineInfo, SampleEfficiencyPoint, TrainingRecord)
from equitac_sdk.bench.closed_loop.runner import (ABLATION_OPTIONS, EQUITAC_OPTIONS, SLIP_OPTIONS, held_object_names,
                                                  make_runner)
from equitac_sdk.bench.report import load_average
from equitac_sdk.bench.stats import wilson_interval


class Progress:
    """Prints `[closed-loop +elapsed s] message` (flushed), or nothing when disabled."""

    def __init__(self, enabled: bool = True, stream=None):
        self.enabled, self.stream, self.t0 = enabled, stream, time.perf_counter()

    def __call__(self, message: str) -> None:
        if self.enabled:
            print(f"[closed-loop +{time.perf_counter() - self.t0:7.1f} s] {message}", file=self.stream or sys.stdout,
                  flush=True)


def _load_average() -> tuple[float, float, float]:
    """report.load_average as the schema's 3-tuple (zeros where the OS has none)."""
    a, b, c = load_average() or [0.0, 0.0, 0.0]
    return (a, b, c)


def episode_record(task, condition, method, index, outcome, every: int) -> EpisodeRecord:
    """EpisodeOutcome -> EpisodeRecord, traces sampled every `every` steps."""
    sl = slice(0, None, every)
    yaw_deg = np.degrees(outcome.yaw_rad) if len(outcome.yaw_rad) else np.zeros(1)
    residual = np.degrees(outcome.yaw_rad + outcome.alpha_rad) if len(outcome.yaw_rad) else np.zeros(1)
    held = np.degrees(np.abs(outcome.held_yaw_error_rad)) if len(outcome.held_yaw_error_rad) else np.zeros(1)
    drift = np.degrees(np.abs(outcome.base_drift_rad)) if len(outcome.base_drift_rad) else np.zeros(1)
    err = outcome.task_error
    settle = outcome.settle or {}
    shift_mm = np.hypot(*outcome.shift_m.T) * 1e3 if len(outcome.shift_m) else np.zeros(0)
    shift_err_mm = (np.hypot(*(outcome.shift_m - outcome.commanded_shift_m).T) * 1e3
                    if len(outcome.shift_m) else np.zeros(0))
    return EpisodeRecord(
        task=task, condition=condition, method=method, episode=index, seed=outcome.seed, success=outcome.success,
        failure_reason=outcome.failure_reason, steps=outcome.steps, sim_time_s=outcome.sim_time_s,
        wall_s=outcome.wall_s, final_task_error=float(err[-1]) if len(err) else float("nan"),
        initial_yaw_deg=float(np.degrees(outcome.initial_yaw_rad)), max_abs_yaw_deg=float(np.abs(yaw_deg).max()),
        max_abs_in_hand_residual_deg=float(np.abs(residual).max()), max_abs_held_yaw_error_deg=float(held.max()),
        late_abs_held_yaw_error_deg=float(held[len(held) // 2:].mean()), max_abs_base_drift_deg=float(drift.max()),
        settle_holds=int(settle.get("holds", 0)), settled_s=float(settle.get("settled_s", 0.0)),
        settle_ended_at_bound=int(settle.get("ended_at_bound", 0)), statuses=outcome.statuses,
        trace_time_s=[float(v) for v in outcome.time_s[sl]], trace_yaw_rad=[float(v) for v in outcome.yaw_rad[sl]],
        trace_alpha_rad=[float(v) for v in outcome.alpha_rad[sl]],
        trace_task_error=[float(v) for v in err[sl]],
        trace_held_yaw_error_rad=[float(v) for v in outcome.held_yaw_error_rad[sl]],
        trace_base_drift_rad=[float(v) for v in outcome.base_drift_rad[sl]],
        trace_settling=[bool(v) for v in outcome.settling[sl]],
        max_abs_in_hand_shift_mm=float(shift_mm.max()) if len(shift_mm) else 0.0,
        late_abs_held_shift_error_mm=float(shift_err_mm[len(shift_err_mm) // 2:].mean()) if len(shift_err_mm) else 0.0,
        slip_statuses=outcome.slip_statuses,
        trace_shift_m=[[float(a), float(b)] for a, b in outcome.shift_m[sl]],
        trace_commanded_shift_m=[[float(a), float(b)] for a, b in outcome.commanded_shift_m[sl]])


def cell_result(task, condition, method, records, paper) -> CellResult:
    n = len(records)
    k = sum(r.success for r in records)
    lo, hi = wilson_interval(k, n)
    reasons = Counter(r.failure_reason for r in records if not r.success)
    return CellResult(task=task, condition=condition, method=method, n=n, successes=k, success_rate=k / n,
                      wilson_low=lo, wilson_high=hi, failure_reasons=dict(sorted(reasons.items())),
                      paper_success_rate=paper, mean_episode_wall_s=float(np.mean([r.wall_s for r in records])))


class ClosedLoopBenchmark:
    """State of one run: trained parts per task, cells done, episode records, progress with time left."""

    def __init__(self, protocol: ClosedLoopProtocol, out_dir, progress=None):
        self.protocol = protocol
        self.out_dir = Path(out_dir)
        self.progress = progress or Progress()
        self.records: list[EpisodeRecord] = []
        self.sample_efficiency: list[SampleEfficiencyPoint] = []
        self.cells: dict = {}
        self.training: list[TrainingRecord] = []
        self.env_notes: dict = {}
        self.parts: dict = {}  # task -> (fm, bundle): what the GIFs replay
        self._episodes_done = 0
        self._episode_wall = 0.0
        self.total_episodes = self._planned_episodes()

    def _planned_episodes(self, tasks=None, with_se: bool = True) -> int:
        p = self.protocol
        tasks = p.tasks if tasks is None else tasks
        per_task = (len(p.conditions) * len(p.methods) + len(p.table_iv_conditions)
                    + len(p.ablation_conditions) * len(p.ablations))
        per_task += len([c for c in p.table_iv_conditions if c not in p.conditions or "equitac" not in p.methods])
        cells = len(tasks) * per_task
        if p.sample_efficiency is not None and with_se:
            cells += len(p.sample_efficiency.demo_counts) + len(p.sample_efficiency.lag_curve_s) + 1
        return cells * p.episodes

    def _eta(self) -> str:
        if not self._episodes_done:
            return ""
        left = max(self.total_episodes - self._episodes_done, 0) * self._episode_wall / self._episodes_done
        return f", ~{left / 60:.0f} min of episodes left"

    def run_cell(self, task, condition, method, runner, paper) -> CellResult:
        """Run protocol.episodes seeded episodes with `runner`; cached under (task, condition, method)."""
        key = (task, condition, method)
        if key in self.cells:
            return self.cells[key]
        p = self.protocol
        records = []
        for i in range(p.episodes):
            outcome = runner.run_episode(p.episode_seed + i)
            rec = episode_record(task, condition, method, i, outcome, p.replan_every_steps)
            records.append(rec)
            self._episodes_done += 1
            self._episode_wall += outcome.wall_s
        self.records.extend(records)
        cell = cell_result(task, condition, method, records, paper)
        self.cells[key] = cell
        self._log_line({"cell": cell.model_dump(), "episodes": [r.model_dump() for r in records]})
        reasons = ", ".join(f"{k} {v}" for k, v in cell.failure_reasons.items()) or "-"
        self.progress(f"{task:6s} {condition:8s} {method:20s} success {cell.successes}/{cell.n} "
                      f"[{cell.wilson_low:.2f}, {cell.wilson_high:.2f}] failures: {reasons}; "
                      f"{cell.mean_episode_wall_s:.1f} s/episode{self._eta()}")
        return cell

    def _log_line(self, item: dict) -> None:
        """Append one finished item to out_dir/partial.jsonl: a run cut short still has its finished cells."""
        import json

        self.out_dir.mkdir(parents=True, exist_ok=True)
        with open(self.out_dir / "partial.jsonl", "a") as f:
            f.write(json.dumps(item) + "\n")

    # -- training ---------------------------------------------------------------------------------
    def train_policy(self, task, demos, with_tactile: bool, what: str):
        from equitac_sdk.bench.closed_loop.policies import train_task_policy

        self.progress(f"{task}: train {what} on {len(demos)} demonstrations "
                      f"({self.protocol.policy.training_steps} steps)")
        from equitac_sdk.sim.closed_loop.tasks import TASKS

        policy, report = train_task_policy(demos, self.protocol.policy, with_tactile, self.protocol.training_seed,
                                           TASKS[task].scene_fields)
        self.progress(f"{task}: {what} trained in {report.wall_s:.0f} s, loss {report.first_loss:.3f} -> "
                      f"{report.final_loss:.3f}")
        self.training.append(TrainingRecord(task=task, what=what, n_demos=len(demos), n_frames=None,
                                            train_s=report.wall_s, final_loss=report.final_loss, command=None,
                                            eval_mean_error_deg=None))
        self._log_line({"training": self.training[-1].model_dump()})
        return policy

    def train_bundle(self, task, object_name, input_kind: str):
        from equitac_sdk.bench.closed_loop.estimator import build_task_bundle

        self.progress(f"{task}: train the {input_kind} estimator on {self.protocol.estimator.canonical_frames} "
                      f"canonical frames of each of {object_name}")
        from equitac_sdk.sim.closed_loop.tasks import TASKS

        b = build_task_bundle(object_name, self.out_dir / "models" / task, self.protocol.estimator,
                              self.protocol.training_seed, input_kind, progress=self.progress,
                              grasp_offset_m=TASKS[task].grasp_offset_m)
        self.training.append(TrainingRecord(task=task, what=f"estimator_{input_kind}", n_demos=None,
                                            n_frames=b.n_frames, train_s=b.train_s, final_loss=None,
                                            command=b.command, eval_mean_error_deg=b.eval_mean_error_deg))
        self._log_line({"training": self.training[-1].model_dump()})
        return b

    def collect(self, task, n, condition, reorienting: bool = False, lag_s: float = 0.25, error_deg: float = 0.0):
        """n successful demonstrations (tactile frames kept as thumbnails); reorienting: see ReorientingExpert
        (lag_s: its reaction time, error_deg: RMS of its misjudgement of the yaw)."""
        from equitac_sdk.bench.closed_loop.features import tactile_thumbnail
        from equitac_sdk.sim.closed_loop.expert import collect_demonstrations

        from equitac_sdk.sim.closed_loop.expert import Disturbance

        t0 = time.perf_counter()
        push = Disturbance(amplitude_m=self.protocol.disturbance_m.get(task, 0.0))
        if reorienting:
            demos = collect_reorienting_demonstrations(task, n, self.protocol.demo_seed, condition, disturbance=push,
                                                       lag_s=lag_s, error_deg=error_deg)
        else:
            demos = collect_demonstrations(task, n, seed=self.protocol.demo_seed, condition=condition,
                                           keep_tactile=tactile_thumbnail, progress=False, disturbance=push)
        who = (f"reorienting operator ({lag_s:.2f} s reaction, {error_deg:.1f} deg RMS misjudgement)" if reorienting
               else "scripted expert")
        self.progress(f"{task}: {len(demos)} {condition} demonstrations by the {who} in "
                      f"{time.perf_counter() - t0:.0f} s")
        return demos

    # -- the run ------------------------------------------------------------------------------------
    def run(self) -> None:
        """Every task, then the sample-efficiency study, in this process."""
        for task in self.protocol.tasks:
            self.run_task(task)
        se = self.protocol.sample_efficiency
        if se is not None and se.task in self.protocol.tasks:
            self.run_sample_efficiency()

    def run_task(self, task: str) -> None:
        """Demonstrations, training and every cell of one task (Table III, IV, proprioception)."""
        from equitac_sdk.bench.closed_loop.paper import paper_table_iii, paper_table_iv
        from equitac_sdk.sim.closed_loop import make_env

        p = self.protocol
        demos = self.collect(task, p.demos[task], "no_var")
        fm = self.train_policy(task, demos, False, "fm")
        needs_fmt = "fm_tactile" in p.methods or p.equitac_base.get(task) == "fm_tactile"
        fmt = self.train_policy(task, demos, True, "fm_tactile") if needs_fmt else None
        del demos
        probe = make_env(task, "no_var")
        objects = held_object_names(probe)
        self.env_notes[task] = env_note(probe)
        self._log_line({"env_note": [task, self.env_notes[task]]})
        probe.close()
        bundle = self.train_bundle(task, objects, "normals")
        bundle_rgb = self.train_bundle(task, objects, "rgb") if p.table_iv_conditions else None
        self.parts[task] = (fmt if p.equitac_base.get(task) == "fm_tactile" else fm, bundle)
        ablations = [m for m in p.ablations if m != "equitac_raw_tactile" or p.equitac_base.get(task) == "fm_tactile"]
        conditions = list(dict.fromkeys([*p.conditions, *p.table_iv_conditions,
                                         *(p.ablation_conditions if ablations else ())]))
        for condition in conditions:
            env = make_env(task, condition)
            plan: list[tuple[str, float | None]] = []
            if condition in p.conditions:
                plan += [(m, paper_table_iii(m, task, condition)) for m in p.methods]
            if condition in p.table_iv_conditions:
                plan += [("equitac", paper_table_iv("equitac", task, condition)),
                         ("equitac_rgb", paper_table_iv("equitac_rgb", task, condition))]
            if condition in p.ablation_conditions and ablations:
                plan += [("equitac", None)] + [(m, None) for m in ablations]
            for method, paper in plan:
                if (task, condition, method) in self.cells:
                    continue
                self.run_cell(task, condition, method, self._runner(env, task, method, fm, fmt, bundle, bundle_rgb),
                              paper)
            env.close()

    def _runner(self, env, task, method, fm, fmt, bundle, bundle_rgb):
        r = self.protocol.replan_every_steps
        base = fmt if self.protocol.equitac_base.get(task, "fm") == "fm_tactile" else fm
        if method == "fm":
            return make_runner(env, fm, r)
        if method == "fm_tactile":
            return make_runner(env, fmt, r)
        if method == "equitac_slip":
            return make_runner(env, base, r, bundle, adapter_options=EQUITAC_OPTIONS, slip=SLIP_OPTIONS)
        if method == "equitac_rgb":
            return make_runner(env, base, r, bundle_rgb, adapter_options=EQUITAC_OPTIONS)
        if method in ABLATION_OPTIONS:
            proprioception, options = ABLATION_OPTIONS[method]
            return make_runner(env, base, r, bundle, proprioception=proprioception,
                               adapter_options={**EQUITAC_OPTIONS, **options})
        raise ValueError(method)

    def run_sample_efficiency(self) -> None:
        """FM w/T on demo_counts reorientation demos (and at the lag curve's operator lags) vs EquiTac on
        equitac_demos canonical ones."""
        from equitac_sdk.bench.closed_loop.estimator import TaskBundle
        from equitac_sdk.sim.closed_loop import make_env

        p, se = self.protocol, self.protocol.sample_efficiency
        if se is None:
            return
        env = make_env(se.task, se.eval_condition)
        points = [(n, se.operator_lag_s) for n in se.demo_counts]
        points += [(se.lag_curve_demos, lag) for lag in se.lag_curve_s if (se.lag_curve_demos, lag) not in points]
        for n, lag in points:
            demos = self.collect(se.task, n, se.demo_condition, reorienting=True, lag_s=lag,
                                 error_deg=se.operator_error_deg)
            tag = f"fm_tactile@{n}" if lag == se.operator_lag_s else f"fm_tactile@{n}@lag{lag:g}"
            policy = self.train_policy(se.task, demos, True, tag)
            del demos
            cell = self.run_cell(se.task, se.eval_condition, tag, make_runner(env, policy, p.replan_every_steps), None)
            self.sample_efficiency.append(SampleEfficiencyPoint(
                method="fm_tactile", n_demos=n, demo_condition=se.demo_condition, operator_lag_s=lag,
                operator_error_deg=se.operator_error_deg, cell=cell))
            self._log_line({"sample_efficiency": self.sample_efficiency[-1].model_dump()})
        key = (se.task, se.eval_condition, "equitac")
        if se.equitac_demos == p.demos[se.task] and key in self.cells:
            cell = self.cells[key]
        else:
            demos = self.collect(se.task, se.equitac_demos, "no_var")
            fm = self.train_policy(se.task, demos, False, f"fm@{se.equitac_demos}")
            folder = self.out_dir / "models" / se.task / "bundle_normals"
            bundle = TaskBundle(folder, "normals", "", 0, 0.0, "", 0.0)
            cell = self.run_cell(se.task, se.eval_condition, f"equitac@{se.equitac_demos}",
                                 make_runner(env, fm, p.replan_every_steps, bundle, adapter_options=EQUITAC_OPTIONS),
                                 None)
        self.sample_efficiency.append(SampleEfficiencyPoint(method="equitac", n_demos=se.equitac_demos,
                                                            demo_condition="no_var", operator_lag_s=None,
                                                            operator_error_deg=None, cell=cell))
        self._log_line({"sample_efficiency": self.sample_efficiency[-1].model_dump()})
        env.close()

    def report(self, wall_s: float, load_start, command) -> ClosedLoopReport:
        p = self.protocol
        t3 = [c for (t, cond, m), c in self.cells.items() if cond in p.conditions and m in p.methods]
        t4 = [c for (t, cond, m), c in self.cells.items()
              if cond in p.table_iv_conditions and m in ("equitac", "equitac_rgb")]
        ab = [c for (t, cond, m), c in self.cells.items()
              if p.ablations and cond in p.ablation_conditions and (m == "equitac" or m in p.ablations)]
        return ClosedLoopReport(
            schema_version=SCHEMA_VERSION, mode=p.mode, protocol=p, table_iii=t3, table_iv=t4, ablations=ab,
            sample_efficiency=getattr(self, "sample_efficiency", []), training=self.training, episodes=self.records,
            env_notes=self.env_notes,
            machine=MachineInfo(cpu=platform.processor() or platform.machine(), cores=os.cpu_count() or 0,
                                load_average_start=load_start, load_average_end=_load_average()),
            wall_s=wall_s, command=list(command))


def collect_reorienting_demonstrations(task: str, n: int, seed: int, condition: str, max_attempts=None,
                                       disturbance=None, lag_s: float = 0.25, error_deg: float = 0.0) -> list:
    """n successful episodes of the ReorientingExpert (seeds seed, seed + 1, ...), thumbnails kept.

    disturbance: an expert.Disturbance (arm pushes the operator corrects), None for none;
    lag_s / error_deg: the operator's reaction time (s) and yaw misjudgement (deg RMS).
    """
    from equitac_sdk.bench.closed_loop.features import tactile_thumbnail
    from equitac_sdk.errors import InputError
    from equitac_sdk.sim.closed_loop import make_env
    from equitac_sdk.sim.closed_loop.expert import run_episode

    env = make_env(task, condition)
    expert = ReorientingExpert(task, disturbance, lag_s=lag_s, error_deg=error_deg)
    episodes: list = []
    s, limit = int(seed), 3 * n if max_attempts is None else int(max_attempts)
    while len(episodes) < n:
        if s - seed >= limit:
            raise InputError(f"only {len(episodes)} of {n} reorienting {task} demonstrations succeeded in {limit} "
                             "attempts")
        ep = run_episode(env, expert, s, keep_tactile=tactile_thumbnail)
        s += 1
        if ep["success"]:
            episodes.append(ep)
    env.close()
    return episodes


def _reorienting_expert_class():
    import math

    from equitac_sdk.errors import ConfigError
    from equitac_sdk.sim.closed_loop.env import action_to_pose, pose_to_action
    from equitac_sdk.sim.closed_loop.expert import ScriptedExpert
    from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame

    class _ReorientingExpert(ScriptedExpert):
        """The scripted operator who also watches the object and turns the gripper back by the in-hand yaw.

        The paper's sample-efficiency demonstrations "explicitly demonstrate
        reorientation" with a SpaceMouse; this operator sees the in-hand yaw
        theta (privileged, as a human sees the object) `lag_s` late (a reaction
        time) and misjudges it by a constant error drawn per episode
        (N(0, error_deg^2)), and sends plan @ Rot_z(-(theta_seen + error)).
        """

        def __init__(self, task, horizon, noise, disturbance, lag_s: float, error_deg: float):
            super().__init__(task, horizon, noise, disturbance)
            if not (0.0 <= lag_s <= 2.0 and 0.0 <= error_deg <= 20.0):
                raise ConfigError(f"operator lag {lag_s} s / error {error_deg} deg; expected 0..2 s and 0..20 deg")
            self.lag_s, self.error_deg = float(lag_s), float(error_deg)

        def reset(self, env, seed):
            super().reset(env, seed)
            self._env, self._seen = env.unwrapped, []
            self._error_rad = math.radians(self.error_deg) * float(np.random.default_rng([int(seed), 7]).normal())

        def _theta_seen(self, t_s: float) -> float:
            """The in-hand yaw as the operator sees it at t_s: the one lag_s earlier (linear between samples)."""
            self._seen.append((t_s, self._env.in_hand_yaw_rad))
            times = np.array([t for t, _ in self._seen])
            yaws = np.array([y for _, y in self._seen])
            return float(np.interp(t_s - self.lag_s, times, yaws))

        def act(self, obs):
            chunk = super().act(obs)
            t = float(np.asarray(obs["time_s"]).reshape(-1)[0])
            turn = -(self._theta_seen(t) + self._error_rad)
            T = np.stack([action_to_pose(c)[0] for c in chunk])
            return np.stack([pose_to_action(t_, c[7]) for t_, c in zip(apply_yaw_in_tcp_frame(T, turn), chunk)])

    return _ReorientingExpert


def ReorientingExpert(task: str, disturbance=None, lag_s: float = 0.25, error_deg: float = 0.0):
    """A ScriptedExpert that compensates the in-hand yaw (see _ReorientingExpert); built lazily (sim extra)."""
    from equitac_sdk.sim.closed_loop.expert import DEFAULT_HORIZON, Disturbance, OperatorNoise

    return _reorienting_expert_class()(task, DEFAULT_HORIZON, OperatorNoise(), disturbance or Disturbance(),
                                       lag_s, error_deg)


def env_note(env) -> str:
    """One paragraph on what the env's scene state holds and its success test (from the task's docstring)."""
    task = env.unwrapped.task
    doc = type(task).__doc__ or sys.modules[type(task).__module__].__doc__ or ""
    return " ".join(doc.split())


def _job(args):
    """One worker's share: some tasks (and the sample-efficiency study); returns its results as plain data."""
    import torch

    protocol_json, tasks, with_se, out_dir, gifs, rerun_seed = args
    torch.set_num_threads(1)
    protocol = ClosedLoopProtocol.model_validate_json(protocol_json)
    bench = ClosedLoopBenchmark(protocol, out_dir, Progress())
    bench.total_episodes = bench._planned_episodes(tasks, with_se)
    for task in tasks:
        bench.run_task(task)
    if with_se:
        bench.run_sample_efficiency()
    gif_paths = []
    if gifs:
        from equitac_sdk.bench.closed_loop.plots import write_gifs

        gif_paths = write_gifs(protocol, bench, out_dir, bench.progress)
    if rerun_seed is not None:
        from equitac_sdk.bench.closed_loop.recording import write_recordings

        gif_paths += write_recordings(protocol, bench, out_dir, rerun_seed, bench.progress)
    return {"cells": [(k, c.model_dump()) for k, c in bench.cells.items()],
            "records": [r.model_dump() for r in bench.records],
            "training": [t.model_dump() for t in bench.training], "env_notes": bench.env_notes,
            "sample_efficiency": [pt.model_dump() for pt in getattr(bench, "sample_efficiency", [])],
            "gifs": gif_paths}


def plan_jobs(protocol: ClosedLoopProtocol) -> list[tuple[list, bool]]:
    """(tasks, run sample efficiency) per job: one task each, the study with its task (it reuses its cell)."""
    se = protocol.sample_efficiency
    se_task = se.task if se is not None and se.task in protocol.tasks else None
    jobs = [([t], t == se_task) for t in protocol.tasks]
    return sorted(jobs, key=lambda j: not j[1])  # the longest job (with the study) first


def report_from_partial(protocol: ClosedLoopProtocol, out_dir, command) -> ClosedLoopReport:
    """The report of whatever finished so far (out_dir/partial.jsonl), e.g. of a run cut short."""
    import json

    bench = ClosedLoopBenchmark(protocol, out_dir, Progress(enabled=False))
    for line in (Path(out_dir) / "partial.jsonl").read_text().splitlines():
        item = json.loads(line)
        if "cell" in item:
            c = CellResult.model_validate(item["cell"])
            bench.cells[(c.task, c.condition, c.method)] = c
            bench.records += [EpisodeRecord.model_validate(r) for r in item["episodes"]]
        elif "training" in item:
            bench.training.append(TrainingRecord.model_validate(item["training"]))
        elif "sample_efficiency" in item:
            bench.sample_efficiency.append(SampleEfficiencyPoint.model_validate(item["sample_efficiency"]))
        elif "env_note" in item:
            bench.env_notes[item["env_note"][0]] = item["env_note"][1]
    order = {t: i for i, t in enumerate(protocol.tasks)}
    bench.cells = dict(sorted(bench.cells.items(), key=lambda kv: order[kv[0][0]]))
    return bench.report(0.0, _load_average(), command)


def run_closed_loop_benchmark(protocol: ClosedLoopProtocol, out_dir, progress=None, command=None, workers: int = 1,
                              gifs: bool = False, rerun_seed: int | None = None):
    """Run a protocol in `workers` processes (one task per job); returns (ClosedLoopReport, GIF and .rrd paths).

    rerun_seed: also record one EquiTac episode per task (Pert., this seed) to a rerun .rrd (the [viz] extra).

    Results do not depend on the number of workers: every task's training and
    episodes are seeded and independent of the others.
    """
    progress = progress or Progress()
    load_start = _load_average()
    t0 = time.perf_counter()
    jobs = [(protocol.model_dump_json(), tasks, se, str(out_dir), gifs, rerun_seed)
            for tasks, se in plan_jobs(protocol)]
    partial = Path(out_dir) / "partial.jsonl"
    if partial.exists():
        partial.unlink()
    total = ClosedLoopBenchmark(protocol, out_dir, progress)
    progress(f"{protocol.mode} run: tasks {list(protocol.tasks)}, conditions {list(protocol.conditions)}, methods "
             f"{list(protocol.methods)}, {protocol.episodes} episodes per cell, ~{total.total_episodes} episodes, "
             f"{workers} worker(s)")
    if workers <= 1:
        results = [_job(j) for j in jobs]
    else:
        import multiprocessing as mp

        with mp.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            results = list(pool.imap_unordered(_job, jobs))
    order = {t: i for i, t in enumerate(protocol.tasks)}
    gif_paths = []
    cells = {}
    for res in results:
        for key, c in res["cells"]:
            cells[tuple(key)] = CellResult.model_validate(c)
        total.records += [EpisodeRecord.model_validate(r) for r in res["records"]]
        total.training += [TrainingRecord.model_validate(t) for t in res["training"]]
        total.env_notes.update(res["env_notes"])
        if res["sample_efficiency"]:
            total.sample_efficiency = [SampleEfficiencyPoint.model_validate(pt) for pt in res["sample_efficiency"]]
        gif_paths += res["gifs"]
    total.cells = dict(sorted(cells.items(), key=lambda kv: order[kv[0][0]]))
    total.records.sort(key=lambda r: (order[r.task], r.condition, r.method, r.episode))
    total.training.sort(key=lambda t: order[t.task])
    total.env_notes = dict(sorted(total.env_notes.items(), key=lambda kv: order[kv[0]]))
    report = total.report(time.perf_counter() - t0, load_start, command if command is not None else sys.argv)
    return report, sorted(gif_paths)
