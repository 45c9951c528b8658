"""The many-robots path: several normal maps, one onnxruntime call, the same estimates as one by one.

Real parts: the shipped bundle's reconstructor and estimator, its Taxim demo frames, onnxruntime.
"""
import json

import numpy as np
import pytest

from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
from equitac_sdk.cli import main
from equitac_sdk.errors import FrameDtypeError, FrameShapeError

FRAMES = np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"]


def test_a_batch_of_normal_maps_gives_each_maps_own_estimate():
    corrector = load_bundle()
    maps = [corrector.reconstructor.reconstruct(f) for f in FRAMES[:5]]
    maps.append(corrector.reconstructor.reconstruct(FRAMES[0][:, ::-1].copy()))  # a mirrored press: another yaw
    kept = [m.normals.copy() for m in maps]
    batched = corrector.estimator.estimate_batch(maps)
    single = [corrector.estimator.estimate(m) for m in maps]
    assert len(batched) == len(maps)
    for b, s in zip(batched, single):
        assert b.alpha_t_rad == pytest.approx(s.alpha_t_rad, abs=1e-5)
        assert b.confidence == pytest.approx(s.confidence, abs=1e-5)
    assert len({round(b.alpha_t_rad, 3) for b in batched}) > 1                     # not one answer for all
    for m, k in zip(maps, kept):
        np.testing.assert_array_equal(m.normals, k)                               # inputs untouched
    with pytest.raises(FrameShapeError, match="no normal maps"):
        corrector.estimator.estimate_batch([])
    with pytest.raises(FrameDtypeError, match="item 1"):
        corrector.estimator.estimate_batch([maps[0], FRAMES[0]])


def test_bench_batch_prints_frames_per_second_and_writes_json(tmp_path, capsys):
    path = tmp_path / "batch.json"
    assert main(["bench", "batch", "--repeats", "2", "--batch-sizes", "1", "4", "--threads", "1", "2",
                 "--json", str(path)]) == 0
    assert "frames/s" in capsys.readouterr().out
    cells = json.loads(path.read_text())["cells"]
    assert [(c["threads"], c["batch"]) for c in cells] == [(1, 1), (1, 4), (2, 1), (2, 4)]
    for c in cells:
        assert c["estimator_frames_per_s"] > 0 and c["reconstruct_and_estimate_frames_per_s"] > 0
        assert c["max_batched_vs_single_diff_deg"] < 1e-3
