"""A real GelSight Mini: the authors' gs_sdk calibration imported as an ONNX reconstructor, on their real frames."""
from pathlib import Path

import cv2
import numpy as np
import pytest

from equitac_sdk.calibration.gs_sdk import fold_gs_sdk_input, import_gs_sdk, read_gs_sdk_state_dict
from equitac_sdk.calibration.gs_sdk_reference import gs_sdk_features, gs_sdk_mlp, gs_sdk_sensor_normals
from equitac_sdk.cli import main
from equitac_sdk.cli.import_gs_sdk import frame_report
from equitac_sdk.errors import ConfigError, ModelFileError
from equitac_sdk.reconstruction import ContactMaskConfig, OnnxNormalReconstructor, SensorModel
from equitac_sdk.reconstruction.gradients import angular_error_deg
from equitac_sdk.reconstruction.onnx_reconstructor import FEATURES_ABSOLUTE
from equitac_sdk.reconstruction.resolution import normalised_pixel_coordinates

DATA = Path(__file__).resolve().parent / "data" / "gelsight_mini"
FRAMES = ("000000.png", "000003.png", "000005.png")
SHIPPED_ONNX = DATA / "reconstructor_gelsight_mini.onnx"


def bgr(name):
    return cv2.imread(str(DATA / name), cv2.IMREAD_COLOR)


def rgb(name):
    return np.ascontiguousarray(bgr(name)[..., ::-1])


@pytest.fixture(scope="module")
def state():
    return read_gs_sdk_state_dict(DATA / "nnmodel.pth")


@pytest.fixture(scope="module")
def imported(tmp_path_factory):
    return import_gs_sdk(DATA / "nnmodel.pth", rgb("background.png"), 0.0634,
                         tmp_path_factory.mktemp("gs") / "mini.onnx")


def test_the_shipped_data_carries_its_licence_and_attribution():
    assert "MIT License" in (DATA / "LICENSE").read_text() and "Yizhe Zhu" in (DATA / "LICENSE").read_text()
    assert "yizhezhu0925/EquiTac" in (DATA / "README.md").read_text()


def test_folding_gs_sdk_input_scaling_into_the_first_layer_is_exact(state):
    h, w = 240, 320
    img = rgb("000000.png")
    u, v = normalised_pixel_coordinates((h, w))
    sdk = np.concatenate([img.astype(np.float64), u[..., None], v[..., None]], axis=2)
    w1, b1 = fold_gs_sdk_input(state["fc1.weight"], state["fc1.bias"], (h, w))
    gs = gs_sdk_features(img[..., ::-1])
    np.testing.assert_allclose(sdk @ w1.T + b1, gs @ state["fc1.weight"].T + state["fc1.bias"], atol=1e-6, rtol=0)  # U, V are float32


def test_import_agrees_with_an_independent_numpy_evaluation_on_the_real_frames(imported, state):
    rec = OnnxNormalReconstructor(imported, contact_config=ContactMaskConfig(flatten_outside=False))
    assert rec.features == FEATURES_ABSOLUTE and rec.input_hw_px == (240, 320) and rec.mm_per_px == 0.0634
    for name in FRAMES:
        err = angular_error_deg(rec.reconstruct(rgb(name)).normals,
                                gs_sdk_sensor_normals(state, bgr(name), bgr("background.png")))
        assert err.max() < 0.1, name


def test_the_stick_lying_across_the_pad_comes_out_horizontal():
    rec = OnnxNormalReconstructor(SHIPPED_ONNX)
    for name in FRAMES:
        r = frame_report(rec.reconstruct(rgb(name)))
        assert 0.1 < r["contact_fraction"] < 0.35, name
        assert abs(r["object_axis_deg"]) < 10.0, name  # the stick: horizontal
        assert abs(abs(r["normal_axis_deg"]) - 90.0) < 10.0, name  # its normals: across it
        assert abs(r["mask_axis_deg"]) < 5.0 and r["mask_elongation"] > 0.6, name
        assert 8.0 < r["tilt_mean_deg"] < 16.0, name


