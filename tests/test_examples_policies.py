"""Smoke tests: the policy examples run here (short) and print what they promise."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="the policy examples use torch (train extra)")
pytest.importorskip("taxim", reason="the examples' tactile frames come from the sim extra (taxim + jax)")
ROOT = Path(__file__).resolve().parents[1]


def run_example(name, *args, timeout=120):
    out = subprocess.run([sys.executable, str(ROOT / "examples" / name), *args], capture_output=True, text=True,
                         timeout=timeout, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    return out.stdout


def test_lerobot_example_wraps_the_policy_and_is_bit_for_bit_without_contact():
    text = run_example("lerobot_policy.py", "--steps", "6")
    assert "status=applied" in text, text
    assert text.count("position/gripper identical: True") == 6, text
    assert "actions bit for bit the base policy's: True" in text, text


def test_generic_example_corrects_numpy_and_joint_chunks_and_refuses_at_the_limit():
    text = run_example("generic_callable.py", "--calls", "3")
    assert text.count("numpy.ndarray") == 0 and text.count("ndarray (8, 7) float32") == 3, text
    assert "mid-range wrist: status=applied, returned the input object: False" in text, text
    assert "wrist 3 at its limit: status=ik_refused, returned the input object: True" in text, text
