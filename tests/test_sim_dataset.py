"""Simulated sets: deterministic by seed, re-rendered per yaw, cached on disk, saved as .npz.

Small renderer (120x160, Taxim at 120x160) and a handful of frames.
"""
import math

import numpy as np
import pytest

pytest.importorskip("jax")
pytest.importorskip("taxim")

from equitac_sdk.errors import ConfigError, InputError, ModelFileError, NonFiniteError  # noqa: E402
from equitac_sdk.sim.cache import default_cache_dir  # noqa: E402
from equitac_sdk.sim.dataset import canonical_set, random_yaw_set, render_object_set  # noqa: E402
from equitac_sdk.sim.renderer import TaximRenderer  # noqa: E402
from equitac_sdk.sim.tactile_set import TactileSet  # noqa: E402


@pytest.fixture(scope="module")
def renderer():
    return TaximRenderer(out_hw_px=(120, 160), render_hw_px=(120, 160))


@pytest.fixture()
def kw(renderer, tmp_path):
    return {"renderer": renderer, "cache_dir": tmp_path, "progress": False}


def test_set_holds_frames_and_ground_truth_per_yaw(kw, renderer):
    yaws = np.array([0.0, 0.7, -1.2])
    offsets = np.array([[0.0, 0.0], [0.2, -0.1], [-0.3, 0.25]])
    yaws0, offsets0 = yaws.copy(), offsets.copy()
    s = render_object_set("key", yaws, offsets, noise_std=0.0, **kw)
    np.testing.assert_array_equal(yaws, yaws0)  # inputs untouched
    np.testing.assert_array_equal(offsets, offsets0)
    assert len(s) == 3 and s.frames.shape == (3, 120, 160, 3) and s.frames.dtype == np.uint8
    assert s.normals.shape == (3, 120, 160, 3) and s.normals.dtype == np.float32
    assert s.contact_masks.shape == (3, 120, 160) and s.contact_masks.dtype == bool
    assert s.background.shape == (120, 160, 3)
    np.testing.assert_array_equal(s.yaws_rad, yaws)
    np.testing.assert_array_equal(s.offsets_mm, offsets)
    assert s.meta["object"] == "key" and s.meta["renderer"]["taxim"] != "missing"
    # each frame is the renderer's frame of that pose (re-rendered, not an image rotation)
    frame, gt = renderer.render_object("key", yaws[1], offsets[1])
    np.testing.assert_array_equal(s.frames[1], frame)
    np.testing.assert_array_equal(s.contact_masks[1], gt.contact_mask)
    assert s.normal_map(2).contact_fraction > 0.03
    assert s.frame(0).image.shape == (120, 160, 3)


def test_sets_are_deterministic_by_seed_and_differ_across_seeds(kw, tmp_path):
    a = render_object_set("coin", [0.3, -0.4], noise_std=2.0, seed=5, cache=False, **kw)
    b = render_object_set("coin", [0.3, -0.4], noise_std=2.0, seed=5, cache=False, **kw)
    c = render_object_set("coin", [0.3, -0.4], noise_std=2.0, seed=6, cache=False, **kw)
    np.testing.assert_array_equal(a.frames, b.frames)
    np.testing.assert_array_equal(a.normals, b.normals)
    assert np.any(a.frames != c.frames)
    np.testing.assert_array_equal(a.normals, c.normals)  # noise only touches the pixels
    assert not list(tmp_path.iterdir())  # cache=False writes nothing


def test_cache_returns_identical_arrays_and_keys_on_every_parameter(kw, tmp_path, capsys):
    first = render_object_set("brush", [0.0, 1.0], seed=3, progress=True,
                              **{k: v for k, v in kw.items() if k != "progress"})
    files = list(tmp_path.glob("*.npz"))
    assert len(files) == 1
    assert capsys.readouterr().err == ""  # rendered; the tqdm bar stays silent off a terminal (test_progress.py)
    again = render_object_set("brush", [0.0, 1.0], seed=3, progress=True,
                              **{k: v for k, v in kw.items() if k != "progress"})
    assert "from cache" in capsys.readouterr().err
    for name in ("frames", "yaws_rad", "offsets_mm", "normals", "contact_masks", "background"):
        np.testing.assert_array_equal(getattr(first, name), getattr(again, name))
    assert again.meta == first.meta
    render_object_set("brush", [0.0, 1.0], seed=3, press_depth_mm=0.7, **kw)
    render_object_set("brush", [0.0, 1.0], seed=3, noise_std=0.5, **kw)
    render_object_set("brush", [0.0, 1.0 + 1e-9], seed=3, **kw)
    assert len(list(tmp_path.glob("*.npz"))) == 4


