"""`equitac record-dataset`: a closed-loop task's canonical demonstrations as a LeRobotDataset (local, no hub).

    equitac record-dataset flower --episodes 50 --root datasets/flower [--tactile]
    lerobot-train --dataset.repo_id=equitac/flower --dataset.root=datasets/flower --policy.type=act \\
        --policy.device=cpu --policy.push_to_hub=false --wandb.enable=false --output_dir=outputs/act_flower

The scripted expert's successful No Var. episodes (seeds from --seed), one
frame per env step at the env rate (30 Hz): observation.state (TCP pose,
gripper, time), observation.environment_state (the scene relative to the
TCP), observation.images.tactile (with --tactile) and action (the env's TCP
targets). Written with LeRobot's own LeRobotDataset; LeRobot's loader,
trainer and visualiser read it. Needs lerobot (Python >= 3.12; make
test-lerobot builds .venv-lerobot) and the sim extra.
"""
from __future__ import annotations

import sys

from equitac_sdk.cli.help_format import RealDefaultsHelpFormatter

# Checked by the CLI before the command runs: one line naming the missing extra, not a traceback.
REQUIRES_EXTRAS = ("sim", "lerobot")


def register(subparsers):
    from equitac_sdk.sim.closed_loop.tasks import TASKS

    p = subparsers.add_parser("record-dataset", help="a closed-loop task's demonstrations as a LeRobotDataset",
                              description=__doc__.split("\n\n")[0], formatter_class=RealDefaultsHelpFormatter)
    p.add_argument("task", choices=sorted(TASKS), help="closed-loop task")
    p.add_argument("--episodes", type=int, default=50, help="successful demonstrations to record")
    p.add_argument("--root", required=True, help="dataset folder to create (must not exist)")
    p.add_argument("--seed", type=int, default=0, help="first episode seed (failed expert seeds are skipped)")
    p.add_argument("--tactile", action="store_true", help="also store the tactile frame as an image feature")
    p.add_argument("--disturbance-m", type=float, default=None, metavar="M",
                   help="amplitude of the arm pushes the expert corrects while demonstrating, m (default: the "
                        "benchmark protocol's for the task, as the FM rows are trained; 0: none)")
    p.add_argument("--min-std", type=float, default=0.01,
                   help="floor of the recorded std of every state / scene / action dim in meta/stats.json (the TCP "
                        "quaternion never moves in canonical demonstrations: LeRobot's normaliser would make a wrist "
                        "lag a 20-sigma input); 0: LeRobot's stats as computed")
    p.add_argument("--repo-id", default=None, help="dataset repo id (default: equitac/TASK; nothing goes to a hub)")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from equitac_sdk.bench.closed_loop.lerobot_base import record_dataset
    from equitac_sdk.errors import ConfigError, EquitacError

    try:
        if args.episodes < 1:
            raise ConfigError(f"--episodes {args.episodes}; expected >= 1")
        if not args.min_std >= 0:
            raise ConfigError(f"--min-std {args.min_std}; expected >= 0 (0: LeRobot's stats as computed)")
        if Path(args.root).exists():
            raise ConfigError(f"--root {args.root} exists; expected a new folder (LeRobotDataset.create makes it)")
        record_dataset(args.task, args.episodes, args.root, seed=args.seed, tactile=args.tactile,
                       repo_id=args.repo_id, disturbance_m=args.disturbance_m,
                       min_std=args.min_std or None)
    except EquitacError as exc:
        print(f"equitac record-dataset: {' '.join(str(exc).split())}", file=sys.stderr)
        return 1
    return 0
