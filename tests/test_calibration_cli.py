"""`equitac calibrate` and the three reconstructor benchmarks, run as a user would (in-process)."""
import json

import cv2
import numpy as np
import pytest

pytest.importorskip("torch")
pytest.importorskip("onnx")
pytest.importorskip("taxim")

from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402
from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor  # noqa: E402

FAST = ["--epochs", "2", "--hidden", "8,8", "--holdout-every", "4"]


@pytest.fixture(scope="module")
def presses():
    return load_datapack(taxim_datapack_path("gelsight"))


@pytest.fixture(scope="module")
def small_pack(presses, tmp_path_factory):
    path = tmp_path_factory.mktemp("pack") / "dataPack.npz"
    idx = [0, 7, 14, 21]
    np.savez(path, f0=presses.background[..., ::-1], imgs=presses.images[idx][..., ::-1],
             touch_center=presses.centres_xy_px[idx], touch_radius=presses.radii_px[idx])
    return path


def test_calibrate_a_folder_of_pngs(presses, tmp_path, capsys):
    folder = tmp_path / "my_sensor"
    folder.mkdir()
    for k, i in enumerate([1, 9, 17, 25]):
        cv2.imwrite(str(folder / f"press_{k}.png"), presses.images[i][..., ::-1])
    cv2.imwrite(str(folder / "background.png"), presses.background[..., ::-1])
    out = tmp_path / "mine.onnx"
    review = tmp_path / "review"
    rc = main(["calibrate", "--images", str(folder), "--ball-radius-mm", "2.0", "--mm-per-px", "0.0295",
               "--out", str(out), "--review-dir", str(review), *FAST])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "circle   4/4" in text and "epoch   2/2" in text and "held-out presses [3]" in text
    assert len(list(review.glob("circle_*.png"))) == 4
    meta = OnnxNormalReconstructor(out).metadata
    assert meta["calibration"]["circle_source"] == "detected" and meta["calibration"]["holdout_indices"] == [3]


def test_calibrate_a_data_pack(small_pack, tmp_path, capsys):
    out = tmp_path / "pack.onnx"
    rc = main(["calibrate", "--datapack", str(small_pack), "--ball-radius-mm", "2.0", "--mm-per-px", "0.0295",
               "--out", str(out), *FAST])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "labelled contact circles of 4 presses" in text and out.is_file()


def test_calibrate_reports_bad_input_without_a_traceback(tmp_path, capsys):
    rc = main(["calibrate", "--images", str(tmp_path / "missing"), "--ball-radius-mm", "2", "--mm-per-px", "0.03",
               "--out", str(tmp_path / "x.onnx")])
    assert rc == 1 and "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit):  # argparse: the ball radius is required
        main(["calibrate", "--datapack", "x.npz", "--mm-per-px", "0.03", "--out", "x.onnx"])


def test_bench_circles(small_pack, tmp_path, capsys):
    out = tmp_path / "circles.json"
    rc = main(["bench", "circles", "--datapack", str(small_pack), "--plots", str(tmp_path / "plots"),
               "--json", str(out)])
    assert rc == 0
    name = small_pack.parent.name
    s = json.loads(out.read_text())["circles"][name]
    assert s["all"]["n"] == 4 and s["all"]["centre_mean_px"] < 6 and s["all"]["radius_mean_abs_px"] < 6
    assert len(list((tmp_path / "plots" / name).glob("*.png"))) == 4
    assert "centre mean" in capsys.readouterr().out


def test_bench_normals_on_the_shipped_model(tmp_path):
    out = tmp_path / "normals.json"
    assert main(["bench", "normals", "--json", str(out), "--figure", str(tmp_path / "fig.png")]) == 0
    scores = json.loads(out.read_text())["holdout"]
    for size in ("480x640", "240x320"):
        m = scores[size]["summary"]
        assert m["presses"] == 8 and m["disc_mean_deg"] < 6.5 and m["mask_recall"] > 0.95
        assert m["radius_mean_abs_err_mm"] < 0.2 and m["depth_mean_abs_err_mm"] < 0.2
    assert cv2.imread(str(tmp_path / "fig.png")).shape[1] == 3 * 320


def test_bench_reconstructor_latency(tmp_path):
    out = tmp_path / "lat.json"
    assert main(["bench", "reconstructor-latency", "--repeats", "3", "--json", str(out)]) == 0
    rows = json.loads(out.read_text())["latency"]
    assert {(tuple(r["output_hw_px"]), r["mode"]) for r in rows} >= {((240, 320), "press (mask ROI)"),
                                                                     ((480, 640), "full-frame graph"),
                                                                     ((120, 160), "graph only, full frame")}
    assert all(r["p50_ms"] > 0 for r in rows)


def test_auto_circles_hold_out_is_scored_against_the_circles_trained_on(small_pack, tmp_path, capsys):
    out = tmp_path / "auto.onnx"
    rc = main(["calibrate", "--datapack", str(small_pack), "--ball-radius-mm", "2.0", "--mm-per-px", "0.0295",
               "--out", str(out), "--auto-circles", *FAST])
    text = capsys.readouterr().out
    assert rc == 0, text
    assert "scored against the detected circles the model was trained on" in text
    assert "per held-out press" in text and "against the data pack's own labels (not trained on)" in text
    assert "training presses cover" in text
    from equitac_sdk.calibration.holdout import holdout_circles
    from equitac_sdk.calibration.presses import load_datapack

    rec = OnnxNormalReconstructor(out)
    pack = load_datapack(small_pack, ball_radius_mm=2.0, mm_per_px=0.0295)
    idx, centres, _, source = holdout_circles(rec, pack)
    assert source == "detected"
    np.testing.assert_allclose(centres, rec.metadata["calibration"]["centres_xy_px"])
    assert holdout_circles(rec, pack, circles="labels")[3] == "labels"
