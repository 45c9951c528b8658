"""TactileCorrector with the real shipped stages: what is applied, what is refused, and why."""
import math

import numpy as np
import pytest

from equitac_sdk import ActionChunk, CorrectionStatus, CorrectorConfig, TactileCorrector, TactileFrame
from equitac_sdk.bundle import DEFAULT_BUNDLE
from equitac_sdk.errors import ChunkError, ConfigError, FrameDtypeError, FrameShapeError, InputError
from equitac_sdk.geometry import se3


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


@pytest.fixture(scope="module")
def demo():
    data = np.load(DEFAULT_BUNDLE / "demo_frames.npz")
    return data["frames"], data["yaws_rad"]


@pytest.fixture()
def clock():
    return Clock()


@pytest.fixture()
def corrector(clock):
    return TactileCorrector.from_bundle(clock=clock)


def chunk(m=16):
    T = se3.homogeneous(np.repeat(se3.rot_z(0.4)[None], m, 0),
                        np.stack([np.linspace(0.3, 0.4, m), np.full(m, 0.1), np.full(m, 0.25)], -1))
    return ActionChunk.from_matrices(T, np.linspace(0, 1, m))


def background_frame(corrector):
    """The real no-contact frame of the calibration (resized to the bundle's frame size)."""
    import cv2

    bg = corrector.reconstructor.background
    h, w = corrector.provenance.frame_hw_px
    return cv2.resize(bg, (w, h), interpolation=cv2.INTER_AREA) if bg.shape[:2] != (h, w) else bg


def test_a_frame_without_contact_returns_the_chunk_bit_for_bit(corrector, clock):
    c = chunk()
    before = c.T_world_tcp.copy()
    result = corrector.correct(c, TactileFrame(background_frame(corrector), clock()))
    assert result.status is CorrectionStatus.NO_CONTACT and not result.applied
    assert result.chunk is c and np.array_equal(result.chunk.T_world_tcp, before)
    assert result.contact is False and "contact" in result.message
    assert corrector.alpha_rad == 0.0


def test_contact_frames_are_corrected_towards_minus_the_in_hand_yaw(corrector, clock, demo):
    frames, yaws = demo
    i = int(np.argmax(np.abs(yaws)))  # the most rotated demo frame
    c = chunk()
    result = corrector.correct(c, TactileFrame(frames[i], clock()))
    assert result.status is CorrectionStatus.APPLIED, result.message
    # alpha_t estimates -theta (docs/frames.md) within a few degrees
    err = math.degrees(float(abs((result.alpha_t_rad + yaws[i] + math.pi / 2) % math.pi - math.pi / 2)))
    assert err < 10.0
    # first call: K_p (alpha_t - 0), bounded by max_step_rad
    cfg = corrector.config
    expected = float(np.clip(cfg.k_p * result.alpha_t_rad, -cfg.max_step_rad, cfg.max_step_rad))
    assert result.residual_rad == pytest.approx(expected, abs=1e-12) and corrector.alpha_rad == result.alpha_rad
    # every pose turned about its own TCP z axis by alpha; positions and gripper untouched
    np.testing.assert_allclose(result.chunk.T_world_tcp, c.T_world_tcp @ se3.transform_rot_z(result.alpha_rad),
                               atol=1e-12)
    np.testing.assert_array_equal(result.chunk.T_world_tcp[:, :3, 3], c.T_world_tcp[:, :3, 3])
    np.testing.assert_array_equal(result.chunk.gripper, c.gripper)
    assert {"reconstruct", "estimate", "correct", "total"} <= set(result.timings_ms)


def test_repeated_frames_converge_and_respect_the_rate_limit(corrector, clock, demo):
    frames, yaws = demo
    i = int(np.argmax(np.abs(yaws)))
    cfg = corrector.config
    alphas = []
    for _ in range(60):
        clock.t += 1 / 60
        r = corrector.correct(chunk(), TactileFrame(frames[i], clock()))
        assert r.applied
        alphas.append(r.alpha_rad)
    steps = np.abs(np.diff(alphas))
    assert np.all(steps <= cfg.max_rate_rad_s / 60 + 1e-12)
    assert abs(alphas[-1] - r.alpha_t_rad) < math.radians(1.0)


def test_stale_frames_are_refused_without_running_the_network(corrector, clock, demo):
    c = chunk()
    result = corrector.correct(c, TactileFrame(demo[0][0], clock() - 0.5))
    assert result.status is CorrectionStatus.STALE_FRAME and result.chunk is c
    assert "reconstruct" not in result.timings_ms and "old" in result.message


