"""`equitac bench slip`: the object's translation on the pad (open loop) in simulation, per object.

    equitac bench slip [--quick] [--objects NAME ...] [--json F] [--models-dir DIR]
                       [--slips MIN_MM MAX_MM] [--max-yaw-deg DEG] [--pad-shift {default,closed_loop}]
                       [--slid-training-frames N]
    equitac bench slip --from-json F          # re-print a saved run

Per object: canonical frames are the references; test frames re-render it at random in-hand yaws
and random slips up to 3 mm (Taxim, the shipped reconstructor); the yaw from the equivariant
network, the slip from equitac_sdk.estimation.pad_shift. Prints the translation error on the
directions reported observable, their share, and the yaw error (docs/slip.md); --json writes the
SlipReport (schema: equitac_sdk.bench.slip.schema). --quick: `make test`'s smoke run (one object,
four frames, the shipped bundle's estimator; seconds).
"""
from __future__ import annotations

import sys

REQUIRES_EXTRAS = ("sim",)


def register(subparsers):
    p = subparsers.add_parser("slip", help="open-loop slip (in-plane translation) estimation per object",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="smoke run: the demo object, 4 frames, the bundle's estimator")
    p.add_argument("--objects", nargs="+", metavar="NAME", help="only these objects (sim registry names)")
    p.add_argument("--frames", type=int, metavar="N", help="test frames per object (default: the protocol's)")
    p.add_argument("--slips", nargs=2, type=float, metavar=("MIN_MM", "MAX_MM"),
                   help="test slips uniform in area on this annulus, mm (default: the protocol's, 0 3)")
    p.add_argument("--max-yaw-deg", type=float, metavar="DEG",
                   help="test yaws uniform in +-DEG (default: the protocol's, 180)")
    p.add_argument("--pad-shift", choices=("default", "closed_loop"), default="default",
                   help="the slip stage's settings: PadShiftConfig's defaults, or the closed loop's "
                        "(bench.closed_loop.runner.SLIP_OPTIONS: a 6.5 mm search, the canonical half only, the yaw "
                        "registered with the shift) (default: default)")
    p.add_argument("--slid-training-frames", type=int, metavar="N",
                   help="learned yaw estimators also train on N renders of the canonical grasp slid 1.5-5 mm (the "
                        "closed loop's EquiTac (slip + yaw) trains on 10) (default: the protocol's, 0)")
    p.add_argument("--json", metavar="PATH", help="write the results (SlipReport schema) here")
    p.add_argument("--models-dir", metavar="DIR", help="keep (and reuse) the trained yaw estimators here")
    p.add_argument("--reconstructor", metavar="ONNX", help="normal reconstructor (default: the shipped GelSight one)")
    p.add_argument("--from-json", metavar="PATH", help="do not run: validate and re-print a saved run")
    p.set_defaults(func=run)


def run(args) -> int:
    from pathlib import Path

    from equitac_sdk.bench.report import write_json
    from equitac_sdk.bench.slip.protocol import FULL_SLIP_PROTOCOL, QUICK_SLIP_PROTOCOL
    from equitac_sdk.bench.slip.runner import Progress, run_slip_benchmark
    from equitac_sdk.bench.slip.schema import SlipReport
    from equitac_sdk.bench.slip.tables import print_slip_tables
    from equitac_sdk.errors import ConfigError

    if args.from_json:
        path = Path(args.from_json)
        if not path.is_file():
            raise ConfigError(f"--from-json {path} does not exist; expected a JSON file written by "
                              "`equitac bench slip --json`")
        report = SlipReport.model_validate_json(path.read_text())
        print_slip_tables(report)
        return 0
    protocol = QUICK_SLIP_PROTOCOL if args.quick else FULL_SLIP_PROTOCOL
    update: dict = {}
    if args.objects:
        update["objects"] = tuple(args.objects)
    if args.frames is not None:
        if args.frames < 1:
            raise ConfigError(f"--frames is {args.frames}; expected a positive frame count")
        update["n_test_frames"] = args.frames
    if args.slips is not None:
        update["min_shift_mm"], update["max_shift_mm"] = args.slips
    if args.max_yaw_deg is not None:
        import math

        if not 0 < args.max_yaw_deg <= 180:
            raise ConfigError(f"--max-yaw-deg is {args.max_yaw_deg}; expected 0 < DEG <= 180")
        update["max_yaw_rad"] = math.radians(args.max_yaw_deg)
    if args.slid_training_frames is not None:
        update["slid_training_frames"] = args.slid_training_frames
    if args.pad_shift == "closed_loop":
        from equitac_sdk.bench.closed_loop.runner import SLIP_OPTIONS

        update["pad_shift"] = SLIP_OPTIONS["pad_shift"]
    if update:
        try:
            protocol = type(protocol)(**{**protocol.model_dump(), **update})
        except ValueError as exc:  # pydantic's, one line
            raise ConfigError(f"bench slip: {exc}") from exc
    report = run_slip_benchmark(protocol, models_dir=args.models_dir, reconstructor_path=args.reconstructor,
                                progress=Progress(), command=list(sys.argv), mode="quick" if args.quick else "full")
    print_slip_tables(report)
    print(f"\nwall time {report.wall_s:.0f} s ({report.mode} run) on {report.machine.cpu}, load average "
          f"{report.machine.load_average_start} -> {report.machine.load_average_end}")
    write_json(args.json, report.model_dump(mode="json"))
    return 0
