"""Training options of the normal calibration: rim weighting, position scaling, contact targets.

Each option changes what the MLP is trained on, never what the exported graph
computes: the weights stay bounded, the position scale folds into the first
layer exactly, and "centre" targets are the ball's gradient where the held-out
score reads it.
"""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

pytest.importorskip("torch")

from equitac_sdk.calibration.config import CalibrationConfig  # noqa: E402
from equitac_sdk.calibration.mlp import build_mlp, predict_gradients, rim_weights  # noqa: E402
from equitac_sdk.calibration.samples import press_grid  # noqa: E402
from equitac_sdk.calibration.sphere import pixel_centres_full_res, sphere_gradients  # noqa: E402
from equitac_sdk.errors import CalibrationError  # noqa: E402

finite = st.floats(-50.0, 50.0, allow_nan=False)


@settings(max_examples=60, deadline=None)
@given(gx=finite, gy=finite, rim_weight=st.floats(0.0, 20.0))
def test_rim_weight_grows_with_tilt_and_stays_bounded(gx, gy, rim_weight):
    flat, steep = rim_weights(np.array([[0.0, 0.0], [gx, gy]]), rim_weight)
    assert flat == pytest.approx(1.0)
    assert 1.0 <= steep <= 1.0 + rim_weight + 1e-5
    tilt = np.arctan(np.hypot(gx, gy))
    assert steep == pytest.approx(1.0 + rim_weight * np.sin(tilt) ** 2, rel=1e-5, abs=1e-5)


def test_rim_weight_zero_is_the_unweighted_loss():
    g = np.random.default_rng(0).normal(size=(100, 2)) * 3
    assert np.all(rim_weights(g, 0.0) == 1.0)


@settings(max_examples=10, deadline=None)
@given(scale=st.floats(0.0, 4.0), seed=st.integers(0, 100))
def test_position_scale_folds_into_the_first_layer(scale, seed):
    """The exported layers (linear_layers) compute exactly what the torch model does, at any position scale."""
    model = build_mlp((8, 8), seed=seed, position_scale=scale)
    x = np.random.default_rng(seed).uniform(-1, 1, size=(50, 5)).astype(np.float32) * [80, 80, 80, 1, 1]
    h = x.astype(np.float64)
    layers = model.linear_layers()
    for k, (w, b) in enumerate(layers):
        h = h @ w.T + b
        if k < len(layers) - 1:
            h = np.maximum(h, 0.0)
    np.testing.assert_allclose(h, predict_gradients(model, x), rtol=1e-4, atol=1e-4)


def test_position_scale_zero_ignores_where_a_pixel_lies():
    model = build_mlp((8,), seed=1, position_scale=0.0)
    x = np.array([[10, -5, 3, -0.9, 0.7], [10, -5, 3, 0.8, -0.2]], np.float32)
    g = predict_gradients(model, x)
    np.testing.assert_allclose(g[0], g[1])


def _press(hw=(48, 64), centre=(30.3, 21.7), radius=13.0):
    rng = np.random.default_rng(0)
    img = rng.integers(0, 255, size=hw + (3,), dtype=np.uint8)
    return img, np.full_like(img, 100), centre, radius


@pytest.mark.parametrize("scale", [1, 2, 4])
def test_centre_targets_are_the_ball_at_the_pixel_centres(scale):
    img, bg, centre, radius = _press()
    g = press_grid(img, bg, centre, radius, 20.0, scale, contact_target="centre")
    xs, ys = pixel_centres_full_res(g.contact.shape, scale)
    gx, gy, disc = sphere_gradients(xs, ys, centre, radius, 20.0)
    np.testing.assert_array_equal(g.contact, disc)
    np.testing.assert_allclose(g.targets[..., 0], gx, rtol=1e-6)
    np.testing.assert_allclose(g.targets[..., 1], gy, rtol=1e-6)


def test_centre_targets_add_the_rim_pixels_of_a_downsampled_grid():
    img, bg, centre, radius = _press()
    area = press_grid(img, bg, centre, radius, 20.0, 2, contact_target="area")
    centre_g = press_grid(img, bg, centre, radius, 20.0, 2, contact_target="centre")
    assert np.all(centre_g.contact[area.contact])  # every wholly covered pixel has its centre inside
    assert centre_g.contact.sum() > area.contact.sum()  # and the straddling rim pixels join
    full = press_grid(img, bg, centre, radius, 20.0, 1, contact_target="area")
    full_c = press_grid(img, bg, centre, radius, 20.0, 1, contact_target="centre")
    np.testing.assert_array_equal(full.contact, full_c.contact)  # at full resolution the rules agree
    np.testing.assert_allclose(full.targets, full_c.targets)


