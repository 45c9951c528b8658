"""Tables of a closed-loop report, printed from the saved JSON (ClosedLoopReport), beside the paper's figures."""
from __future__ import annotations

from equitac_sdk.bench.closed_loop.paper import PAPER_SAMPLE_EFFICIENCY
from equitac_sdk.bench.closed_loop.protocol import CONDITION_LABELS, METHOD_LABELS, TASK_LABELS
from equitac_sdk.bench.closed_loop.schema import ClosedLoopReport


def _cell(c) -> str:
    if c is None:
        return "-"
    paper = "  -  " if c.paper_success_rate is None else f"{c.paper_success_rate:.2f}"
    return f"{c.success_rate:.2f} [{c.wilson_low:.2f},{c.wilson_high:.2f}] ({paper})"


def _grid(cells, tasks, methods, conditions, title: str, note: str) -> list[str]:
    by = {(c.task, c.method, c.condition): c for c in cells}
    w = 26
    lines = [title, note, f"{'task':7s} {'method':34s} " + " ".join(f"{CONDITION_LABELS[c]:{w}s}" for c in conditions)]
    for t in tasks:
        for m in methods:
            row = [by.get((t, m, c)) for c in conditions]
            if all(r is None for r in row):
                continue
            lines.append(f"{TASK_LABELS[t]:7s} {METHOD_LABELS.get(m, m):34s} " + " ".join(f"{_cell(r):{w}s}" for r in row))
    return lines


def true_metric_lines(report: ClosedLoopReport, cells) -> list[str]:
    """Per cell of a wrapped method: where the held object sat (the true metric) and how much the base drifted."""
    out = [f"  {'task':7s} {'condition':10s} {'method':32s} {'late |held err|':>16s} {'max |drift|':>12s} "
           f"{'settled':>8s}  (deg, deg, s: means over the cell's episodes)"]
    for c in cells:
        recs = [r for r in report.episodes if (r.task, r.condition, r.method) == (c.task, c.condition, c.method)]
        if not recs or c.method.startswith("fm"):
            continue
        late = sum(r.late_abs_held_yaw_error_deg for r in recs) / len(recs)
        drift = sum(r.max_abs_base_drift_deg for r in recs) / len(recs)
        settled = sum(r.settled_s for r in recs) / len(recs)
        out.append(f"  {TASK_LABELS[c.task]:7s} {CONDITION_LABELS[c.condition]:10s} "
                   f"{METHOD_LABELS.get(c.method, c.method):32s} {late:16.2f} {drift:12.2f} {settled:8.2f}")
    return out


def shift_metric_lines(report: ClosedLoopReport, cells) -> list[str]:
    """Per cell where the object slid: how far (sim state) and how far from the demonstrations' grasp it was
    while the task was done (the slide minus the commanded shift, late half), mm."""
    out = [f"  {'task':7s} {'condition':12s} {'method':32s} {'max |slide|':>12s} {'late |slide - shift|':>21s}  "
           "(mm: means over the cell's episodes)"]
    for c in cells:
        recs = [r for r in report.episodes if (r.task, r.condition, r.method) == (c.task, c.condition, c.method)]
        if not recs or max(r.max_abs_in_hand_shift_mm for r in recs) < SLID_MM:
            continue
        slide = sum(r.max_abs_in_hand_shift_mm for r in recs) / len(recs)
        late = sum(r.late_abs_held_shift_error_mm for r in recs) / len(recs)
        out.append(f"  {TASK_LABELS[c.task]:7s} {CONDITION_LABELS[c.condition]:12s} "
                   f"{METHOD_LABELS.get(c.method, c.method):32s} {slide:12.2f} {late:21.2f}")
    return out


#: a cell whose object slid less than this (mm) gets no row in the slide table
SLID_MM = 0.5


def failure_lines(cells) -> list[str]:
    out = []
    for c in cells:
        if c.failure_reasons:
            reasons = ", ".join(f"{k} x{v}" for k, v in c.failure_reasons.items())
            out.append(f"  {TASK_LABELS[c.task]} / {CONDITION_LABELS[c.condition]} / "
                       f"{METHOD_LABELS.get(c.method, c.method)}: {reasons}")
    return out


