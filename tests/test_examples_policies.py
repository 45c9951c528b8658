"""Smoke tests: the policy examples run here (short) and print what they promise."""
from __future__ import annotations

import pytest

from example_scripts import run_example

pytest.importorskip("torch", reason="the policy examples use torch (train extra)")
pytest.importorskip("taxim", reason="the examples' tactile frames come from the sim extra (taxim + jax)")


def test_lerobot_example_wraps_the_policy_and_is_bit_for_bit_without_contact():
    text = run_example("lerobot_policy.py", "--steps", "6")
    assert "status=applied" in text, text
    assert text.count("position/gripper identical: True") == 6, text
    assert "TCP still turned by" in text and "deg: True" in text, text  # contact lost: correction held
    assert "actions bit for bit the base policy's: True" in text, text  # after reset(), no contact


def test_generic_example_corrects_numpy_and_joint_chunks_and_refuses_at_the_limit():
    text = run_example("generic_callable.py", "--calls", "3")
    assert text.count("numpy.ndarray") == 0 and text.count("ndarray (8, 7) float32") == 3, text
    assert "mid-range wrist: status=applied, returned the input object: False" in text, text
    assert "wrist 3 at its limit: status=ik_refused, returned the input object: True" in text, text