def test_canonical_set_is_one_orientation_with_small_offsets(kw):
    s = canonical_set("screw_train", n_frames=3, max_offset_mm=0.3, seed=0, **kw)
    assert np.all(s.yaws_rad == 0.0)
    np.testing.assert_array_equal(s.offsets_mm[0], [0.0, 0.0])
    r = np.hypot(s.offsets_mm[:, 0], s.offsets_mm[:, 1])
    assert np.all(r <= 0.3) and r[1:].min() > 0


def test_random_yaw_set_draws_fixed_yaws_in_the_half_open_range(kw):
    a = random_yaw_set("key", n=3, seed=4, **kw)
    b = random_yaw_set("key", n=3, seed=4, cache=False, **kw)
    c = random_yaw_set("key", n=3, seed=5, cache=False, **kw)
    assert np.all(a.yaws_rad >= -math.pi / 2) and np.all(a.yaws_rad < math.pi / 2)
    np.testing.assert_array_equal(a.yaws_rad, b.yaws_rad)
    np.testing.assert_array_equal(a.frames, b.frames)
    assert np.all(a.yaws_rad != c.yaws_rad)
    # different yaws give different contact masks (the geometry was turned)
    assert np.mean(a.contact_masks[0] != a.contact_masks[1]) > 0.01


def test_save_load_round_trip_and_bad_files(kw, tmp_path):
    s = render_object_set("key", [0.5], **kw)
    path = s.save(tmp_path / "sub" / "key.npz")
    t = TactileSet.load(path)
    np.testing.assert_array_equal(s.frames, t.frames)
    np.testing.assert_array_equal(s.normals, t.normals)
    assert t.meta == s.meta and t.mm_per_px == s.mm_per_px
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"not a zip")
    with pytest.raises(ModelFileError):
        TactileSet.load(junk)
    with pytest.raises(FileNotFoundError):
        TactileSet.load(tmp_path / "missing.npz")


def test_default_cache_dir_follows_equitac_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("EQUITAC_CACHE", str(tmp_path))
    assert default_cache_dir() == tmp_path / "sim"
    monkeypatch.delenv("EQUITAC_CACHE")
    assert default_cache_dir().parts[-3:] == (".cache", "equitac", "sim")


def test_bad_arguments_raise_typed_errors(kw):
    with pytest.raises(NonFiniteError):
        render_object_set("key", [0.0, np.nan], **kw)
    with pytest.raises(InputError):
        render_object_set("key", [], **kw)
    with pytest.raises(InputError):
        render_object_set("key", [0.0, 1.0], np.zeros((3, 2)), **kw)
    with pytest.raises(InputError, match="crop"):
        render_object_set("key", [0.0], [[2.0, 0.0]], **kw)
    with pytest.raises(InputError):
        render_object_set("key", [0.0], seed=-1, **kw)
    with pytest.raises(InputError):
        render_object_set("key", [0.0], noise_std=-1.0, **kw)
    with pytest.raises(InputError):
        render_object_set("key", [0.0], press_depth_mm=3.0, **kw)
    with pytest.raises(ConfigError):
        render_object_set("spoon", [0.0], **kw)
    with pytest.raises(InputError):
        canonical_set("key", n_frames=0, **kw)
    with pytest.raises(InputError):
        random_yaw_set("key", n=2, max_offset_mm=-0.1, **kw)


def test_a_damaged_cache_file_is_rendered_again(kw, tmp_path):
    first = render_object_set("coin", [0.2], **kw)
    (path,) = tmp_path.glob("*.npz")
    path.write_bytes(b"damaged")
    again = render_object_set("coin", [0.2], **kw)
    np.testing.assert_array_equal(first.frames, again.frames)
    assert TactileSet.load(path).meta == first.meta  # rewritten
