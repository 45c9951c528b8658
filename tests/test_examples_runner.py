"""Smoke test: the two-rate example (simulated 60 Hz sensor, 5 Hz chunks) prints deadlines and percentiles."""
from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytest.importorskip("torch", reason="the runner example's base policy is the flow-matching policy (train extra)")
pytest.importorskip("taxim", reason="the simulated sensor needs the sim extra (taxim + jax)")
ROOT = Path(__file__).resolve().parents[1]


def test_runner_example_prints_missed_deadlines_and_latency_percentiles():
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "runner_two_rate.py"), "--duration", "2.0",
                          "--train-steps", "200"], capture_output=True, text=True, timeout=150, cwd=ROOT)
    assert out.returncode == 0, out.stdout[-2000:] + out.stderr[-3000:]
    text = out.stdout
    m = re.search(r"missed deadlines: corrections (\d+)/(\d+), chunks (\d+)/(\d+); correction latency "
                  r"p50 ([\d.]+) ms, p90 ([\d.]+) ms, p99 ([\d.]+) ms \(correct\(\) itself p50 ([\d.]+) ms\)", text)
    assert m, text
    missed_c, n_c, missed_k, n_k = map(int, m.groups()[:4])
    p50, p90, p99, compute_p50 = map(float, m.groups()[4:])
    assert 0 <= missed_c <= n_c and 0 <= missed_k <= n_k
    assert n_c > 0.2 * 60 * 2.0 and abs(n_k - 5 * 2.0) <= 2, text  # a smoke check, not a latency test
    assert p50 <= p90 <= p99 and compute_p50 <= p50, text
    assert "stopped: duration 2.00 s reached" in text, text
