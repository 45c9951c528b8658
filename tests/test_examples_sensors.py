"""Smoke tests: the sensor examples run here on replayed real frames or the simulated sensor."""
from __future__ import annotations

import re

import pytest

from example_scripts import run_example


def test_opencv_example_reads_the_real_presses_through_cv2_and_reports_the_end():
    pytest.importorskip("taxim", reason="the real GelSight recordings ship with taxim (sim extra)")
    text = run_example("sensor_opencv.py", "--frames", "6")
    assert text.count("(240, 320, 3) uint8 RGB") == 6, text
    assert "SensorError (as expected at the end of a recording)" in text, text
    assert re.search(r"6 frames at [\d.]+ Hz", text), text


def test_replay_example_runs_the_corrector_on_real_frames():
    pytest.importorskip("taxim", reason="the real GelSight recordings ship with taxim (sim extra)")
    # 20 Hz: every frame reaches the corrector even on a busy machine (this is not a latency test)
    text = run_example("sensor_replay.py", "--frames", "4", "--rate-hz", "20")
    assert "frame  0: " in text and "-> no_contact" in text.split("frame  1:")[0], text
    assert "-> unknown_object" in text, text  # real ball presses vs the key's bundle: refused, not applied
    assert "SensorError at the end of the recording" in text, text
    m = re.search(r"([45]) frames at ([\d.]+) Hz", text)  # a slow first call may drop one frame (newest wins)
    assert m and 8.0 < float(m.group(2)) < 30.0, text


def test_taxim_sim_example_tracks_the_in_hand_yaw():
    pytest.importorskip("taxim", reason="the simulated sensor needs the sim extra (taxim + jax)")
    text = run_example("sensor_taxim_sim.py", "--yaws-deg", "0,25,-25", "--frames-per-yaw", "10")
    m = re.search(r"mean \|estimate - target\| = ([\d.]+) deg over 3 yaws", text)
    assert m, text
    assert float(m.group(1)) < 10.0, text  # a quarter of the 25 deg turns, at most
