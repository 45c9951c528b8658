"""`equitac make-bundle` writes a consistent bundle, and no bundle whose measured error exceeds its limit.

Real parts: Taxim renders of the simulated key (cached on disk after the first run), escnn training
(a deliberately tiny schedule), the shipped reconstructor, onnxruntime.
"""
from __future__ import annotations

import pytest

pytest.importorskip("torch", reason="make-bundle trains an estimator (train extra)")
pytest.importorskip("escnn", reason="make-bundle trains an estimator (train extra)")
pytest.importorskip("taxim", reason="make-bundle renders frames (sim extra)")

from equitac_sdk.bundle import load_bundle, read_manifest  # noqa: E402
from equitac_sdk.cli import main  # noqa: E402
from equitac_sdk.estimation import OnnxYawEstimator  # noqa: E402

TINY = ["--object", "key", "--eval-frames", "10", "--demo-frames", "2", "--epochs", "1", "--steps-per-epoch", "2"]


def test_a_tiny_model_is_refused_unless_asked_for_and_the_bundle_records_its_frames(tmp_path, capsys):
    out = tmp_path / "bundle"
    assert main(["make-bundle", "--out", str(out), *TINY]) == 1
    captured = capsys.readouterr()
    err = [line for line in captured.err.splitlines() if line.startswith("equitac make-bundle")]
    assert len(err) == 1 and "re-rendered random yaws" in err[0] and "not written" in err[0], captured.err
    assert "median confidence" in captured.out and not out.exists()
    assert main(["make-bundle", "--out", str(out), *TINY, "--write-even-if-inaccurate"]) == 0
    manifest = read_manifest(out)[1]
    est = OnnxYawEstimator(out / manifest.estimator_file)
    # the estimator's training frames are the signature's: the loader compares them
    assert [r.name for r in manifest.canonical_frames] == [r["name"] for r in est.metadata["canonical_frames"]]
    assert [r.sha256 for r in manifest.canonical_frames] == [r["sha256"] for r in est.metadata["canonical_frames"]]
    assert manifest.object_signature.trained_on == est.metadata["training_object"] == "key"
    assert manifest.training["batch_size"] == 8 and manifest.training["epochs"] == 1
    load_bundle(out)


def test_make_bundle_records_the_int8_verdict_and_ships_int8_only_if_it_passed(tmp_path):
    out = tmp_path / "bundle"
    assert main(["make-bundle", "--out", str(out), *TINY, "--write-even-if-inaccurate"]) == 0
    manifest = read_manifest(out)[1]
    q = manifest.quantization
    assert q is not None and q.check_frames == 10 and q.check_source.startswith("10 re-rendered random yaws")
    assert (manifest.estimator_int8_file is not None) == q.passed == (manifest.estimator_precision == "int8")
    assert (out / "estimator.int8.onnx").exists() == q.passed
    assert load_bundle(out).estimator.precision == manifest.estimator_precision


def test_equitac_quantize_adds_a_gated_int8_estimator_to_an_existing_bundle(tmp_path, capsys):
    from bundle_copies import fp32_bundle_copy

    src = fp32_bundle_copy(tmp_path / "fp32")
    out = tmp_path / "int8"
    assert main(["quantize", str(src), "--sim-object", "key", "--out", str(out)]) == 0  # the 100 yaws of the shipped record
    assert "passed" in capsys.readouterr().out
    manifest = read_manifest(out)[1]
    assert manifest.estimator_precision == "int8" and manifest.quantization.passed
    assert manifest.quantization.calibration_source == "5 canonical frames of key x 24 turns"
    assert read_manifest(src)[1].estimator_int8_file is None  # --out: the source bundle is unchanged
    assert load_bundle(out).estimator.precision == "int8"
    assert load_bundle(out, precision="fp32").estimator.precision == "fp32"
