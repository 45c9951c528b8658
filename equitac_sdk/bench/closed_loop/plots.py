"""Figures of a closed-loop run, drawn from the saved report: success bars, traces, sample efficiency; GIFs.

write_plots(report, out_dir) redraws everything from the JSON alone:
    closed_loop_table_iii.png     success rate per task x condition x method, Wilson 95 % bars, paper ticks
    closed_loop_traces_TASK.png   one Var. Init. episode (same seed) per method: in-hand yaw and alpha, the
                                  true metric (held object's world yaw error, base drift), task error
    closed_loop_sample_efficiency.png   success against demonstrations, and against the operator's lag
write_gifs(protocol, bench, out_dir) replays one Pert. episode per task with the
bare FM and with EquiTac (same seed, rendered offscreen) side by side.
"""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from equitac_sdk.bench.closed_loop.protocol import CONDITION_LABELS, METHOD_LABELS, TASK_LABELS  # noqa: E402

_COLORS = {"expert": "tab:red", "expert+equitac": "tab:cyan", "fm": "tab:gray", "fm_tactile": "tab:orange", "equitac": "tab:blue", "equitac_rgb": "tab:purple",
           "equitac_as_measured": "tab:green", "equitac_no_settle": "tab:olive", "equitac_commanded": "tab:brown",
           "equitac_raw_tactile": "tab:pink"}


