"""PNG figures people look at (needs matplotlib, a dev/demo dependency)."""
from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def normals_to_rgb(normals) -> np.ndarray:
    """(H, W, 3) unit normals -> (H, W, 3) float image, (n + 1) / 2 per channel (flat gel = pale blue)."""
    return np.clip((np.asarray(normals, dtype=np.float32) + 1.0) * 0.5, 0.0, 1.0)


def _arrow(ax, centre, angle_rad, length, **kw):
    # image axes: x right, y down on screen, so an angle CCW (y up) flips the y component
    dx, dy = length * math.cos(angle_rad), -length * math.sin(angle_rad)
    ax.annotate("", xy=(centre[0] + dx, centre[1] + dy), xytext=(centre[0] - dx, centre[1] - dy),
                arrowprops=dict(arrowstyle="-", lw=2.5, **kw))


def plot_demo(path, frame_rgb, normal_map, true_in_hand_yaw_rad, result, base_chunk, executed_T):
    """Tactile frame, normal map, predicted vs true axis, and base vs corrected trajectory."""
    fig, axes = plt.subplots(1, 4, figsize=(16, 4))
    axes[0].imshow(frame_rgb)
    axes[0].set_title("tactile frame (Taxim, real GelSight calibration)", fontsize=9)
    nm = normals_to_rgb(normal_map.normals)
    axes[1].imshow(nm)
    axes[1].contour(normal_map.contact_mask, levels=[0.5], colors="w", linewidths=0.8)
    axes[1].set_title("normal map (n+1)/2, contact outline", fontsize=9)
    h, w = nm.shape[:2]
    axes[2].imshow(nm)
    c, L = (w / 2, h / 2), 0.4 * min(h, w)
    # The object axis the corrector believes in: the in-hand yaw is -alpha_t.
    _arrow(axes[2], c, true_in_hand_yaw_rad, L, color="lime")
    if result.alpha_t_rad is not None:
        _arrow(axes[2], c, -result.alpha_t_rad, L * 0.8, color="red")
    axes[2].set_title(f"in-hand yaw: true {math.degrees(true_in_hand_yaw_rad):+.1f} (green), "
                      f"estimated {math.degrees(-(result.alpha_t_rad or 0)):+.1f} deg (red)", fontsize=9)
    for ax in axes[:3]:
        ax.set_xticks([])
        ax.set_yticks([])
    ax = axes[3]
    # Yaw of each executed pose about its own TCP z relative to the base pose, and what it
    # does to the object: its yaw error in the world is the in-hand yaw plus that turn.
    R_rel = np.swapaxes(base_chunk.T_world_tcp[:, :3, :3], -1, -2) @ executed_T[:, :3, :3]
    turn_deg = np.degrees(np.arctan2(R_rel[:, 1, 0], R_rel[:, 0, 0]))
    steps = np.arange(len(turn_deg))
    theta_deg = math.degrees(true_in_hand_yaw_rad)
    ax.axhline(0.0, color="0.8", lw=1)
    ax.plot(steps, np.full(len(steps), theta_deg), "--", color="0.4", label="object yaw error, base chunk")
    ax.plot(steps, theta_deg + turn_deg, "-o", ms=3, color="tab:blue", label="object yaw error, corrected")
    ax.plot(steps, turn_deg, ":", color="tab:red", label="correction about TCP z")
    ax.set_xlabel("chunk step")
    ax.set_ylabel("deg")
    ax.set_title("corrected vs base chunk (yaw about TCP z)", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
