"""`equitac` command line: one module per subcommand, loaded lazily.

Each module in SUBCOMMANDS defines `register(subparsers)`, adding its parser
with `set_defaults(func=...)`. Lazy loading keeps `equitac --help` fast and
keeps torch out of commands that do not train. A command that needs an extra
that is not installed (torch for training, taxim for simulation, ...) prints
one line naming the extra and exits 1, never a traceback (cli/extras.py).
"""
from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

from equitac_sdk.cli.extras import add_unavailable_command, missing_extras_message, missing_module_message
from equitac_sdk.errors import EquitacError, MissingDependencyError

# name -> (module, one-line help)
SUBCOMMANDS = {
    "demo": ("equitac_sdk.cli.demo", "end-to-end demo on the embedded default bundle"),
    "doctor": ("equitac_sdk.cli.doctor", "versions, installed extras, bundle and sensor checks"),
    "calibrate": ("equitac_sdk.cli.calibrate", "train a normal reconstructor from ball presses"),
    "train-estimator": ("equitac_sdk.cli.train_estimator", "train the C8 yaw estimator from canonical frames"),
    "make-bundle": ("equitac_sdk.cli.make_bundle", "build a corrector bundle (reconstructor + estimator + config)"),
    "quantize": ("equitac_sdk.cli.quantize", "add an accuracy-gated int8 estimator to a bundle"),
    "import-gs-sdk": ("equitac_sdk.cli.import_gs_sdk", "import a gs_sdk calibration (nnmodel.pth) as an ONNX reconstructor"),
    "capture": ("equitac_sdk.cli.capture", "capture a background or canonical frames from a sensor (PNG)"),
    "bundle": ("equitac_sdk.cli.bundle", "write a bundle from your reconstructor, estimator, background, canonical frames"),
    "live": ("equitac_sdk.cli.live", "live view of a bundle on a sensor (window, video or PNG sequence)"),
    "record-dataset": ("equitac_sdk.cli.record_dataset", "a closed-loop task's demonstrations as a LeRobotDataset"),
    "bench": ("equitac_sdk.cli.bench", "benchmarks: latency, accuracy, angle tables"),
}

# Exit status of a command that cannot run because an extra is missing.
EXIT_MISSING_EXTRA = 1


def register_command(sub, name: str, module: str, help_text: str, label: str) -> None:
    """Import `module` and call its register(sub); if an extra it imports is missing, a one-line stand-in.

    A module's REQUIRES_EXTRAS (names in cli/extras.EXTRAS) are checked before the command runs.
    """
    try:
        mod = importlib.import_module(module)
        mod.register(sub)
        sub.choices[name].set_defaults(requires_extras=tuple(getattr(mod, "REQUIRES_EXTRAS", ())))
    except ModuleNotFoundError as exc:
        message = missing_module_message(label, exc.name or "")
        if message is None:
            raise
        add_unavailable_command(sub, name, help_text, message)


def build_parser(argv_command: str | None = None) -> argparse.ArgumentParser:
    """The `equitac` parser; only `argv_command`'s module is imported (all of them when None)."""
    from equitac_sdk import __version__

    parser = argparse.ArgumentParser(prog="equitac", description="EquiTac tactile rotation correction SDK")
    parser.add_argument("--version", action="version", version=f"equitac-sdk {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, help_text) in SUBCOMMANDS.items():
        if argv_command in (None, name):
            register_command(sub, name, module, help_text, name)
        else:
            sub.add_parser(name, help=help_text)
    return parser


def _label(args: argparse.Namespace) -> str:
    """`demo`, `bench angles`, ...: the command as typed, for one-line errors."""
    return " ".join(str(v) for v in (getattr(args, "command", None), getattr(args, "bench", None)) if v)


def main(argv: Sequence[str] | None = None) -> int:
    """Run `equitac ARGV`; returns the exit status (0 ok, 1 failed or an extra missing, 2 usage)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    command = argv[0] if argv and not argv[0].startswith("-") else None
    parser = build_parser(command if command in SUBCOMMANDS else None)
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    missing = missing_extras_message(_label(args), getattr(args, "requires_extras", ()))
    if missing is not None:
        print(missing, file=sys.stderr)
        return EXIT_MISSING_EXTRA
    try:
        return int(args.func(args) or 0)
    except MissingDependencyError as exc:
        print(f"equitac {_label(args)}: " + " ".join(str(exc).split()), file=sys.stderr)
        return EXIT_MISSING_EXTRA
    except ModuleNotFoundError as exc:
        message = missing_module_message(_label(args), exc.name or "")
        if message is None:
            raise
        print(message, file=sys.stderr)
        return EXIT_MISSING_EXTRA
    except EquitacError as exc:  # bad input or settings, a sensor or model file problem: one line, no traceback
        print(f"equitac {_label(args)}: error: " + " ".join(str(exc).split()), file=sys.stderr)
        return 1


if __name__ == "__main__":
    raise SystemExit(main())