def plot_table_iii(report, path) -> Path:
    p = report.protocol
    by = {(c.task, c.condition, c.method): c for c in report.table_iii}
    fig, axes = plt.subplots(1, len(p.tasks), figsize=(4.2 * len(p.tasks), 3.6), squeeze=False, sharey=True)
    width = 0.8 / len(p.methods)
    for ax, task in zip(axes[0], p.tasks):
        for j, m in enumerate(p.methods):
            xs, ys, lo, hi, paper = [], [], [], [], []
            for i, cond in enumerate(p.conditions):
                c = by.get((task, cond, m))
                if c is None:
                    continue
                xs.append(i + (j - (len(p.methods) - 1) / 2) * width)
                ys.append(c.success_rate)
                lo.append(c.success_rate - c.wilson_low)
                hi.append(c.wilson_high - c.success_rate)
                paper.append(c.paper_success_rate)
            ax.bar(xs, ys, width, yerr=[lo, hi], capsize=2, color=_COLORS.get(m), label=METHOD_LABELS.get(m, m))
            for x, pr in zip(xs, paper):
                if pr is not None:
                    ax.plot([x - width / 2, x + width / 2], [pr, pr], "k-", lw=1.5)
        ax.set_xticks(range(len(p.conditions)), [CONDITION_LABELS[c] for c in p.conditions])
        ax.set_title(f"{TASK_LABELS[task]} ({p.demos[task]} demos)")
        ax.set_ylim(0, 1.05)
    axes[0][0].set_ylabel(f"success rate ({p.episodes} episodes)")
    axes[0][-1].legend(fontsize=7, loc="lower right", title="black tick: paper", title_fontsize=7)
    fig.suptitle("Closed loop in simulation (MuJoCo + Taxim), Wilson 95 % intervals", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_traces(report, task, path, condition: str = "var_init", episode: int = 0,
                methods=("fm", "fm_tactile", "equitac", "equitac_no_settle", "equitac_commanded")) -> Path | None:
    """report: anything with .episodes (EpisodeRecord list). The middle panel is the true metric."""
    recs = [r for r in report.episodes if r.task == task and r.condition == condition and r.episode == episode
            and r.method in methods]
    if not recs:
        return None
    fig, axes = plt.subplots(3, 1, figsize=(7, 7.5), sharex=True)
    for r in recs:
        t = np.asarray(r.trace_time_s)
        col = _COLORS.get(r.method)
        lab = f"{METHOD_LABELS.get(r.method, r.method)} ({'success' if r.success else r.failure_reason[:40]})"
        axes[0].plot(t, np.degrees(r.trace_yaw_rad), color=col, label=lab)
        axes[0].plot(t, np.degrees(r.trace_alpha_rad), color=col, ls="--")
        axes[1].plot(t, np.degrees(r.trace_held_yaw_error_rad), color=col)
        axes[1].plot(t, np.degrees(r.trace_base_drift_rad), color=col, ls=":")
        held = np.asarray(r.trace_settling, dtype=bool)
        if held.any():
            axes[1].fill_between(t, -1, 1, where=held, color=col, alpha=0.15, step="mid", lw=0)
        axes[2].plot(t, r.trace_task_error, color=col)
    axes[0].set_ylabel("in-hand yaw (solid),\nalpha (dashed) (deg)")
    axes[1].set_ylabel("held object's world yaw error\n(solid), base drift (dotted) (deg)")
    axes[1].axhline(0.0, color="k", lw=0.5)
    axes[2].set_ylabel("task error")
    axes[2].set_xlabel("time (s); shaded: settling")
    axes[0].legend(fontsize=7)
    axes[0].set_title(f"{TASK_LABELS[task]}, {CONDITION_LABELS[condition]}, seed {recs[0].seed}", fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_sample_efficiency(report, path) -> Path | None:
    pts = report.sample_efficiency
    if not pts:
        return None
    se = report.protocol.sample_efficiency
    fig, (ax, ax_lag) = plt.subplots(1, 2, figsize=(9.5, 3.6), sharey=True)
    fmt = [pt for pt in pts if pt.method == "fm_tactile" and pt.operator_lag_s == se.operator_lag_s]
    eq = [pt for pt in pts if pt.method == "equitac"]

    def bars(points, xs, axis, **style):
        y = np.array([pt.cell.success_rate for pt in points])
        err = [y - [pt.cell.wilson_low for pt in points], [pt.cell.wilson_high for pt in points] - y]
        axis.errorbar(xs, y, yerr=err, capsize=3, **style)

    if fmt:
        bars(fmt, [pt.n_demos for pt in fmt], ax, marker="o", color=_COLORS["fm_tactile"],
             label=f"FM w/T, demos with reorientations (operator lag {se.operator_lag_s:.2f} s)")
    for pt in eq:
        for axis in (ax, ax_lag):
            bars([pt], [pt.n_demos] if axis is ax else [0.0], axis, marker="*", ms=12, ls="none",
                 color=_COLORS["equitac"], label=f"EquiTac, {pt.n_demos} canonical demos")
    ax.axhline(0.90, color=_COLORS["equitac"], ls=":", lw=1, label="paper: EquiTac 0.90 (10 demos)")
    ax.axhline(0.75, color=_COLORS["fm_tactile"], ls=":", lw=1, label="paper: FM w/T best 0.75 (60 demos)")
    ax.set_xlabel("demonstrations")
    ax.set_ylabel(f"success ({CONDITION_LABELS[se.eval_condition]})")
    ax.set_ylim(0, 1.05)
    ax.set_title(f"Sample efficiency, {TASK_LABELS[se.task]}", fontsize=10)
    ax.legend(fontsize=6)
    curve = sorted((pt for pt in pts if pt.method == "fm_tactile" and pt.n_demos == se.lag_curve_demos
                    and pt.operator_lag_s is not None), key=lambda pt: pt.operator_lag_s)
    if curve:
        bars(curve, [pt.operator_lag_s for pt in curve], ax_lag, marker="o", color=_COLORS["fm_tactile"],
             label=f"FM w/T, {se.lag_curve_demos} demos")
    ax_lag.axvspan(0.2, 0.25, color="k", alpha=0.1, label="human simple reaction time")
    ax_lag.set_xlabel(f"reorienting operator's lag (s), misjudgement {se.operator_error_deg:.1f} deg RMS")
    ax_lag.set_title("FM w/T against the operator's lag", fontsize=10)
    ax_lag.legend(fontsize=6)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def write_plots(report, out_dir) -> list[str]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths: list = [plot_table_iii(report, out / "closed_loop_table_iii.png")]
    for task in report.protocol.tasks:
        paths.append(plot_traces(report, task, out / f"closed_loop_traces_{task}.png"))
    paths.append(plot_sample_efficiency(report, out / "closed_loop_sample_efficiency.png"))
    return [str(p) for p in paths if p is not None]


def _label(frame: np.ndarray, text: str) -> np.ndarray:
    """Frame with a dark caption strip on top (matplotlib text rendering, no extra font dependency)."""
    h, w = frame.shape[:2]
    fig = plt.figure(figsize=(w / 100, h / 100), dpi=100)
    ax = fig.add_axes((0.0, 0.0, 1.0, 1.0))
    ax.imshow(frame)
    ax.axis("off")
    ax.text(4, 14, text, color="w", fontsize=8, backgroundcolor=(0, 0, 0, 0.6))
    fig.canvas.draw()
    img = np.asarray(getattr(fig.canvas, "buffer_rgba")())[..., :3].copy()  # the Agg canvas
    plt.close(fig)
    return img


def write_gifs(protocol, bench, out_dir, progress=print, condition: str = "pert", fps: int = 10) -> list[str]:
    """One GIF per task: the bare base policy | EquiTac on the same Pert. seed, rendered every 3rd step (10 Hz)."""
    import imageio.v2 as imageio

    from equitac_sdk.bench.closed_loop.runner import EQUITAC_OPTIONS, make_runner
    from equitac_sdk.sim.closed_loop import make_env

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    seed = protocol.episode_seed
    r = protocol.replan_every_steps
    for task, (fm, bundle) in bench.parts.items():
        base = METHOD_LABELS[protocol.equitac_base.get(task, "fm")].split(" (")[0]  # FM, or FM w/T for Straw
        env = make_env(task, condition, render_mode="rgb_array")
        bare = make_runner(env, fm, r, render_every_steps=r).run_episode(seed)
        wrapped = make_runner(env, fm, r, bundle, render_every_steps=r, adapter_options=EQUITAC_OPTIONS).run_episode(seed)
        env.close()
        n = max(len(bare.frames), len(wrapped.frames))
        frames = []
        for i in range(n):
            a = bare.frames[min(i, len(bare.frames) - 1)]
            b = wrapped.frames[min(i, len(wrapped.frames) - 1)]
            left = _label(a, f"{base}: {'success' if bare.success else bare.failure_reason}"
                          if i >= len(bare.frames) - 1 else f"{base}  t={bare.time_s[min(i * r, len(bare.time_s) - 1)]:.1f} s")
            right = _label(b, f"EquiTac: {'success' if wrapped.success else wrapped.failure_reason}"
                           if i >= len(wrapped.frames) - 1 else
                           f"EquiTac  t={wrapped.time_s[min(i * r, len(wrapped.time_s) - 1)]:.1f} s")
            frames.append(np.concatenate([left, right], axis=1))
        path = out / f"closed_loop_{task}_pert.gif"
        imageio.mimsave(path, frames, duration=1.0 / fps, loop=0)
        progress(f"{task}: GIF of seed {seed} under {CONDITION_LABELS[condition]} ({base} {bare.success}, "
                 f"EquiTac {wrapped.success}) -> {path}")
        paths.append(str(path))
    return paths
