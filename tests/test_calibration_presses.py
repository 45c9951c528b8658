"""Loading presses (data packs, PNG folders), the sensor model, and contact-circle detection on real presses."""
import cv2
import numpy as np
import pytest

pytest.importorskip("taxim")

from equitac_sdk.calibration.circles import detect_contact_circle, review_image, save_review_images  # noqa: E402
from equitac_sdk.calibration.presses import (PressSet, load_datapack, load_press_folder,  # noqa: E402
                                             taxim_datapack_path)
from equitac_sdk.errors import CalibrationError, ConfigError, FrameShapeError  # noqa: E402
from equitac_sdk.reconstruction.sensor import CropPx, SensorModel  # noqa: E402


@pytest.fixture(scope="module")
def presses():
    return load_datapack(taxim_datapack_path("gelsight"))


def test_datapack_is_converted_from_bgr_once(presses):
    raw = np.load(presses.source)
    np.testing.assert_array_equal(presses.background, raw["f0"][..., ::-1])
    np.testing.assert_array_equal(presses.images[7], raw["imgs"][7][..., ::-1])
    assert len(presses) == 48 and presses.hw_px == (480, 640) and presses.has_labels
    assert presses.ball_radius_px == pytest.approx(2.0 / 0.0295)
    same = load_datapack(presses.source, colour_order="RGB")
    np.testing.assert_array_equal(same.background, raw["f0"])


def test_datapack_errors(tmp_path):
    with pytest.raises(CalibrationError, match="does not exist"):
        load_datapack(tmp_path / "none.npz")
    np.savez(tmp_path / "bad.npz", f0=np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(CalibrationError, match="lacks"):
        load_datapack(tmp_path / "bad.npz")
    np.savez(tmp_path / "shape.npz", f0=np.zeros((4, 4, 3), np.uint8), imgs=np.zeros((2, 5, 4, 3), np.uint8))
    with pytest.raises(CalibrationError, match="expected"):
        load_datapack(tmp_path / "shape.npz")
    with pytest.raises(CalibrationError, match="colour_order"):
        load_datapack(taxim_datapack_path("gelsight"), colour_order="GRB")


def test_png_folder_round_trip_and_errors(presses, tmp_path):
    for i in range(2):
        cv2.imwrite(str(tmp_path / f"press_{i}.png"), presses.images[i][..., ::-1])
    cv2.imwrite(str(tmp_path / "background.png"), presses.background[..., ::-1])
    ps = load_press_folder(tmp_path, ball_radius_mm=2.0, mm_per_px=0.0295)
    assert ps.names == ("press_0.png", "press_1.png") and not ps.has_labels
    np.testing.assert_array_equal(ps.images[1], presses.images[1])
    np.testing.assert_array_equal(ps.background, presses.background)
    crop = SensorModel(resolution_hw_px=(480, 640), crop=CropPx(top_px=0, left_px=0, height_px=240, width_px=320),
                       mm_per_px=0.0295)
    assert load_press_folder(tmp_path, ball_radius_mm=2.0, mm_per_px=0.0295, sensor=crop).hw_px == (240, 320)
    with pytest.raises(CalibrationError, match="background"):
        load_press_folder(tmp_path, ball_radius_mm=2.0, mm_per_px=0.0295, background="missing.png")
    with pytest.raises(CalibrationError, match="does not exist"):
        load_press_folder(tmp_path / "nowhere", ball_radius_mm=2.0, mm_per_px=0.0295)
    cv2.imwrite(str(tmp_path / "press_9.png"), presses.images[0][:100, :100, ::-1])
    with pytest.raises(FrameShapeError, match="like the background"):
        load_press_folder(tmp_path, ball_radius_mm=2.0, mm_per_px=0.0295)
    with pytest.raises(CalibrationError, match="> 0"):
        PressSet(presses.background, presses.images[:1], ("a",), 0.0, 2.0)


def test_sensor_model_converts_bgr_and_crops():
    frame = np.random.default_rng(0).integers(0, 255, (10, 12, 3), dtype=np.uint8)
    s = SensorModel(resolution_hw_px=(10, 12), crop=CropPx(top_px=2, left_px=3, height_px=6, width_px=8),
                    mm_per_px=0.05, colour_order="BGR")
    out = s.to_rgb(frame)
    np.testing.assert_array_equal(out, frame[2:8, 3:11, ::-1])
    assert out.flags.c_contiguous and s.frame_hw_px == (6, 8)
    rgb = SensorModel(resolution_hw_px=(10, 12), mm_per_px=0.05)
    assert rgb.to_rgb(frame) is not frame and np.array_equal(rgb.to_rgb(frame), frame)
    with pytest.raises(FrameShapeError, match="expects"):
        s.to_rgb(np.zeros((12, 10, 3), np.uint8))
    with pytest.raises(ValueError, match="does not fit"):
        SensorModel(resolution_hw_px=(10, 12), crop=CropPx(top_px=5, left_px=0, height_px=6, width_px=8),
                    mm_per_px=0.05)
    with pytest.raises(ValueError):
        SensorModel(resolution_hw_px=(10, 12), mm_per_px=0.05, colour_order="GBR")


def test_sensor_model_json_file(tmp_path):
    p = tmp_path / "sensor.json"
    p.write_text(SensorModel(resolution_hw_px=(240, 320), mm_per_px=0.059, colour_order="BGR").model_dump_json())
    assert SensorModel.from_json_file(p).colour_order == "BGR"
    p.write_text('{"resolution_hw_px": [240, 320]}')
    with pytest.raises(ConfigError, match="mm_per_px"):
        SensorModel.from_json_file(p)


@pytest.mark.parametrize("i", [0, 13, 26, 39])
def test_detected_circles_agree_with_the_labels(presses, i):
    fit = detect_contact_circle(presses.images[i], presses.background, presses.ball_radius_px)
    assert not fit.doubtful, fit.reasons
    assert np.hypot(*(np.array(fit.centre_xy_px) - presses.centres_xy_px[i])) < 6.0
    assert abs(fit.radius_px - presses.radii_px[i]) < 6.0


def test_no_contact_and_implausible_fits_are_flagged(presses):
    empty = detect_contact_circle(presses.background, presses.background, presses.ball_radius_px)
    assert empty.doubtful and "no contact" in empty.reasons[0]
    # the same press read as if the ball were half as large: the contact cannot be a cap of it
    small_ball = detect_contact_circle(presses.images[0], presses.background, presses.ball_radius_px / 2)
    assert small_ball.doubtful and any("plausible" in r for r in small_ball.reasons)


def test_review_plots(presses, tmp_path):
    fit = detect_contact_circle(presses.images[0], presses.background, presses.ball_radius_px)
    img = review_image(presses.images[0], fit, (tuple(presses.centres_xy_px[0]), presses.radii_px[0]), "t")
    assert img.shape == presses.images[0].shape and img.dtype == np.uint8
    assert not np.array_equal(img, presses.images[0])
    sub = PressSet(presses.background, presses.images[:2], presses.names[:2], presses.mm_per_px,
                   presses.ball_radius_mm, presses.centres_xy_px[:2], presses.radii_px[:2])
    paths = save_review_images(tmp_path, sub, [fit, fit])
    assert [p.name for p in paths] == ["circle_00.png", "circle_01.png"]
    assert cv2.imread(str(paths[1])).shape == (480, 640, 3)
