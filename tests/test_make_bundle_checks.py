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
