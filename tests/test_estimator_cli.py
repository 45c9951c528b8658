"""`equitac train-estimator`, the canonical-frame loader and `equitac bench estimator-latency`."""
import json
from pathlib import Path

import numpy as np
import pytest

from equitac_sdk.cli import main
from equitac_sdk.errors import CanonicalFrameError, FrameShapeError, InputError, NoContactFrameError
from equitac_sdk.estimation import OnnxYawEstimator
from equitac_sdk.training.canonical_frames import (NpyNormalSource, check_canonical_frames, load_canonical_frames,
                                                   runtime_contact_limits)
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


TINY = ["--epochs", "1", "--steps-per-epoch", "2", "--batch-size", "2"]  # a deliberately untrained model


def test_train_estimator_command_writes_a_loadable_model(tmp_path, capsys):
    d = _write_frames(tmp_path / "frames")
    out = tmp_path / "est.onnx"
    log = tmp_path / "log.json"
    rc = main(["train-estimator", "--frames", str(d), "--out", str(out), "--preset", "fast", "--seed", "3", *TINY,
               "--object", "bumps", "--log", str(log), "--write-even-if-inaccurate"])
    assert rc == 0
    text = capsys.readouterr().out
    assert "epoch 1/1" in text and "wrote" in text
    est = OnnxYawEstimator(out)
    assert est.metadata["preset"] == "fast" and est.metadata["training_object"] == "bumps"
    assert est.metadata["trained_on_hw_px"] == [40, 48]   # the size of its normal maps: a bundle must match it
    # the frames it was given (a bundle's canonical frames must be these), the one held out and the check
    assert [r["name"] for r in est.metadata["canonical_frames"]] == ["frame0.npy", "frame1.npy", "frame2.npy"]
    assert est.metadata["holdout_frames"] == ["frame2.npy"] and est.metadata["check"]["measured"] == "held_out"
    logged = json.loads(log.read_text())
    assert logged["config"]["seed"] == 3 and logged["holdout_frames"] == [2] and logged["n_frames"] == 2


def test_the_self_check_says_what_it_measured_and_gates_the_model(tmp_path, capsys):
    """3+ frames: the last is held out and scored turned; an inaccurate model is not written without the flag."""
    d = _write_frames(tmp_path / "frames")
    out = tmp_path / "est.onnx"
    rc = main(["train-estimator", "--frames", str(d), "--out", str(out), *TINY, "--max-check-error-deg", "0.001"])
    captured = capsys.readouterr()
    assert rc == 1 and not out.exists()
    assert "self-check on held-out frames ['frame2.npy'] (not trained on), each turned to 16 angles 22.5 deg apart " \
           "from 7.5 deg" in captured.out, captured.out
    assert "self-consistency, not a test: the 2 training frames" in captured.out
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and "exceeds --max-check-error-deg 0.001" in err[0] and "not written" in err[0], err
    rc = main(["train-estimator", "--frames", str(d), "--out", str(out), *TINY, "--max-check-error-deg", "0.001",
               "--write-even-if-inaccurate", "--holdout-frames", "0"])
    text = capsys.readouterr().out
    assert rc == 0 and out.is_file()
    assert "self-check on the 3 training frames only (--holdout-frames 0: no frame held out)" in text, text
    assert "written anyway (--write-even-if-inaccurate)" in text
    assert OnnxYawEstimator(out).metadata["check"]["written_even_if_inaccurate"] is True
    two = _write_frames(tmp_path / "two", 2)
    assert main(["train-estimator", "--frames", str(two), "--out", str(tmp_path / "e2.onnx"), *TINY,
                 "--write-even-if-inaccurate"]) == 0
    assert "training frames only (fewer than 3 frames: no frame held out)" in capsys.readouterr().out
    assert main(["train-estimator", "--frames", str(two), "--out", str(tmp_path / "e3.onnx"), *TINY,
                 "--holdout-frames", "2"]) == 1
    assert "--holdout-frames 2 with 2 frames" in capsys.readouterr().err


def _npy_with_contact(path, fraction, h=40, w=48):
    """A normal map whose first `fraction` of pixels (row-major) are tilted: contact on that share of the pad."""
    n = np.zeros((h, w, 3), np.float32)
    n[..., 2] = 1.0
    k = int(round(fraction * h * w))
    flat = n.reshape(-1, 3)
    flat[:k] = (0.2, 0.1, np.sqrt(1 - 0.05))
    np.save(path, n)


