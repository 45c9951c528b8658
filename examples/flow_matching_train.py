"""Train the reference flow-matching base policy on generated demonstrations and print how well it reproduces them.

    python examples/flow_matching_train.py                  # 20 demos, 3000 steps (~20 s on one CPU thread)
    python examples/flow_matching_train.py --tactile        # also condition on tactile features
    python examples/flow_matching_train.py --out fm.pt      # save the trained weights

Task: reach a sheet of paper and draw a rectangle with a brush (the paper's
"Draw on Paper"), TCP poses as UR / RTDE vectors + gripper. The policy is
the paper's pi_b: velocity-field objective, N-step Euler sampling,
conditioned on proprioception and image features (the paper position), and
optionally tactile features. Errors: sampled chunks vs the demonstrated
chunks at every demonstrated state (open loop), and rollouts from every
demonstration's start (closed loop), for x0 ~ N(0, sigma^2 I) as in the
paper and for x0 = 0; on the training demos and on unseen starts.
"""
from __future__ import annotations

import argparse

import torch

from equitac_sdk.adapters.flow_matching import (FlowMatchingConfig, evaluate_reproduction, make_draw_demonstrations,
                                                train_flow_matching)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--demos", type=int, default=20)
    ap.add_argument("--steps", type=int, default=3000, help="training steps")
    ap.add_argument("--tactile", action="store_true", help="condition on tactile features too")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="save the state dict here")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)

    demos = make_draw_demonstrations(args.demos, seed=args.seed)
    cfg = FlowMatchingConfig(training_steps=args.steps, tactile_feature_dim=2 if args.tactile else 0, seed=args.seed)
    print(f"{demos.n_episodes} demonstrations x {demos.n_steps} steps, chunks of {cfg.chunk_size} x {cfg.action_dim}, "
          f"{cfg.n_euler_steps} Euler steps, tactile input: {bool(cfg.tactile_feature_dim)}")
    policy, report = train_flow_matching(demos, cfg, log=lambda s: print("  " + s))
    print(f"trained {report.steps} steps in {report.wall_s:.1f} s: velocity-matching loss "
          f"{report.first_loss:.3f} -> {report.final_loss:.3f}")
    unseen = make_draw_demonstrations(5, seed=args.seed + 1000)
    for name, d in (("training demonstrations", demos), ("unseen starts", unseen)):
        for scale in (1.0, 0.0):
            print(f"{name}: " + evaluate_reproduction(policy, d, noise_scale=scale).format().replace("\n", "\n    "))
    if args.out:
        torch.save({"config": cfg.model_dump(), "state_dict": policy.state_dict()}, args.out)
        print(f"saved {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
