"""Figures of the angle benchmark (matplotlib, Agg): where each variant fails, and what it sees.

- angles_error_vs_yaw.png: per test object, the error of every variant against the true
  in-hand yaw. Systematic failures show up as structure (a baseline that is right only near
  0 deg, errors that grow away from the C8 angles), noise as scatter.
- angles_qualitative.png: the paper's Fig. 4 idea: for a few test frames per Table I object,
  the reconstructed normal map with the true object axis and each variant's predicted axis.
- angles_table_i.png: Table I as bars, simulation beside the paper's figures.
- angles_inputs.png: what each input source looks like for one test frame per object (RGB,
  colour difference with the true and the reconstructed contact, reconstructed and true normals):
  the gap between the full model and the oracle row starts here.
"""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from equitac_sdk.bench.angles.paper import OBJECT_LABELS  # noqa: E402
from equitac_sdk.estimation.preprocess import center_square  # noqa: E402
from equitac_sdk.plots import normals_to_rgb  # noqa: E402

COLOURS = {"full_fast": "tab:red", "full_reference": "tab:purple", "oracle_fast": "tab:green",
           "no_normal_map": "tab:orange", "no_equivariance": "tab:blue", "no_augmentation": "tab:brown",
           "principal_axis": "tab:gray", "registration": "tab:olive"}
MARKERS = {"full_fast": "o", "full_reference": "D", "oracle_fast": "^", "no_normal_map": "s",
           "no_equivariance": "v", "no_augmentation": "P", "principal_axis": "x", "registration": "+"}
#: Errors below this are drawn at it on the log axis (a 0.0 deg error would vanish).
ERROR_FLOOR_DEG = 0.01


def qualitative_indices(n_available: int, k: int) -> list[int]:
    """k test-frame indices spread over the first n_available frames (every variant has those)."""
    return sorted(set(np.linspace(0, n_available - 1, k).round().astype(int).tolist()))


def plot_error_vs_yaw(report, path) -> Path:
    objects = list(dict.fromkeys((*report.table_i.objects, *report.table_ii.objects)))
    cols = min(4, len(objects))
    rows = math.ceil(len(objects) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 3.3 * rows + 0.9), squeeze=False, sharey=True)
    for ax, obj in zip(axes.flat, objects):
        means = []
        for name, v in report.variants.items():
            res = v.objects.get(obj)
            if res is None:
                continue
            ax.scatter(res.true_in_hand_yaw_deg, np.maximum(res.error_deg, ERROR_FLOOR_DEG), s=10,
                       marker=MARKERS.get(name, "o"), color=COLOURS.get(name), alpha=0.7, label=name)
            means.append(f"{name} {res.errors.mean_deg:.1f}")
        ax.set_yscale("log")
        ax.set_ylim(ERROR_FLOOR_DEG, 100)
        ax.set_xlim(-90, 90)
        trained = next((v.objects[obj].trained_on for v in report.variants.values() if obj in v.objects), obj)
        ax.set_title(obj + ("" if trained == obj else f" (trained on {trained})"), fontsize=9)
        ax.set_xlabel("true in-hand yaw (deg)", fontsize=8)
        ax.text(0.01, 0.01, "mean deg: " + ", ".join(means[:4]) + ("\n" + ", ".join(means[4:]) if means[4:] else ""),
                transform=ax.transAxes, fontsize=5, va="bottom")
        ax.grid(alpha=0.3, which="both")
    for ax in axes.flat[len(objects):]:
        ax.axis("off")
    for ax in axes[:, 0]:
        ax.set_ylabel("|angle error| (deg, log)", fontsize=8)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=len(labels), fontsize=8, markerscale=1.5)
    fig.suptitle(f"angle error vs true in-hand yaw ({report.mode} run)", fontsize=10)
    fig.tight_layout(rect=(0, 0.05, 1, 0.97))
    return _save(fig, path)


def _axis_line(ax, centre, angle_rad, length, **kw):
    # image axes: x right, y down on screen; a CCW angle (y up) flips the y component
    dx, dy = length * math.cos(angle_rad), -length * math.sin(angle_rad)
    ax.plot([centre[0] - dx, centre[0] + dx], [centre[1] - dy, centre[1] + dy], **kw)


