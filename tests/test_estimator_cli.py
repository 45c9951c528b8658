"""`equitac train-estimator`, the canonical-frame loader and `equitac bench estimator-latency`."""
import json

import numpy as np
import pytest

from equitac_sdk.cli import main
from equitac_sdk.errors import FrameShapeError, InputError
from equitac_sdk.estimation import OnnxYawEstimator
from equitac_sdk.training.canonical_frames import NpyNormalSource, load_canonical_frames
from estimator_synthetic import bump_normals, canonical_frames


def _write_frames(d, n=3, h=40, w=48):
    d.mkdir(parents=True, exist_ok=True)
    for i, f in enumerate(canonical_frames(n, h, w)):
        np.save(d / f"frame{i}.npy", f)
    return d


def test_loader_reads_npy_frames_and_labels(tmp_path):
    d = _write_frames(tmp_path / "frames")
    (d / "notes.txt").write_text("ignored")
    frames = load_canonical_frames(d)
    assert frames.names == ("frame0.npy", "frame1.npy", "frame2.npy")
    assert frames.fields.shape == (3, 40, 48, 3) and frames.fields.dtype == np.float32
    np.testing.assert_array_equal(frames.alpha_t_rad, 0.0)
    labels = tmp_path / "labels.json"
    labels.write_text(json.dumps({"frame1.npy": 0.25}))
    np.testing.assert_allclose(load_canonical_frames(d, labels).alpha_t_rad, [0.0, 0.25, 0.0])


def test_a_second_frame_source_plugs_in(tmp_path):
    class FlatFromText:  # stands in for "tactile PNG -> reconstructor -> normals"
        suffixes = (".flat",)

        def load(self, path):
            h, w = (int(v) for v in path.read_text().split())
            f = np.zeros((h, w, 3), np.float32)
            f[..., 2] = 1.0
            return f

    d = _write_frames(tmp_path / "frames", 1)
    (d / "z.flat").write_text("40 48")
    frames = load_canonical_frames(d, sources=(NpyNormalSource(), FlatFromText()))
    assert frames.names == ("frame0.npy", "z.flat")
    np.testing.assert_array_equal(frames.fields[1, ..., 2], 1.0)
    assert load_canonical_frames(d).names == ("frame0.npy",)  # default: .npy only


def test_loader_errors_say_what_is_wrong(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        load_canonical_frames(tmp_path / "nope")
    (tmp_path / "empty").mkdir()
    with pytest.raises(InputError, match="no frames"):
        load_canonical_frames(tmp_path / "empty")
    d = _write_frames(tmp_path / "f", 2)
    bad_labels = tmp_path / "l.json"
    bad_labels.write_text(json.dumps({"other.npy": 0.1}))
    with pytest.raises(InputError, match="not in"):
        load_canonical_frames(d, bad_labels)
    np.save(d / "frame9.npy", bump_normals(20, 20))
    with pytest.raises(FrameShapeError, match="different shapes"):
        load_canonical_frames(d)
    d2 = tmp_path / "g"
    d2.mkdir()
    np.save(d2 / "rgb.npy", np.full((8, 8, 3), 120.0, np.float32))
    with pytest.raises(InputError, match="unit"):
        load_canonical_frames(d2)


def test_train_estimator_command_writes_a_loadable_model(tmp_path, capsys):
    d = _write_frames(tmp_path / "frames")
    out = tmp_path / "est.onnx"
    log = tmp_path / "log.json"
    rc = main(["train-estimator", "--frames", str(d), "--out", str(out), "--preset", "fast", "--seed", "3",
               "--epochs", "1", "--steps-per-epoch", "2", "--batch-size", "2", "--object", "bumps",
               "--log", str(log)])
    assert rc == 0
    text = capsys.readouterr().out
    assert "epoch 1/1" in text and "wrote" in text
    est = OnnxYawEstimator(out)
    assert est.metadata["preset"] == "fast" and est.metadata["training_object"] == "bumps"
    assert est.metadata["trained_on_hw_px"] == [40, 48]   # the size of its normal maps: a bundle must match it
    assert json.loads(log.read_text())["config"]["seed"] == 3


def test_train_estimator_command_reports_bad_options(tmp_path, capsys):
    d = _write_frames(tmp_path / "frames", 1)
    assert main(["train-estimator", "--frames", str(d), "--out", str(tmp_path / "e.onnx"), "--preset", "huge"]) == 1
    assert "unknown estimator preset" in capsys.readouterr().err
    assert main(["train-estimator", "--frames", str(tmp_path / "x"), "--out", str(tmp_path / "e.onnx")]) == 1


def test_latency_bench_prints_and_writes_json(tmp_path, capsys):
    path = tmp_path / "lat.json"
    assert main(["bench", "estimator-latency", "--presets", "fast", "--repeats", "3", "--eager-repeats", "1",
                 "--json", str(path)]) == 0
    assert "yaw estimator latency" in capsys.readouterr().out
    row = json.loads(path.read_text())["presets"][0]
    assert row["preset"] == "fast" and row["ort_net"]["n"] == 3
    assert row["ort_net"]["p50_ms"] > 0 and row["eager_over_ort_p50"] > 0
