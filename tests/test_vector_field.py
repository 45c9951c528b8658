"""Rotating a normal field rotates the grid and the vectors together (the paper's g . N)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.errors import FrameShapeError
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns, rotate_vector_field


def bump_field(n=33, seed=0):
    """Unit normals of an asymmetric height map, (n, n, 3), y up."""
    rng = np.random.default_rng(seed)
    y, x = np.mgrid[0:n, 0:n].astype(float)
    y = (n - 1) - y  # row 0 is the top: y up
    h = np.zeros((n, n))
    for _ in range(3):
        cx, cy, s = rng.uniform(8, n - 8), rng.uniform(8, n - 8), rng.uniform(2, 4)
        h += np.exp(-((x - cx) ** 2 + (y - cy) ** 2) / (2 * s * s))
    gy, gx = np.gradient(h)  # d/drow, d/dcol
    gy = -gy  # d/dy with y up
    n_ = np.stack([-gx, -gy, np.ones_like(h)], -1)
    return (n_ / np.linalg.norm(n_, axis=-1, keepdims=True)).astype(np.float32)


@given(st.integers(-8, 8), st.integers(0, 50))
@settings(max_examples=30)
def test_quarter_turns_compose_and_four_are_identity(k, seed):
    f = bump_field(seed=seed)
    np.testing.assert_allclose(rotate_field_quarter_turns(rotate_field_quarter_turns(f, k), 1),
                               rotate_field_quarter_turns(f, k + 1), atol=1e-7)
    np.testing.assert_allclose(rotate_field_quarter_turns(f, 4 * k), f, atol=1e-7)


def test_a_point_right_of_centre_with_an_outward_normal_goes_up_and_points_up():
    f = np.zeros((9, 9, 3), np.float32)
    f[..., 2] = 1
    f[4, 7] = [0.6, 0.0, 0.8]  # right of centre, tilted towards +x
    out = rotate_vector_field(f, math.pi / 2)
    moved = np.argwhere(np.abs(out[..., :2]).sum(-1) > 0.1)
    assert moved.tolist() == [[1, 4]]  # above the centre (row 1)
    np.testing.assert_allclose(out[1, 4], [0.0, 0.6, 0.8], atol=1e-6)  # now tilted towards +y (up)


def test_interpolated_path_agrees_with_the_exact_quarter_turn():
    f = bump_field()
    # nudge the angle off the exact path so interpolation runs
    approx = rotate_vector_field(f, math.pi / 2 + 1e-9)
    np.testing.assert_allclose(approx, rotate_field_quarter_turns(f, 1), atol=1e-4)


@given(st.floats(-math.pi, math.pi), st.integers(0, 20))
@settings(max_examples=25, deadline=None)
def test_rotation_keeps_unit_normals_fills_flat_and_inverts_inside(theta, seed):
    f = bump_field(seed=seed)
    before = f.copy()
    out = rotate_vector_field(f, theta)
    np.testing.assert_array_equal(f, before)  # input untouched
    np.testing.assert_allclose(np.linalg.norm(out, axis=-1), 1.0, atol=1e-5)
    back = rotate_vector_field(out, -theta)
    c = f.shape[0] // 2
    r = 8  # inside the disc that stays on the grid; linear interpolation twice
    np.testing.assert_allclose(back[c - r:c + r, c - r:c + r], f[c - r:c + r, c - r:c + r], atol=0.05)
    if abs(math.sin(2 * theta)) > 0.5:  # corners come from outside the grid: flat gel
        np.testing.assert_allclose(out[0, 0], [0, 0, 1], atol=1e-6)


def test_in_plane_vectors_turn_and_nz_is_invariant():
    f = np.zeros((15, 15, 3), np.float32)
    f[...] = [0.6, 0.0, 0.8]  # uniform tilted field: no grid effect in the interior
    out = rotate_vector_field(f, math.radians(30), fill=(0.6, 0.0, 0.8))
    np.testing.assert_allclose(out[7, 7], [0.6 * math.cos(math.radians(30)), 0.6 * math.sin(math.radians(30)), 0.8],
                               atol=1e-5)


def test_wrong_shapes_are_rejected():
    with pytest.raises(FrameShapeError, match=r"\(H, W, 3\)"):
        rotate_vector_field(np.zeros((4, 4)), 0.1)
    with pytest.raises(FrameShapeError):
        rotate_field_quarter_turns(np.zeros((4, 4, 5)), 1)
