"""The object's translation on the pad (estimation.pad_shift): runtime only, numpy + OpenCV.

Claims: a known slip of a contact is recovered to a few hundredths of a mm; a line contact that
slides along itself is reported unobservable along its axis and that component is 0, never guessed;
the yaw's half turn is told apart; the sensor -> TCP mapping is a rotation and a unit change;
inputs are never modified; bad inputs raise the SDK's typed errors.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.errors import ConfigError, FrameShapeError, InputError, NonFiniteError
from equitac_sdk.estimation.pad_shift import (PadShiftConfig, PadShiftEstimator, _vertex_step, quadratic_fit_3x3,
                                              round_window, second_peak_ratio, second_peak_ratios, sensor_to_tcp_m)
from equitac_sdk.geometry.so2 import rot2, wrap_to_half_pi, wrap_to_pi
from equitac_sdk.tactile import NormalMap

H, W, MPP = 240, 320, 0.059  # the simulated GelSight's processed frame
#: an asymmetric cluster of bumps (x mm, y mm, height mm, sigma mm) in the object's frame
BLOBS = ((0.0, 0.0, 0.30, 0.8), (1.5, 0.5, 0.20, 0.5), (-1.0, 1.2, 0.15, 0.4), (0.6, -1.4, 0.25, 0.6))


def _sensor_coords(h=H, w=W, mpp=MPP):
    cols, rows = np.meshgrid(np.arange(w), np.arange(h))
    return (cols - (w - 1) / 2) * mpp, ((h - 1) / 2 - rows) * mpp  # x right, y up, mm


def _normal_map(gx, gy, inside, mpp=MPP):
    gx, gy = np.where(inside, gx, 0.0), np.where(inside, gy, 0.0)
    n = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    return NormalMap(n.astype(np.float32), np.asarray(inside, bool), mpp)


def blob_map(yaw_rad=0.0, shift_mm=(0.0, 0.0), h=H, w=W, mpp=MPP):
    """The bump cluster turned by yaw about the pad centre, then slid by shift_mm (sensor frame)."""
    x, y = _sensor_coords(h, w, mpp)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    px, py = x - shift_mm[0], y - shift_mm[1]
    qx, qy = c * px + s * py, -s * px + c * py  # object coordinates R(-yaw)(p - d)
    hgt, gqx, gqy = np.zeros_like(x), np.zeros_like(x), np.zeros_like(x)
    for bx, by, a, sig in BLOBS:
        g = a * np.exp(-((qx - bx) ** 2 + (qy - by) ** 2) / (2 * sig * sig))
        hgt += g
        gqx += -g * (qx - bx) / sig ** 2
        gqy += -g * (qy - by) / sig ** 2
    gx, gy = c * gqx - s * gqy, s * gqx + c * gqy  # the gradient back in the sensor frame: R(yaw) grad_q
    return _normal_map(gx, gy, hgt > 0.01, mpp)


def line_map(axis_rad, shift_mm=(0.0, 0.0), radius_mm=1.5, depth_mm=0.4):
    """A cylinder (a straw, a pen's barrel) across the whole pad along axis_rad, slid by shift_mm."""
    x, y = _sensor_coords()
    perp = (-math.sin(axis_rad), math.cos(axis_rad))
    rho = (x - shift_mm[0]) * perp[0] + (y - shift_mm[1]) * perp[1]
    half = math.sqrt(radius_mm ** 2 - (radius_mm - depth_mm) ** 2)
    inside = np.abs(rho) < half
    dh = -rho / np.sqrt(np.maximum(radius_mm ** 2 - rho ** 2, 1e-9))
    return _normal_map(dh * perp[0], dh * perp[1], inside)


@pytest.fixture(scope="module")
def blob_estimator():
    return PadShiftEstimator(blob_map().normals[None], MPP)


# -- a known slip is recovered ------------------------------------------------------------------
@pytest.mark.parametrize("yaw_deg, shift_mm", [(0.0, (1.234, -0.771)), (37.0, (-2.41, 0.35)),
                                               (-121.0, (0.52, 2.66)), (170.0, (-1.1, -1.9))])
def test_a_known_slip_and_yaw_are_recovered(blob_estimator, yaw_deg, shift_mm):
    theta = math.radians(yaw_deg)
    alpha_t = float(wrap_to_half_pi(-theta))  # what the double-angle network can say: theta mod pi
    r = blob_estimator.estimate(blob_map(theta, shift_mm), alpha_t)
    assert r.observable.all()
    np.testing.assert_allclose(r.shift_sensor_mm, shift_mm, atol=0.03)
    assert abs(float(wrap_to_pi(r.in_hand_yaw_rad - theta))) < 1e-9  # the half turn told apart
    u = np.stack([np.cos(r.axes_rad), np.sin(r.axes_rad)], -1)
    np.testing.assert_allclose(r.shift_along_axes_mm, u @ r.shift_sensor_mm, atol=1e-12)
    np.testing.assert_allclose(r.shift_tcp_m, [*np.asarray(r.shift_sensor_mm) * 1e-3, 0.0], atol=1e-15)
    assert r.match > 0.9


def test_several_references_are_aligned_on_the_first(blob_estimator):
    refs = np.stack([blob_map().normals, blob_map(0.0, (0.2, -0.1)).normals, blob_map(0.0, (-0.15, 0.25)).normals])
    est = PadShiftEstimator(refs, MPP)
    r = est.estimate(blob_map(0.4, (1.0, 1.5)), -0.4)
    np.testing.assert_allclose(r.shift_sensor_mm, (1.0, 1.5), atol=0.03)  # 0 = where the first one held it


# -- observability: a line contact slipping along itself ----------------------------------------
@pytest.mark.parametrize("axis_deg, yaw_deg, along_mm, across_mm", [(17.0, 0.0, 1.5, 0.4), (17.0, 29.0, -2.0, -0.7),
                                                                    (17.0, 69.0, 2.5, 0.0), (-40.0, -46.0, 0.0, 1.0)])
def test_a_line_contact_slipping_along_its_axis_is_unobservable_and_not_corrected(axis_deg, yaw_deg, along_mm,
                                                                                  across_mm):
    est = PadShiftEstimator(line_map(math.radians(axis_deg)).normals[None], MPP)
    axis = math.radians(axis_deg + yaw_deg)
    a, p = np.array([math.cos(axis), math.sin(axis)]), np.array([-math.sin(axis), math.cos(axis)])
    r = est.estimate(line_map(axis, along_mm * a + across_mm * p), -math.radians(yaw_deg))
    assert abs(float(wrap_to_half_pi(r.axes_rad[0] - axis))) < math.radians(2.0)  # the major axis is the line's
    assert list(r.observable) == [False, True]
    assert r.shift_along_axes_mm[0] == 0.0
    assert abs(float(r.shift_sensor_mm @ a)) < 0.04  # nothing invented along the line
    assert abs(float(r.shift_sensor_mm @ p) - across_mm) < 0.03  # across it: measured
    assert r.any_observable


def test_a_pure_slip_along_a_line_is_reported_as_no_shift_at_all():
    est = PadShiftEstimator(line_map(0.0).normals[None], MPP)
    r = est.estimate(line_map(0.0, (2.0, 0.0)), 0.0)
    assert not r.observable[0]
    assert np.linalg.norm(r.shift_sensor_mm) < 0.03 and np.linalg.norm(r.shift_tcp_m) < 3e-5


def test_a_flat_frame_has_no_observable_direction(blob_estimator):
    flat = np.zeros((H, W, 3), np.float32)
    flat[..., 2] = 1.0
    r = blob_estimator.estimate(NormalMap(flat, np.zeros((H, W), bool), MPP), 0.0)
    assert not r.observable.any() and np.all(r.shift_sensor_mm == 0.0)


# -- units and frames (pure math) ---------------------------------------------------------------
finite_mm = st.floats(-10.0, 10.0, allow_nan=False)


@settings(max_examples=60)
@given(x=finite_mm, y=finite_mm, sign=st.sampled_from([1, -1]), turn=st.floats(-math.pi, math.pi))
def test_sensor_to_tcp_is_a_rotation_in_metres(x, y, sign, turn):
    d = np.array([x, y])
    t = sensor_to_tcp_m(d, sign, turn)
    assert t.shape == (3,) and t[2] == 0.0
    assert math.isclose(float(np.linalg.norm(t)), float(np.linalg.norm(d)) * 1e-3, rel_tol=1e-9, abs_tol=1e-15)
    np.testing.assert_allclose(t[:2], rot2(turn) @ sensor_to_tcp_m(d, sign, 0.0)[:2], atol=1e-15)
    np.testing.assert_allclose(sensor_to_tcp_m(d, sign, 0.0)[:2], [x * 1e-3, sign * y * 1e-3], atol=1e-18)


@settings(max_examples=40)
@given(a=st.tuples(finite_mm, finite_mm), b=st.tuples(finite_mm, finite_mm), sign=st.sampled_from([1, -1]),
       turn=st.floats(-math.pi, math.pi))
def test_sensor_to_tcp_composes_slips_linearly(a, b, sign, turn):
    both = sensor_to_tcp_m(np.add(a, b), sign, turn)
    np.testing.assert_allclose(both, sensor_to_tcp_m(a, sign, turn) + sensor_to_tcp_m(b, sign, turn), atol=1e-15)
    batch = sensor_to_tcp_m(np.array([a, b]), sign, turn)
    np.testing.assert_allclose(batch[1], sensor_to_tcp_m(b, sign, turn), atol=1e-18)


@settings(max_examples=8)
@given(yaw=st.floats(-math.pi, math.pi), r_mm=st.floats(0.0, 2.5), phi=st.floats(-math.pi, math.pi))
def test_the_slip_is_the_canonical_shift_turned_by_the_yaw(yaw, r_mm, phi):
    """d = R(theta) s: a slip s in the object's own axes shows as R(theta) s on the pad, at any yaw."""
    est = _small_estimator()
    s = r_mm * np.array([math.cos(phi), math.sin(phi)])
    d = rot2(yaw) @ s
    r = est.estimate(blob_map(yaw, d, 120, 160, 2 * MPP), float(wrap_to_half_pi(-yaw)))
    np.testing.assert_allclose(r.shift_sensor_mm, d, atol=0.06)
    np.testing.assert_allclose(rot2(-r.in_hand_yaw_rad) @ r.shift_sensor_mm, s, atol=0.06)


_SMALL: list = []


def _small_estimator():
    if not _SMALL:
        _SMALL.append(PadShiftEstimator(blob_map(0.0, (0.0, 0.0), 120, 160, 2 * MPP).normals[None], 2 * MPP,
                                        PadShiftConfig(input_px=60, max_shift_mm=3.0)))
    return _SMALL[0]


@settings(max_examples=40)
@given(c=st.floats(-50, 50), gx=st.floats(-5, 5), gy=st.floats(-5, 5), hxx=st.floats(-5, 5), hyy=st.floats(-5, 5),
       hxy=st.floats(-5, 5))
def test_the_3x3_fit_returns_a_quadratics_gradient_and_hessian(c, gx, gy, hxx, hyy, hxy):
    x, y = np.meshgrid([-1.0, 0.0, 1.0], [1.0, 0.0, -1.0])  # rows go down: y up
    z = c + gx * x + gy * y + 0.5 * (hxx * x * x + 2 * hxy * x * y + hyy * y * y)
    g, h = quadratic_fit_3x3(z)
    np.testing.assert_allclose(g, [gx, gy], atol=1e-9)
    np.testing.assert_allclose(h, [[hxx, hxy], [hxy, hyy]], atol=1e-9)


@settings(max_examples=60)
@given(hxx=st.floats(-5, 5), hyy=st.floats(-5, 5), hxy=st.floats(-5, 5), gx=st.floats(-5, 5), gy=st.floats(-5, 5))
def test_the_vertex_step_is_the_quadratics_maximum_where_it_has_one(hxx, hyy, hxy, gx, gy):
    x, y = np.meshgrid([-1.0, 0.0, 1.0], [1.0, 0.0, -1.0])
    z = gx * x + gy * y + 0.5 * (hxx * x * x + 2 * hxy * x * y + hyy * y * y)
    h = np.array([[hxx, hxy], [hxy, hyy]])
    _, _, step = _vertex_step(z)
    eig = np.linalg.eigvalsh(h)
    if np.all(eig < -1e-6):
        np.testing.assert_allclose(step, np.clip(-np.linalg.solve(h, [gx, gy]), -1.0, 1.0), atol=1e-6)
    elif np.any(eig > 1e-6):
        assert step is None


def _second_peak_one_side_at_a_time(profile, peak):  # the definition, written as a loop
    k = (len(profile) - 1) // 2
    if peak <= 0:
        return 1.0
    best = -np.inf
    for side in (profile[k:], profile[k::-1]):
        rising = np.flatnonzero(np.diff(side) >= 0)
        if rising.size:
            best = max(best, float(side[int(rising[0]) + 1:].max()))
    return float(np.clip(best / peak, 0.0, 1.0)) if np.isfinite(best) else 0.0


@settings(max_examples=60)
@given(seed=st.integers(0, 2 ** 31 - 1), k=st.integers(1, 30), peak=st.floats(-1.0, 3.0), smooth=st.booleans())
def test_second_peak_ratios_of_many_profiles_are_each_profiles_own(seed, k, peak, smooth):
    rng = np.random.default_rng(seed)
    profiles = rng.normal(size=(3, 2 * k + 1))
    if smooth:  # a lobe about the centre, as a score profile has
        profiles = np.cumsum(profiles, axis=1) - 0.3 * np.abs(np.arange(-k, k + 1))[None]
    got = second_peak_ratios(profiles, peak)
    assert got == pytest.approx([_second_peak_one_side_at_a_time(p, peak) for p in profiles], abs=1e-12)


def test_second_peak_ratio_sees_a_period_and_not_a_single_peak():
    t = np.arange(-30, 31, dtype=np.float64)
    assert second_peak_ratio(np.cos(2 * np.pi * t / 7.0) * (1 - np.abs(t) / 200), 1.0) > 0.9
    assert second_peak_ratio(np.exp(-t * t / 20.0), 1.0) == 0.0
    w = round_window(64, 20.0, 4.0)
    assert w.shape == (64, 64) and w.max() == 1.0 and w[0, 0] == 0.0 and np.allclose(w, w[::-1, ::-1])


# -- contract: inputs untouched, typed errors, frozen results -----------------------------------
def test_inputs_are_not_modified_and_results_are_read_only(blob_estimator):
    nm = blob_map(0.3, (1.0, -0.5))
    before = nm.normals.copy(), nm.contact_mask.copy()
    refs = blob_map().normals[None].copy()
    refs_before = refs.copy()
    PadShiftEstimator(refs, MPP)
    r = blob_estimator.estimate(nm, -0.3)
    assert np.array_equal(nm.normals, before[0]) and np.array_equal(nm.contact_mask, before[1])
    assert np.array_equal(refs, refs_before)
    for a in (r.shift_sensor_mm, r.shift_tcp_m, r.axes_rad, r.observable, r.shift_along_axes_mm, r.width_mm):
        with pytest.raises(ValueError):
            a[0] = 1


def test_bad_inputs_raise_typed_errors(blob_estimator):
    good = blob_map().normals
    with pytest.raises(FrameShapeError):
        PadShiftEstimator(good, MPP)  # (H, W, 3), not (n, H, W, 3)
    with pytest.raises(NonFiniteError):
        PadShiftEstimator(np.full((1, H, W, 3), np.nan, np.float32), MPP)
    with pytest.raises(InputError):
        PadShiftEstimator(good[None], 0.0)
    with pytest.raises(ConfigError):
        PadShiftEstimator(good[None], MPP, PadShiftConfig(window_radius_mm=7.5))  # beyond the 7.08 mm disc
    with pytest.raises(ConfigError):
        PadShiftEstimator(good[None], MPP, PadShiftConfig(window_radius_mm=1.5, taper_mm=1.0))  # no flat window
    with pytest.raises(ConfigError):
        PadShiftConfig(max_width_mm=float("nan"))
    with pytest.raises(ConfigError):
        PadShiftConfig(yaw_sign=0)
    with pytest.raises(InputError):
        blob_estimator.estimate(good, 0.0)  # an array, not a NormalMap
    with pytest.raises(NonFiniteError):
        blob_estimator.estimate(blob_map(), float("inf"))
    with pytest.raises(FrameShapeError):
        blob_estimator.estimate(blob_map(0.0, (0.0, 0.0), 120, 160, 2 * MPP), 0.0)  # another size and pitch
    with pytest.raises(FrameShapeError):
        sensor_to_tcp_m(np.zeros(3))
    with pytest.raises(ConfigError):
        sensor_to_tcp_m(np.zeros(2), yaw_sign=2)


# -- a rendered frame (Taxim, the shipped reconstructor) ----------------------------------------
def test_a_known_slip_of_a_rendered_frame_is_recovered():
    pytest.importorskip("taxim")
    from equitac_sdk.bench.angles.data import make_reconstructor
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, canonical_set, render_object_set
    from equitac_sdk.sim.renderer import TaximRenderer

    renderer = TaximRenderer(render_hw_px=(240, 320))
    canonical = canonical_set("key", n_frames=2, renderer=renderer, progress=False)
    yaws, shifts = np.array([0.6, -2.2]), np.array([[1.7, -2.1], [-2.6, 0.9]])
    test = render_object_set("key", yaws, shifts, renderer=renderer, progress=False, allow_partial=True)
    rec = make_reconstructor(canonical.background, None, SIM_CONTACT_THRESHOLD_RGB_LEVELS)
    est = PadShiftEstimator(np.stack([rec.reconstruct(f).normals for f in canonical.frames]), canonical.mm_per_px)
    for i in range(2):
        r = est.estimate(rec.reconstruct(test.frames[i]), float(wrap_to_half_pi(-yaws[i])))
        assert r.observable.all()
        np.testing.assert_allclose(r.shift_sensor_mm, shifts[i], atol=0.08)
        assert abs(float(wrap_to_pi(r.in_hand_yaw_rad - yaws[i]))) < 1e-9


# -- slips beyond the old 3.2 mm limit: zero-padding, the disc, the coverage ---------------------
@pytest.fixture(scope="module")
def far_estimator():
    return PadShiftEstimator(blob_map().normals[None], MPP, PadShiftConfig(max_shift_mm=6.5))


def test_the_default_grid_is_no_larger_than_the_square_and_a_far_search_pads_it():
    near = PadShiftEstimator(blob_map().normals[None], MPP)
    assert near.grid_px == near.config.input_px == 96  # the default costs what it did
    far = PadShiftEstimator(blob_map().normals[None], MPP, PadShiftConfig(max_shift_mm=6.5))
    assert far.grid_px == 120 and far.max_shift_px > 40  # the window (3.6 mm) is the default's either way


def test_the_score_is_the_misfit_on_the_disc_per_reference_energy_seen_with_no_wrap_around(far_estimator):
    """The DFT surfaces equal the direct sums on an unbounded grid, at the farthest searched shifts too:
    score(s) = P - E(s) P / C(s), E(s) = sum_q m(q) w(q - s) |R f(q) - r(q - s)|^2, C(s) = sum_q m(q) w |r|^2(q - s)."""
    from equitac_sdk.estimation.pad_shift import _area_square

    est, theta = far_estimator, 0.7
    f = est._on_disc(est._field(_area_square(blob_map(theta, (4.0, -3.0)).normals, est.config.input_px)), theta)
    (surface,), _ = est._scores(f, -theta, halves=1)
    P = est.grid_px
    c, s = math.cos(-theta), math.sin(-theta)
    frame = np.zeros((3 * P, 3 * P, 2))  # the P grid in the middle of a grid three times as wide: no wrap
    frame[P:2 * P, P:2 * P] = np.stack([c * f[..., 0] - s * f[..., 1], s * f[..., 0] + c * f[..., 1]], -1)
    disc = np.zeros((3 * P, 3 * P))
    disc[P:2 * P, P:2 * P] = est._disc
    ref, window = est.reference_field.astype(np.float64), est._window.astype(np.float64)
    energy = float(np.sum(window[..., None] * ref ** 2))

    def moved(a, down, right):  # a (P, P, ...) image moved by (rows, cols) on the wide grid
        out = np.zeros((3 * P, 3 * P) + a.shape[2:])
        out[P + down:2 * P + down, P + right:2 * P + right] = a
        return out

    rows, cols = np.divmod(est._valid_idx, P)
    down, right = (rows + P // 2) % P - P // 2, (cols + P // 2) % P - P // 2  # row, col shifts of the window
    far = np.argsort(-np.maximum(np.abs(down), np.abs(right)))[:4]
    assert np.max(np.maximum(np.abs(down), np.abs(right))) > 40  # the search reaches beyond 40 grid px (5.9 mm)
    for k in [*far, *np.random.default_rng(0).choice(len(rows), 6, replace=False)]:
        w = moved(window, down[k], right[k])
        e = float(np.sum(disc * w * np.sum((frame - moved(ref, down[k], right[k])) ** 2, -1)))
        seen = float(np.sum(disc * w * np.sum(moved(ref, down[k], right[k]) ** 2, -1)))
        assert surface[rows[k], cols[k]] == pytest.approx(energy - e * energy / seen, abs=2e-4 * energy)


@pytest.mark.parametrize("yaw_deg, shift_mm", [(0.0, (0.0, 5.8)), (30.0, (0.0, -6.0)), (-60.0, (5.5, 2.0)),
                                               (120.0, (-4.0, 4.3)), (10.0, (6.2, 0.0))])
def test_a_slip_that_carries_part_of_the_contact_off_the_pad_is_not_pulled_back(far_estimator, yaw_deg, shift_mm):
    """Part of the bump cluster (and of the reference's 3.6 mm window) lies beyond the frame's 7.08 mm disc:
    the misfit counts only what is on the pad, per unit of the reference seen there, so the slip comes out
    unbiased; scoring the part off the pad as a misfit (2 B - A, the window's energy P taken as seen) pulls
    the estimate back towards the centre."""
    theta = math.radians(yaw_deg)
    alpha_t = float(wrap_to_half_pi(-theta))
    nm = blob_map(theta, shift_mm)
    assert np.hypot(*shift_mm) + far_estimator.config.window_radius_mm > 7.08  # the window leaves the disc
    r = far_estimator.estimate(nm, alpha_t)
    assert r.observable.all()
    np.testing.assert_allclose(r.shift_sensor_mm, shift_mm, atol=0.05)
    assert abs(float(wrap_to_pi(r.in_hand_yaw_rad - theta))) < 1e-9
    unnormalised = PadShiftEstimator(blob_map().normals[None], MPP, PadShiftConfig(max_shift_mm=6.5))
    unnormalised._gains = [np.where(unnormalised._scored, 1.0, 0.0).astype(np.float32)] * 2
    pulled = unnormalised.estimate(nm, alpha_t)
    shortfall = np.hypot(*shift_mm) - float(np.dot(pulled.shift_sensor_mm, shift_mm) / np.hypot(*shift_mm))
    assert shortfall > 0.06


def test_a_line_contact_sliding_far_along_itself_is_still_unobservable_along_it():
    est = PadShiftEstimator(line_map(0.3).normals[None], MPP, PadShiftConfig(max_shift_mm=6.5))
    a, p = np.array([math.cos(0.3), math.sin(0.3)]), np.array([-math.sin(0.3), math.cos(0.3)])
    r = est.estimate(line_map(0.3, 5.5 * a + 0.8 * p), 0.0)
    assert list(r.observable) == [False, True]
    assert abs(float(r.shift_sensor_mm @ a)) < 0.04 and abs(float(r.shift_sensor_mm @ p) - 0.8) < 0.03


def test_rendered_key_and_stem_slips_of_5_to_6_mm_are_measured():
    """max_shift_mm 6.5 (the recommended setting for 2-6 mm slips): the key slid 5.5-6 mm (half of it or
    more off the pad in the 6 mm case) and the stem 5.5-5.9 mm, within 0.15 mm on the observable directions."""
    pytest.importorskip("taxim")
    from equitac_sdk.bench.angles.data import make_reconstructor
    from equitac_sdk.sim.dataset import SIM_CONTACT_THRESHOLD_RGB_LEVELS, canonical_set, render_object_set
    from equitac_sdk.sim.renderer import TaximRenderer

    renderer = TaximRenderer(render_hw_px=(240, 320))
    cases = {"key": ([0.5, 2.9], [[4.1, -3.6], [0.0, -6.0]]), "stem": ([2.16, -2.84], [[1.16, -5.76], [5.75, 1.21]])}
    for name, (yaws, shifts) in cases.items():
        canonical = canonical_set(name, n_frames=2, renderer=renderer, progress=False)
        test = render_object_set(name, yaws, shifts, renderer=renderer, progress=False, allow_partial=True)
        rec = make_reconstructor(canonical.background, None, SIM_CONTACT_THRESHOLD_RGB_LEVELS)
        est = PadShiftEstimator(np.stack([rec.reconstruct(f).normals for f in canonical.frames]), canonical.mm_per_px,
                                PadShiftConfig(max_shift_mm=6.5))
        for yaw, shift, image in zip(yaws, shifts, test.frames):
            r = est.estimate(rec.reconstruct(image), float(wrap_to_half_pi(-yaw)))
            assert r.observable.all(), (name, shift)
            u = np.stack([np.cos(r.axes_rad), np.sin(r.axes_rad)], -1)
            np.testing.assert_allclose(r.shift_along_axes_mm, u @ np.asarray(shift), atol=0.15, err_msg=name)
            assert abs(float(wrap_to_pi(r.in_hand_yaw_rad - yaw))) < 1e-9


def test_near_half_only_registers_against_the_canonical_half_alone():
    """The yaw correction works within +-90 deg of the canonical grasp; the slip stage can take the same range."""
    from equitac_sdk.estimation.pad_shift import PadShiftConfig, PadShiftEstimator

    rng = np.random.default_rng(3)
    ref = rng.normal(0.0, 0.2, (1, 96, 96, 3))
    ref[..., 2] = 1.0
    ref /= np.linalg.norm(ref, axis=-1, keepdims=True)
    mm = 14.2 / 96
    both = PadShiftEstimator(ref, mm)
    near = PadShiftEstimator(ref, mm, PadShiftConfig(near_half_only=True))
    turned = np.ascontiguousarray(ref[0, ::-1, ::-1] * np.array([-1.0, -1.0, 1.0]))  # the map turned a half turn
    nm = NormalMap(turned.astype(np.float32), np.ones((96, 96), bool), mm)
    assert abs(abs(both.estimate(nm, 0.0).in_hand_yaw_rad) - np.pi) < 1e-6  # the better half: the half turn
    r = near.estimate(nm, 0.0)
    assert r.in_hand_yaw_rad == 0.0 and r.match < both.estimate(nm, 0.0).match


# -- the yaw registered with the shift (register_yaw) -------------------------------------------
@pytest.fixture(scope="module")
def yaw_estimator():
    return PadShiftEstimator(blob_map().normals[None], MPP, PadShiftConfig(max_shift_mm=6.5, yaw_window_deg=4.5))


@pytest.mark.parametrize("yaw_deg, off_deg, shift_mm", [(20.0, 3.2, (1.1, -2.3)), (-47.0, -2.4, (-4.2, 1.5)),
                                                        (3.0, 0.0, (0.0, 0.0)), (71.0, 4.1, (2.9, 3.6))])
def test_register_yaw_moves_a_wrong_yaw_to_the_true_one_at_any_slip(yaw_estimator, yaw_deg, off_deg, shift_mm):
    """The network's alpha_t off by a few degrees: the registration with the canonical field brings it within
    0.1 deg whatever the slip (the pad-shift search runs at every offset), and estimate() at the registered
    yaw then finds the slip."""
    theta = math.radians(yaw_deg)
    nm = blob_map(theta, shift_mm)
    guess = float(wrap_to_half_pi(-theta + math.radians(off_deg)))
    r = yaw_estimator.register_yaw(nm, guess)
    assert r.refined
    assert abs(math.degrees(float(wrap_to_half_pi(r.alpha_t_rad + theta)))) < 0.1, r
    assert abs(math.degrees(r.offset_rad) - off_deg) < 0.1
    assert len(r.offsets_rad) == len(r.matches) == 7 and not r.matches.flags.writeable
    np.testing.assert_allclose(yaw_estimator.estimate(nm, r.alpha_t_rad).shift_sensor_mm, shift_mm, atol=0.05)


def test_register_yaw_searches_once_more_past_the_edge_and_then_keeps_the_estimate(yaw_estimator):
    nm = blob_map(0.0)
    r = yaw_estimator.register_yaw(nm, math.radians(7.5))  # beyond the +-4.5 deg window: a second search about it
    assert r.refined and abs(math.degrees(r.alpha_t_rad)) < 0.1
    r = yaw_estimator.register_yaw(nm, math.radians(11.0))  # beyond both (+-9 deg)
    assert not r.refined and r.alpha_t_rad == math.radians(11.0) and r.offset_rad == 0.0


def test_register_yaw_needs_a_window_and_checks_its_inputs(blob_estimator, yaw_estimator):
    nm = blob_map(0.0)
    with pytest.raises(ConfigError, match="yaw_window_deg"):
        blob_estimator.register_yaw(nm, 0.0)
    with pytest.raises(NonFiniteError):
        yaw_estimator.register_yaw(nm, float("nan"))
    with pytest.raises(FrameShapeError):
        yaw_estimator.register_yaw(blob_map(0.0, h=120, w=160), 0.0)
    with pytest.raises(ConfigError, match="yaw_step_deg"):
        PadShiftConfig(yaw_window_deg=1.0, yaw_step_deg=2.0)
    before = nm.normals.copy()
    yaw_estimator.register_yaw(nm, 0.01)
    np.testing.assert_array_equal(nm.normals, before)


def test_register_yaw_reads_a_rendered_slid_key_closer_than_the_network():
    """The shipped key's network on a key slid 4-5 mm (part of it off the pad) and turned: the registration
    brings it closer to the rendered yaw."""
    pytest.importorskip("taxim")
    from equitac_sdk import TactileCorrector
    from equitac_sdk.sim.dataset import canonical_set, render_object_set

    corrector = TactileCorrector.from_bundle()
    rec = corrector.reconstructor
    canonical = canonical_set("key", progress=False)
    est = PadShiftEstimator(np.stack([rec.reconstruct(f).normals for f in canonical.frames]), canonical.mm_per_px,
                            PadShiftConfig(max_shift_mm=6.5, near_half_only=True, yaw_window_deg=4.5))
    yaws, shifts = [0.35, -0.5], [[3.1, -3.4], [-4.4, 1.2]]
    frames = render_object_set("key", yaws, shifts, allow_partial=True, progress=False).frames
    net, reg = [], []
    for yaw, image in zip(yaws, frames):
        nm = rec.reconstruct(image)
        a = float(corrector.estimator.estimate(nm).alpha_t_rad)
        net.append(abs(math.degrees(float(wrap_to_half_pi(a + yaw)))))
        reg.append(abs(math.degrees(float(wrap_to_half_pi(est.register_yaw(nm, a).alpha_t_rad + yaw)))))
    assert max(reg) < 1.0 and sum(reg) < sum(net), (net, reg)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2 ** 31 - 1), st.floats(-math.pi / 2, math.pi / 2 - 1e-6), st.floats(0.0, 1.0))
