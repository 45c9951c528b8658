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
from bundle_copies import fp32_bundle_copy

onnx = pytest.importorskip("onnx", reason="rewriting model metadata needs the onnx package (dev extra)")

FRAMES = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]


def _bundle_with(tmp_path, trained_on_hw_px, reconstruct_hw_px):
    """A copy of the shipped bundle whose estimator says it was trained at trained_on_hw_px."""
    folder = fp32_bundle_copy(tmp_path / "bundle")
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


def _set_estimator_metadata(path, **values):
    """Rewrite an estimator file's metadata keys (JSON values), as another valid export would carry them."""
    model = onnx.load(str(path))
    for key, value in values.items():
        for entry in list(model.metadata_props):
            if entry.key == key:
                model.metadata_props.remove(entry)
        entry = model.metadata_props.add()
        entry.key, entry.value = key, json.dumps(value)
    onnx.save(model, str(path))


def _copy(tmp_path, **estimator_metadata):
    folder = fp32_bundle_copy(tmp_path / "bundle")
    if estimator_metadata:
        _set_estimator_metadata(folder / "estimator.onnx", **estimator_metadata)
    return folder


def test_an_estimator_of_another_object_swapped_in_with_its_hash_is_refused(tmp_path):
    """The key's signature would pass key frames to a brush estimator: the bundle must not load."""
    folder = _copy(tmp_path, training_object="brush")
    rehash_bundle(folder, read_manifest(folder)[1])  # the hash edited to match: the file check passes
    with pytest.raises(ModelMetadataError, match=r"trained on 'brush' \(its ONNX metadata training_object\) but the "
                                                 r"bundle's object signature is of 'key'"):
        load_bundle(folder)


def test_the_canonical_frames_of_signature_and_estimator_must_agree(tmp_path):
    from equitac_sdk.bundle_format import CanonicalFrameRecord

    rec = [{"name": f"k{i}.png", "sha256": f"{i:064x}"} for i in range(5)]
    folder = _copy(tmp_path, canonical_frames=rec)
    _, manifest = read_manifest(folder)
    same = tuple(CanonicalFrameRecord(**r) for r in rec)
    rehash_bundle(folder, manifest.model_copy(update={"canonical_frames": same}))
    load_bundle(folder)  # the same five frames: loads
    other = same[:4] + (CanonicalFrameRecord(name="other.png", sha256="f" * 64),)
    rehash_bundle(folder, manifest.model_copy(update={"canonical_frames": other}))
    with pytest.raises(ModelMetadataError, match=r"not trained on: \['other.png'\]; trained on but not in the "
                                                 r"signature: \['k4.png'\]"):
        load_bundle(folder)
    rehash_bundle(folder, manifest.model_copy(update={"canonical_frames": same[:2]}))
    with pytest.raises(ModelMetadataError, match="fitted on 5 maps .* lists 2 canonical_frames"):
        load_bundle(folder)


def test_write_bundle_refuses_parts_that_disagree_and_writes_nothing(tmp_path):
    from equitac_sdk.bundle import write_bundle

    est = tmp_path / "brush.onnx"
    shutil.copyfile(DEFAULT_BUNDLE / "estimator.onnx", est)
    _set_estimator_metadata(est, training_object="brush")
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    with pytest.raises(ModelMetadataError, match="disagree about the object"):
        write_bundle(tmp_path / "out", manifest.model_copy(update={"files": {}}),
                     DEFAULT_BUNDLE / "reconstructor.onnx", est)
    assert not (tmp_path / "out").exists()


def test_a_contact_threshold_other_than_the_estimators_is_refused(tmp_path):
    folder = _copy(tmp_path, contact_threshold_rgb_levels=23.0)  # the bundle masks at 12 (its contact_mask)
    rehash_bundle(folder, read_manifest(folder)[1])
    with pytest.raises(ModelMetadataError, match="masked at 23 RGB levels .* the bundle masks at 12"):
        load_bundle(folder)


@pytest.mark.parametrize("field, value, message", [
    ("reconstruct_hw_px", [30000, 40000], r"at most 4 x frame_hw_px \(240, 320\) = \(960, 1280\) px"),
    ("reconstruct_hw_px", [8, 8], "at least 16 px"),
    ("frame_hw_px", [30000, 40000], "at most 4096 px"),
])
def test_sizes_in_the_manifest_are_bounded(tmp_path, field, value, message):
    """[30000, 40000] loaded and the first correct() raised MemoryError: now the manifest is refused."""
    folder = tmp_path / "bundle"
    shutil.copytree(DEFAULT_BUNDLE, folder)
    raw = json.loads((folder / "bundle.json").read_text())
    raw[field] = value
    (folder / "bundle.json").write_text(json.dumps(raw))
    with pytest.raises(ModelMetadataError, match=message):
        read_manifest(folder)
    if field == "reconstruct_hw_px":  # the bound itself is a manifest (the estimator's size check is later)
        raw[field] = [960, 1280]
        (folder / "bundle.json").write_text(json.dumps(raw))
        assert read_manifest(folder)[1].runtime_reconstruct_hw_px == (960, 1280)
