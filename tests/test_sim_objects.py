"""Object library: analytic height maps, placement by geometry rotation, fit in the crop.

No taxim here: these are pure numpy checks of equitac_sdk.sim.objects.
"""
import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk.errors import ConfigError, InputError, NonFiniteError
from equitac_sdk.geometry.so2 import rot2
from equitac_sdk.sim.grid import SensorGrid
from equitac_sdk.sim.objects import (
    DEMO_OBJECT,
    MAX_OBJECT_RADIUS_MM,
    OBJECTS,
    TABLE_I_OBJECTS,
    TABLE_II_OBJECTS,
    CLOSED_LOOP_OBJECTS,
    BrushSpec,
    CoinSpec,
    KeySpec,
    ScrewSpec,
    get_object,
    sample_height_map,
)

# the 240x320 GelSight grid (0.059 mm/px) and a coarser one for quick sweeps
GRID = SensorGrid(shape_hw_px=(240, 320), mm_per_px=0.059)
COARSE = GRID.resized((120, 160))


def test_registry_has_the_papers_objects():
    assert set(OBJECTS) == {"brush", "coin", "key", "screw_train",
                            "screw_test_1", "screw_test_2", "screw_test_3", "screw_test_4",
                            "stem", "straw_ribbed", "straw_fluted", "teacup_handle"}
    assert set(CLOSED_LOOP_OBJECTS) <= set(OBJECTS)
    assert DEMO_OBJECT in OBJECTS and DEMO_OBJECT == "key"
    assert set(TABLE_I_OBJECTS) <= set(OBJECTS) and set(TABLE_II_OBJECTS) <= set(OBJECTS)
    for name, spec in OBJECTS.items():
        assert get_object(name) is spec
        assert spec.name == name


def test_unseen_screws_have_other_thread_patterns_than_the_training_screw():
    train = OBJECTS["screw_train"]
    thread = ("major_diameter_mm", "pitch_mm", "thread_angle_rad", "crest_truncation", "handedness")
    patterns = {tuple(getattr(OBJECTS[n], f) for f in thread) for n in TABLE_II_OBJECTS}
    assert len(patterns) == len(TABLE_II_OBJECTS)
    hm_train = sample_height_map(train, GRID)
    for n in TABLE_II_OBJECTS[1:]:
        assert np.abs(sample_height_map(OBJECTS[n], GRID) - hm_train).mean() > 0.01


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_height_map_is_pure_and_deterministic(name):
    spec = OBJECTS[name]
    x, y = GRID.coords_mm()
    x0, y0 = x.copy(), y.copy()
    a = spec.height_mm(x, y)
    b = spec.height_mm(x, y)
    assert a.dtype == np.float64 and a.shape == x.shape
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(x, x0)  # inputs untouched
    np.testing.assert_array_equal(y, y0)
    assert a.min() >= 0.0
    assert a.max() == pytest.approx(spec.max_height_mm, abs=0.02)
    # the object is there, and the sensor around it is not
    assert (a > 0).mean() > 0.02 and (a == 0).mean() > 0.3


@settings(max_examples=25, deadline=None)
@given(yaw=st.floats(-math.pi, math.pi), ox=st.floats(-0.4, 0.4), oy=st.floats(-0.4, 0.4),
       seed=st.integers(0, 2**31 - 1))
def test_turning_the_object_equals_sampling_it_at_rotated_points(yaw, ox, oy, seed):
    # pixel p of the map of the object turned by yaw and moved by offset must show
    # the object point q = R(-yaw) (p - offset) (rotation of the geometry, not the image)
    spec = OBJECTS["key"]
    hm = sample_height_map(spec, COARSE, yaw, (ox, oy))
    x, y = COARSE.coords_mm()
    rng = np.random.default_rng(seed)
    idx = (rng.integers(0, COARSE.height_px, 40), rng.integers(0, COARSE.width_px, 40))
    p = np.stack([x[idx] - ox, y[idx] - oy], -1)
    q = p @ rot2(-yaw).T
    np.testing.assert_allclose(q @ rot2(yaw).T + (ox, oy), np.stack([x[idx], y[idx]], -1), atol=1e-9)
    np.testing.assert_allclose(hm[idx], spec.height_mm(q[:, 0], q[:, 1]), atol=1e-9)