def test_register_yaw_returns_a_wrapped_finite_yaw_on_any_field(yaw_estimator, seed, alpha_t, contact_share):
    """Noise, a blank pad, a contact anywhere: an alpha_t in [-pi/2, pi/2) (the input's where not refined), its
    offset within twice the window, finite matches of at most 1."""
    rng = np.random.default_rng(seed)
    n = rng.normal(0.0, 0.3, (H, W, 3)).astype(np.float32)
    mask = rng.uniform(size=(H, W)) < contact_share
    n[..., :2] *= mask[..., None]
    n[..., 2] = 1.0
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    r = yaw_estimator.register_yaw(NormalMap(n, mask, MPP), alpha_t)
    assert -math.pi / 2 <= r.alpha_t_rad < math.pi / 2 and math.isfinite(r.offset_rad)
    assert abs(r.offset_rad) <= 2 * math.radians(yaw_estimator.config.yaw_window_deg) + 1e-9
    assert r.refined or (r.alpha_t_rad == alpha_t and r.offset_rad == 0.0)
    assert np.all(np.isfinite(r.matches)) and np.all(r.matches <= 1.0 + 1e-6)


def test_the_reference_centroid_is_where_the_canonical_grasp_holds_the_contact():
    centred = PadShiftEstimator(blob_map().normals[None], MPP)
    off = PadShiftEstimator(blob_map(0.0, (3.0, -1.0)).normals[None], MPP)
    np.testing.assert_allclose(off.reference_centroid_mm - centred.reference_centroid_mm, [3.0, -1.0], atol=0.05)
    assert not off.reference_centroid_mm.flags.writeable


