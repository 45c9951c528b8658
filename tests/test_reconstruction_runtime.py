"""The shipped ONNX reconstructor on real GelSight presses, and every way it must refuse bad input."""
import json

import numpy as np
import pytest

from equitac_sdk.correction.protocols import NormalReconstructor
from equitac_sdk.errors import (BackgroundMissingError, FrameDtypeError, FrameShapeError, ModelFileError,
                                ModelMetadataError)
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.reconstruction.onnx_reconstructor import (READABLE_VERSIONS, OnnxNormalReconstructor,
                                                           default_reconstructor_path)
from equitac_sdk.reconstruction.resolution import resize_image

onnx = pytest.importorskip("onnx")
pytest.importorskip("taxim")


@pytest.fixture(scope="module")
def presses():
    from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path

    return load_datapack(taxim_datapack_path("gelsight"))


@pytest.fixture(scope="module")
def model_path():
    path = default_reconstructor_path()
    assert path.is_file(), "the default calibration must ship with the package"
    return path


def rewrite(model_path, tmp_path, name, **changes):
    """A copy of the shipped model with some metadata values replaced (None: key removed)."""
    m = onnx.load(str(model_path))
    props = {p.key: p.value for p in m.metadata_props}
    for k, v in changes.items():
        if v is None:
            props.pop(k, None)
        else:
            props[k] = v if k in ("equitac_kind", "equitac_format_version") else json.dumps(v)
    del m.metadata_props[:]
    for k, v in props.items():
        e = m.metadata_props.add()
        e.key, e.value = k, v
    out = tmp_path / name
    onnx.save(m, str(out))
    return out


def test_shipped_model_metadata_and_stored_background(model_path, presses):
    rec = OnnxNormalReconstructor(model_path)
    meta = rec.metadata
    assert isinstance(rec, NormalReconstructor)
    assert rec.input_hw_px == (480, 640) and rec.mm_per_px == pytest.approx(0.0295)
    assert meta["reconstructor_version"] in READABLE_VERSIONS and "background_png" not in meta
    assert meta["calibration"]["holdout_indices"] and meta["calibration"]["ball_radius_mm"] == 2.0
    assert set(meta["calibration"]["holdout_indices"]).isdisjoint(meta["calibration"]["train_indices"])
    assert len(rec.calibration_id) == 16
    # the stored background is the data pack's f0, in RGB order (the pack stores BGR)
    stored = rec.background
    raw_f0 = np.load(presses.source)["f0"]
    np.testing.assert_array_equal(stored, raw_f0[..., ::-1])


@pytest.mark.parametrize("frame_hw", [(480, 640), (240, 320)])
def test_held_out_press_is_a_ball_seen_with_y_up(model_path, presses, frame_hw):
    from equitac_sdk.calibration.sphere import pixel_centres_full_res, sphere_gradients
    from equitac_sdk.reconstruction.gradients import angular_error_deg, gradients_to_normals

    rec = OnnxNormalReconstructor(model_path)
    held = rec.metadata["calibration"]["holdout_indices"]
    i = held[0]
    frame = np.ascontiguousarray(resize_image(presses.images[i], frame_hw))
    nmap = rec.reconstruct(frame)
    s = 480 / frame_hw[0]
    assert nmap.normals.shape == frame_hw + (3,) and nmap.normals.dtype == np.float32
    assert nmap.mm_per_px == pytest.approx(0.0295 * s)
    x, y = pixel_centres_full_res(frame_hw, s)
    c, a = presses.centres_xy_px[i], presses.radii_px[i]
    gx, gy, disc = sphere_gradients(x, y, c, a, presses.ball_radius_px)
    err = angular_error_deg(nmap.normals, gradients_to_normals(gx, gy))
    assert err[disc].mean() < 7.0
    # sensor frame: the upper half of the ball (smaller rows) faces +y, the right half +x
    upper = disc & (y < c[1] - 0.3 * a) & (np.abs(x - c[0]) < 0.2 * a)
    right = disc & (x > c[0] + 0.3 * a) & (np.abs(y - c[1]) < 0.2 * a)
    assert nmap.normals[upper, 1].mean() > 0.3 and nmap.normals[right, 0].mean() > 0.3
    assert nmap.contact_mask[disc].mean() > 0.95