def test_positive_yaw_turns_counter_clockwise_with_y_up():
    # the key's area centroid c0 (object frame) must go to R(+90 deg) c0 in the
    # sensor frame (x along columns, y up), not R(-90 deg) c0
    key = OBJECTS["key"]
    x, y = GRID.coords_mm()

    def centroid(h):
        w = h > 0
        return np.array([x[w].mean(), y[w].mean()])

    c0 = centroid(sample_height_map(key, GRID, 0.0))
    c90 = centroid(sample_height_map(key, GRID, math.pi / 2))
    assert np.hypot(*c0) > 0.5  # asymmetric enough to tell
    np.testing.assert_allclose(c90, rot2(math.pi / 2) @ c0, atol=0.02)
    # the bow hole (object point (-3.5, 0), h = 0 inside the ring) goes to sensor (0, -3.5)
    up = sample_height_map(key, GRID, math.pi / 2)
    r = np.hypot(x, y + 3.5)
    assert np.all(up[r < 0.5] == 0) and np.all(up[(r > 1.3) & (r < 2.0)] > 1.0)


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_quarter_turn_of_the_geometry_is_an_exact_grid_rotation_on_the_square_crop(name):
    spec = OBJECTS[name]
    rs, cs = GRID.crop_slices()
    h0 = sample_height_map(spec, GRID, 0.0)[rs, cs]
    h90 = sample_height_map(spec, GRID, math.pi / 2)[rs, cs]
    np.testing.assert_allclose(h90, np.rot90(h0, 1), atol=1e-6)


def test_the_two_straws_differ_only_in_texture_and_touch_tells_them_apart():
    ribbed, fluted = OBJECTS["straw_ribbed"], OBJECTS["straw_fluted"]
    assert ribbed.model_dump(exclude={"texture"}) == fluted.model_dump(exclude={"texture"})
    a, b = sample_height_map(ribbed, GRID), sample_height_map(fluted, GRID)
    assert np.abs(a - b).max() > 0.1  # mm: the texture depth is 0.15 mm
    # ribs run across the straw (height varies along x), flutes along it (varies across y)
    x, y = GRID.coords_mm()
    on_axis = (np.abs(y) < 0.06) & (np.abs(x) < 3.0)
    assert np.ptp(a[on_axis]) > 0.1 and np.ptp(b[on_axis]) < 0.02


def test_stem_and_teacup_handle_are_not_half_turn_symmetric():
    for name in ("stem", "teacup_handle"):
        spec = OBJECTS[name]
        h0, h180 = sample_height_map(spec, GRID), sample_height_map(spec, GRID, yaw_rad=math.pi)
        assert np.abs(h0 - h180).max() > 0.15, name  # mm; the brush gives 1e-14


def test_half_turn_leaves_the_brush_unchanged_but_not_the_key():
    for name, symmetric in (("brush", True), ("key", False)):
        spec = OBJECTS[name]
        h0 = sample_height_map(spec, GRID, 0.0)
        h180 = sample_height_map(spec, GRID, math.pi)
        contact0 = h0 > spec.max_height_mm - spec.press_depth_mm
        contact180 = h180 > spec.max_height_mm - spec.press_depth_mm
        outline_changed = np.mean(contact0 != contact180)
        if symmetric:
            np.testing.assert_allclose(h180, h0, atol=1e-6)
            assert outline_changed == 0
        else:
            assert np.abs(h180 - h0).mean() > 0.1
            assert outline_changed > 0.02


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_every_object_stays_inside_the_centred_square_crop_at_every_yaw(name):
    spec = OBJECTS[name]
    assert spec.bounding_radius_mm <= MAX_OBJECT_RADIUS_MM <= GRID.crop_half_side_mm
    rs, cs = COARSE.crop_slices()
    outside = np.ones(COARSE.shape_hw_px, bool)
    outside[rs, cs] = False
    max_offset = GRID.crop_half_side_mm - spec.bounding_radius_mm
    for yaw in np.linspace(-math.pi / 2, math.pi / 2, 13, endpoint=False):
        for off in ((0.0, 0.0), (max_offset * 0.99, 0.0), (0.0, -max_offset * 0.99)):
            h = sample_height_map(spec, COARSE, yaw, off)
            assert h[outside].max() == 0.0, (yaw, off)
            assert h[~outside].max() > 0