def plot_qualitative(report, datas, path) -> Path:
    """Normal map (reconstructed) + true axis (black, dashed) + each variant's axis, a few frames per object."""
    objects = list(report.table_i.objects)
    n_avail = min(v.n_test_frames for v in report.variants.values())
    idx = qualitative_indices(n_avail, report.protocol.qualitative_frames_per_object)
    fig, axes = plt.subplots(len(objects), len(idx), figsize=(3.2 * len(idx), 3.3 * len(objects)), squeeze=False)
    for r, obj in enumerate(objects):
        data = datas[obj]
        for c, i in enumerate(idx):
            ax = axes[r, c]
            nm = data.test_reconstructed[i]
            sq = center_square(nm.normals)
            mask = center_square(data.test.contact_masks[i])
            ax.imshow(normals_to_rgb(sq))
            s = sq.shape[0]
            rows_, cols_ = np.nonzero(mask)
            centre = (cols_.mean(), rows_.mean()) if rows_.size else ((s - 1) / 2, (s - 1) / 2)
            theta = float(data.test.yaws_rad[i])
            _axis_line(ax, centre, theta, 0.45 * s, color="black", lw=2.5, ls="--", label="truth")
            for name, v in report.variants.items():
                res = v.objects.get(obj)
                if res is None or i >= len(res.predicted_alpha_t_deg):
                    continue
                pred_yaw = -math.radians(res.predicted_alpha_t_deg[i])  # alpha_t = -theta
                _axis_line(ax, centre, pred_yaw, 0.38 * s, color=COLOURS.get(name), lw=1.4,
                           label=f"{name}")
            ax.set_xlim(-0.5, s - 0.5)
            ax.set_ylim(s - 0.5, -0.5)
            ax.set_title(f"{OBJECT_LABELS.get(obj, obj)}, true yaw {math.degrees(theta):+.1f} deg", fontsize=8)
            ax.set_xticks([])
            ax.set_yticks([])
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=min(5, len(labels)), fontsize=8)
    fig.suptitle("predicted object axis per variant on reconstructed normal maps (black dashed: truth)", fontsize=10)
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    return _save(fig, path)


def plot_table_i(report, path) -> Path:
    table = report.table_i
    rows = list(table.rows)
    x = np.arange(len(rows))
    fig, ax = plt.subplots(figsize=(1.1 * len(rows) + 3, 3.8))
    ax.bar(x - 0.2, [r.mean_deg for r in rows], 0.4, label="simulation", color="tab:blue")
    paper = [r.paper_mean_deg if r.paper_mean_deg is not None else np.nan for r in rows]
    ax.bar(x + 0.2, paper, 0.4, label="paper (real robot)", color="tab:orange")
    ax.set_xticks(x, [r.label for r in rows], rotation=30, ha="right", fontsize=7)
    ax.set_ylabel("mean angle error (deg)")
    ax.set_title(f"Table I mean over {', '.join(table.column_labels)}", fontsize=9)
    ax.legend(fontsize=8)
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def plot_inputs(report, datas, path) -> Path:
    """What each input source looks like: RGB frame, |frame - background| with the true contact (white) and the
    reconstructed mask (red), reconstructed normals, ground-truth normals (one test frame per object)."""
    objects = list(dict.fromkeys((*report.table_i.objects, report.table_ii.objects[0])))
    fig, axes = plt.subplots(len(objects), 4, figsize=(13, 2.9 * len(objects)), squeeze=False)
    for r, obj in enumerate(objects):
        data = datas[obj]
        i = 0
        frame = data.test.frames[i]
        diff = np.linalg.norm(frame.astype(np.float32) - data.canonical.background.astype(np.float32), axis=-1)
        rec = data.test_reconstructed[i]
        q = report.reconstructor.quality.get(obj)
        panels = (
            (frame, f"{obj}: Taxim RGB frame, yaw {math.degrees(float(data.test.yaws_rad[i])):+.0f} deg"),
            (diff, "|frame - background| (levels); white: true contact, red: reconstructed mask"),
            (normals_to_rgb(rec.normals), "reconstructed normals (the full pipeline's input)"
             + (f"\nmask IoU {q.mask_iou:.2f}, error in contact {q.contact_normal_error_mean_deg:.1f} deg" if q else "")),
            (normals_to_rgb(data.test.normals[i]), "ground-truth normals (the oracle's input)"),
        )
        for c, (img, title) in enumerate(panels):
            ax = axes[r, c]
            if img.ndim == 2:
                ax.imshow(img, vmin=0, vmax=40)
            else:
                ax.imshow(img)
            if c == 1:
                ax.contour(data.test.contact_masks[i], levels=[0.5], colors="white", linewidths=0.8)
                ax.contour(rec.contact_mask, levels=[0.5], colors="red", linewidths=0.8)
            ax.set_title(title, fontsize=7)
            ax.set_xticks([])
            ax.set_yticks([])
    fig.tight_layout()
    return _save(fig, path, dpi=75)  # four full frames per object: keep the PNG small


def write_plots(report, datas, out_dir) -> list[str]:
    """Write the four figures into out_dir; returns their paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [plot_error_vs_yaw(report, out / "angles_error_vs_yaw.png"),
             plot_qualitative(report, datas, out / "angles_qualitative.png"),
             plot_table_i(report, out / "angles_table_i.png"),
             plot_inputs(report, datas, out / "angles_inputs.png")]
    return [str(p) for p in paths]


def _save(fig, path, dpi: int = 110) -> Path:
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, dpi=dpi)
    plt.close(fig)
    return p
