"""SO(2) and the double-angle code: the properties the paper's decoding relies on."""
import math

import numpy as np
from hypothesis import given, strategies as st

from equitac_sdk.geometry.so2 import (decode_double_angle, encode_double_angle, rot2, rotate_vectors,
                                      wrap_to_half_pi, wrap_to_half_pi_float, wrap_to_pi, wrap_to_pi_float)

angles = st.floats(-50.0, 50.0, allow_nan=False)


@given(angles)
def test_wrap_to_pi_is_half_open_and_preserves_the_angle(a):
    w = float(wrap_to_pi(a))
    assert -math.pi <= w < math.pi
    assert math.isclose(math.cos(w), math.cos(a), abs_tol=1e-9) and math.isclose(math.sin(w), math.sin(a), abs_tol=1e-9)


@given(angles)
def test_wrap_to_half_pi_is_half_open_and_pi_periodic(a):
    w = float(wrap_to_half_pi(a))
    assert -math.pi / 2 <= w < math.pi / 2
    assert math.isclose(math.cos(2 * w), math.cos(2 * a), abs_tol=1e-9)
    assert math.isclose(math.sin(2 * w), math.sin(2 * a), abs_tol=1e-9)


@given(st.one_of(angles, st.sampled_from([math.pi, -math.pi, math.pi / 2, -math.pi / 2, 3 * math.pi, 0.0, -0.0])))
def test_the_float_wraps_are_the_array_wraps(a):
    assert wrap_to_pi_float(a) == float(wrap_to_pi(a))
    assert wrap_to_half_pi_float(a) == float(wrap_to_half_pi(a))
    assert isinstance(wrap_to_pi_float(a), float) and isinstance(wrap_to_half_pi_float(a), float)


def test_decoding_range_is_exactly_minus_half_pi_to_half_pi_at_the_boundary():
    # atan2(-0.0, -1) = -pi would decode to +pi/2; it must wrap to -pi/2.
    assert decode_double_angle(np.array([-1.0, -0.0])) == -math.pi / 2
    assert decode_double_angle(np.array([-1.0, 0.0])) == -math.pi / 2
    assert float(decode_double_angle(encode_double_angle(math.pi / 2))) == -math.pi / 2


@given(st.floats(-math.pi / 2, math.pi / 2, exclude_max=True))
def test_double_angle_round_trip_inside_the_range(a):
    # Equal as axial angles (mod pi): just below +pi/2 the code rounds onto the boundary, which
    # decodes to -pi/2, the same axis (hypothesis found a = pi/2 - 2e-16).
    decoded = float(decode_double_angle(encode_double_angle(a)))
    assert abs(float(wrap_to_half_pi(decoded - a))) < 1e-9
    if abs(a) < math.pi / 2 - 1e-6:
        assert math.isclose(decoded, a, abs_tol=1e-9)


@given(angles)
def test_alpha_and_alpha_plus_pi_share_one_code(a):
    np.testing.assert_allclose(encode_double_angle(a), encode_double_angle(a + math.pi), atol=1e-9)


@given(angles, st.floats(0.1, 10.0))
def test_decoding_ignores_the_vector_norm(a, scale):
    v = encode_double_angle(a) * scale
    assert math.isclose(float(decode_double_angle(v)), float(wrap_to_half_pi(a)), abs_tol=1e-9)


@given(angles, angles)
def test_rotating_the_code_by_2g_shifts_alpha_by_minus_g(a, g):
    # The estimator's output counter-rotates: an object turned by g needs alpha_t - g.
    v = rotate_vectors(encode_double_angle(a), 2 * g)
    expected = wrap_to_half_pi(a - g)
    d = float(wrap_to_half_pi(decode_double_angle(v) - expected))
    assert abs(d) < 1e-9


@given(angles, angles)
def test_rot2_composes_and_inverts(a, b):
    np.testing.assert_allclose(rot2(a) @ rot2(b), rot2(a + b), atol=1e-12)
    np.testing.assert_allclose(rot2(a) @ rot2(-a), np.eye(2), atol=1e-12)
    np.testing.assert_allclose(rot2(a).T @ rot2(a), np.eye(2), atol=1e-12)