def test_a_press_tilts_the_gel_outwards_as_in_the_sdk_convention(state):
    # the SDK's convention (calibration.sphere): a press is a cap towards the camera, its normals point away
    # from the contact's middle line; gs_sdk's own gradients have the other sign (a dent).
    rec = OnnxNormalReconstructor(SHIPPED_ONNX)
    nm = rec.reconstruct(rgb("000000.png"))
    rows = np.nonzero(nm.contact_mask)[0]
    middle = rows.mean()
    above = nm.contact_mask & (np.arange(240)[:, None] < middle - 5)
    below = nm.contact_mask & (np.arange(240)[:, None] > middle + 5)
    assert nm.normals[..., 1][above].mean() > 0.05 and nm.normals[..., 1][below].mean() < -0.05


def test_the_shipped_onnx_is_what_the_import_writes(imported):
    a, b = OnnxNormalReconstructor(SHIPPED_ONNX), OnnxNormalReconstructor(imported)
    for name in FRAMES:
        np.testing.assert_allclose(a.reconstruct(rgb(name)).normals, b.reconstruct(rgb(name)).normals, atol=1e-6)
    assert a.calibration_id == b.calibration_id


def test_a_coarser_output_still_matches_the_downsampled_full_resolution_normals():
    rec_full = OnnxNormalReconstructor(SHIPPED_ONNX, contact_config=ContactMaskConfig(flatten_outside=False))
    rec_half = OnnxNormalReconstructor(SHIPPED_ONNX, output_hw_px=(120, 160),
                                       contact_config=ContactMaskConfig(flatten_outside=False))
    full = rec_full.reconstruct(rgb("000003.png")).normals
    half = rec_half.reconstruct(rgb("000003.png")).normals
    pooled = cv2.resize(full, (160, 120), interpolation=cv2.INTER_AREA)
    assert np.median(angular_error_deg(half, pooled)) < 1.0


def test_the_mini_preset_and_a_wrong_sensor_at_load_time():
    mini = SensorModel.gelsight_mini()
    assert mini.frame_hw_px == (240, 320) and mini.mm_per_px == 0.0634
    raw = np.zeros((2464, 3280, 3), np.uint8)
    assert mini.to_rgb(raw).shape == (240, 320, 3)  # the native 1.3312 stream is cropped to 4:3, not refused
    OnnxNormalReconstructor(SHIPPED_ONNX, sensor=mini)
    OnnxNormalReconstructor(SHIPPED_ONNX, sensor=SensorModel.gelsight_mini_processed())
    with pytest.raises(ConfigError, match="mm/px"):
        OnnxNormalReconstructor(SHIPPED_ONNX, sensor=SensorModel.digit())
    with pytest.raises(ConfigError, match="aspect"):
        OnnxNormalReconstructor(SHIPPED_ONNX, sensor=SensorModel(resolution_hw_px=(240, 240), mm_per_px=0.0634))


def test_import_refuses_a_file_that_is_not_a_gs_sdk_model(tmp_path):
    torch = pytest.importorskip("torch")
    bad = tmp_path / "other.pth"
    torch.save({"fc1.weight": torch.zeros(32, 4), "fc1.bias": torch.zeros(32)}, bad)
    with pytest.raises(ModelFileError, match="fc1"):
        read_gs_sdk_state_dict(bad)
    (tmp_path / "junk.pth").write_bytes(b"not a model")
    with pytest.raises(ModelFileError, match="state_dict"):
        read_gs_sdk_state_dict(tmp_path / "junk.pth")


def test_import_command_prints_agreement_and_axes_and_writes_the_figure(tmp_path, capsys):
    out, fig = tmp_path / "R.onnx", tmp_path / "import.png"
    rc = main(["import-gs-sdk", str(DATA / "nnmodel.pth"), "--background", str(DATA / "background.png"),
               "--mm-per-px", "0.0634", "--out", str(out), "--frames", *[str(DATA / f) for f in FRAMES],
               "--figure", str(fig), "--sensor-preset", "gelsight_mini"])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "agreement with the independent numpy evaluation" in text and text.count("object axis") == 3
    img = cv2.imread(str(fig))
    assert img.shape == (3 * 240, 3 * 320, 3)
    assert OnnxNormalReconstructor(out).metadata["sensor"]["name"] == "GelSight Mini"
