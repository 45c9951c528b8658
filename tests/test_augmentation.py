"""Rotation augmentation and label transform (equitac_sdk.training.augmentation)."""
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.errors import FrameShapeError, InputError
from equitac_sdk.geometry.so2 import encode_double_angle, rot2, wrap_to_half_pi
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns
from equitac_sdk.training.augmentation import (augment_batch, augment_normals, augment_rgb, background_rgb,
                                               rotate_label, sample_augmentation, shift_field)
from estimator_synthetic import bump_normals

angles = st.floats(-20.0, 20.0, allow_nan=False)


def _central_disc(s, radius_frac):
    rr, cc = np.mgrid[0:s, 0:s]
    c = (s - 1) / 2
    return (rr - c) ** 2 + (cc - c) ** 2 <= (radius_frac * s / 2) ** 2


@given(angles, angles)
def test_rotated_label_is_the_double_angle_target_turned_by_twice_the_input_rotation(alpha, g):
    new = rotate_label(alpha, g)
    assert -np.pi / 2 <= new < np.pi / 2
    np.testing.assert_allclose(encode_double_angle(new), rot2(2 * g) @ encode_double_angle(alpha), atol=1e-9)


@given(angles, angles, angles)
def test_label_rotations_compose(alpha, g1, g2):
    a = rotate_label(rotate_label(alpha, g1), g2)
    b = rotate_label(alpha, g1 + g2)
    assert abs(wrap_to_half_pi(a - b)) < 1e-9


def test_label_of_a_ccw_object_rotation_is_minus_the_angle():
    # Object turned CCW by 30 deg -> the gripper must turn -30 deg to restore it.
    assert rotate_label(0.0, np.radians(30)) == pytest.approx(np.radians(-30))
    # pi-periodic: a 180 deg turn leaves the target unchanged.
    assert rotate_label(0.2, np.pi) == pytest.approx(0.2)


@given(st.integers(-7, 7), st.integers(-7, 7))
@settings(max_examples=30, deadline=None)
def test_shift_moves_pixels_exactly_and_fills_with_flat_gel(dx, dy):
    f = bump_normals(16, 16)
    before = f.copy()
    out = shift_field(f, (dx, dy), (0.0, 0.0, 1.0))
    np.testing.assert_array_equal(f, before)  # input untouched
    for r in range(16):
        for c in range(16):
            src_r, src_c = r + dy, c - dx  # y up: a +dy shift moves content to smaller rows
            if 0 <= src_r < 16 and 0 <= src_c < 16:
                np.testing.assert_array_equal(out[r, c], f[src_r, src_c])
            else:
                np.testing.assert_array_equal(out[r, c], (0.0, 0.0, 1.0))


@given(st.integers(-3, 3), st.integers(0, 2))
@settings(max_examples=20, deadline=None)
def test_quarter_turn_augmentation_is_exact(k, shift):
    f = bump_normals(24, 24)
    out = augment_normals(f, k * np.pi / 2, (0, 0))
    np.testing.assert_array_equal(out, rotate_field_quarter_turns(f, k))
    assert out is not f


@given(st.floats(-np.pi, np.pi))
@settings(max_examples=25, deadline=None)
def test_augmented_normals_stay_unit_and_input_is_untouched(g):
    f = bump_normals(32, 32)
    before = f.copy()
    out = augment_normals(f, g, (1, -2))
    np.testing.assert_array_equal(f, before)
    assert out.dtype == np.float32 and out.shape == f.shape
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-5)


