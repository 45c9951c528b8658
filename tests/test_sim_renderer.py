"""Taxim renderer: RGB frames from the real GelSight calibration, ground-truth normals.

Renders a few small frames (out 120x160, Taxim at 240x320) with one compiled
renderer for the whole file.
"""
import math

import cv2
import numpy as np
import pytest

pytest.importorskip("jax")
pytest.importorskip("taxim")

from equitac_sdk.errors import ConfigError, FrameShapeError, InputError, NonFiniteError  # noqa: E402
from equitac_sdk.geometry.vector_field import rotate_field_quarter_turns  # noqa: E402
from equitac_sdk.sim.objects import OBJECTS, sample_height_map  # noqa: E402
from equitac_sdk.sim.renderer import TaximRenderer  # noqa: E402
from equitac_sdk.tactile import NormalMap  # noqa: E402


@pytest.fixture(scope="module")
def renderer():
    return TaximRenderer(out_hw_px=(120, 160), render_hw_px=(240, 320))


@pytest.fixture(scope="module")
def key_frames(renderer):
    """Key at yaw 0 and +90 deg: (frame, NormalMap) each, re-rendered from the turned geometry."""
    return renderer.render_object("key", 0.0), renderer.render_object("key", math.pi / 2)


def _angles_deg(a, b):
    return np.degrees(np.arccos(np.clip((a * b).sum(-1), -1.0, 1.0)))


def test_frame_is_uint8_rgb_of_the_requested_size_and_deterministic(renderer):
    spec = OBJECTS["coin"]
    hm = sample_height_map(spec, renderer.render_grid, 0.3)
    hm0 = hm.copy()
    a = renderer.render(hm, spec.press_depth_mm)
    b = renderer.render(hm, spec.press_depth_mm)
    assert a.dtype == np.uint8 and a.shape == (120, 160, 3)
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(hm, hm0)  # input untouched
    assert renderer.mm_per_px == pytest.approx(0.0295 * 4)
    # contact changes the image against the no-contact frame
    assert np.abs(a.astype(float) - renderer.background()).max() > 30


def test_output_is_rgb_checked_against_a_real_ball_press(renderer):
    # a real calibration press (4 mm ball) vs the same ball rendered by Taxim: the
    # render's channel k must follow dataPack channel 2 - k, i.e. dataPack is BGR
    # (cv2 capture) and the render RGB
    data = np.load(renderer.calib_folder / "dataPack.npz", allow_pickle=True)
    i = 0
    (cx, cy), radius_px = data["touch_center"][i], data["touch_radius"][i]
    scale = renderer.render_grid.width_px / renderer.calib_grid.width_px
    mm = renderer.render_grid.mm_per_px
    rows, cols = np.mgrid[0:renderer.render_grid.height_px, 0:renderer.render_grid.width_px]
    r2 = ((cols - cx * scale) ** 2 + (rows - cy * scale) ** 2) * mm * mm
    ball_r = 2.0
    hm = np.sqrt(np.clip(ball_r ** 2 - r2, 0, None))
    a = radius_px * renderer.calib_grid.mm_per_px
    sim = renderer.render(hm, ball_r - math.sqrt(ball_r ** 2 - a ** 2)).astype(float) - renderer.background()
    size = (renderer.out_hw_px[1], renderer.out_hw_px[0])
    real = cv2.resize(data["imgs"][i].astype(np.float32) - data["f0"].astype(np.float32), size,
                      interpolation=cv2.INTER_AREA)
    out_r2 = cv2.resize(r2, size, interpolation=cv2.INTER_AREA)
    m = out_r2 < (1.2 * a) ** 2
    flipped = [np.corrcoef(sim[..., k][m], real[..., 2 - k][m])[0, 1] for k in range(3)]
    same = [np.corrcoef(sim[..., k][m], real[..., k][m])[0, 1] for k in range(3)]
    assert min(flipped) > 0.7, flipped
    assert same[0] < 0.2 and same[2] < 0.2, same


def test_noise_is_seeded(renderer):
    spec = OBJECTS["key"]
    hm = sample_height_map(spec, renderer.render_grid)
    clean = renderer.render(hm, spec.press_depth_mm).astype(float)
    a = renderer.render(hm, spec.press_depth_mm, noise_std=3.0, rng=7)
    b = renderer.render(hm, spec.press_depth_mm, noise_std=3.0, rng=np.random.default_rng(7))
    c = renderer.render(hm, spec.press_depth_mm, noise_std=3.0, rng=8)
    np.testing.assert_array_equal(a, b)
    assert np.any(a != c)
    assert 2.0 < np.std(a - clean) < 4.0
    with pytest.raises(InputError, match="rng"):
        renderer.render(hm, spec.press_depth_mm, noise_std=1.0)


