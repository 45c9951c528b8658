"""Packaging: the runtime stays torch-free and every package folder ships."""
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = tomllib.loads((ROOT / "pyproject.toml").read_text())

RUNTIME_MODULES = [
    "equitac_sdk",
    "equitac_sdk.chunk",
    "equitac_sdk.correction.corrector",
    "equitac_sdk.reconstruction",
    "equitac_sdk.estimation",
    "equitac_sdk.kinematics",
    "equitac_sdk.bundle",
    "equitac_sdk.correction.joint_space",
    "equitac_sdk.estimation.baselines",
]


def test_runtime_dependencies_are_exactly_the_five():
    names = sorted(d.split(">")[0].split("=")[0].split("<")[0].strip() for d in PYPROJECT["project"]["dependencies"])
    assert names == ["numpy", "onnxruntime", "opencv-python-headless", "pin", "pydantic"]


def test_every_package_folder_is_listed_for_installation():
    listed = set(PYPROJECT["tool"]["setuptools"]["packages"])
    found = set()
    for top, name in (("equitac_sdk", "equitac_sdk"), ("adapters", "equitac_sdk.adapters")):
        for init in (ROOT / top).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / top).parts
            found.add(".".join((name,) + rel))
    # Data folders (no __init__.py) are listed so that setuptools ships their files without warnings.
    data = {"equitac_sdk.assets.default_bundle", "equitac_sdk.kinematics.urdf"}
    found |= data
    assert found == listed, f"pyproject packages differ from the tree: missing {found - listed}, stale {listed - found}"
    assert "adapters" not in listed  # never a generic top-level module in site-packages


def test_runtime_path_never_imports_torch_or_escnn():
    code = (
        "import importlib, sys\n"
        f"for m in {RUNTIME_MODULES!r}:\n"
        "    importlib.import_module(m)\n"
        "from equitac_sdk import TactileCorrector\n"
        "TactileCorrector.from_bundle()\n"
        "bad = [m for m in ('torch', 'escnn', 'jax', 'taxim') if m in sys.modules]\n"
        "assert not bad, bad\n"
        "print('clean')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "clean"
