"""Pictures of the four closed-loop tasks (docs/img/closed_loop_<task>.png, closed_loop_tasks.png).

python -m equitac_sdk.sim.closed_loop.pictures [--out-dir docs/img] [--seed 0]

For each task: the scripted expert in No Var. (start, middle, end of the
episode, side camera looking along TCP z, so the in-hand yaw is a rotation in
the image), the same seed under Var. Init. at the end (the bare expert fails),
and the Taxim tactile frames the policy receives at both in-hand yaws. Plus one
overview of all four tasks at the end of their No Var. episodes.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path


from equitac_sdk.sim.closed_loop import make_env
from equitac_sdk.sim.closed_loop.expert import make_expert
from equitac_sdk.sim.closed_loop.tasks import TASKS


def _run(task, condition, seed, capture_fracs, camera):
    """Expert episode; renders at the given fractions of its length. Returns (images, infos, tactile frames)."""
    env = make_env(task, condition, render_mode="rgb_array", camera=camera, render_hw_px=(360, 480))
    expert = make_expert(task)
    obs, info = env.reset(seed=seed)
    expert.reset(env, seed)
    n_est = int(round(min(expert.plan_duration_s + 0.3, env.time_limit_s) / env.dt_s))
    marks = sorted({min(int(f * n_est), n_est) for f in capture_fracs})
    images, infos, tactile = {}, {}, obs["tactile"]
    if 0 in marks:
        images[0], infos[0] = env.render(), info
    done, k, step = False, 3, 0
    while not done:
        if k >= 3:
            chunk, k = expert.act(obs), 0
        obs, _, term, trunc, info = env.step(chunk[k])
        k += 1
        step += 1
        done = term or trunc
        if step in marks or done:
            images[step], infos[step] = env.render(), info
    env.close()
    return images, infos, tactile


def task_picture(task: str, out: Path, seed: int = 0) -> dict:
    """Write docs/img/closed_loop_<task>.png; returns the outcomes shown."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    imgs, infos, tac0 = _run(task, "no_var", seed, (0.0, 0.5), "side")
    bad, bad_infos, tac1 = _run(task, "var_init", seed, (), "side")
    steps = sorted(imgs)
    fig, ax = plt.subplots(1, 6, figsize=(22, 3.8))
    for a, s, title in zip(ax[:3], steps[:3], ("start", "middle", "end")):
        inf = infos[s]
        a.imshow(imgs[s])
        verdict = "success" if inf["success"] else (inf["failure_reason"] or "running")
        a.set_title(f"No Var., {title} (t = {s / 30:.1f} s)\n{verdict}", fontsize=9)
    last = max(bad)
    inf = bad_infos[last]
    ax[3].imshow(bad[last])
    ax[3].set_title(f"Var. Init. {math.degrees(inf['initial_yaw_rad']):+.0f} deg, same expert\n"
                    f"{'success' if inf['success'] else inf['failure_reason']}", fontsize=9, wrap=True)
    ax[4].imshow(tac0)
    ax[4].set_title(f"tactile, in-hand yaw {math.degrees(infos[steps[0]]['in_hand_yaw_rad']):+.1f} deg", fontsize=9)
    ax[5].imshow(tac1)
    ax[5].set_title(f"tactile, in-hand yaw {math.degrees(inf['initial_yaw_rad']):+.1f} deg", fontsize=9)
    for a in ax:
        a.set_xticks([])
        a.set_yticks([])
    fig.suptitle(f"{task}: held {infos[steps[0]]['held_object']}", fontsize=11)
    fig.tight_layout()
    path = out / f"closed_loop_{task}.png"
    fig.savefig(path, dpi=70)
    plt.close(fig)
    return {"task": task, "no_var_success": bool(infos[max(infos)]["success"]),
            "var_init_success": bool(inf["success"]), "var_init_reason": inf["failure_reason"], "path": str(path)}


def overview_picture(out: Path, seed: int = 0) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 4, figsize=(18, 3.9))
    for a, task in zip(ax, TASKS):
        imgs, infos, _ = _run(task, "no_var", seed, (0.8,), "overview")
        s = sorted(imgs)[0]
        a.imshow(imgs[s])
        a.set_title(f"{task} (expert, No Var., t = {s / 30:.1f} s)", fontsize=10)
        a.set_xticks([])
        a.set_yticks([])
    fig.tight_layout()
    path = out / "closed_loop_tasks.png"
    fig.savefig(path, dpi=70)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m equitac_sdk.sim.closed_loop.pictures", description=__doc__.split("\n")[0])
    p.add_argument("--out-dir", default="docs/img")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--tasks", nargs="+", default=list(TASKS))
    a = p.parse_args(argv)
    out = Path(a.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for task in a.tasks:
        print(task_picture(task, out, a.seed), flush=True)
    print(overview_picture(out, a.seed), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