def test_a_map_registered_then_estimated_is_prepared_once(yaw_estimator, monkeypatch):
    """SlipCorrector runs register_yaw, then estimate() at the registered yaw, on one NormalMap: its square is
    prepared once; another map object is prepared afresh (never a stale field)."""
    calls = []
    original = yaw_estimator._field
    monkeypatch.setattr(yaw_estimator, "_field", lambda sq: calls.append(1) or original(sq))
    nm = blob_map(0.3, (1.0, -0.5))
    r = yaw_estimator.register_yaw(nm, float(wrap_to_half_pi(-0.3 + 0.04)))
    a = yaw_estimator.estimate(nm, r.alpha_t_rad)
    assert len(calls) == 1
    other = blob_map(0.3, (-2.0, 1.0))
    np.testing.assert_allclose(yaw_estimator.estimate(other, r.alpha_t_rad).shift_sensor_mm, [-2.0, 1.0], atol=0.05)
    assert len(calls) == 2 and np.allclose(a.shift_sensor_mm, [1.0, -0.5], atol=0.05)


def test_refine_is_register_yaw_in_the_refiner_interface(yaw_estimator):
    """PadShiftEstimator.refine (what RefinedYawEstimator calls in the slip corrector's yaw stage): the registered
    alpha_t, the network's confidence; a non-finite estimate passes through for the corrector to refuse."""
    from equitac_sdk.correction.protocols import YawEstimate
    from equitac_sdk.geometry.so2 import encode_double_angle

    nm = blob_map(0.3, (1.0, -0.5))
    guess = float(wrap_to_half_pi(-0.3 + 0.05))
    est = YawEstimate(double_angle=encode_double_angle(guess) * 0.8, alpha_t_rad=guess, confidence=0.8)
    r = yaw_estimator.refine(nm, est)
    assert r.alpha_t_rad == yaw_estimator.register_yaw(nm, guess).alpha_t_rad and r.confidence == 0.8
    np.testing.assert_allclose(r.double_angle, encode_double_angle(r.alpha_t_rad) * 0.8)
    bad = YawEstimate(double_angle=np.array([np.nan, np.nan]), alpha_t_rad=float("nan"), confidence=0.0)
    assert yaw_estimator.refine(nm, bad) is bad
