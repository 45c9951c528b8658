"""`equitac bench angles`: the paper's angle tables (I and II) reproduced in simulation.

    equitac bench angles --json results.json [--quick] [--out-dir DIR] [--models-dir DIR]
    equitac bench angles --from-json results.json [--out-dir DIR]     # re-print and re-plot a run

Per object: train on one canonical orientation (a few Taxim frames with small
contact offsets) with rotation augmentation, test on random orientations
re-rendered by Taxim (the same frames for every variant); the full pipeline
reconstructs normal maps from the RGB frames with the shipped calibration.
Prints Table I and Table II beside the paper's numbers, writes the JSON
(schema: equitac_sdk.bench.angles.schema, docs/angles_schema.md) and the
figures. --quick is a CI smoke run (seconds, meaningless numbers); the full
run takes about half an hour on 2 CPU cores (docs/angle_tables.md).
"""
from __future__ import annotations

import sys


def register(subparsers):
    p = subparsers.add_parser("angles", help="Table I / Table II angle errors in simulation vs the paper",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--json", metavar="PATH", help="write the results (AnglesReport schema) here")
    p.add_argument("--quick", action="store_true", help="smoke run: 1 Table I object, few frames, tiny models")
    p.add_argument("--out-dir", default="angles_out", metavar="DIR", help="figures go here (default angles_out)")
    p.add_argument("--models-dir", metavar="DIR", help="keep the exported ONNX models here (default: discarded)")
    p.add_argument("--reconstructor", metavar="ONNX", help="normal reconstructor (default: the shipped GelSight one)")
    p.add_argument("--threads", type=int, metavar="N", help="torch training threads (default: the protocol's, 1)")
    p.add_argument("--no-plots", action="store_true", help="skip the figures")
    p.add_argument("--fast-schedule", choices=("protocol", "default"), default="protocol",
                   help="fast-preset variants train with the protocol's shared schedule (10 x 20 x 16 at 3e-3, "
                        "the tables' setting) or with EstimatorTrainConfig's default (8 x 15 x 8 at 1e-2, what "
                        "train-estimator and make-bundle use)")
    p.add_argument("--variants", nargs="+", metavar="NAME", default=None,
                   help="run only these rows (and the rows they reuse a model of), e.g. full_fast full_fast_int8 "
                        "(default: every row of both tables)")
    p.add_argument("--from-json", metavar="PATH", help="do not run: re-print the tables of a saved run and redraw "
                   "its figures (frames reloaded from the sim cache, same settings)")
    p.set_defaults(func=run)


def default_fast_schedule():
    """EstimatorTrainConfig's default schedule as a TrainSchedule (rate included)."""
    from equitac_sdk.bench.angles.protocol import TrainSchedule
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig

    d = EstimatorTrainConfig()
    return TrainSchedule(epochs=d.epochs, steps_per_epoch=d.steps_per_epoch, batch_size=d.batch_size, lr=d.lr)


def only_variants(protocol, names):
    """The protocol restricted to `names` plus the variants whose models they reuse, in table order."""
    from equitac_sdk.bench.angles.protocol import VARIANTS
    from equitac_sdk.errors import ConfigError

    unknown = [n for n in names if n not in VARIANTS]
    if unknown:
        raise ConfigError(f"--variants {unknown} unknown; expected some of {list(VARIANTS)}")
    wanted = set(names) | {VARIANTS[n].model_of for n in names if VARIANTS[n].model_of}
    keep = {t: tuple(v for v in getattr(protocol, t) if v in wanted) for t in ("table_i_variants", "table_ii_variants")}
    if not keep["table_i_variants"] or not keep["table_ii_variants"]:
        raise ConfigError(f"--variants {list(names)} leaves a table empty; expected at least one row of each "
                          f"(Table I: {list(protocol.table_i_variants)}, Table II: {list(protocol.table_ii_variants)})")
    return protocol.model_copy(update=keep)


def run(args) -> int:
    from equitac_sdk.bench.angles.protocol import FULL_PROTOCOL, QUICK_PROTOCOL
    from equitac_sdk.bench.angles.runner import Progress, run_angle_benchmark
    from equitac_sdk.bench.angles.tables import print_angle_tables
    from equitac_sdk.bench.report import write_json
    from equitac_sdk.errors import ConfigError

    if args.from_json:
        return replot(args)
    protocol = QUICK_PROTOCOL if args.quick else FULL_PROTOCOL
    if args.threads is not None:
        if args.threads < 1:
            raise ConfigError(f"--threads is {args.threads}; expected a positive thread count")
        protocol = protocol.model_copy(update={"train_threads": args.threads})
    if args.variants:
        protocol = only_variants(protocol, args.variants)
    if args.fast_schedule == "default" and not args.quick:
        protocol = protocol.model_copy(update={"fast_schedule": default_fast_schedule()})
    progress = Progress()
    report, datas = run_angle_benchmark(protocol, models_dir=args.models_dir, reconstructor_path=args.reconstructor,
                                        progress=progress, command=list(sys.argv))
    if not args.no_plots:
        from equitac_sdk.bench.angles.plots import write_plots

        plots = write_plots(report, datas, args.out_dir)
        report = report.model_copy(update={"plots": plots})
        for p in plots:
            progress(f"wrote {p}")
    print_angle_tables(report)
    print(f"\nwall time {report.wall_s:.0f} s ({report.mode} run), "
          f"load average {report.machine.load_average_start} -> {report.machine.load_average_end}")
    write_json(args.json, report.model_dump(mode="json"))
    return 0


def replot(args) -> int:
    """--from-json: validate a saved report, redraw its figures from the same (cached) frames, re-print it."""
    from pathlib import Path

    from equitac_sdk.bench.angles.runner import Progress, prepare_data
    from equitac_sdk.bench.angles.schema import AnglesReport
    from equitac_sdk.bench.angles.tables import print_angle_tables
    from equitac_sdk.bench.report import write_json
    from equitac_sdk.errors import ConfigError

    path = Path(args.from_json)
    if not path.is_file():
        raise ConfigError(f"--from-json {path} does not exist; expected a JSON file written by "
                             "`equitac bench angles --json`")
    report = AnglesReport.model_validate_json(path.read_text())
    if not args.no_plots:
        from equitac_sdk.bench.angles.plots import write_plots

        progress = Progress()
        datas = prepare_data(report.protocol, args.reconstructor or report.reconstructor.model_file, progress)
        report = report.model_copy(update={"plots": write_plots(report, datas, args.out_dir)})
        for p in report.plots:
            progress(f"wrote {p}")
    print_angle_tables(report)
    write_json(args.json, report.model_dump(mode="json"))
    return 0
