"""Without the extras, every `equitac` command either works or prints one line naming the extra.

Two ways to be "without extras": the real runtime-only venv (numpy 2 + pin 4, no
torch / escnn / taxim / jax / matplotlib), built by tools/check_runtime_install.sh,
which points EQUITAC_RUNTIME_PYTHON at its interpreter (CI does); otherwise this
environment's interpreter with those packages hidden from import (a meta-path
finder that refuses them, exactly as a missing package fails).
"""
from __future__ import annotations

import os
import subprocess
import sys

import cv2
import numpy as np
import pytest

from equitac_sdk.bundle import DEFAULT_BUNDLE
from equitac_sdk.cli import SUBCOMMANDS
from equitac_sdk.cli.bench import BENCHES
from equitac_sdk.cli.extras import EXTRAS

RUNTIME_PYTHON = os.environ.get("EQUITAC_RUNTIME_PYTHON")
HIDDEN = sorted({m for extra, (modules, _) in EXTRAS.items() if extra != "dev" for m in modules} | {"matplotlib"})

RUN_CLI = f"""
import importlib.abc, sys
HIDDEN = set({HIDDEN!r}) if {RUNTIME_PYTHON is None!r} else set()
class Hide(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in HIDDEN:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None
sys.meta_path.insert(0, Hide())
from equitac_sdk.cli import main
sys.exit(main(sys.argv[1:]))
"""

# Commands that must work on the runtime alone (the rest need an extra).
WORKS_WITHOUT_EXTRAS = {"demo", "doctor", "capture", "bundle", "live", "bench latency", "bench soak", "bench batch",
                        "bench stage-split"}


def _arguments(tmp_path) -> dict[str, list[str]]:
    frames = tmp_path / "frames"
    frames.mkdir()
    normals = np.zeros((32, 32, 3), np.float32)
    normals[..., 2] = 1.0
    np.save(frames / "flat.npy", normals)
    pngs = tmp_path / "recorded"  # real (Taxim-rendered) frames a replay sensor serves like a camera
    pngs.mkdir()
    for i, rgb in enumerate(np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][:2]):
        cv2.imwrite(str(pngs / f"frame{i}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    b = DEFAULT_BUNDLE
    return {
        "demo": ["--frames", "2", "--steps", "4", "--png", ""],
        "import-gs-sdk": [str(tmp_path / "nnmodel.pth"), "--background", str(b / "background.png"),
                          "--mm-per-px", "0.0634", "--out", str(tmp_path / "gs.onnx")],
        "capture": ["--sensor", f"replay:{pngs}", "--background", "--out", str(tmp_path / "background.png")],
        "bundle": ["--reconstructor", str(b / "reconstructor.onnx"), "--estimator", str(b / "estimator.onnx"),
                   "--background", str(b / "background.png"), "--out", str(tmp_path / "my_bundle")],
        "live": ["--sensor", f"replay:{pngs}", "--out", str(tmp_path / "live"), "--max-frames", "2"],
        "doctor": [],
        "calibrate": ["--datapack", str(tmp_path / "pack.npz"), "--ball-radius-mm", "2.0", "--mm-per-px", "0.0295", "--out", str(tmp_path / "rec.onnx")],
        "train-estimator": ["--frames", str(frames), "--out", str(tmp_path / "est.onnx")],
        "make-bundle": ["--out", str(tmp_path / "bundle")],
        "quantize": [str(tmp_path / "bundle"), "--sim-object", "key"],
        "record-dataset": ["flower", "--episodes", "1", "--root", str(tmp_path / "ds")],
        "bench latency": ["--repeats", "5"],
        "bench stage-split": ["--repeats", "3"],
        "bench batch": ["--repeats", "2", "--batch-sizes", "1", "3", "--threads", "1"],
        "bench soak": ["--calls", "100", "--lock-repeats", "10"],
        "bench unknown-object": ["--test-frames", "2", "--canonical-frames", "1", "--objects", "key"],
    }


def _run(argv: list[str]) -> subprocess.CompletedProcess:
    python = RUNTIME_PYTHON or sys.executable
    env = dict(os.environ, MPLBACKEND="Agg")
    return subprocess.run([python, "-c", RUN_CLI, *argv], capture_output=True, text=True, cwd="/", env=env,
                          timeout=600)


COMMANDS = [c for c in SUBCOMMANDS if c != "bench"] + [f"bench {b}" for b in BENCHES]


@pytest.mark.parametrize("command", COMMANDS)
def test_command_works_or_names_the_extra_in_one_line(command, tmp_path):
    argv = command.split() + _arguments(tmp_path).get(command, [])
    out = _run(argv)
    assert "Traceback" not in out.stderr + out.stdout, out.stderr[-2000:]
    if command in WORKS_WITHOUT_EXTRAS:
        assert out.returncode == 0, out.stderr[-2000:]
        return
    assert out.returncode == 1, (out.returncode, out.stdout[-1000:], out.stderr[-1000:])
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith(f"equitac {command}: "), lines[0]
    assert "pip install 'equitac-sdk[" in lines[0] or "pip install 'lerobot" in lines[0], lines[0]


def test_demo_without_the_sim_extra_says_it_uses_the_bundled_frames(tmp_path):
    out = _run(["demo", "--frames", "2", "--steps", "4", "--png", ""])
    assert out.returncode == 0, out.stderr
    assert "frames stored in the bundle (the sim extra is not installed" in out.stdout
    assert "joint-space path (FK -> correct -> IK) on the last frame: " in out.stdout


def test_version_and_doctor(tmp_path):
    from equitac_sdk import __version__

    out = _run(["--version"])
    assert out.returncode == 0 and out.stdout.strip() == f"equitac-sdk {__version__}"
    out = _run(["doctor"])
    assert out.returncode == 0, out.stderr
    assert "extra train: not installed" in out.stdout and "extra sim: not installed" in out.stdout
    assert "ok   bundle default_bundle: loads" in out.stdout and "status applied" in out.stdout