def test_unknown_contact_target_is_refused():
    img, bg, centre, radius = _press()
    with pytest.raises(CalibrationError):
        press_grid(img, bg, centre, radius, 20.0, 2, contact_target="edge")


def test_new_options_are_validated():
    with pytest.raises(ValueError):
        CalibrationConfig(rim_weight=-1.0)
    with pytest.raises(ValueError):
        CalibrationConfig(position_scale=-0.5)
    with pytest.raises(ValueError):
        CalibrationConfig(contact_target="edge")
    assert CalibrationConfig().rim_weight == 0.0


def test_absolute_features_are_the_runtime_layout():
    img, bg, centre, radius = _press()
    g = press_grid(img, bg, centre, radius, 20.0, 2, features="absolute")
    d = press_grid(img, bg, centre, radius, 20.0, 2, features="difference")
    assert g.features.shape[-1] == 8 and d.features.shape[-1] == 5
    np.testing.assert_allclose(g.features[..., :3] - g.features[..., 5:8], d.features[..., :3], atol=1e-4)
    np.testing.assert_allclose(g.features[..., 3:5], d.features[..., 3:5])
    with pytest.raises(CalibrationError):
        press_grid(img, bg, centre, radius, 20.0, 2, features="ratio")


@pytest.fixture(scope="module")
def absolute_model(tmp_path_factory):
    """(CalibrationResult, ONNX path, PressSet) of a tiny absolute-colour calibration on 4 real presses."""
    pytest.importorskip("onnx")
    pytest.importorskip("taxim")
    import warnings

    from equitac_sdk.calibration.coverage import CalibrationCoverageWarning
    from equitac_sdk.calibration.pipeline import calibrate
    from equitac_sdk.calibration.presses import PressSet, load_datapack, taxim_datapack_path

    ps = load_datapack(taxim_datapack_path("gelsight"))
    idx = [0, 3, 5, 8]
    ps = PressSet(ps.background, ps.images[idx], tuple(ps.names[i] for i in idx), ps.mm_per_px, ps.ball_radius_mm,
                  ps.centres_xy_px[idx], ps.radii_px[idx], ps.source)
    cfg = CalibrationConfig(hidden_sizes=(8,), epochs=2, batch_size=256, scales=(4,), contact_samples_per_press=500,
                            flat_samples_per_press=200, holdout_every=0, features="absolute", position_scale=0.5)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CalibrationCoverageWarning)  # 4 presses cover little of the gel
        result = calibrate(ps, cfg, progress=None)
    return result, result.save_onnx(tmp_path_factory.mktemp("abs") / "abs.onnx"), ps


def test_absolute_model_exports_to_the_absolute_runtime_layout(absolute_model):
    """An absolute-colour calibration exports a graph the runtime feeds with frame and background: ONNX = torch."""
    from equitac_sdk.reconstruction.contact import ContactMaskConfig
    from equitac_sdk.reconstruction.gradients import gradients_to_normals
    from equitac_sdk.reconstruction.onnx_reconstructor import FEATURES_ABSOLUTE, OnnxNormalReconstructor
    from equitac_sdk.reconstruction.resolution import normalised_pixel_coordinates, resize_image

    result, path, ps = absolute_model
    hw = (120, 160)
    every_pixel = ContactMaskConfig(flatten_outside=False)  # compare the MLP itself, on every pixel
    rec = OnnxNormalReconstructor(path, background=ps.background, output_hw_px=hw, contact_config=every_pixel)
    assert rec.features == FEATURES_ABSOLUTE
    u, v = normalised_pixel_coordinates(hw)
    frame, bg = resize_image(ps.images[1], hw).astype(np.float32), resize_image(ps.background, hw).astype(np.float32)
    feats = np.concatenate([frame, u[..., None], v[..., None], bg], axis=-1)
    g = predict_gradients(result.model, feats)
    np.testing.assert_allclose(rec.reconstruct(ps.images[1]).normals, gradients_to_normals(g[..., 0], g[..., 1]),
                               atol=1e-4)


def test_latency_bench_feeds_an_absolute_model_its_eight_channels(absolute_model, tmp_path):
    import json

    from equitac_sdk.cli import main

    out = tmp_path / "lat.json"
    assert main(["bench", "reconstructor-latency", "--model", str(absolute_model[1]), "--repeats", "2",
                 "--json", str(out)]) == 0
    assert any(r["mode"] == "graph only, full frame" for r in json.loads(out.read_text())["latency"])
