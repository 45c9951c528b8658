"""`equitac` command line: one module per subcommand, loaded lazily.

Each module in SUBCOMMANDS defines `register(subparsers)`, adding its parser
with `set_defaults(func=...)`. Lazy loading keeps `equitac --help` fast and
keeps torch out of commands that do not train.
"""
from __future__ import annotations

import argparse
import importlib
import sys

# name -> (module, one-line help)
SUBCOMMANDS = {
    "demo": ("equitac_sdk.cli.demo", "end-to-end demo on the embedded default bundle"),
    "calibrate": ("equitac_sdk.cli.calibrate", "train a normal reconstructor from ball presses"),
    "train-estimator": ("equitac_sdk.cli.train_estimator", "train the C8 yaw estimator from canonical frames"),
    "make-bundle": ("equitac_sdk.cli.make_bundle", "build a corrector bundle (reconstructor + estimator + config)"),
    "import-gs-sdk": ("equitac_sdk.cli.import_gs_sdk", "import a gs_sdk calibration (nnmodel.pth) as an ONNX reconstructor"),
    "capture": ("equitac_sdk.cli.capture", "capture a background or canonical frames from a sensor (PNG)"),
    "bundle": ("equitac_sdk.cli.bundle", "write a bundle from your reconstructor, estimator, background, canonical frames"),
    "live": ("equitac_sdk.cli.live", "live view of a bundle on a sensor (window, video or PNG sequence)"),
    "bench": ("equitac_sdk.cli.bench", "benchmarks: latency, accuracy, angle tables"),
}


def build_parser(argv_command=None):
    parser = argparse.ArgumentParser(prog="equitac", description="EquiTac tactile rotation correction SDK")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        if argv_command in (None, name):
            try:
                importlib.import_module(module).register(sub)
            except ModuleNotFoundError as exc:
                if exc.name != module:
                    raise
                sub.add_parser(name, help=f"{help_text} (not available in this build)")
        else:
            sub.add_parser(name, help=help_text)
    return parser


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and not argv[0].startswith("-") else None
    parser = build_parser(command if command in SUBCOMMANDS else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    raise SystemExit(main())
