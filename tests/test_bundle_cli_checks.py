"""`equitac bundle` writes only a bundle that works: its parts agree and its corrector applies every canonical frame.

Real parts: the shipped bundle's reconstructor and estimator (trained on the simulated key), and the key rendered
at its canonical yaw as that estimator's training frames were (sim.dataset.canonical_set, with the renderer's
background), written as PNG the way `equitac capture --frames` writes canonical frames.
"""
from __future__ import annotations

import json
import shutil
import warnings

import cv2
import numpy as np
import pytest

from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle, read_manifest
from equitac_sdk.cli import main

@pytest.fixture
def canon(tmp_path):
    pytest.importorskip("taxim")
    from equitac_sdk.sim.dataset import canonical_set

    canonical = canonical_set("key", n_frames=3, progress=False)  # (3, 240, 320, 3) uint8 RGB at yaw 0
    d = tmp_path / "canon"
    d.mkdir()
    for k, rgb in enumerate(canonical.frames):
        cv2.imwrite(str(d / f"frame_{k:03d}.png"), np.ascontiguousarray(rgb[..., ::-1]))
    cv2.imwrite(str(d / "background.png"), np.ascontiguousarray(canonical.background[..., ::-1]))
    return d


def bundle_args(canon, out, estimator=DEFAULT_BUNDLE / "estimator.onnx", *extra):
    """`equitac bundle` argv; canon None: no --canonical (the shipped background then)."""
    background = (canon if canon is not None else DEFAULT_BUNDLE) / "background.png"
    args = ["bundle", "--reconstructor", str(DEFAULT_BUNDLE / "reconstructor.onnx"), "--estimator", str(estimator),
            "--background", str(background), "--out", str(out)]
    return args + (["--canonical", str(canon)] if canon is not None else []) + list(extra)


def test_a_consistent_bundle_is_written_and_records_its_canonical_frames(canon, tmp_path, capsys):
    out = tmp_path / "b"
    assert main(bundle_args(canon, out, DEFAULT_BUNDLE / "estimator.onnx", "--name", "my_key")) == 0
    text = capsys.readouterr().out
    assert "all 3 canonical frames applied by its corrector" in text and text.count(": applied, alpha_t") == 3, text
    m = read_manifest(out)[1]
    assert m.name == "my_key" and m.object_signature.trained_on == "key"  # the object is the estimator's
    assert [r.name for r in m.canonical_frames] == ["frame_000.png", "frame_001.png", "frame_002.png"]
    assert not any(p.name.startswith(".b.") for p in tmp_path.iterdir())  # the staging folder is gone
    load_bundle(out)


def test_canonical_frames_its_own_corrector_refuses_stop_the_command(canon, tmp_path, capsys):
    out = tmp_path / "b"
    assert main(bundle_args(canon, out, DEFAULT_BUNDLE / "estimator.onnx", "--signature-threshold", "0.01")) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and not out.exists(), err
    assert "canonical frames are not applied by this bundle's own corrector" in err[0]
    assert "frame_000.png: unknown_object" in err[0] and "not written" in err[0], err
    shutil.copy(canon / "background.png", canon / "frame_009.png")  # a "press" with nothing on the gel
    assert main(bundle_args(canon, out)) == 1
    err = capsys.readouterr().err
    assert "frame_009.png: contact on 0.00% of the pad" in err and "no_contact" in err and not out.exists(), err


def test_without_canonical_frames_one_line_says_there_is_no_guard(canon, tmp_path, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no raw UserWarning with a source path any more
        assert main(bundle_args(None, tmp_path / "b")) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["warning: no --canonical frames: the bundle has no unknown-object guard and will correct for any "
                   "object (give --canonical DIR, the frames the estimator was trained on)"], err
    assert read_manifest(tmp_path / "b")[1].object_signature is None


def test_npy_normal_maps_are_explained_not_silently_missing(tmp_path, capsys):
    d = tmp_path / "npy"
    d.mkdir()
    flat = np.zeros((240, 320, 3), np.float32)
    flat[..., 2] = 1.0
    np.save(d / "canonical_00.npy", flat)
    shutil.copy(DEFAULT_BUNDLE / "background.png", d / "background.png")
    assert main(bundle_args(d, tmp_path / "b")) == 1
    err = capsys.readouterr().err
    assert ".npy normal maps (canonical_00.npy) and no .png frames" in err and "PNG" in err, err


def test_frames_other_than_the_estimators_training_frames_are_refused(canon, tmp_path, capsys):
    onnx = pytest.importorskip("onnx", reason="rewriting model metadata needs the onnx package (dev extra)")
    est = tmp_path / "key.onnx"
    model = onnx.load(str(DEFAULT_BUNDLE / "estimator.onnx"))
    entry = model.metadata_props.add()  # what train-estimator records: the frames it was given
    entry.key = "canonical_frames"
    entry.value = json.dumps([{"name": f"frame_{k:03d}.png", "sha256": f"{k:064x}"} for k in range(3)])
    onnx.save(model, str(est))
    out = tmp_path / "b"
    assert main(bundle_args(canon, out, est)) == 1
    err = capsys.readouterr().err
    assert "disagree about the canonical frames" in err and "not trained on: ['frame_000.png'" in err, err
    assert not out.exists()
