"""Resolution as data: a bundle reconstructs at the size its estimator was trained on, whatever the frame's size.

Real parts: the shipped bundle (reconstructor, estimator, demo frames), onnxruntime.
"""
import json
import shutil

import cv2
import numpy as np
import pytest

from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle, read_manifest, rehash_bundle
from equitac_sdk.errors import ModelMetadataError

onnx = pytest.importorskip("onnx", reason="rewriting model metadata needs the onnx package (dev extra)")

FRAMES = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]


def _bundle_with(tmp_path, trained_on_hw_px, reconstruct_hw_px):
    """A copy of the shipped bundle whose estimator says it was trained at trained_on_hw_px."""
    folder = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, folder)
    model = onnx.load(str(folder / "estimator.onnx"))
    for entry in model.metadata_props:
        if entry.key == "trained_on_hw_px":
            model.metadata_props.remove(entry)
            break
    entry = model.metadata_props.add()
    entry.key, entry.value = "trained_on_hw_px", json.dumps(list(trained_on_hw_px))
    onnx.save(model, str(folder / "estimator.onnx"))
    _, manifest = read_manifest(folder)
    rehash_bundle(folder, manifest.model_copy(update={"reconstruct_hw_px": reconstruct_hw_px}))
    return folder


def test_a_bundle_that_reconstructs_at_another_size_than_its_estimator_was_trained_on_is_refused(tmp_path):
    load_bundle(_bundle_with(tmp_path / "a", (240, 320), None))           # None: the frame size, 240x320
    load_bundle(_bundle_with(tmp_path / "b", (240, 320), (240, 320)))
    with pytest.raises(ModelMetadataError, match=r"\(240, 320\) px but the bundle reconstructs at \(120, 160\)"):
        load_bundle(_bundle_with(tmp_path / "c", (240, 320), (120, 160)))


def test_a_larger_frame_is_reconstructed_at_the_bundles_size_and_gives_the_same_estimate():
    corrector = load_bundle()
    assert corrector.provenance.runtime_reconstruct_hw_px == (240, 320)
    for frame in FRAMES[:4]:
        big = cv2.resize(frame, (640, 480), interpolation=cv2.INTER_LINEAR)
        kept = big.copy()
        small_map = corrector.reconstructor.reconstruct(frame)
        big_map = corrector.reconstructor.reconstruct(big)
        np.testing.assert_array_equal(big, kept)                            # the frame is not modified
        assert big_map.normals.shape == small_map.normals.shape == (240, 320, 3)
        a = corrector.estimator.estimate(small_map).alpha_t_rad
        b = corrector.estimator.estimate(big_map).alpha_t_rad
        assert abs(np.degrees(a - b)) < 0.5
