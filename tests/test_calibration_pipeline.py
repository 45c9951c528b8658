"""Calibration end to end on a few real presses: training, ONNX export = torch, metadata, refusals.

Tiny models for few epochs keep this fast; the real calibration runs in
`equitac calibrate` and is scored by `equitac bench normals`.
"""
import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")
pytest.importorskip("taxim")

from equitac_sdk.calibration.config import CalibrationConfig, holdout_indices  # noqa: E402
from equitac_sdk.calibration.mlp import predict_gradients  # noqa: E402
from equitac_sdk.calibration.pipeline import calibrate  # noqa: E402
from equitac_sdk.calibration.presses import PressSet, load_datapack, taxim_datapack_path  # noqa: E402
from equitac_sdk.calibration.samples import press_grid  # noqa: E402
from equitac_sdk.errors import CalibrationError  # noqa: E402
from equitac_sdk.reconstruction.gradients import angular_error_deg, gradients_to_normals  # noqa: E402
from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor  # noqa: E402

TINY = dict(hidden_sizes=(12, 12), epochs=8, batch_size=256, scales=(2,), contact_samples_per_press=2500,
            flat_samples_per_press=800, holdout_every=3, learning_rate=1e-2)


def subset(ps, idx):
    return PressSet(ps.background, ps.images[idx], tuple(ps.names[i] for i in idx), ps.mm_per_px,
                    ps.ball_radius_mm, ps.centres_xy_px[idx], ps.radii_px[idx], ps.source)


@pytest.fixture(scope="module")
def presses():
    return subset(load_datapack(taxim_datapack_path("gelsight")), [0, 3, 5, 8, 10, 13])


@pytest.fixture(scope="module")
def trained(presses, tmp_path_factory):
    lines = []
    result = calibrate(presses, CalibrationConfig(**TINY), progress=lines.append)
    path = result.save_onnx(tmp_path_factory.mktemp("model") / "tiny.onnx")
    return result, path, lines


def test_split_holds_out_whole_presses_and_training_shows_progress(trained):
    result, _, lines = trained
    assert result.holdout_indices == holdout_indices(6, 3) == [2, 5]
    assert set(result.train_indices) == {0, 1, 3, 4}
    assert sum(line.lstrip().startswith("epoch") for line in lines) == TINY["epochs"]
    assert result.history[-1]["train_loss"] < result.history[0]["train_loss"]


def test_onnx_export_matches_torch_to_1e4(trained, presses):
    result, path, _ = trained
    rec = OnnxNormalReconstructor(path, contact_config=result.contact.model_copy(update={"flatten_outside": False}))
    for hw in [(480, 640), (240, 320), (120, 160)]:
        frame = np.ascontiguousarray(presses.images[2]) if hw == (480, 640) else None
        scale = 480 // hw[0]
        g = press_grid(presses.images[2], presses.background, presses.centres_xy_px[2], presses.radii_px[2],
                       presses.ball_radius_px, scale)
        torch_normals = gradients_to_normals(*np.moveaxis(predict_gradients(result.model, g.features), -1, 0))
        rec_hw = OnnxNormalReconstructor(path, output_hw_px=hw, contact_config=rec.contact_config)
        onnx_normals = rec_hw.reconstruct(presses.images[2] if frame is None else frame).normals
        assert np.abs(onnx_normals - torch_normals).max() < 1e-4


def test_held_out_error_is_that_of_a_ball_reader(trained, presses):
    """Four training presses, eight epochs: far from the shipped model, but a broken pipeline
    (wrong frame, swapped axes, wrong colours) gives 20-40 deg."""
    _, path, _ = trained
    rec = OnnxNormalReconstructor(path, output_hw_px=(240, 320))
    for i in (2, 5):
        g = press_grid(presses.images[i], presses.background, presses.centres_xy_px[i], presses.radii_px[i],
                       presses.ball_radius_px, 2)
        truth = gradients_to_normals(g.targets[..., 0], g.targets[..., 1])
        err = angular_error_deg(rec.reconstruct(presses.images[i]).normals, truth)[g.contact].mean()
        swapped = OnnxNormalReconstructor(path, output_hw_px=(240, 320),
                                          background=np.ascontiguousarray(presses.background[..., ::-1]))
        err_swapped = angular_error_deg(swapped.reconstruct(np.ascontiguousarray(presses.images[i][..., ::-1]))
                                        .normals, truth)[g.contact].mean()
        assert err < 12.0
        assert err_swapped > err + 5.0


def test_metadata_describes_the_calibration(trained, presses):
    result, path, _ = trained
    rec = OnnxNormalReconstructor(path)
    meta = rec.metadata
    assert rec.calibration_id == result.calibration_id
    assert meta["input_hw_px"] == [480, 640] and meta["mm_per_px"] == pytest.approx(0.0295)
    assert meta["calibration"]["holdout_indices"] == [2, 5] and meta["calibration"]["circle_source"] == "labels"
    assert meta["contact_mask"]["threshold_rgb_levels"] == result.contact.threshold_rgb_levels
    assert len(meta["background_stats"]["mean_rgb"]) == 3
    np.testing.assert_array_equal(rec.background, presses.background)


def test_detected_circles_skip_doubtful_presses(presses):
    # a "press" that is the background itself has no contact: detected as doubtful and skipped
    imgs = np.concatenate([presses.images[:3], presses.background[None]])
    ps = PressSet(presses.background, imgs, ("a", "b", "c", "empty"), presses.mm_per_px, presses.ball_radius_mm,
                  source="test")
    result = calibrate(ps, CalibrationConfig(**{**TINY, "epochs": 1, "holdout_every": 0}), progress=None)
    assert result.circle_source == "detected" and result.skipped_indices == [3]
    assert result.circle_fits[3].doubtful and "no contact" in result.circle_fits[3].reasons[0]


def test_too_few_presses_is_a_calibration_error(presses):
    with pytest.raises(CalibrationError, match="at least"):
        calibrate(subset(presses, [0, 1]), CalibrationConfig(**{**TINY, "holdout_every": 2}), progress=None)


def test_config_is_validated():
    with pytest.raises(ValueError):
        CalibrationConfig(hidden_sizes=())
    with pytest.raises(ValueError):
        CalibrationConfig(scales=(0,))
    with pytest.raises(ValueError):
        CalibrationConfig(epochs=0)