def test_unit_normals_flat_outside_the_mask_and_inputs_untouched(model_path, presses):
    rec = OnnxNormalReconstructor(model_path, background=presses.background)
    frame = presses.images[5]
    before, bg_before = frame.copy(), presses.background.copy()
    nmap = rec.reconstruct(frame)
    np.testing.assert_array_equal(frame, before)
    np.testing.assert_array_equal(presses.background, bg_before)
    np.testing.assert_allclose(np.linalg.norm(nmap.normals, axis=2), 1.0, atol=1e-5)
    assert np.all(nmap.normals[~nmap.contact_mask] == np.array([0, 0, 1], np.float32))
    assert 0.01 < nmap.contact_fraction < 0.3


def test_contact_pixel_path_equals_running_the_graph_on_every_pixel(model_path, presses):
    roi = OnnxNormalReconstructor(model_path, output_hw_px=(240, 320))
    full = OnnxNormalReconstructor(model_path, output_hw_px=(240, 320),
                                   contact_config=roi.contact_config.model_copy(update={"flatten_outside": False}))
    a, b = roi.reconstruct(presses.images[11]), full.reconstruct(presses.images[11])
    np.testing.assert_array_equal(a.contact_mask, b.contact_mask)
    np.testing.assert_allclose(a.normals[a.contact_mask], b.normals[b.contact_mask], atol=1e-6)
    assert np.any(b.normals[~b.contact_mask, 2] < 0.9999)  # the graph really ran outside the mask there
    assert a.flat_outside_contact and not b.flat_outside_contact  # only the flattened map makes the promise


def test_lower_output_resolution_keeps_the_sensor_geometry(model_path, presses):
    frame = np.ascontiguousarray(resize_image(presses.images[29], (240, 320)))
    low = OnnxNormalReconstructor(model_path, output_hw_px=(120, 160)).reconstruct(frame)
    native = OnnxNormalReconstructor(model_path).reconstruct(frame)
    assert low.normals.shape == (120, 160, 3) and low.mm_per_px == pytest.approx(0.118)
    pooled = resize_image(native.normals, (120, 160))
    both = low.contact_mask & (resize_image(native.contact_mask.astype(np.float32), (120, 160)) > 0.99)
    cos = np.sum(low.normals[both] * pooled[both], axis=1) / np.linalg.norm(pooled[both], axis=1)
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))).mean() < 3.0


def test_contact_config_override():
    with pytest.raises(ValueError):
        ContactMaskConfig(threshold_rgb_levels=-1)


@pytest.mark.parametrize("bad, error, match", [
    (np.zeros((480, 640, 3), np.float32), FrameDtypeError, "dtype"),
    (np.zeros((480, 640, 4), np.uint8), FrameShapeError, r"\(H, W, 3\)"),
    (np.zeros((480, 640), np.uint8), FrameShapeError, r"\(H, W, 3\)"),
    ([[0, 0, 0]], FrameDtypeError, "numpy"),
    (np.zeros((240, 240, 3), np.uint8), FrameShapeError, "aspect"),
    (np.zeros((300, 640, 3), np.uint8), FrameShapeError, "aspect"),
])
def test_bad_frames_raise_typed_errors(model_path, bad, error, match):
    rec = OnnxNormalReconstructor(model_path)
    with pytest.raises(error, match=match):
        rec.reconstruct(bad)


