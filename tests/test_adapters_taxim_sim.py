"""The Taxim-simulated sensor: real-calibration renders of an object at a settable in-hand yaw."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from equitac_sdk.adapters import make_sensor
from equitac_sdk.adapters.taxim_sim import TaximSimSensorConfig, TaximSimTactileSensor
from equitac_sdk.errors import ConfigError, NonFiniteError, SensorError

pytest.importorskip("taxim", reason="the simulated sensor needs the sim extra (taxim + jax)")

CFG = TaximSimSensorConfig(object_name="key", rate_hz=60.0, yaw_grid_rad=math.radians(5.0), noise_std=1.5)


@pytest.fixture(scope="module")
def sensor():
    s = TaximSimTactileSensor(CFG)
    s.start()
    yield s
    s.close()


def test_frames_are_rgb_uint8_at_the_configured_size_and_rate(sensor):
    sensor.read()  # the first frame may be slow on a loaded machine: start_timeout_s covers it
    frames = [sensor.read(1.0) for _ in range(12)]
    for f in frames:
        assert f.image.shape == (240, 320, 3) and f.image.dtype == np.uint8
    dt = np.diff([f.timestamp_s for f in frames])
    assert np.all(dt > 0)
    assert 1 / 60 * 0.7 < np.median(dt) < 1 / 60 * 1.6, np.median(dt)


def test_every_frame_has_fresh_noise_like_a_camera(sensor):
    a, b = sensor.read(1.0).image, sensor.read(1.0).image
    assert not np.array_equal(a, b)
    assert np.abs(a.astype(int) - b.astype(int)).mean() < 3.0  # the same scene, only noise apart


def test_turning_the_object_in_hand_changes_the_frames_and_lifting_it_gives_the_background(sensor):
    sensor.set_in_hand_yaw(0.0)
    still = sensor.render_clean()
    sensor.rotate_in_hand(math.radians(30.0))
    assert sensor.in_hand_yaw_rad == pytest.approx(math.radians(30.0))
    turned = sensor.render_clean()
    assert np.abs(turned.astype(int) - still.astype(int)).mean() > 1.0
    sensor.set_contact(False)
    try:
        bg = sensor.render_clean()
        np.testing.assert_array_equal(bg, sensor.renderer.background())
        deadline = time.monotonic() + 1.0
        frame = sensor.read(1.0)
        while time.monotonic() < deadline and np.abs(frame.image.astype(int) - bg).mean() > 3.0:
            frame = sensor.read(1.0)  # frames already in flight may still show the press
        assert np.abs(frame.image.astype(int) - bg).mean() < 3.0
    finally:
        sensor.set_contact(True)
        sensor.set_in_hand_yaw(0.0)


def test_yaws_are_rounded_to_the_cache_grid(sensor):
    a = sensor.render_clean(yaw_rad=math.radians(10.0))
    b = sensor.render_clean(yaw_rad=math.radians(11.0))  # the same 5 deg grid point
    assert a is b


def test_a_first_frame_slower_than_stall_timeout_s_is_not_a_stall(sensor):
    # the reported failure: "stalled: no new frame for 1.000 s (after 0 frames)" on a loaded machine. Here the
    # stall timeout (1 ms) is far below any first frame's time, and read() waits for it under start_timeout_s
    cfg = CFG.model_copy(update={"stall_timeout_s": 0.001, "start_timeout_s": 60.0})
    with TaximSimTactileSensor(cfg, renderer=sensor.renderer) as fresh:
        frame = fresh.read()
        assert frame.image.shape == (240, 320, 3) and fresh.frames_captured >= 1
    # and after the first frame a sensor that stops delivering is still a stall (SensorError)
    with TaximSimTactileSensor(cfg.model_copy(update={"rate_hz": 1.0}), renderer=sensor.renderer) as slow:
        slow.read()
        with pytest.raises(SensorError, match=r"stalled: no new frame for 0.001 s \(after 1 frames\)"):
            slow.read()


def test_bad_settings_are_refused():
    with pytest.raises(ConfigError, match="noise_std = 0"):
        TaximSimTactileSensor({"noise_std": 0.0})
    with pytest.raises(ConfigError, match="unknown object"):
        make_sensor("taxim_sim", object_name="teapot")
    s = TaximSimTactileSensor(CFG)
    with pytest.raises(NonFiniteError):
        s.set_in_hand_yaw(float("nan"))


def test_the_grip_force_is_a_press_depth_a_lighter_press_touches_less_of_the_gel(sensor):
    from equitac_sdk.errors import InputError

    assert sensor.press_depth_mm == sensor.spec.press_depth_mm  # the object's reference press by default
    diff = {}
    try:
        for depth in (0.5, 1.0):
            sensor.set_press_depth(depth)
            assert sensor.press_depth_mm == depth
            frame = sensor.render_clean(yaw_rad=0.0, contact=True)
            diff[depth] = np.count_nonzero(np.abs(frame.astype(int) - sensor.renderer.background().astype(int))
                                           .max(axis=-1) > 12)
        assert diff[0.5] < 0.8 * diff[1.0], diff
        for bad in (0.0, -1.0, float("nan"), 99.0, "0.5", True):
            with pytest.raises(InputError):
                sensor.set_press_depth(bad)
    finally:
        sensor.set_press_depth(sensor.spec.press_depth_mm)
    with pytest.raises(ValueError):
        TaximSimSensorConfig(object_name="key", press_depth_mm=-0.5)
