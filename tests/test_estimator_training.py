"""train_estimator: reproducible, learns from canonical frames, validates its inputs."""
import numpy as np
import pytest
import torch

from equitac_sdk.errors import FrameDtypeError, FrameShapeError, InputError, NonFiniteError
from equitac_sdk.estimation.preprocess import normals_to_input
from equitac_sdk.geometry.so2 import decode_double_angle, wrap_to_half_pi
from equitac_sdk.training.estimator_config import EstimatorArchitecture, EstimatorTrainConfig
from equitac_sdk.training.train_estimator import train_estimator
from estimator_synthetic import bump_normals, canonical_frames

TINY = EstimatorArchitecture(input_px=32, widths=(2, 4, 4, 8), kernel_px=(5, 3, 3, 3))


def _cfg(**kw):
    base = dict(architecture=TINY, epochs=2, steps_per_epoch=4, batch_size=4, lr=1e-2, seed=0)
    base.update(kw)
    return EstimatorTrainConfig(**base)


def test_same_seed_gives_identical_weights_and_another_seed_does_not():
    frames = canonical_frames(3, 40, 48)
    a, log_a = train_estimator(frames, np.zeros(3), _cfg(), progress=None, sweep_angles=0)
    b, log_b = train_estimator(frames, np.zeros(3), _cfg(), progress=None, sweep_angles=0)
    c, _ = train_estimator(frames, np.zeros(3), _cfg(seed=1), progress=None, sweep_angles=0)
    sa, sb, sc = a.state_dict(), b.state_dict(), c.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)
    assert [e.loss for e in log_a.epochs] == [e.loss for e in log_b.epochs]
    assert any(not torch.equal(sa[k], sc[k]) for k in sa if sa[k].dtype.is_floating_point)


def test_a_few_canonical_frames_teach_every_orientation():
    """Trained at alpha_t = 0 only, the estimator finds the yaw of the object rotated anywhere."""
    frames = canonical_frames(3, 48, 64, seed=1)
    lines = []
    model, log = train_estimator(frames, np.zeros(3), _cfg(epochs=6, steps_per_epoch=10, batch_size=8),
                                 progress=lines.append)
    assert len(lines) == 7 and lines[0].startswith("epoch 1/6")
    assert log.epochs[-1].loss < 0.5 * log.epochs[0].loss
    assert log.rotation_sweep_error_deg is not None and log.rotation_sweep_error_deg < 10.0
    # Unseen: the object analytically rotated (not by the augmentation code) and shifted.
    rng = np.random.default_rng(7)
    g = rng.uniform(-np.pi, np.pi, 12)
    x = np.stack([normals_to_input(bump_normals(48, 64, a, tuple(rng.uniform(-2, 2, 2))), 32) for a in g])
    with torch.no_grad():
        pred = decode_double_angle(model(torch.from_numpy(x)).numpy())
    err_deg = np.degrees(np.abs(wrap_to_half_pi(pred - wrap_to_half_pi(-g))))
    assert err_deg.mean() < 10.0, err_deg


def test_labels_other_than_zero_are_learned():
    frames = canonical_frames(3, 40, 40, seed=2)
    model, _ = train_estimator(frames, np.full(3, 0.6), _cfg(epochs=6, steps_per_epoch=10, batch_size=8),
                               progress=None, sweep_angles=0)
    with torch.no_grad():
        pred = decode_double_angle(model(torch.from_numpy(normals_to_input(frames[0], 32)[None])).numpy())
    assert abs(np.degrees(wrap_to_half_pi(pred[0] - 0.6))) < 15.0


@pytest.mark.parametrize("kw", [dict(variant="plain"), dict(augment=False), dict(input_kind="rgb")])
def test_ablation_variants_train(kw):
    frames = canonical_frames(3, 32, 32)
    if kw.get("input_kind") == "rgb":
        frames = (0.5 + 0.5 * frames).astype(np.float32)  # any colours in [0, 1]
    model, log = train_estimator(frames, np.zeros(3), _cfg(**kw), progress=None, sweep_angles=4)
    assert np.isfinite(log.epochs[-1].loss) and log.config.model_dump()["variant"] == kw.get("variant", "equivariant")
    assert not model.training


def test_inputs_are_validated_and_not_modified():
    frames = canonical_frames(2, 32, 32)
    before = frames.copy()
    train_estimator(frames, np.zeros(2), _cfg(epochs=1, steps_per_epoch=1), progress=None, sweep_angles=0)
    np.testing.assert_array_equal(frames, before)
    with pytest.raises(FrameShapeError, match=r"\(n, H, W, 3\)"):
        train_estimator(frames[0], np.zeros(1), _cfg())
    with pytest.raises(FrameDtypeError, match="float32"):
        train_estimator(frames.astype(np.int32), np.zeros(2), _cfg())
    with pytest.raises(InputError, match="one label per frame"):
        train_estimator(frames, np.zeros(3), _cfg())
    bad = frames.copy()
    bad[0, 0, 0, 0] = np.nan
    with pytest.raises(NonFiniteError):
        train_estimator(bad, np.zeros(2), _cfg())
    with pytest.raises(InputError, match="unit"):
        train_estimator(frames * 2.0, np.zeros(2), _cfg())
    with pytest.raises(InputError, match=r"\[0, 1\]"):
        train_estimator(frames, np.zeros(2), _cfg(input_kind="rgb"))


def test_held_out_frames_are_not_trained_on_and_are_scored_turned():
    """holdout: the model never sees those frames; the log scores them at angles off the C8 grid."""
    from equitac_sdk.training.train_estimator import held_out_angles_rad

    frames = canonical_frames(4, 40, 40, seed=3)
    model, log = train_estimator(frames, np.zeros(4), _cfg(epochs=3, steps_per_epoch=6, batch_size=8),
                                 progress=None, sweep_angles=8, holdout=[3])
    assert log.n_frames == 3 and log.holdout_frames == [3]
    assert log.holdout_error_deg is not None and 0.0 <= log.holdout_error_deg <= log.holdout_max_error_deg
    assert log.check_error_deg == log.holdout_error_deg and log.check_confidence_median == log.holdout_confidence_median
    angles = np.degrees(held_out_angles_rad(16))
    assert angles[0] == pytest.approx(7.5) and np.all(np.abs(np.remainder(angles, 45.0)) > 1.0)
    # the same seed without a hold-out trains on other batches: the held-out frame did change the run
    _, all_frames = train_estimator(frames, np.zeros(4), _cfg(epochs=3, steps_per_epoch=6, batch_size=8),
                                    progress=None, sweep_angles=8)
    assert all_frames.holdout_frames == [] and all_frames.check_error_deg == all_frames.rotation_sweep_error_deg
    with pytest.raises(InputError, match="out of range"):
        train_estimator(frames, np.zeros(4), _cfg(), progress=None, holdout=[4])
    with pytest.raises(InputError, match="at least one training frame"):
        train_estimator(frames, np.zeros(4), _cfg(), progress=None, holdout=[0, 1, 2, 3])


def test_flat_frames_are_refused_before_training():
    from equitac_sdk.errors import NoContactFrameError

    frames = canonical_frames(3, 32, 32)
    frames[1] = 0.0
    frames[1, ..., 2] = 1.0  # the whole map is the flat gel: nothing pressed
    with pytest.raises(NoContactFrameError, match=r"1 of 3 frames \(indices \[1\]\) are flat"):
        train_estimator(frames, np.zeros(3), _cfg(), progress=None)
