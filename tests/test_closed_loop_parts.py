"""Pure parts of the closed-loop sim: yaw grid, conditions, task geometry, tactile cache frames."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.errors import ConfigError, InputError, NonFiniteError
from equitac_sdk.sim.closed_loop import conditions as cond
from equitac_sdk.sim.closed_loop.tactile_cache import (
    SENSOR_YAW_AT_HINGE_ZERO_RAD, load_or_build, nearest_index, yaw_grid_rad)
from equitac_sdk.sim.closed_loop.tasks.base import R_WORLD_TCP_CANONICAL, rot_tcp_z
from equitac_sdk.sim.closed_loop.tasks.draw import distance_to_path, perimeter_samples, rectangle_corners
from equitac_sdk.sim.closed_loop.tasks.pour import SPOUT_IN_HELD_M, tcp_position_for_spout


def test_yaw_grid_covers_the_range_in_equal_steps():
    g = yaw_grid_rad(0.5, 90.0)
    assert g.shape == (361,) and g[0] == pytest.approx(-math.pi / 2) and g[-1] == pytest.approx(math.pi / 2)
    np.testing.assert_allclose(np.diff(g), math.radians(0.5))
    with pytest.raises(InputError):
        yaw_grid_rad(0.7, 90.0)
    with pytest.raises(InputError):
        yaw_grid_rad(0.0, 90.0)


@given(st.floats(-1.6, 1.6), st.sampled_from([0.5, 2.0, 10.0]))
def test_the_nearest_grid_angle_is_within_half_a_step(theta, step_deg):
    g = yaw_grid_rad(step_deg, 90.0)
    i = nearest_index(theta, g[0], g[1] - g[0], len(g))
    if g[0] <= theta <= g[-1]:
        assert abs(g[i] - theta) <= 0.5 * math.radians(step_deg) + 1e-12
    else:
        assert i in (0, len(g) - 1)


@settings(max_examples=50)
@given(st.integers(0, 10_000))
def test_condition_draws_stay_in_their_ranges(seed):
    rng = np.random.default_rng(seed)
    no_var, var_init, pert = (cond.condition_config(n) for n in cond.CONDITION_NAMES)
    assert abs(math.degrees(cond.initial_yaw_rad(no_var, rng))) <= 2.0
    assert 15.0 <= abs(math.degrees(cond.initial_yaw_rad(var_init, rng))) <= 40.0
    assert cond.poke_plan(no_var, (0.4, 1.0), rng) is None and cond.poke_plan(var_init, (0.4, 1.0), rng) is None
    t, d = cond.poke_plan(pert, (0.4, 1.0), rng)
    assert 0.4 <= t <= 1.0 and 15.0 <= abs(math.degrees(d)) <= 35.0


def test_unknown_conditions_and_bad_ranges_are_config_errors():
    with pytest.raises(ConfigError):
        cond.condition_config("stormy")
    with pytest.raises(ConfigError):
        cond.condition_config("pert", poke_push_fraction=-1.0)
    with pytest.raises(ConfigError):
        cond.condition_config("pert", poke_strength=3.0)  # unknown field


@given(st.floats(0.4, 0.6), st.floats(0.0, 0.2))
def test_the_rectangle_perimeter_lies_on_the_rectangle(cx, cy):
    corners = rectangle_corners(cx, cy)
    pts = perimeter_samples(corners)
    assert distance_to_path(pts, corners).max() < 1e-12
    assert distance_to_path(np.array([[cx, cy]]), corners)[0] == pytest.approx(0.02)  # half the 0.04 m side


@given(st.floats(0.0, 1.7), st.floats(-0.5, 0.5), st.floats(-0.5, 0.5), st.floats(0.0, 0.5))
def test_the_pour_pose_puts_the_spout_where_asked(phi, x, y, z):
    target = np.array([x, y, z])
    p = tcp_position_for_spout(target, phi)
    spout = p + R_WORLD_TCP_CANONICAL @ rot_tcp_z(phi) @ SPOUT_IN_HELD_M
    np.testing.assert_allclose(spout, target, atol=1e-12)


def test_cached_frames_are_taxim_renders_at_the_grid_angle_and_noise_never_touches_the_cache():
    from equitac_sdk.sim.dataset import default_renderer
    from equitac_sdk.sim.objects import OBJECTS, sample_height_map

    cache = load_or_build("stem", 10.0, 90.0, progress=False)
    r = default_renderer()
    theta = cache.yaws_rad[11]  # +20 deg
    spec = OBJECTS["stem"]
    exact = r.render(sample_height_map(spec, r.render_grid, SENSOR_YAW_AT_HINGE_ZERO_RAD + theta), spec.press_depth_mm)
    # nearest grid angle; XLA on the CPU may round a few pixels differently from run to run
    d = np.abs(cache.clean_frame(theta + math.radians(4.0)).astype(int) - exact)
    assert d.max() <= 1 and (d > 0).mean() < 1e-3
    before = cache.frames.copy()
    noisy = cache.frame(theta, np.random.default_rng(0))
    assert noisy.dtype == np.uint8 and 1.0 < np.abs(noisy.astype(int) - exact).mean() < 3.0  # std 2 levels
    np.testing.assert_array_equal(cache.frames, before)
    assert not cache.frames.flags.writeable
    with pytest.raises(NonFiniteError):
        cache.frame(float("nan"), None)


def test_canonical_frames_are_the_hinge_zero_frames_and_save_losslessly_for_the_training_cli(tmp_path):
    import cv2

    from equitac_sdk.sim.closed_loop.tactile_cache import canonical_frames, save_frames_png

    frames = canonical_frames("stem", 2, seed=3)
    cache = load_or_build("stem", 10.0, 90.0, progress=False)
    paths = save_frames_png(frames, cache.background, tmp_path)
    assert [p.name for p in paths] == ["canonical_0.png", "canonical_1.png", "background.png"]
    for p, f in zip(paths, list(frames) + [cache.background]):
        np.testing.assert_array_equal(cv2.imread(str(p), cv2.IMREAD_COLOR)[..., ::-1], f)  # RGB in memory, BGR on disk
    # frame 0 is centred: the cached hinge-0 frame plus noise, not a turned one
    d0 = np.abs(frames[0].astype(int) - cache.clean_frame(0.0)).mean()
    d30 = np.abs(frames[0].astype(int) - cache.clean_frame(math.radians(30))).mean()
    assert d0 < 2.0 and d30 > d0 + 0.5, (d0, d30)  # noise std 2 levels: mean |difference| ~1.6