def test_frames_the_runtime_would_refuse_are_refused_before_training(tmp_path, capsys):
    lo, hi = runtime_contact_limits()
    assert (lo, hi) == (0.005, 0.6)  # CorrectorConfig().min_contact_fraction; the whole-pad guard's 60 %
    d = _write_frames(tmp_path / "light", 2)
    _npy_with_contact(d / "frame9.npy", 0.003)  # a light press: 0.3 % of the pad
    out = tmp_path / "e.onnx"
    assert main(["train-estimator", "--frames", str(d), "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not out.exists()
    assert "1 of 3 canonical frames have no contact by the runtime's rule" in err[0]
    assert "light/frame9.npy: contact on 0.31% of the pad" in err[0] and "no_contact" in err[0], err
    d2 = _write_frames(tmp_path / "flooded", 2)
    _npy_with_contact(d2 / "frame9.npy", 0.8)
    assert main(["train-estimator", "--frames", str(d2), "--out", str(out)]) == 1
    assert "implausible contact" in capsys.readouterr().err
    frames = load_canonical_frames(d2)
    with pytest.raises(CanonicalFrameError, match="frame9.npy: contact on 80.0% of the pad"):
        check_canonical_frames(frames.names, frames.fields, frames.contact_fractions, frames.contact_rules)
    d3 = _write_frames(tmp_path / "twice", 2)
    np.save(d3 / "frame1_copy.npy", np.load(d3 / "frame1.npy"))
    assert main(["train-estimator", "--frames", str(d3), "--out", str(out)]) == 1
    assert "frame1.npy and" in capsys.readouterr().err and not out.exists()
    d4 = _write_frames(tmp_path / "close", 2)
    _npy_with_contact(d4 / "frame9.npy", 0.0075)  # accepted, with a note: a lighter press will be refused
    frames = load_canonical_frames(d4)
    notes = check_canonical_frames(frames.names, frames.fields, frames.contact_fractions, frames.contact_rules)
    assert len(notes) == 1 and "frame9.npy: contact on 0.73%" in notes[0]


def _noisy(rgb, rng, std=1.5):
    return np.clip(rgb.astype(np.float64) + rng.normal(0, std, rgb.shape), 0, 255).astype(np.uint8)


def test_a_background_captured_with_the_object_pressed_gives_flat_frames_and_no_model(tmp_path, capsys):
    """The new user's trap: background = the object pressed, so every frame minus background is flat."""
    import cv2

    from equitac_sdk.bundle import DEFAULT_BUNDLE
    from equitac_sdk.training.estimator_config import EstimatorTrainConfig
    from equitac_sdk.training.train_estimator import train_estimator

    pressed = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][0]  # a simulated key, pressed
    rng = np.random.default_rng(0)
    d = tmp_path / "frames"
    d.mkdir()
    cv2.imwrite(str(d / "background.png"), _noisy(pressed, rng)[..., ::-1])  # "nothing on the gel", it was not
    for k in range(3):
        cv2.imwrite(str(d / f"canonical_{k:02d}.png"), _noisy(pressed, rng)[..., ::-1])
    out = tmp_path / "est.onnx"
    assert main(["train-estimator", "--frames", str(d), "--out", str(out), "--object", "key"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not out.exists(), err
    assert "3 of 3 canonical frames have no contact" in err[0]
    assert "canonical_00.png: contact on 0.00% of the pad (the reconstructor's contact mask)" in err[0]
    assert "background was probably captured with the object already pressed" in err[0]
    # the Python API refuses the same flat normal maps (no contact mask needed: every normal is (0, 0, 1))
    flat = np.zeros((3, 40, 48, 3), np.float32)
    flat[..., 2] = 1.0
    with pytest.raises(NoContactFrameError, match="3 of 3 frames .* are flat"):
        train_estimator(flat, np.zeros(3), EstimatorTrainConfig(epochs=1, steps_per_epoch=1), progress=None)


def test_train_estimator_int8_writes_a_gated_copy_or_says_why_not(tmp_path, capsys):
    pytest.importorskip("onnx", reason="quantization writes ONNX with the onnx package")
    d = _write_frames(tmp_path / "frames")
    out = tmp_path / "est.onnx"
    assert main(["train-estimator", "--frames", str(d), "--out", str(out), *TINY, "--write-even-if-inaccurate",
                 "--int8"]) == 0
    text = capsys.readouterr().out
    int8 = tmp_path / "est.int8.onnx"
    line = [ln for ln in text.splitlines() if ln.startswith("[int8]")]
    assert len(line) == 1 and "1 held-out canonical frames x 16 other turns" in line[0], text
    if "passed" in line[0]:
        est = OnnxYawEstimator(int8)
        assert est.precision == "int8" and json.loads(json.dumps(est.metadata["quantization"]))["passed"]
        assert f"wrote {int8} (int8" in text
    else:  # a one-epoch model may not quantize within the gate: then no file, and the reason printed
        assert not int8.exists() and "no int8 copy: the accuracy gate refused it" in text
