"""Which optional extra provides which module, and the one-line message when one is missing.

The runtime (`pip install equitac-sdk`) is numpy, opencv, pydantic, pin and
onnxruntime. Training, simulation, plots and LeRobot come from extras; a
command that needs one says so in one line instead of a traceback.
"""
from __future__ import annotations

import importlib.util

# extra -> (top-level modules it provides, how to install it)
EXTRAS: dict[str, tuple[tuple[str, ...], str]] = {
    "train": (("torch", "escnn", "onnx", "lie_learn", "pymanopt"),
              "pip install 'equitac-sdk[train]' && pip install --no-deps escnn==1.0.11 "
              "(or tools/setup_train_env.sh; docs/install_training.md)"),
    "sim": (("taxim", "jax", "jaxlib", "mujoco", "gymnasium"), "pip install 'equitac-sdk[sim]'"),
    "dev": (("matplotlib", "pytest", "hypothesis"), "pip install 'equitac-sdk[dev]'"),
    "viz": (("rerun",), "pip install 'equitac-sdk[viz]' (rerun-sdk; with numpy 1: 'rerun-sdk[numpy1]'; docs/visualise.md)"),
    "lerobot": (("lerobot",), "pip install 'lerobot[diffusion]==0.6.1' (Python >= 3.12; `make test-lerobot`)"),
}


def extra_of_module(module_name: str | None) -> str | None:
    """The extra that provides `module_name` (dotted names by their top level), or None."""
    if not module_name:
        return None
    top = module_name.split(".")[0]
    for extra, (modules, _) in EXTRAS.items():
        if top in modules:
            return extra
    return None


def missing_module_message(command: str, module_name: str) -> str | None:
    """One line for a ModuleNotFoundError of `module_name`, or None if no extra provides it."""
    extra = extra_of_module(module_name)
    if extra is None:
        return None
    return (f"equitac {command}: needs {module_name.split('.')[0]} from the '{extra}' extra, which is not "
            f"installed: {EXTRAS[extra][1]}")


def installed(module_name: str) -> bool:
    """True if `module_name` can be imported (found on sys.path; nothing is imported)."""
    try:
        return importlib.util.find_spec(module_name) is not None
    except (ImportError, ValueError):
        return False


def extra_status() -> dict[str, dict[str, bool]]:
    """extra -> {module: installed} for every module each extra provides."""
    return {extra: {m: installed(m) for m in modules} for extra, (modules, _) in EXTRAS.items()}


def add_unavailable_command(subparsers, name: str, help_text: str, message: str) -> None:
    """Register `name` so that running it prints `message` (one line) and exits 1, whatever its arguments."""
    p = subparsers.add_parser(name, help=f"{help_text} (needs an extra: run it for the install line)",
                              add_help=False)
    p.add_argument("rest", nargs="...", help="ignored")
    p.set_defaults(func=lambda args: _report_unavailable(message))


def _report_unavailable(message: str) -> int:
    import sys

    print(message, file=sys.stderr)
    return 1


def missing_extras_message(command: str, extras: tuple[str, ...]) -> str | None:
    """One line naming the first of `extras` (declared by a command) that is not installed, or None."""
    for extra in extras:
        modules, how = EXTRAS[extra]
        absent = [m for m in modules if not installed(m)]
        if absent:
            return (f"equitac {command}: needs the '{extra}' extra ({', '.join(absent)} not installed): {how}")
    return None
