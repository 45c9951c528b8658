"""The per-frame memo of the tactile stages changes no result, only skips repeated work (real ONNX stages)."""
from __future__ import annotations

import numpy as np

from equitac_sdk import ActionChunk, TactileCorrector, TactileFrame
from equitac_sdk.bundle import DEFAULT_BUNDLE
from equitac_sdk.correction.frame_memo import MemoEstimator, MemoReconstructor, memoize_stages


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def _frames():
    return np.load(DEFAULT_BUNDLE / "demo_frames.npz")["frames"][:2]


def test_same_results_as_without_memo_over_a_call_sequence():
    frames = _frames()
    chunk = ActionChunk.from_matrices(np.repeat(np.eye(4)[None], 3, axis=0))
    clocks = Clock(), Clock()
    plain = TactileCorrector.from_bundle(clock=clocks[0])
    memo = memoize_stages(TactileCorrector.from_bundle(clock=clocks[1]))
    # a 50 Hz control loop over a 25 Hz sensor: every frame is seen twice, then a new one comes
    sequence = [0, 0, 1, 1, 0, 0, 1]
    for k, i in enumerate(sequence):
        for c in clocks:
            c.t = 0.02 * k
        stamp = 0.04 * (k // 2)
        a = plain.correct(chunk, TactileFrame(frames[i], stamp))
        b = memo.correct(chunk, TactileFrame(frames[i].copy(), stamp))
        assert a.status == b.status and a.alpha_rad == b.alpha_rad and a.alpha_t_rad == b.alpha_t_rad
        np.testing.assert_array_equal(a.chunk.T_world_tcp, b.chunk.T_world_tcp)
    assert memo.reconstructor.hits == 3 and memo.estimator.hits == 3  # the repeats were not recomputed


def test_changed_pixels_a_refilled_buffer_and_a_new_background_recompute():
    frames = _frames()
    corrector = TactileCorrector.from_bundle()
    rec = MemoReconstructor(corrector.reconstructor)
    buffer = frames[0].copy()
    first = rec.reconstruct(buffer)
    assert rec.reconstruct(buffer) is first and rec.hits == 1
    buffer[:] = frames[1]  # the caller refills its buffer in place: a new frame
    second = rec.reconstruct(buffer)
    assert second is not first and rec.hits == 1
    assert not np.array_equal(second.normals, first.normals)
    changed = buffer.copy()
    changed[0, 0, 0] ^= 1  # one level of one pixel
    assert rec.reconstruct(changed) is not second
    rec.set_background(frames[1])
    assert rec.reconstruct(changed) is not second and rec.hits == 1
    assert rec.calibration_id == corrector.reconstructor.calibration_id  # other attributes pass through


def test_estimator_memo_keys_on_the_normal_map_object():
    frames = _frames()
    corrector = TactileCorrector.from_bundle()
    est = MemoEstimator(corrector.estimator)
    nm = corrector.reconstructor.reconstruct(frames[0])
    e1 = est.estimate(nm)
    assert est.estimate(nm) is e1 and est.hits == 1
    other = corrector.reconstructor.reconstruct(frames[0])  # equal content, another object: recomputed
    assert est.estimate(other) is not e1 and est.hits == 1
    memoize_stages(corrector)
    memoize_stages(corrector)  # idempotent: one layer of memo
    assert not isinstance(corrector.reconstructor.inner, MemoReconstructor)
    assert not isinstance(corrector.estimator.inner, MemoEstimator)