def format_tables(report: ClosedLoopReport) -> str:
    """Every table of the report as plain text (what the CLI prints and docs/closed_loop.md quotes)."""
    p = report.protocol
    n = p.episodes
    lines = _grid(report.table_iii, p.tasks, p.methods, p.conditions,
                  f"Table III: success rate over {n} seeded episodes per cell, Wilson 95 % interval, "
                  "(paper, real robot)",
                  "  demos per task: " + ", ".join(f"{TASK_LABELS[t]} {p.demos[t]}" for t in p.tasks)
                  + "; FM ~ the paper's FM (RGB), FM w/T ~ FM (RGB w/T)")
    lines += ["", "Table III failure reasons:"] + (failure_lines(report.table_iii) or ["  none"])
    if report.table_iv:
        conds: list = [c for c in ("no_var", "pert") if c in p.table_iv_conditions]
        lines += [""] + _grid(report.table_iv, p.tasks, ("equitac_rgb", "equitac"), conds,
                              "Table IV: EquiTac with an RGB-input vs a normal-map estimator (paper, real robot)",
                              "  No Var. = the paper's w/o perturbation, Pert. = w/")
        lines += ["Table IV failure reasons:"] + (failure_lines(report.table_iv) or ["  none"])
    if report.ablations:
        conds = list(p.ablation_conditions)
        lines += [""] + _grid(report.ablations, p.tasks, ("equitac", *p.ablations), conds,
                              "Ablations: EquiTac with one base-policy-view setting changed (no paper counterpart)",
                              "  no settling; the commanded (not the reached) correction removed from the pose; the "
                              "pose as measured; the raw tactile image (FM w/T bases only)")
        lines += ["Ablation failure reasons:"] + (failure_lines(report.ablations) or ["  none"])
    if any(r.max_abs_held_yaw_error_deg > 0 for r in report.episodes):
        lines += ["", "The true metric: the held object's world yaw against the demonstrations' (late: second half "
                      "of the episode), the base policy's own commanded drift, time held for settling"]
        lines += true_metric_lines(report, report.table_iii + [c for c in report.ablations if c.method != "equitac"])
    if any(r.max_abs_in_hand_shift_mm >= SLID_MM for r in report.episodes):
        lines += ["", "The in-hand slide: how far the object slid on the pad, and how far from where the "
                      "demonstrations held it it was while the task was done (late: second half of the episode)"]
        lines += shift_metric_lines(report, report.table_iii)
    if report.sample_efficiency and p.sample_efficiency is not None:
        se = p.sample_efficiency
        lines += ["", f"Sample efficiency ({TASK_LABELS[se.task]}, evaluated under {CONDITION_LABELS[se.eval_condition]}, "
                      f"{n} episodes): paper: EquiTac {PAPER_SAMPLE_EFFICIENCY['equitac_10_demos']:.2f} with 10 demos, "
                      f"FM w/T at most {PAPER_SAMPLE_EFFICIENCY['fm_tactile_best_up_to_60_demos']:.2f} with up to 60",
                  f"{'method':10s} {'demos':>6s} {'demo condition':15s} {'operator lag':>12s} success [Wilson 95 %]   "
                  "failures"]
        for pt in report.sample_efficiency:
            c = pt.cell
            reasons = ", ".join(f"{k} x{v}" for k, v in c.failure_reasons.items()) or "-"
            lag = "-" if pt.operator_lag_s is None else f"{pt.operator_lag_s:.2f} s"
            lines.append(f"{METHOD_LABELS.get(pt.method, pt.method):10s} {pt.n_demos:6d} "
                         f"{CONDITION_LABELS[pt.demo_condition]:15s} {lag:>12s} {c.success_rate:.2f} "
                         f"[{c.wilson_low:.2f},{c.wilson_high:.2f}]   {reasons}")
        lines.append(f"  the reorienting operator: reaction {se.operator_lag_s:.2f} s (human simple visual reaction "
                     f"time, Woods et al. 2015), misjudges the yaw by {se.operator_error_deg:.1f} deg RMS (assumed)")
    if report.training:
        lines += ["", "Training:"]
        for t in report.training:
            extra = (f"loss {t.final_loss:.3f}" if t.final_loss is not None else
                     f"mean error {t.eval_mean_error_deg:.2f} deg at random yaws" if t.eval_mean_error_deg is not None
                     else "")
            size = f"{t.n_demos} demos" if t.n_demos is not None else f"{t.n_frames} frames"
            lines.append(f"  {TASK_LABELS[t.task]:7s} {t.what:20s} {size:10s} {t.train_s:6.0f} s  {extra}")
    return "\n".join(lines)


def print_closed_loop_tables(report: ClosedLoopReport) -> None:
    print(format_tables(report))
