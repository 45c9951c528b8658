"""Ground-truth geometry of ball presses: sphere gradients, integration, sphere and circle fits."""
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from equitac_sdk.calibration.circles import fit_circle_least_squares, fit_circle_ransac
from equitac_sdk.calibration.integration import fit_sphere, frankot_chellappa
from equitac_sdk.calibration.sphere import (pixel_centres_full_res, press_depth, sphere_gradients, sphere_height)


@settings(max_examples=40)
@given(st.floats(20, 80), st.floats(0.2, 0.9), st.floats(-0.8, 0.8), st.floats(-0.8, 0.8))
def test_sphere_gradients_are_the_derivatives_of_the_cap(ball_px, frac, fx, fy):
    assume(fx * fx + fy * fy < 0.8 ** 2)
    a = frac * ball_px
    c = (100.0, 90.0)
    x, y = c[0] + fx * a, c[1] + fy * a  # a point inside the disc
    gx, gy, inside = sphere_gradients(np.array(x), np.array(y), c, a, ball_px)
    assert inside
    h = 1e-4
    dzdx = (sphere_height(x + h, y, c, a, ball_px) - sphere_height(x - h, y, c, a, ball_px)) / (2 * h)
    dzdy = (sphere_height(x, y + h, c, a, ball_px) - sphere_height(x, y - h, c, a, ball_px)) / (2 * h)
    assert gx == pytest.approx(dzdx, rel=1e-5, abs=1e-6)
    assert gy == pytest.approx(dzdy, rel=1e-5, abs=1e-6)
    # the cap bulges towards the camera: height falls away from the centre
    assert gx * (x - c[0]) + gy * (y - c[1]) <= 0


@given(st.floats(0.1, 10), st.floats(0.01, 0.99))
def test_press_depth_closes_the_circle_geometry(ball, frac):
    a = frac * ball
    d = press_depth(a, ball)
    assert (ball - d) ** 2 + a ** 2 == pytest.approx(ball ** 2, rel=1e-9)
    assert sphere_height(np.array(0.0), np.array(0.0), (0.0, 0.0), a, ball) == pytest.approx(d)


def test_pixel_centres_of_a_downsampled_grid():
    x, y = pixel_centres_full_res((2, 3), scale=2)
    assert x[0].tolist() == [0.5, 2.5, 4.5] and y[:, 0].tolist() == [0.5, 2.5]


def test_frankot_chellappa_recovers_a_cap_depth_and_ball_radius():
    hw, c, a, rb = (160, 200), (95.0, 82.0), 40.0, 55.0
    x, y = pixel_centres_full_res(hw)
    gx, gy, inside = sphere_gradients(x, y, c, a, rb)
    z = frankot_chellappa(gx, gy)
    r = np.hypot(x - c[0], y - c[1])
    z -= np.median(z[r > 1.5 * a])
    depth = z[r < 3].mean()
    assert depth == pytest.approx(press_depth(a, rb), rel=0.05)
    _, radius = fit_sphere(x[r < 0.9 * a], y[r < 0.9 * a], z[r < 0.9 * a])
    assert radius == pytest.approx(rb, rel=0.05)


@given(st.floats(-50, 50), st.floats(-50, 50), st.floats(-20, 20), st.floats(1, 40))
def test_sphere_fit_is_exact_on_a_sphere(cx, cy, cz, radius):
    rng = np.random.default_rng(0)
    d = rng.normal(size=(50, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    p = np.array([cx, cy, cz]) + radius * d
    centre, r = fit_sphere(p[:, 0], p[:, 1], p[:, 2])
    np.testing.assert_allclose(centre, [cx, cy, cz], atol=1e-6 * max(1, radius))
    assert r == pytest.approx(radius, rel=1e-8)


@given(st.floats(-100, 100), st.floats(-100, 100), st.floats(2, 100))
def test_circle_fits_are_exact_on_a_circle_and_robust_to_outliers(cx, cy, r):
    th = np.linspace(0, 2 * np.pi, 60, endpoint=False)
    pts = np.stack([cx + r * np.cos(th), cy + r * np.sin(th)], 1)
    assert fit_circle_least_squares(pts) == pytest.approx((cx, cy, r), rel=1e-7, abs=1e-6)
    noisy = pts.copy()
    off = 1.0 + (0.5 * r + 5) / r  # a quarter of the points pushed radially far off the circle
    noisy[::4] = np.array([cx, cy]) + (pts[::4] - np.array([cx, cy])) * off
    fcx, fcy, fr, inl, rms = fit_circle_ransac(noisy, tolerance_px=1.0, iterations=200)
    assert (fcx, fcy, fr) == pytest.approx((cx, cy, r), rel=1e-6, abs=1e-5)
    assert inl.sum() == 45 and rms < 1e-6
