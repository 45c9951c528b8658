"""`equitac bench closed-loop`: the paper's manipulation tables (III, IV, sample efficiency) in simulation.

    equitac bench closed-loop --json results.json [--quick] [--tasks flower pour] [--episodes N] [--out-dir D]
    equitac bench closed-loop --from-json results.json          # re-print the tables of a saved run

MuJoCo tasks (equitac_sdk.sim.closed_loop) with Taxim tactile frames; FM and
FM w/T trained on canonical demonstrations, EquiTac = FM wrapped by the SDK's
LeRobot adapter with a corrector trained by `equitac train-estimator` on 5
canonical frames. Prints every table beside the paper's numbers, writes the
JSON (schema: equitac_sdk.bench.closed_loop.schema) with per-episode records,
and the figures (--gifs adds one GIF per task, bare vs wrapped under Pert.).
--quick is the CI smoke run (1 task, 2 episodes, tiny training; meaningless rates).
"""
from __future__ import annotations

import sys


def register(subparsers):
    p = subparsers.add_parser("closed-loop", help="Table III / IV / sample efficiency in simulation vs the paper",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--json", metavar="PATH", help="write the results (ClosedLoopReport schema) here")
    p.add_argument("--quick", action="store_true", help="smoke run: 1 task, 2 episodes, tiny training")
    p.add_argument("--tasks", nargs="+", metavar="TASK", help="subset of draw flower straw pour, or draw_off_centre "
                   "(the brush grasped 4 mm off the pad centre: its in-hand turn pivots off the TCP, docs/slip.md)")
    p.add_argument("--episodes", type=int, metavar="N", help="episodes per cell (default: the protocol's, 20)")
    p.add_argument("--episode-seed", type=int, metavar="S",
                   help="seed of episode 0 of every cell (default: the protocol's, 1000): a check on other seeds")
    p.add_argument("--methods", nargs="+", metavar="METHOD",
                   help="Table III rows (default fm fm_tactile equitac)")
    p.add_argument("--conditions", nargs="+", metavar="CONDITION",
                   help="Table III columns: no_var var_init pert (the paper's, the default) and slip slip_turn (the "
                        "in-hand slip of issue 23; --quick runs pert slip)")
    p.add_argument("--no-extras", action="store_true",
                   help="Table III only: no Table IV, ablations or sample-efficiency study")
    p.add_argument("--out-dir", default="closed_loop_out", metavar="DIR",
                   help="models, figures and GIFs go here (default closed_loop_out)")
    p.add_argument("--workers", type=int, default=1, metavar="N",
                   help="processes (one task per job; results do not depend on N)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--gifs", action="store_true", help="also record one GIF per task (bare FM vs EquiTac, Pert.)")
    p.add_argument("--base", default=None, metavar="lerobot:DIR",
                   help="evaluate a LeRobot checkpoint (lerobot-train's pretrained_model folder, trained on `equitac "
                        "record-dataset TASK`) bare and wrapped by EquiTac on --tasks TASK instead of the FM rows "
                        "(needs lerobot: .venv-lerobot; docs/closed_loop_lerobot.md)")
    p.add_argument("--equitac-bundle", default=None, metavar="DIR",
                   help="with --base: the task's EquiTac bundle (default: OUT_DIR/models/TASK/bundle_normals as the "
                        "main benchmark writes it, else trained now, which needs the train extra)")
    p.add_argument("--rerun", type=int, default=None, metavar="SEED",
                   help="also record one EquiTac episode per task (Pert., this seed) to DIR/closed_loop_TASK_seedSEED.rrd: "
                        "the scene's bodies, every frame, normal map, estimate and corrected chunk (the [viz] extra; "
                        "docs/visualise.md)")
    p.add_argument("--from-json", metavar="PATH", help="do not run: validate a saved run and re-print its tables")
    p.add_argument("--from-partial", metavar="DIR", help="do not run: the report of the cells a run (full protocol, "
                   "or --quick / --tasks / --episodes as given) finished in DIR/partial.jsonl, e.g. one cut short")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from equitac_sdk.bench.closed_loop.protocol import FULL_PROTOCOL, QUICK_PROTOCOL
    from equitac_sdk.bench.closed_loop.schema import ClosedLoopReport
    from equitac_sdk.bench.closed_loop.tables import print_closed_loop_tables
    from equitac_sdk.bench.report import write_json
    from equitac_sdk.errors import ConfigError

    if args.from_json:
        path = Path(args.from_json)
        if not path.is_file():
            raise ConfigError(f"--from-json {path} does not exist; expected a file written by "
                              "`equitac bench closed-loop --json`")
        report = ClosedLoopReport.model_validate_json(path.read_text())
        if not args.no_plots:
            from equitac_sdk.bench.closed_loop.plots import write_plots

            report = report.model_copy(update={"plots": write_plots(report, args.out_dir)})
        print_closed_loop_tables(report)
        write_json(args.json, report.model_dump(mode="json"))
        return 0
    from equitac_sdk.bench.closed_loop.benchmark import Progress, report_from_partial, run_closed_loop_benchmark

    protocol = (QUICK_PROTOCOL if args.quick else FULL_PROTOCOL).with_selection(
        args.tasks, args.episodes, args.episode_seed, args.methods, extras=not args.no_extras,
        conditions=args.conditions)
    if args.from_partial:
        report = report_from_partial(protocol, args.from_partial, list(sys.argv))
        if not args.no_plots:
            from equitac_sdk.bench.closed_loop.plots import write_plots

            report = report.model_copy(update={"plots": write_plots(report, args.out_dir)})
        print_closed_loop_tables(report)
        write_json(args.json, report.model_dump(mode="json"))
        return 0
    if args.base is not None:
        kind, _, path = args.base.partition(":")
        if kind != "lerobot" or not path:
            raise ConfigError(f"--base {args.base!r}; expected lerobot:CHECKPOINT_DIR")
        if not (Path(path) / "config.json").is_file():
            raise ConfigError(f"--base {path}: no config.json there; expected lerobot-train's pretrained_model folder "
                              "(OUTPUT_DIR/checkpoints/last/pretrained_model)")
        from equitac_sdk.bench.closed_loop.benchmark import Progress
        from equitac_sdk.bench.closed_loop.lerobot_eval import run_lerobot_base

        result = run_lerobot_base(protocol, path, args.out_dir, Progress(), equitac_bundle=args.equitac_bundle)
        write_json(args.json, result)
        return 0
    if args.workers < 1:
        raise ConfigError(f"--workers {args.workers}; expected >= 1")
    if args.rerun is not None:
        from equitac_sdk.viz.rerun_logger import import_rerun

        import_rerun()  # the missing extra in one line, before any training
    progress = Progress()
    report, gifs = run_closed_loop_benchmark(protocol, args.out_dir, progress, command=list(sys.argv),
                                             workers=args.workers, gifs=args.gifs, rerun_seed=args.rerun)
    plots = list(gifs)
    if not args.no_plots:
        from equitac_sdk.bench.closed_loop.plots import write_plots

        plots += write_plots(report, args.out_dir)
    report = report.model_copy(update={"plots": plots})
    for path in plots:
        progress(f"wrote {path}")
    print_closed_loop_tables(report)
    print(f"\nwall time {report.wall_s:.0f} s ({report.mode} run), load average "
          f"{report.machine.load_average_start} -> {report.machine.load_average_end}")
    write_json(args.json, report.model_dump(mode="json"))
    return 0
