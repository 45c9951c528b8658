"""Smoke test: the flow-matching example trains (short) and prints how well it reproduces the demos."""
from __future__ import annotations

import re

import pytest

from example_scripts import run_example

pytest.importorskip("torch", reason="the reference flow-matching policy needs torch (train extra)")


def test_flow_matching_example_trains_and_prints_reproduction_errors():
    text = run_example("flow_matching_train.py", "--demos", "6", "--steps", "800")
    m = re.search(r"velocity-matching loss ([\d.]+) -> ([\d.]+)", text)
    assert m and float(m.group(2)) < float(m.group(1)), text
    errors = [float(v) for v in re.findall(r"position error mean ([\d.]+) mm", text)]
    assert len(errors) == 8, text  # open + closed loop, 2 noise scales, 2 demo sets
    assert "unseen starts" in text and "x0 ~ N(0, sigma^2 I)" in text
