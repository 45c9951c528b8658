"""Draw docs/img/two_rate_loop.png: the two-rate loop with the SDK's real residual policy.

Base chunks arrive at 5 Hz, tactile frames at 60 Hz; an object sits 25 deg off
its demonstrated in-hand yaw (so alpha_t = -25 deg), and a perturbation at
t = 0.9 s turns it by another 15 deg. alpha is what ProportionalResidual makes of it.
Usage: .venv/bin/python experiments/plot_two_rate_loop.py [--out docs/img/two_rate_loop.png]
"""
import argparse
import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from equitac_sdk.correction.config import CorrectorConfig
from equitac_sdk.correction.residual import ProportionalResidual


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default="docs/img/two_rate_loop.png")
    args = ap.parse_args()
    cfg = CorrectorConfig()
    policy = ProportionalResidual(cfg.k_p, cfg.max_step_rad, cfg.max_rate_rad_s)
    dt = 1 / 60
    t = np.arange(0, 1.6, dt)
    target = np.where(t < 0.9, -25.0, -40.0)
    alpha, last, alphas = 0.0, None, []
    for ti, at in zip(t, np.radians(target)):
        inc, _ = policy.increment(at, alpha, None if last is None else ti - last)
        alpha += inc
        last = ti
        alphas.append(math.degrees(alpha))
    fig, ax = plt.subplots(figsize=(8, 3.4))
    for tc in np.arange(0, 1.6, 0.2):
        ax.axvline(tc, color="0.85", lw=1)
    ax.plot(t, target, "k--", lw=1.2, label=r"target $\alpha_t$ from each tactile frame")
    ax.step(t, alphas, where="post", color="tab:blue", lw=1.8, label=r"applied correction $\alpha$ (60 Hz)")
    ax.text(0.01, 2, "grey lines: a new base chunk (5 Hz); alpha carries over", fontsize=8, color="0.4")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("yaw about TCP z [deg]")
    ax.set_title(f"Two-rate loop: K_p = {cfg.k_p}, max step {math.degrees(cfg.max_step_rad):.0f} deg/call, "
                 f"max rate {math.degrees(cfg.max_rate_rad_s):.0f} deg/s", fontsize=9)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_ylim(-45, 6)
    fig.tight_layout()
    fig.savefig(args.out, dpi=120)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
