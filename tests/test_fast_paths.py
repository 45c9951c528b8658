"""The hot path's shortcuts give the values of the plain computations they replace (issue 13).

Each shortcut (contact-box preprocessing, the guard's percentile and axis sums,
the OpenCV colour-difference magnitude) is checked against the straightforward
numpy formula it stands for, on generated inputs and on the shipped demo frames.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk.errors import InputError, NonFiniteError
from equitac_sdk.estimation.preprocess import (area_blocks, normal_map_to_input, normals_to_input,
                                               square_contact_normals, square_normals)
from equitac_sdk.geometry.contact_axes import in_plane_axis
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.guards.contact_features import linear_percentile
from equitac_sdk.reconstruction.contact import difference_magnitude
from equitac_sdk.tactile import NormalMap

SIZES = [(240, 320), (120, 160), (480, 640), (192, 256), (96, 128), (300, 400), (250, 320)]


def flat_outside_box(hw, box, seed):
    """Random unit normals inside box (x, y, w, h), exactly (0, 0, 1) outside; mask = the box."""
    h, w = hw
    x, y, bw, bh = box
    n = np.zeros((h, w, 3), np.float32)
    n[..., 2] = 1.0
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(bh, bw, 3)).astype(np.float32)
    v[..., 2] = np.abs(v[..., 2]) + 0.5
    n[y:y + bh, x:x + bw] = v / np.linalg.norm(v, axis=-1, keepdims=True)
    mask = np.zeros((h, w), bool)
    mask[y:y + bh, x:x + bw] = True
    return n, mask


@st.composite
def boxed_maps(draw):
    hw = draw(st.sampled_from(SIZES))
    bw, bh = draw(st.integers(1, hw[1])), draw(st.integers(1, hw[0]))
    x, y = draw(st.integers(0, hw[1] - bw)), draw(st.integers(0, hw[0] - bh))
    return hw, (x, y, bw, bh), draw(st.integers(0, 2**16))


@settings(max_examples=60, deadline=None)
@given(boxed_maps(), st.sampled_from([96, 48, 32]))
def test_contact_box_preprocessing_equals_the_whole_square_bit_for_bit(case, input_px):
    hw, box, seed = case
    n, mask = flat_outside_box(hw, box, seed)
    before = n.copy()
    fast = square_contact_normals(n, mask, input_px)
    np.testing.assert_array_equal(fast, square_normals(n, input_px))
    np.testing.assert_array_equal(n, before)  # the input is not modified
    nm = NormalMap(n, mask, 0.06, flat_outside_contact=True)
    np.testing.assert_array_equal(normal_map_to_input(nm, input_px), normals_to_input(n, input_px))


def test_an_empty_contact_gives_the_flat_input_of_the_whole_square():
    n, mask = flat_outside_box((240, 320), (0, 0, 1, 1), 0)
    n[0, 0] = (0.0, 0.0, 1.0)
    mask[:] = False
    np.testing.assert_array_equal(square_contact_normals(n, mask, 96), square_normals(n, 96))


def test_a_non_finite_normal_inside_the_contact_is_refused():
    n, mask = flat_outside_box((240, 320), (100, 80, 30, 20), 1)
    n[90, 110, 0] = np.nan
    with pytest.raises(NonFiniteError, match="contact"):
        square_contact_normals(n, mask, 96)


@given(st.integers(1, 1000), st.integers(1, 300))
def test_area_blocks_are_exact_block_ratios_with_a_power_of_two_denominator(side, input_px):
    blocks = area_blocks(side, input_px)
    q_lowest = input_px // math.gcd(side, input_px)
    if blocks is None:
        assert side <= input_px or q_lowest & (q_lowest - 1) != 0
        return
    p, q = blocks
    assert p * input_px == q * side and math.gcd(p, q) == 1 and q & (q - 1) == 0 and p > q


def test_the_shipped_sizes_have_exact_blocks():
    assert area_blocks(240, 96) == (5, 2) and area_blocks(120, 96) == (5, 4) and area_blocks(192, 96) == (2, 1)
    assert area_blocks(96, 96) is None  # no resize at all: the whole (cheap) path


@settings(max_examples=200)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=1, max_size=60), st.floats(0.0, 100.0))
def test_linear_percentile_equals_numpy(values, q):
    v = np.array(values)
    assert linear_percentile(v, q) == pytest.approx(float(np.percentile(v, q)), rel=1e-12, abs=1e-9)


@settings(max_examples=100)
@given(st.integers(1, 400), st.integers(0, 2**16))
def test_in_plane_axis_is_the_double_angle_mean(n, seed):
    rng = np.random.default_rng(seed)
    nx, ny = rng.normal(size=n), rng.normal(size=n)
    z = (nx + 1j * ny) ** 2 / np.maximum(np.hypot(nx, ny), 1e-12)
    axis, coherence = in_plane_axis(nx, ny)
    assert coherence == pytest.approx(abs(z.sum()) / np.hypot(nx, ny).sum(), rel=1e-9, abs=1e-12)
    if coherence > 1e-6:
        assert abs(wrap_to_half_pi(axis - 0.5 * np.angle(z.sum()))) < 1e-7


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 50), st.integers(1, 50), st.integers(0, 2**16))
def test_difference_magnitude_is_the_l2_norm_over_the_colours(h, w, seed):
    d = np.random.default_rng(seed).integers(-255, 256, size=(h, w, 3)).astype(np.float32)
    before = d.copy()
    expected = np.sqrt(d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1] + d[..., 2] * d[..., 2])
    np.testing.assert_allclose(difference_magnitude(d), expected, rtol=1e-6)
    np.testing.assert_array_equal(d, before)
    assert difference_magnitude(d).shape == (h, w)


def test_the_flatness_promise_is_a_bool():
    n, mask = flat_outside_box((32, 32), (4, 4, 8, 8), 0)
    with pytest.raises(InputError, match="flat_outside_contact"):
        NormalMap(n, mask, 0.06, flat_outside_contact=1)
    assert NormalMap(n, mask, 0.06).flat_outside_contact is False


def test_the_contact_fraction_counts_pixels():
    n, mask = flat_outside_box((40, 50), (3, 4, 10, 5), 0)
    assert NormalMap(n, mask, 0.06).contact_fraction == 50 / 2000


def test_demo_frames_estimate_the_same_through_either_preprocessing():
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle

    corrector = load_bundle(DEFAULT_BUNDLE)
    frames = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][:4]
    for f in frames:
        nm = corrector.reconstructor.reconstruct(f)
        assert nm.flat_outside_contact and nm.contact_mask.any()
        np.testing.assert_array_equal(nm.normals[~nm.contact_mask], np.float32([0, 0, 1])[None].repeat(
            int((~nm.contact_mask).sum()), 0))
        plain = NormalMap(nm.normals, nm.contact_mask, nm.mm_per_px)
        assert corrector.estimator.estimate(nm).alpha_t_rad == corrector.estimator.estimate(plain).alpha_t_rad


def test_a_broken_flatness_promise_is_refused_not_read_as_flat():
    """flat_outside_contact=True lets the estimator read the contact's box only, so a map that
    claims it while holding a tilted or NaN normal outside the mask must not get through."""
    n, mask = flat_outside_box((240, 320), (100, 80, 30, 20), 2)
    NormalMap(n, mask, 0.06, flat_outside_contact=True)  # the promise holds
    for bad in ((0.6, 0.0, 0.8), (np.nan, 0.0, 1.0)):
        broken = n.copy()
        broken[5, 7] = bad  # far outside the box
        with pytest.raises(InputError, match="not exactly"):
            NormalMap(broken, mask, 0.06, flat_outside_contact=True)
        assert not NormalMap(broken, mask, 0.06).flat_outside_contact  # the default promises nothing


def test_the_reconstructor_keeps_its_promise_without_the_check():
    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle

    corrector = load_bundle(DEFAULT_BUNDLE)
    frame = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][0]
    nm = corrector.reconstructor.reconstruct(frame)
    assert nm.flat_outside_contact
    outside = nm.normals[~nm.contact_mask]
    np.testing.assert_array_equal(outside, np.broadcast_to(np.float32([0, 0, 1]), outside.shape))
