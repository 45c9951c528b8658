"""Table I and Table II of the angle benchmark: built from the results, printed beside the paper's.

Why separate from the runner: the tables are a view of the per-variant
results (the JSON keeps both), and the same code prints them live and when
re-reading a JSON file. Each cell is `sim (paper)`: the simulated mean
absolute error in deg, and the paper's real-robot figure, or `-` where the
paper has no such row (oracle, baselines, the second preset).
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.bench.angles.paper import (OBJECT_LABELS, PAPER_TABLE_I_DEG, PAPER_TABLE_I_MEAN_DEG,
                                           PAPER_TABLE_II_DEG, TABLE_II_LABELS)
from equitac_sdk.bench.metrics import signed_angle_errors_deg
from equitac_sdk.bench.angles.protocol import VARIANTS, AngleProtocol
from equitac_sdk.bench.angles.schema import AngleTable, TableRow, VariantResult
from equitac_sdk.bench.report import print_table


def _paper_mean(paper: dict, objects, printed: float | None) -> float | None:
    """The paper's printed mean when the columns are the paper's, else the mean of the cells present."""
    cells = [paper.get(o) for o in objects]
    if any(c is None for c in cells):
        return None
    if printed is not None and set(objects) == set(paper):
        return printed
    return float(np.mean([float(c) for c in cells if c is not None]))


def _row(variant: str, result: VariantResult, objects, paper: dict, paper_mean) -> TableRow:
    values = {o: result.objects[o].errors.mean_deg for o in objects}
    return TableRow(variant=variant, label=VARIANTS[variant].label, values_deg=values,
                    mean_deg=float(np.mean(list(values.values()))),
                    paper_values_deg={o: paper.get(o) for o in objects},
                    paper_mean_deg=_paper_mean(paper, objects, paper_mean) if paper else None)


def build_table_i(protocol: AngleProtocol, variants: dict[str, VariantResult]) -> AngleTable:
    objects = list(protocol.table_i_objects)
    rows = []
    for name in protocol.table_i_variants:
        key = VARIANTS[name].paper_row
        paper = PAPER_TABLE_I_DEG.get(key, {}) if key else {}
        rows.append(_row(name, variants[name], objects, paper, PAPER_TABLE_I_MEAN_DEG.get(key) if key else None))
    return AngleTable(name="table_i", title="Table I: mean angle error (deg), trained per object on one "
                      "orientation, tested on random orientations: sim (paper)",
                      objects=objects, column_labels=[OBJECT_LABELS[o] for o in objects], rows=rows)


def build_table_ii(protocol: AngleProtocol, variants: dict[str, VariantResult]) -> AngleTable:
    objects = list(protocol.table_ii_objects)
    rows = []
    for name in protocol.table_ii_variants:
        paper = PAPER_TABLE_II_DEG if VARIANTS[name].paper_row == "full" else {}
        rows.append(_row(name, variants[name], objects, paper, None))
    return AngleTable(name="table_ii", title=f"Table II: mean angle error (deg), trained on "
                      f"{protocol.table_ii_training_object} only: sim (paper)",
                      objects=objects, column_labels=[TABLE_II_LABELS[o] for o in objects], rows=rows)


def _cell(sim: float, paper: float | None) -> str:
    return f"{sim:.1f} ({'-' if paper is None else f'{paper:.1f}'})"


def table_rows(table: AngleTable, with_mean: bool) -> tuple[list, list]:
    """(header, rows) of strings as printed."""
    header = ["Configuration", *table.column_labels] + (["Mean"] if with_mean else [])
    rows = []
    for r in table.rows:
        cells = [_cell(r.values_deg[o], r.paper_values_deg[o]) for o in table.objects]
        if with_mean:
            cells.append(_cell(r.mean_deg, r.paper_mean_deg))
        rows.append([r.label, *cells])
    return header, rows


def print_angle_tables(report) -> None:
    """Print Table I, Table II and the per-variant details of an AnglesReport."""
    h, rows = table_rows(report.table_i, with_mean=True)
    print_table(report.table_i.title, h, rows)
    h, rows = table_rows(report.table_ii, with_mean=False)
    print_table(report.table_ii.title, h, rows)
    print_table("Per object: mean / median / p95 angle error / bias (mean signed error) (deg)",
                *per_object_rows(report))
    print_table("Per variant: error statistics over all its test objects (deg), latency of one estimate "
                "(ms, onnxruntime 1 thread), training time (s)", *details_rows(report))
    if report.shift_column is not None:
        c = report.shift_column
        print_table(f"Shift column: {VARIANTS[c.variant].label} on the same test yaws with the object slid up to "
                    f"{c.max_shift_mm:g} mm on the pad (mean / p95 angle error, deg; registered: the yaw registered with "
                    f"the shift, +-{c.yaw_window_deg:g} deg; shift: translation error on the observable directions, mm)",
                    *shift_rows(c))


def shift_rows(column) -> tuple[list, list]:
    header = ["object", "trained on", "frames", "in place", "slid", "slid p95", "registered", "registered p95",
              "shift mm", "observable"]
    rows = [[r.object, r.trained_on, r.n, f"{r.in_place_mean_deg:.2f}", f"{r.slid_mean_deg:.2f}",
             f"{r.slid_p95_deg:.2f}", f"{r.registered_mean_deg:.2f}", f"{r.registered_p95_deg:.2f}",
             "-" if r.shift_error_mean_mm is None else f"{r.shift_error_mean_mm:.3f}", f"{r.observable_share:.2f}"]
            for r in column.rows.values()]
    return header, rows


def per_object_rows(report) -> tuple[list, list]:
    objects = list(dict.fromkeys((*report.table_i.objects, *report.table_ii.objects)))
    rows = []
    for name, v in report.variants.items():
        cells = []
        for o in objects:
            e = v.objects[o].errors if o in v.objects else None
            bias = "-" if e is None or e.bias_deg is None else f"{e.bias_deg:+.2f}"
            cells.append("" if e is None else f"{e.mean_deg:.1f} / {e.median_deg:.1f} / {e.p95_deg:.1f} / {bias}")
        rows.append([name, *cells])
    return ["variant", *objects], rows


def details_rows(report) -> tuple[list, list]:
    header = ["variant", "objects", "frames/object", "mean", "median", "p95", "max", "bias", "latency p50 ms",
              "train s (total)"]
    rows = []
    for name, v in report.variants.items():
        err = np.concatenate([np.asarray(o.error_deg) for o in v.objects.values()])
        # recomputed from the stored per-frame values, so older files print a bias too
        signed = np.concatenate([signed_angle_errors_deg(np.radians(o.predicted_alpha_t_deg),
                                                         np.radians(o.true_in_hand_yaw_deg))
                                 for o in v.objects.values()])
        rows.append([name, len(v.objects), v.n_test_frames, f"{err.mean():.2f}", f"{np.median(err):.2f}",
                     f"{np.percentile(err, 95):.2f}", f"{err.max():.2f}", f"{signed.mean():+.2f}",
                     f"{v.latency_ms.p50_ms:.2f}", f"{v.train_s_total:.0f}"])
    return header, rows
