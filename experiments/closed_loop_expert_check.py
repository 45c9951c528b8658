"""EquiTac around the scripted expert: what the corrector alone adds when the base policy itself is sound.

    python experiments/closed_loop_expert_check.py --task flower --bundle DIR --episodes 10 --json F [--plot P.png]

The expert (equitac_sdk.sim.closed_loop.expert) plans for the canonical grasp;
wrapped by EquitacLeRobotPolicy with the task's corrector bundle (as
`equitac bench closed-loop` trains it, DIR = OUT/models/TASK/bundle_normals)
it runs the same seeded Var. Init. / Pert. episodes as the bare expert.
Prints success with Wilson 95 % intervals and failure reasons; --json writes
the cells and episode records (bench.closed_loop.schema models).
"""
from __future__ import annotations

import argparse
import json
import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--task", default="flower")
    p.add_argument("--bundle", required=True, help="corrector bundle folder (normal-map estimator)")
    p.add_argument("--conditions", nargs="+", default=["var_init", "pert"])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--seed", type=int, default=1000, help="seed of episode 0 (the bench's episode_seed)")
    p.add_argument("--json", default=None)
    p.add_argument("--plot", default=None, help="PNG of episode 0 under Pert.: in-hand yaw and alpha, the held object's world yaw error, task error")
    args = p.parse_args(argv)

    from pathlib import Path

    from equitac_sdk.bench.closed_loop.benchmark import cell_result, episode_record
    from equitac_sdk.bench.closed_loop.runner import EQUITAC_OPTIONS, make_runner
    from equitac_sdk.bench.closed_loop.estimator import TaskBundle
    from equitac_sdk.bench.closed_loop.features import scene_axes
    from equitac_sdk.bench.closed_loop.policies import ExpertChunkPolicy
    from equitac_sdk.sim.closed_loop import make_env
    from equitac_sdk.sim.closed_loop.tasks import TASKS
    from equitac_sdk.sim.closed_loop.tasks.base import R_WORLD_TCP_CANONICAL
    from equitac_sdk.geometry import se3

    q_ref = se3.matrix_to_quat_xyzw(R_WORLD_TCP_CANONICAL)
    bundle = TaskBundle(Path(args.bundle), "normals", "", 0, 0.0, "", 0.0)
    cells, records = [], []
    for condition in args.conditions:
        env = make_env(args.task, condition)
        expert = ExpertChunkPolicy(args.task, env, q_ref, scene_axes(TASKS[args.task].scene_fields))
        for method, runner in (("expert", make_runner(env, expert, 3)),
                               ("expert+equitac", make_runner(env, expert, 3, bundle, adapter_options=EQUITAC_OPTIONS))):
            recs = [episode_record(args.task, condition, method, i, runner.run_episode(args.seed + i), 3)
                    for i in range(args.episodes)]
            cell = cell_result(args.task, condition, method, recs, None)
            reasons = ", ".join(f"{k} x{v}" for k, v in cell.failure_reasons.items()) or "-"
            print(f"{args.task} {condition:8s} {method:15s} {cell.successes}/{cell.n} = {cell.success_rate:.2f} "
                  f"[{cell.wilson_low:.2f}, {cell.wilson_high:.2f}]  late |held object's world yaw error| mean "
                  f"{sum(r.late_abs_held_yaw_error_deg for r in recs) / len(recs):.1f} deg; failures: {reasons}",
                  flush=True)
            cells.append(cell)
            records += recs
        env.close()
    if args.plot:
        from types import SimpleNamespace

        from equitac_sdk.bench.closed_loop.plots import plot_traces

        plot_traces(SimpleNamespace(episodes=records), args.task, args.plot, "pert", 0, ("expert", "expert+equitac"))
    if args.json:
        Path(args.json).write_text(json.dumps({"cells": [c.model_dump() for c in cells],
                                               "episodes": [r.model_dump() for r in records]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
