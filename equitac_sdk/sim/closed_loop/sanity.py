"""What the envs demand of a corrector: the scripted expert bare and with an oracle correction.

python -m equitac_sdk.sim.closed_loop.sanity [--episodes 10] [--tasks ...] [--json F]

For every task x condition, runs the scripted expert (the demonstrator: it
assumes the canonical grasp) on seeds 0..N-1, once bare and once with an
oracle correction: every target turned by Rot_z(-theta) about TCP z with
theta the TRUE in-hand yaw of the current step (the best any tactile
corrector can do, with no estimation error and no delay). The bare expert
should succeed in No Var. and fail under Var. Init. / Pert.; the oracle
should succeed everywhere. Prints a table with the failure reasons.
"""
from __future__ import annotations

import argparse
import json
import re
import sys
import time
from collections import Counter

from equitac_sdk.sim.closed_loop import CONDITION_NAMES, make_env
from equitac_sdk.sim.closed_loop.env import action_to_pose, pose_to_action
from equitac_sdk.sim.closed_loop.expert import DEFAULT_REPLAN_EVERY, make_expert
from equitac_sdk.sim.closed_loop.tasks import TASKS
from equitac_sdk.sim.closed_loop.tasks.base import rot_tcp_z


def run(env, expert, seed: int, oracle: bool) -> dict:
    obs, info = env.reset(seed=seed)
    expert.reset(env, seed)
    done, k, steps = False, DEFAULT_REPLAN_EVERY, 0
    while not done:
        if k >= DEFAULT_REPLAN_EVERY:
            chunk, k = expert.act(obs), 0
        a = chunk[k]
        k += 1
        if oracle:
            T, g = action_to_pose(a)
            T[:3, :3] = T[:3, :3] @ rot_tcp_z(-info["in_hand_yaw_rad"])
            a = pose_to_action(T, g)
        obs, _, term, trunc, info = env.step(a)
        steps += 1
        done = term or trunc
    return {"seed": seed, "success": info["success"], "failure_reason": info["failure_reason"], "steps": steps}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m equitac_sdk.sim.closed_loop.sanity", description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    p.add_argument("--json", default=None, help="save the rows (per-episode records included)")
    p.add_argument("--from-json", default=None, help="print the table of a saved run instead of running")
    a = p.parse_args(argv)
    if a.from_json:
        with open(a.from_json) as f:
            print_table(json.load(f))
        return 0
    rows = []
    t0 = time.perf_counter()
    for task in a.tasks:
        expert = make_expert(task)
        for cond in CONDITION_NAMES:
            env = make_env(task, cond)
            for oracle in (False, True):
                eps = [run(env, expert, s, oracle) for s in range(a.episodes)]
                n_ok = sum(e["success"] for e in eps)
                reasons = Counter(_short(e["failure_reason"]) for e in eps if not e["success"])
                rows.append({"task": task, "condition": cond, "method": "oracle" if oracle else "bare",
                             "successes": n_ok, "episodes": a.episodes, "reasons": dict(reasons), "episodes_detail": eps})
                print(f"[equitac closed-loop] {task} {cond} {'oracle' if oracle else 'bare'}: {n_ok}/{a.episodes} "
                      f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr, flush=True)
    print_table(rows)
    print(f"wall time {time.perf_counter() - t0:.0f} s")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1)
    return 0


def _short(reason: str) -> str:
    """A failure reason without its figures, so that equal reasons group: 'time limit: #% of ...'."""
    return re.sub(r"[-+]?\d+(\.\d+)?", "#", reason.split(" (")[0])


def print_table(rows: list) -> None:
    """Markdown table: one line per task x condition, bare and oracle side by side."""
    print("| task | condition | expert (bare) | expert + oracle correction | failure reasons (bare; oracle) |")
    print("|---|---|---|---|---|")
    for i in range(0, len(rows), 2):
        b, o = rows[i], rows[i + 1]
        fmt = lambda r: ", ".join(f"{k} x{v}" for k, v in _regroup(r).items()) or "-"  # noqa: E731
        print(f"| {b['task']} | {b['condition']} | {b['successes']}/{b['episodes']} | {o['successes']}/{o['episodes']} "
              f"| {fmt(b)}; {fmt(o)} |")


def _regroup(row: dict) -> dict:
    return dict(Counter(_short(e["failure_reason"]) for e in row["episodes_detail"] if not e["success"]))


if __name__ == "__main__":
    raise SystemExit(main())