def test_bad_background_and_output_size(model_path):
    rec = OnnxNormalReconstructor(model_path)
    with pytest.raises(FrameShapeError, match="aspect"):
        rec.set_background(np.zeros((100, 100, 3), np.uint8))
    with pytest.raises(FrameDtypeError):
        rec.set_background(np.zeros((480, 640, 3), np.int16))
    with pytest.raises(FrameShapeError, match="output_hw_px"):
        OnnxNormalReconstructor(model_path, output_hw_px=(100, 100))


def test_missing_background(model_path, presses, tmp_path):
    path = rewrite(model_path, tmp_path, "nobg.onnx", background_png=None, background_hw_px=None)
    rec = OnnxNormalReconstructor(path)
    assert not rec.has_background
    with pytest.raises(BackgroundMissingError, match="set_background"):
        rec.reconstruct(presses.images[0])
    rec.set_background(presses.background)
    assert rec.reconstruct(presses.images[0]).contact_fraction > 0


def test_missing_corrupted_and_truncated_files(model_path, tmp_path):
    with pytest.raises(ModelFileError, match="does not exist"):
        OnnxNormalReconstructor(tmp_path / "nope.onnx")
    junk = tmp_path / "junk.onnx"
    junk.write_bytes(np.random.default_rng(0).integers(0, 255, 5000, dtype=np.uint8).tobytes())
    with pytest.raises(ModelFileError, match="could not be loaded"):
        OnnxNormalReconstructor(junk)
    cut = tmp_path / "cut.onnx"
    cut.write_bytes(model_path.read_bytes()[:20000])
    with pytest.raises(ModelFileError):
        OnnxNormalReconstructor(cut)


@pytest.mark.parametrize("changes, match", [
    ({"reconstructor_version": 3}, "version 3"),
    ({"features": "R,G,B,U,V,bgR,bgG,bgB"}, "features"),  # an 8-channel layout on a 5-channel graph
    ({"equitac_format_version": "0"}, "format version"),
    ({"equitac_kind": "yaw_estimator"}, "kind"),
    ({"features": "R,G,B,U,V"}, "features"),
    ({"mm_per_px": -1}, "mm_per_px"),
    ({"input_hw_px": [480]}, "input_hw_px"),
    ({"calibration_id": None}, "lacks"),
    ({"contact_mask": {"threshold_rgb_levels": -5}}, "contact_mask"),
    ({"background_png": "not a png"}, "background"),
])
def test_mismatched_metadata_raises_metadata_errors(model_path, tmp_path, changes, match):
    path = rewrite(model_path, tmp_path, "bad.onnx", **changes)
    with pytest.raises(ModelMetadataError, match=match):
        OnnxNormalReconstructor(path)


def test_model_calibrated_for_another_size_rejects_frames(model_path, presses, tmp_path):
    path = rewrite(model_path, tmp_path, "square.onnx", input_hw_px=[400, 400], background_png=None)
    rec = OnnxNormalReconstructor(path, background=np.zeros((400, 400, 3), np.uint8))
    with pytest.raises(FrameShapeError, match="aspect"):
        rec.reconstruct(presses.images[0])


def test_graphs_with_wrong_inputs_are_rejected(model_path, presses, tmp_path):
    m = onnx.load(str(model_path))
    dims = m.graph.input[0].type.tensor_type.shape.dim
    dims[2].dim_value, dims[3].dim_value = 60, 80  # a graph frozen at 60x80
    fixed = tmp_path / "fixed.onnx"
    onnx.save(m, str(fixed))
    rec = OnnxNormalReconstructor(fixed)
    with pytest.raises(FrameShapeError, match="only at"):
        rec.reconstruct(presses.images[0])
    assert OnnxNormalReconstructor(fixed, output_hw_px=(60, 80)).reconstruct(presses.images[0]).normals.shape == (
        60, 80, 3)
    dims[1].dim_value = 4  # four feature channels: not this SDK's features
    four = tmp_path / "four.onnx"
    onnx.save(m, str(four))
    with pytest.raises(ModelFileError):
        OnnxNormalReconstructor(four)
