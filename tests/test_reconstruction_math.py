"""Pure math of the reconstructor: gradient <-> normal, the y-up frame, pixel coordinates, aspect rules."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk.errors import FrameShapeError
from equitac_sdk.reconstruction.gradients import angular_error_deg, gradients_to_normals, normals_to_gradients
from equitac_sdk.reconstruction.resolution import (check_same_aspect, mm_per_px_at, normalised_pixel_coordinates,
                                                   resize_image)

slopes = st.floats(-20, 20, allow_nan=False)


@given(slopes, slopes)
def test_normals_are_unit_upward_and_invert_to_the_gradients(gx, gy):
    n = gradients_to_normals(np.array([gx]), np.array([gy]))[0]
    assert n.dtype == np.float32
    assert abs(np.linalg.norm(n) - 1) < 1e-5
    assert n[2] > 0
    rgx, rgy = normals_to_gradients(n)
    assert rgx == pytest.approx(gx, rel=1e-4, abs=1e-4) and rgy == pytest.approx(gy, rel=1e-4, abs=1e-4)


def test_flat_gel_is_plus_z():
    assert gradients_to_normals(0.0, 0.0).tolist() == [0.0, 0.0, 1.0]


@given(st.floats(0.01, 5))
def test_sensor_frame_has_y_up(slope):
    # Height rising towards the bottom of the image (dz/dv > 0, v down) is a surface
    # facing up in the image: with y up the normal must point to +y.
    n = gradients_to_normals(0.0, slope)
    assert n[1] > 0 and n[0] == 0
    # Height rising to the right faces left: -x.
    assert gradients_to_normals(slope, 0.0)[0] < 0


def test_quarter_turn_of_the_surface_turns_the_normal_counter_clockwise():
    # z(u, v) = u (rising right). Rotating the surface 90 deg counter-clockwise as shown
    # (right -> up) gives z rising upwards, i.e. dz/dv = -1. The normal (-1, 0) must turn
    # to (0, -1): a counter-clockwise quarter turn in the y-up frame, like the field.
    before = gradients_to_normals(1.0, 0.0)
    after = gradients_to_normals(0.0, -1.0)
    rot = np.array([[0, -1], [1, 0]])
    np.testing.assert_allclose(rot @ before[:2], after[:2], atol=1e-6)


@given(st.floats(1e-4, 3.0), st.floats(0, 2 * np.pi))
def test_angular_error_is_exact_for_small_angles(angle, azimuth):
    a = np.array([0.0, 0.0, 1.0])
    b = np.array([np.sin(angle) * np.cos(azimuth), np.sin(angle) * np.sin(azimuth), np.cos(angle)])
    assert angular_error_deg(a, 2.5 * b) == pytest.approx(np.degrees(angle), rel=1e-9, abs=1e-9)


@settings(max_examples=25)
@given(st.integers(1, 40), st.integers(1, 40))
def test_downsampled_pixel_coordinates_are_the_mean_of_the_full_resolution_block(h, w):
    u2, v2 = normalised_pixel_coordinates((h, w))
    u1, v1 = normalised_pixel_coordinates((2 * h, 2 * w))
    np.testing.assert_allclose(u2, u1.reshape(h, 2, w, 2).mean(axis=(1, 3)), atol=1e-6)
    np.testing.assert_allclose(v2, v1.reshape(h, 2, w, 2).mean(axis=(1, 3)), atol=1e-6)
    assert np.all(np.abs(u1) < 1) and np.all(np.abs(v1) < 1)


def test_aspect_and_pitch_rules():
    assert check_same_aspect((240, 320), (480, 640)) == (240, 320)
    assert mm_per_px_at((240, 320), (480, 640), 0.0295) == pytest.approx(0.059)
    assert mm_per_px_at((120, 160), (480, 640), 0.0295) == pytest.approx(0.118)
    for bad in [(240, 240), (320, 240), (0, 0), (241, 320)]:
        with pytest.raises(FrameShapeError, match="aspect"):
            check_same_aspect(bad, (480, 640))


def test_resize_shrinks_by_area_averaging_and_keeps_the_input():
    img = np.arange(4 * 4 * 3, dtype=np.uint8).reshape(4, 4, 3)
    before = img.copy()
    small = resize_image(img, (2, 2))
    np.testing.assert_allclose(small[0, 0], img[:2, :2].reshape(-1, 3).mean(0), atol=0.51)
    np.testing.assert_array_equal(img, before)


def test_runtime_imports_neither_torch_nor_the_training_code():
    import subprocess
    import sys

    code = ("import sys, equitac_sdk.reconstruction as r; r.OnnxNormalReconstructor(r.default_reconstructor_path()); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('torch', 'onnx', 'jax', 'taxim') "
            "or m.startswith('equitac_sdk.calibration')]; print(bad); sys.exit(1 if bad else 0)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