def test_disabled_passes_through(clock, demo):
    corrector = TactileCorrector.from_bundle(clock=clock, enabled=False)
    c = chunk()
    result = corrector.correct(c, TactileFrame(demo[0][0], clock()))
    assert result.status is CorrectionStatus.DISABLED and result.chunk is c


def test_low_confidence_is_refused_with_a_real_non_learned_estimator(clock):
    """A round ball press has no principal axis: that estimator reports ~0 confidence."""
    from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path
    from equitac_sdk.estimation.baselines import PrincipalAxisYawEstimator
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path

    presses = load_datapack(taxim_datapack_path("gelsight"))
    rec = OnnxNormalReconstructor(default_reconstructor_path())
    ball = presses.images[0]  # real 480x640 press of a 4 mm ball (RGB)
    ref = rec.reconstruct(ball)
    corrector = TactileCorrector(rec, PrincipalAxisYawEstimator(ref), CorrectorConfig(min_confidence=0.5), clock=clock)
    c = chunk()
    result = corrector.correct(c, TactileFrame(ball, clock()))
    assert result.status is CorrectionStatus.LOW_CONFIDENCE and result.chunk is c
    assert result.confidence < 0.5 and "confidence" in result.message


def test_bad_input_raises_typed_errors(corrector, clock, demo):
    frame = demo[0][0]
    with pytest.raises(ChunkError, match="ActionChunk"):
        corrector.correct(np.eye(4)[None], frame)
    with pytest.raises(FrameShapeError, match=r"\(H, W, 3\)"):
        corrector.correct(chunk(), frame[..., :2])
    with pytest.raises(FrameDtypeError, match="uint8"):
        corrector.correct(chunk(), frame.astype(np.float32))
    with pytest.raises(FrameShapeError):
        corrector.correct(chunk(), frame[:100, :100])
    with pytest.raises(InputError, match="timestamp_s is a NoneType"):
        TactileFrame(frame, None)
    with pytest.raises(InputError, match="NaN|finite"):
        TactileFrame(frame, float("nan"))
    with pytest.raises(InputError, match="future"):
        corrector.correct(chunk(), TactileFrame(frame, clock() + 1.0))
    with pytest.raises(ConfigError, match="k_p"):
        TactileCorrector.from_bundle(k_p=1.5)


def test_inputs_are_not_modified(corrector, clock, demo):
    frame = demo[0][0].copy()
    c = chunk()
    T = c.T_world_tcp.copy()
    corrector.correct(c, TactileFrame(frame, clock()))
    np.testing.assert_array_equal(frame, demo[0][0])
    np.testing.assert_array_equal(c.T_world_tcp, T)


def test_commit_false_leaves_the_state_alone(corrector, clock, demo):
    frames, yaws = demo
    i = int(np.argmax(np.abs(yaws)))
    r = corrector.correct(chunk(), TactileFrame(frames[i], clock()), commit=False)
    assert r.applied and corrector.alpha_rad == 0.0
    corrector.commit(r)
    assert corrector.alpha_rad == r.alpha_rad
    corrector.reset()
    assert corrector.alpha_rad == 0.0


def test_the_real_gelsight_background_frame_is_no_contact_bit_for_bit(clock):
    """Real sensor data: the data pack's no-contact frame f0 through the shipped calibration."""
    from equitac_sdk.calibration.presses import load_datapack, taxim_datapack_path
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.reconstruction import OnnxNormalReconstructor, default_reconstructor_path

    presses = load_datapack(taxim_datapack_path("gelsight"))
    corrector = TactileCorrector(OnnxNormalReconstructor(default_reconstructor_path()),
                                 OnnxYawEstimator(DEFAULT_BUNDLE / "estimator.onnx"), clock=clock)
    c = chunk()
    T, g = c.T_world_tcp.copy(), c.gripper.copy()
    result = corrector.correct(c, TactileFrame(presses.background, clock()))
    assert result.status is CorrectionStatus.NO_CONTACT
    assert result.chunk is c and np.array_equal(c.T_world_tcp, T) and np.array_equal(c.gripper, g)
    # and a real ball press through the same path is seen as contact
    pressed = corrector.correct(c, TactileFrame(presses.images[5], clock()))
    assert pressed.contact is True