@pytest.mark.parametrize("name", sorted(OBJECTS))
def test_bounding_radius_holds_on_a_fine_ring(name):
    spec = OBJECTS[name]
    a = np.linspace(0, 2 * np.pi, 3600, endpoint=False)
    for r in (spec.bounding_radius_mm + 1e-3, spec.bounding_radius_mm + 0.5):
        assert spec.height_mm(r * np.cos(a), r * np.sin(a)).max() == 0.0


def test_an_offset_that_would_leave_the_crop_is_refused():
    key = OBJECTS["key"]
    too_far = GRID.crop_half_side_mm - key.bounding_radius_mm + 0.05
    with pytest.raises(InputError, match="crop"):
        sample_height_map(key, GRID, 0.0, (too_far, 0.0))


@pytest.mark.parametrize("make", [
    lambda: BrushSpec(handle_diameter_mm=-1.0),
    lambda: BrushSpec(length_mm=20.0),                       # does not fit the crop
    lambda: BrushSpec(ferrule_diameter_mm=3.0),               # thinner than the handle
    lambda: CoinSpec(diameter_mm=16.0),
    lambda: CoinSpec(relief_strokes_mm=()),                   # no yaw cue
    lambda: CoinSpec(relief_strokes_mm=((0.0, 0.0, 5.0, 0.0),)),  # stroke leaves the face
    lambda: KeySpec(press_depth_mm=1.95),                     # floor would touch
    lambda: KeySpec(bitting_depths_mm=(2.0,)),
    lambda: ScrewSpec(pitch_mm=2.0),                          # thread deeper than the core allows
    lambda: ScrewSpec(head_diameter_mm=5.0),                  # head only would touch
    lambda: ScrewSpec(handedness="up"),
    lambda: KeySpec(colour="red"),                            # unknown parameter
])
def test_bad_parameters_raise_config_error(make):
    with pytest.raises(ConfigError):
        make()


def test_bad_inputs_raise_typed_errors():
    key = OBJECTS["key"]
    with pytest.raises(NonFiniteError):
        key.height_mm(np.array([np.nan]), np.array([0.0]))
    with pytest.raises(InputError):
        key.height_mm(np.zeros(3), np.zeros(4))
    with pytest.raises(InputError):
        sample_height_map(key, GRID, 0.0, (0.1, 0.2, 0.3))
    with pytest.raises(NonFiniteError):
        sample_height_map(key, GRID, float("inf"))
    with pytest.raises(ConfigError, match="unknown object"):
        get_object("spoon")
    with pytest.raises(ConfigError):
        get_object(3)
    with pytest.raises(InputError):
        key.check_press_depth(-0.1)
    with pytest.raises(ConfigError):
        SensorGrid(shape_hw_px=(1, 10), mm_per_px=0.1)


def test_with_changes_validates_and_keeps_the_original():
    key = OBJECTS["key"]
    deeper = key.with_changes(press_depth_mm=1.0)
    assert deeper.press_depth_mm == 1.0 and key.press_depth_mm == 0.8
    with pytest.raises(ConfigError):
        key.with_changes(blade_width_mm=-2.0)


def test_importing_the_objects_needs_neither_taxim_nor_jax():
    code = ("import sys, equitac_sdk.sim.objects, equitac_sdk.sim; "
            "bad = [m for m in ('taxim', 'jax', 'torch') if m in sys.modules]; "
            "assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)


def test_docs_describe_every_object_and_parameter():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    text = (root / "docs" / "objects.md").read_text()
    assert (root / "docs" / "img" / "objects.png").is_file()
    for name, spec in OBJECTS.items():
        assert f"`{name}`" in text, name
        for field in type(spec).model_fields:
            assert field in text, (name, field)


def test_specs_round_trip_through_json():
    from equitac_sdk.sim.objects import object_from_json

    for spec in OBJECTS.values():
        assert object_from_json(spec.to_json()) == spec
    with pytest.raises(ConfigError):
        object_from_json('{"kind": "spoon", "params": {}}')
    with pytest.raises(ConfigError):
        object_from_json("not json")
