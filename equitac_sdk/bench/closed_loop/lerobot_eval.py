"""`equitac bench closed-loop --base lerobot:CHECKPOINT_DIR`: a LeRobot-trained policy, bare and wrapped by EquiTac.

One task (the one the checkpoint's dataset was recorded on, `equitac record-dataset`): the task's EquiTac
bundle is trained as in the main benchmark (the estimator on the held object's canonical frames), then
`protocol.episodes` seeded episodes per condition for the bare checkpoint and for
`EquitacLeRobotPolicy(checkpoint, corrector)` with the recommended adapter settings (state layout,
proprioception `correction_reached`, settling, tactile view). Rows are named after the policy type:
"ACT" and "ACT + EquiTac". Cells, Wilson intervals and failure reasons as in Table III.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

LABELS = {"act": "ACT", "diffusion": "Diffusion"}


def task_bundle(bench, task: str, objects, given, out_dir):
    """The task's EquiTac bundle: `given` (a bundle folder), else out_dir/models/TASK/bundle_normals if the main
    benchmark wrote it there, else trained now (needs the train extra: escnn, which cannot share lerobot's numpy 2
    venv, so in .venv-lerobot pass a bundle trained with the development venv)."""
    from equitac_sdk.bench.closed_loop.estimator import TaskBundle
    from equitac_sdk.cli.extras import installed
    from equitac_sdk.errors import ConfigError

    folder = Path(given) if given else Path(out_dir) / "models" / task / "bundle_normals"
    if (folder / "bundle.json").is_file():
        bench.progress(f"{task}: EquiTac bundle {folder}")
        return TaskBundle(folder, "normals", "+".join(objects), 0, 0.0, f"given: {folder}", float("nan"))
    if given:
        raise ConfigError(f"--equitac-bundle {given} is not a bundle folder (no bundle.json)")
    if not installed("escnn"):
        raise ConfigError(f"no EquiTac bundle for {task} at {folder} and no escnn here to train one (lerobot's venv has "
                          f"numpy 2); train it with the development venv: `.venv/bin/equitac bench closed-loop "
                          f"--tasks {task} --methods equitac --out-dir {out_dir}` (or --quick), then run this again "
                          "(or pass --equitac-bundle DIR)")
    return bench.train_bundle(task, objects, "normals")


def run_lerobot_base(protocol, checkpoint, out_dir, progress, equitac_bundle=None) -> dict:
    """Run the cells; returns a JSON-able result (settings, cells, episodes) and prints the table."""
    from equitac_sdk.bench.closed_loop.benchmark import ClosedLoopBenchmark, held_object_names
    from equitac_sdk.bench.closed_loop.lerobot_base import LeRobotBase
    from equitac_sdk.bench.closed_loop.runner import EQUITAC_OPTIONS, make_runner
    from equitac_sdk.bench.report import environment
    from equitac_sdk.errors import ConfigError
    from equitac_sdk.sim.closed_loop import make_env

    if len(protocol.tasks) != 1:
        raise ConfigError(f"--base lerobot:DIR evaluates one checkpoint on the task its dataset was recorded on; "
                          f"got tasks {list(protocol.tasks)}: expected --tasks TASK")
    task = protocol.tasks[0]
    t0 = time.perf_counter()
    base = LeRobotBase(checkpoint, task)
    label = LABELS.get(base.kind, base.kind)
    bench = ClosedLoopBenchmark(protocol, out_dir, progress)
    probe = make_env(task, "no_var")
    objects = held_object_names(probe)
    probe.close()
    bundle = task_bundle(bench, task, objects, equitac_bundle, out_dir)
    methods = {f"lerobot_{base.kind}": label, f"lerobot_{base.kind}_equitac": f"{label} + EquiTac"}
    r = protocol.replan_every_steps
    for condition in protocol.conditions:
        env = make_env(task, condition)
        bench.run_cell(task, condition, f"lerobot_{base.kind}", make_runner(env, base, r), None)
        bench.run_cell(task, condition, f"lerobot_{base.kind}_equitac",
                       make_runner(env, base, r, bundle, adapter_options=EQUITAC_OPTIONS), None)
        env.close()
    train_cfg = Path(checkpoint) / "train_config.json"
    result = {
        "checkpoint": str(checkpoint), "policy_type": base.kind, "task": task, "bundle": str(bundle.folder),
        "conditions": list(protocol.conditions), "episodes": protocol.episodes, "episode_seed": protocol.episode_seed,
        "training": json.loads(train_cfg.read_text()) if train_cfg.is_file() else None,
        "methods": methods, "machine": environment(), "wall_s": time.perf_counter() - t0,
        "cells": [c.model_dump() for c in bench.cells.values()],
        "episodes_records": [e.model_dump() for e in bench.records],
    }
    print_lerobot_table(result)
    return result


def print_lerobot_table(result: dict) -> None:
    """Table III's format: success rate [Wilson 95 %] per condition, then the failure reasons."""
    from equitac_sdk.bench.closed_loop.protocol import CONDITION_LABELS
    from equitac_sdk.bench.report import print_table

    cells = {(c["condition"], c["method"]): c for c in result["cells"]}
    rows, reasons = [], []
    for method, label in result["methods"].items():
        row = [label]
        for cond in result["conditions"]:
            c = cells.get((cond, method))
            row.append("-" if c is None else f"{c['successes'] / c['n']:.2f} [{c['wilson_low']:.2f}, "
                                             f"{c['wilson_high']:.2f}]")
            if c is not None and c["failure_reasons"]:
                reasons.append(f"  {label}, {CONDITION_LABELS.get(cond, cond)}: " +
                               ", ".join(f"{k} {v}" for k, v in c["failure_reasons"].items()))
        rows.append(row)
    print_table(f"{result['task']}: LeRobot {result['policy_type']} checkpoint, success over {result['episodes']} "
                f"episodes (seeds {result['episode_seed']}..), Wilson 95 %",
                ["method", *[CONDITION_LABELS.get(c, c) for c in result["conditions"]]], rows)
    if reasons:
        print("failure reasons:")
        for line in reasons:
            print(line)