def test_ground_truth_normals_are_unit_and_flat_off_contact(renderer, key_frames):
    (_, n0), _ = key_frames
    assert isinstance(n0, NormalMap) and n0.normals.dtype == np.float32
    assert n0.normals.shape == (120, 160, 3)
    np.testing.assert_allclose(np.linalg.norm(n0.normals, axis=-1), 1.0, atol=1e-5)
    off = n0.normals[~n0.contact_mask]
    assert np.all(off == np.array([0, 0, 1], np.float32))
    assert 0.03 < n0.contact_fraction < 0.5
    # the contact has slopes (edges, bitting, groove), not only the flat face
    assert (n0.normals[n0.contact_mask][:, 2] < 0.95).mean() > 0.05


def test_normals_use_the_y_up_sensor_frame(renderer):
    # brush axis along x: on its upper flank (y > 0) the surface faces +y, below it -y
    spec = OBJECTS["brush"]
    _, gt = renderer.render_object(spec, 0.0)
    x, y = renderer.out_grid.coords_mm()
    m = gt.contact_mask & (np.abs(x) < 1.0)
    ny = gt.normals[..., 1]
    assert ny[m & (y > 0.3)].mean() > 0.1
    assert ny[m & (y < -0.3)].mean() < -0.1
    assert np.abs(gt.normals[..., 0][m]).mean() < 0.05  # no slope along the axis in the band


def test_deeper_press_gives_a_larger_contact(renderer):
    spec = OBJECTS["screw_train"]
    hm = sample_height_map(spec, renderer.render_grid)
    fractions = [renderer.ground_truth_normals(hm, p).contact_fraction for p in (0.3, 0.5, 0.8)]
    assert fractions[0] < fractions[1] < fractions[2]


def test_normals_rotate_as_a_vector_field_when_the_object_turns_90_deg(renderer, key_frames):
    (_, n0), (_, n90) = key_frames
    rs, cs = renderer.out_grid.crop_slices()
    a = rotate_field_quarter_turns(n0.normals[rs, cs], 1)
    b = n90.normals[rs, cs]
    m0, m1 = np.rot90(n0.contact_mask[rs, cs]), n90.contact_mask[rs, cs]
    union = m0 | m1
    assert (m0 & m1).sum() / union.sum() > 0.99
    err = _angles_deg(a, b)[union]
    assert err.mean() < 0.5 and np.percentile(err, 99) < 4.0
    # turning the grid without turning the vectors is clearly wrong
    assert _angles_deg(np.rot90(n0.normals[rs, cs]), b)[union].mean() > 5.0


def test_colours_change_with_the_yaw_beyond_an_image_rotation(renderer, key_frames):
    # the LEDs are fixed: the re-rendered frame at 90 deg is not the rotated frame at 0
    (f0, n0), (f90, n90) = key_frames
    rs, cs = renderer.out_grid.crop_slices()
    bg = renderer.background().astype(float)[rs, cs]
    d0 = np.rot90(f0.astype(float)[rs, cs] - bg)
    d90 = f90.astype(float)[rs, cs] - bg
    m = np.rot90(n0.contact_mask[rs, cs]) | n90.contact_mask[rs, cs]
    signal = np.abs(d90)[m].mean()
    assert signal > 3.0
    assert np.abs(d0 - d90)[m].mean() > 0.5 * signal


def test_bad_inputs_raise_typed_errors(renderer):
    hw = renderer.render_grid.shape_hw_px
    hm = sample_height_map(OBJECTS["key"], renderer.render_grid)
    with pytest.raises(FrameShapeError):
        renderer.render(np.zeros((10, 10)), 0.5)
    with pytest.raises(InputError):
        renderer.render(hm.astype(np.int32), 0.5)
    bad = hm.copy()
    bad[0, 0] = np.nan
    with pytest.raises(NonFiniteError):
        renderer.render(bad, 0.5)
    with pytest.raises(InputError, match="negative"):
        renderer.render(hm - 1.0, 0.5)
    with pytest.raises(InputError, match="flat"):
        renderer.render(np.zeros(hw), 0.5)
    with pytest.raises(InputError, match="floor"):
        renderer.render(hm, 1.9)
    with pytest.raises(InputError):
        renderer.render(hm, -0.2)
    with pytest.raises(InputError):
        renderer.render_object("key", 0.0, press_depth_mm=5.0)


def test_bad_configuration_raises_config_error():
    with pytest.raises(ConfigError):
        TaximRenderer(calib="digit")
    with pytest.raises(ConfigError, match="aspect"):
        TaximRenderer(out_hw_px=(240, 240))
    with pytest.raises(ConfigError):
        TaximRenderer(out_hw_px=(240, 320), render_hw_px=(120, 160))
    with pytest.raises(ConfigError):
        TaximRenderer(out_hw_px=(2.5, 3))