@given(st.floats(-np.pi, np.pi))
@settings(max_examples=20, deadline=None)
def test_augmentation_matches_physically_rotating_the_object(g):
    """The field rotation equals the analytic normals of the object turned CCW by g (y-up frame)."""
    s = 64
    rotated_by_sdk = augment_normals(bump_normals(s, s, 0.0), g)
    rotated_object = bump_normals(s, s, g)
    disc = _central_disc(s, 0.9)
    err = np.abs(rotated_by_sdk - rotated_object)[disc].mean()
    assert err < 0.005  # bilinear resampling (measured ~0.0013; the sharpest bump dominates the max)
    mirrored = bump_normals(s, s, -g)
    if abs(np.sin(g)) > 0.3:  # the opposite sense is clearly wrong (measured ~0.05)
        assert np.abs(rotated_by_sdk - mirrored)[disc].mean() > 5 * err


def test_rotating_back_recovers_the_centre():
    f = bump_normals(48, 48)
    back = augment_normals(augment_normals(f, 0.7), -0.7)
    assert np.abs(back - f)[_central_disc(48, 0.6)].mean() < 0.02  # two bilinear resamplings (~0.009)


def test_rgb_augmentation_rotates_colours_as_scalars_with_background_fill():
    rr, cc = np.mgrid[0:16, 0:16] / 15.0
    img = np.stack([0.2 + 0.5 * rr, 0.3 + 0.4 * cc, 0.5 + 0.2 * rr * cc], -1).astype(np.float32)  # smooth
    np.testing.assert_array_equal(augment_rgb(img, np.pi / 2), np.rot90(img, 1, axes=(0, 1)))
    fill = background_rgb(img)
    out = augment_rgb(img, np.pi / 4, (0, 0), fill)
    np.testing.assert_allclose(out[0, 0], fill, atol=1e-6)  # the corner comes from outside the frame
    # the centre keeps its colour (no channel mixing, no vector turn)
    np.testing.assert_allclose(out[7:9, 7:9].mean((0, 1)), img[7:9, 7:9].mean((0, 1)), atol=0.02)


def test_sampled_augmentations_are_uniform_seeded_and_off_without_rotation():
    a1, s1 = sample_augmentation(np.random.default_rng(3), 4000, True, 2)
    a2, s2 = sample_augmentation(np.random.default_rng(3), 4000, True, 2)
    np.testing.assert_array_equal(a1, a2)
    np.testing.assert_array_equal(s1, s2)
    assert a1.min() >= 0 and a1.max() < 2 * np.pi
    hist, _ = np.histogram(a1, bins=8, range=(0, 2 * np.pi))
    assert hist.min() > 400  # ~500 expected per bin
    assert set(np.unique(s1)) == {-2, -1, 0, 1, 2}
    a0, _ = sample_augmentation(np.random.default_rng(3), 10, False, 0)
    np.testing.assert_array_equal(a0, 0.0)


def test_batch_targets_follow_the_label_transform():
    f = np.stack([bump_normals(16, 16)] * 3)
    alpha = np.array([0.0, 0.3, -1.0])
    g = np.array([0.5, np.pi / 2, 2.0])
    x, target = augment_batch(f, alpha, g, np.zeros((3, 2), int))
    assert x.shape == (3, 3, 16, 16) and x.dtype == np.float32
    np.testing.assert_allclose(target, encode_double_angle(rotate_label(alpha, g)), atol=1e-6)
    np.testing.assert_array_equal(x[1], rotate_field_quarter_turns(f[1], 1).transpose(2, 0, 1))


def test_bad_inputs_raise_typed_errors():
    with pytest.raises(FrameShapeError, match="expected \\(S, S, 3\\)"):
        augment_normals(np.zeros((8, 9, 3), np.float32), 0.1)
    with pytest.raises(FrameShapeError):
        augment_batch(np.zeros((8, 8, 3), np.float32), np.zeros(1), np.zeros(1), np.zeros((1, 2), int))
    with pytest.raises(InputError, match="fill_rgb"):
        augment_batch(np.zeros((1, 8, 8, 3), np.float32), np.zeros(1), np.zeros(1), np.zeros((1, 2), int), "rgb")
    with pytest.raises(InputError):
        sample_augmentation(np.random.default_rng(0), 3, True, -1)
