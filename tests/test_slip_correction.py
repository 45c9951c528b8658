"""The translation mode (correction.slip): off by default, the object put back where the demonstrations held it,
only observable directions moved, and the commanded shift within its clamps whatever the statuses (a property
over sequences of calls, as the yaw's contract is tested)."""
import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from equitac_sdk import ActionChunk, CorrectorConfig, TactileCorrector, TactileFrame
from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.correction.slip import (SlipCorrectionConfig, SlipCorrector, SlipStatus, clamp_shift_step,
                                         translated_in_tcp)
from equitac_sdk.estimation.refinement import RefinedYawEstimator
from equitac_sdk.errors import ConfigError
from equitac_sdk.estimation.pad_shift import PadShift, sensor_to_tcp_m
from equitac_sdk.geometry import se3
from equitac_sdk.tactile import NormalMap

H, W = 24, 32


class Clock:
    def __init__(self):
        self.t = 100.0

    def __call__(self):
        return self.t


class Reconstructor:
    """Contact on a quarter of the pad, every frame."""

    def reconstruct(self, image):
        n = np.zeros((H, W, 3), np.float32)
        n[..., 2] = 1.0
        mask = np.zeros((H, W), bool)
        mask[6:18, 8:24] = True
        return NormalMap(n, mask, 0.06)


class Estimator:
    def __init__(self):
        self.alpha_t = 0.3
        self.confidence = 0.9

    def estimate(self, normal_map):
        a = self.alpha_t
        return YawEstimate(double_angle=np.array([math.cos(-2 * a), math.sin(-2 * a)]) * self.confidence,
                           alpha_t_rad=a, confidence=self.confidence)


def pad_shift(d_mm=(2.0, -1.0), observable=(True, True), axes_rad=(0.0, math.pi / 2), match=0.9):
    obs = np.array(observable, bool)
    axes = np.array(axes_rad, np.float64)
    u = np.stack([np.cos(axes), np.sin(axes)], -1)
    along = np.where(obs, u @ np.asarray(d_mm, np.float64), 0.0)
    d = u.T @ along
    return PadShift(shift_sensor_mm=d, shift_tcp_m=sensor_to_tcp_m(d), axes_rad=axes, observable=obs,
                    shift_along_axes_mm=along, width_mm=np.array([0.2, 0.2]), ambiguity=np.zeros(2),
                    in_hand_yaw_rad=-0.3, match=match)


class Shifter:
    def __init__(self):
        self.next = pad_shift()

    def estimate(self, normal_map, alpha_t_rad):
        return self.next


def chunk(m=4):
    T = se3.homogeneous(np.repeat(se3.rot_z(0.4)[None], m, 0), np.stack([np.linspace(0.4, 0.5, m), np.zeros(m),
                                                                        np.full(m, 0.2)], -1))
    return ActionChunk.from_matrices(T)


IMAGE = np.zeros((H, W, 3), np.uint8)


def make(enabled=True, **cfg):
    clock = Clock()
    corrector = TactileCorrector(Reconstructor(), Estimator(), CorrectorConfig(max_frame_age_s=10.0), clock=clock)
    slip = SlipCorrector(corrector, Shifter(), SlipCorrectionConfig(enabled=enabled, **cfg))
    return slip, clock


def frame(clock):
    return TactileFrame(IMAGE, clock.t)


def test_off_by_default_the_chunk_is_the_yaw_correctors():
    assert SlipCorrectionConfig().enabled is False
    slip, clock = make(enabled=False)
    for _ in range(5):
        clock.t += 0.05
        r = slip.correct(chunk(), frame(clock))
        assert r.slip_status == SlipStatus.DISABLED and not r.shift_m.any()
        assert r.chunk.equals(r.yaw.chunk)


def test_the_object_is_put_back_where_the_demonstrations_held_it():
    """T_i @ Rot_z(alpha) @ Trans(-d) undoes the in-hand pose (R(theta), d): T_cmd @ T_tcp_obj = T_i."""
    theta, d = 0.3, np.array([0.002, -0.001])
    base = chunk()
    cmd = translated_in_tcp(base.turned_about_tcp_z(-theta), d)
    T_tcp_obj = se3.homogeneous(se3.rot_z(theta), np.array([d[0], d[1], 0.0]))
    np.testing.assert_allclose(cmd.T_world_tcp @ T_tcp_obj, base.T_world_tcp, atol=1e-12)


def test_a_measured_slip_is_approached_within_the_clamps_and_reached():
    slip, clock = make(max_shift_step_m=0.0005)
    target = np.array([0.002, -0.001])
    shifts = []
    for _ in range(40):
        clock.t += 0.1
        r = slip.correct(chunk(), frame(clock))
        assert r.slip_status == SlipStatus.APPLIED
        assert np.hypot(*r.step_m) <= 0.0005 + 1e-12
        shifts.append(r.shift_m)
    np.testing.assert_allclose(shifts[-1], target, atol=1e-6)
    expected = translated_in_tcp(r.yaw.chunk, r.shift_m)
    np.testing.assert_allclose(r.chunk.T_world_tcp, expected.T_world_tcp, atol=1e-15)


def test_an_unobservable_direction_never_moves_the_shift():
    """A straw sliding along its axis (sensor x here): the x component of the commanded shift stays 0."""
    slip, clock = make()
    slip.shifter.next = pad_shift((3.0, -1.0), observable=(False, True))
    for _ in range(30):
        clock.t += 0.1
        r = slip.correct(chunk(), frame(clock))
        assert abs(r.shift_m[0]) < 1e-15  # (cos(pi / 2) is 6e-17, not 0)
    assert r.shift_m[1] == pytest.approx(-0.001, abs=1e-6)
    slip.shifter.next = pad_shift(observable=(False, False))
    clock.t += 0.1
    r = slip.correct(chunk(), frame(clock))
    assert r.slip_status == SlipStatus.UNOBSERVABLE and not r.step_m.any()


def test_a_refused_frame_holds_then_decays_the_shift():
    slip, clock = make()
    for _ in range(20):
        clock.t += 0.1
        slip.correct(chunk(), frame(clock))
    held = slip.shift_m
    clock.t += 0.1
    r = slip.correct(chunk(), None)
    assert r.slip_status == SlipStatus.YAW_REFUSED and np.array_equal(r.shift_m, held)
    for _ in range(40):  # past hold_s (0.5 s): the corrector's on_hold_expired, "decay"
        clock.t += 0.1
        r = slip.correct(chunk(), None)
    assert not r.shift_m.any()


def test_config_and_wiring_errors_are_typed():
    with pytest.raises(ConfigError):
        SlipCorrectionConfig(max_shift_step_m=0.0)
    with pytest.raises(ConfigError):
        SlipCorrector(object(), Shifter())
    corrector = TactileCorrector(Reconstructor(), Estimator())
    with pytest.raises(ConfigError):
        SlipCorrector(corrector, object())


@settings(max_examples=10)
@given(st.lists(st.tuples(st.floats(0.0, 0.3), st.sampled_from(["good", "none", "stale", "low", "unobs", "one"]),
                          st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)), min_size=1, max_size=40))
def test_the_commanded_shift_never_moves_more_than_its_clamps_whatever_the_statuses(calls):
    step_m, rate = 0.001, 0.01
    slip, clock = make(max_shift_step_m=step_m, max_shift_rate_m_s=rate, max_shift_m=0.004)
    last_change = last_call = None
    prev = slip.shift_m
    for dt, kind, dx, dy in calls:
        clock.t += dt
        slip.shifter.next = pad_shift((dx, dy), observable=(kind != "one", True) if kind != "unobs" else (False, False),
                                      match=0.1 if kind == "low" else 0.9)
        f = None if kind == "none" else TactileFrame(IMAGE, clock.t - (20.0 if kind == "stale" else 0.0))
        r = slip.correct(chunk(), f)
        move = float(np.hypot(*(r.shift_m - prev)))
        assert move <= step_m + 1e-12
        if move > 0:
            since = last_change if r.slip_status == SlipStatus.APPLIED else last_call
            if since is not None:
                assert move <= rate * (clock.t - since) + 1e-12
            last_change = clock.t
        assert np.hypot(*r.shift_m) <= 0.004 + 1e-12
        np.testing.assert_allclose(r.chunk.T_world_tcp, translated_in_tcp(r.yaw.chunk, r.shift_m).T_world_tcp)
        prev, last_call = r.shift_m, clock.t


def test_clamp_shift_step_bounds_the_norm():
    s, limited = clamp_shift_step(np.array([3.0, 4.0]), 1.0, 10.0, None)
    assert limited and np.hypot(*s) == pytest.approx(1.0)
    s, limited = clamp_shift_step(np.array([3.0, 4.0]), 10.0, 1.0, 0.5)
    assert limited and np.hypot(*s) == pytest.approx(0.5)
    s, limited = clamp_shift_step(np.array([0.1, 0.0]), 1.0, 1.0, 1.0)
    assert not limited and s[0] == 0.1


def test_the_shipped_bundle_with_the_translation_mode_reaches_a_rendered_slip():
    pytest.importorskip("taxim")
    from equitac_sdk.estimation.pad_shift import PadShiftEstimator
    from equitac_sdk.sim.dataset import canonical_set, render_object_set

    clock = Clock()
    corrector = TactileCorrector.from_bundle(clock=clock)
    canonical = canonical_set("key", progress=False)
    shifter = PadShiftEstimator(np.stack([corrector.reconstructor.reconstruct(f).normals for f in canonical.frames]),
                                canonical.mm_per_px)
    slip = SlipCorrector(corrector, shifter, {"enabled": True})
    image = render_object_set("key", [0.4], [[1.5, 0.7]], allow_partial=True, progress=False).frames[0]
    for _ in range(30):
        clock.t += 0.1
        r = slip.correct(chunk(), TactileFrame(image, clock.t))
    assert r.slip_status == SlipStatus.APPLIED and r.applied
    np.testing.assert_allclose(r.shift_m, [0.0015, 0.0007], atol=5e-5)  # sensor x, y = TCP x, y (yaw_sign +1)


def test_it_is_a_tactile_corrector_and_commit_false_changes_nothing():
    slip, clock = make()
    assert isinstance(slip, TactileCorrector)
    clock.t += 0.1
    probe = slip.correct(chunk(), frame(clock), commit=False)
    assert probe.slip_status == SlipStatus.APPLIED and probe.step_m.any()
    assert not slip.shift_m.any() and slip.alpha_rad == 0.0  # nothing adopted
    slip.commit(probe)
    np.testing.assert_array_equal(slip.shift_m, probe.shift_m)
    assert slip.alpha_rad == probe.alpha_rad
    slip.reset()
    assert not slip.shift_m.any() and slip.alpha_rad == 0.0


@settings(max_examples=30, deadline=None)
@given(st.integers(-6, 6), st.integers(-6, 6))
def test_recentred_moves_the_contact_back_by_the_shift(dx_px, dy_px):
    from equitac_sdk.correction.slip import recentred

    mm = 0.05
    n = np.zeros((24, 32, 3), np.float32)
    n[..., 2] = 1.0
    mask = np.zeros((24, 32), bool)
    mask[10:14, 14:18] = True
    n[mask] = [0.6, 0.0, 0.8]
    slid_mask = np.roll(np.roll(mask, dx_px, axis=1), -dy_px, axis=0)  # sensor y up: rows go the other way
    flat = np.zeros_like(n)
    flat[..., 2] = 1.0
    slid = NormalMap(np.where(slid_mask[..., None], n[mask][0], flat).astype(np.float32), slid_mask, mm)
    before = slid.normals.copy()
    back = recentred(slid, (dx_px * mm, dy_px * mm))
    np.testing.assert_array_equal(back.contact_mask, mask)
    np.testing.assert_array_equal(back.normals, n)
    np.testing.assert_array_equal(slid.normals, before)  # the input is not modified


def test_the_yaw_stage_reads_a_slid_key_better_recentred():
    pytest.importorskip("taxim")
    from equitac_sdk.correction.slip import recentred
    from equitac_sdk.sim.dataset import render_object_set

    corrector = TactileCorrector.from_bundle()
    yaw, d = 0.3, (2.5, -1.5)
    nm = corrector.reconstructor.reconstruct(
        render_object_set("key", [yaw], [list(d)], allow_partial=True, progress=False).frames[0])

    def err(e):
        return abs(math.degrees((e.alpha_t_rad + yaw + math.pi / 2) % math.pi - math.pi / 2))

    plain, back = err(corrector.estimator.estimate(nm)), err(corrector.estimator.estimate(recentred(nm, d)))
    assert back < plain - 0.5, (plain, back)  # measured: 4.2 deg -> 2.6 deg


def test_a_non_finite_slip_estimate_is_held_not_applied():
    slip, clock = make()
    slip.shifter.next = pad_shift(d_mm=(float("nan"), 1.0))
    for _ in range(3):
        clock.t += 0.1
        r = slip.correct(chunk(), frame(clock))
        assert r.slip_status == SlipStatus.LOW_MATCH and not r.shift_m.any()


def test_the_shown_pose_refuses_a_malformed_shift():
    from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
    from equitac_sdk.adapters.proprioception import StatePresenter
    from equitac_sdk.errors import InputError

    presenter = StatePresenter(ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7,
                                                  action_dim=9))
    batch = {"observation.state": np.array([[0.4, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0, 1.0, 0.0]])}
    for bad in ([float("nan"), 0.0], [0.001, 0.0, 0.0]):
        with pytest.raises(InputError):
            presenter.present(batch, [0.1], None, [bad])
    shown = presenter.present(batch, [0.0], None, [[0.002, 0.0]])["observation.state"]
    np.testing.assert_allclose(shown[0, :3], [0.402, 0.0, 0.2], atol=1e-12)  # T @ Trans(+shift): TCP x = world x
    assert batch["observation.state"][0, 0] == 0.4  # the input is not modified


class RegisteringShifter(Shifter):
    """A shifter whose (x, y, yaw) registration moves alpha_t by a fixed 0.05 rad and records what it got."""

    class config:  # PadShiftConfig's fields the corrector reads
        yaw_sign, sensor_yaw_in_tcp_rad, yaw_window_deg = 1, 0.0, 4.5

    def __init__(self):
        super().__init__()
        self.seen = []

    def refine(self, normal_map, estimate):  # PadShiftEstimator.refine's interface: the registered estimate
        self.seen.append(estimate.alpha_t_rad)
        a = estimate.alpha_t_rad + 0.05
        return YawEstimate(double_angle=np.array([math.cos(-2 * a), math.sin(-2 * a)]) * estimate.confidence,
                           alpha_t_rad=a, confidence=estimate.confidence)


def test_register_yaw_sends_the_registered_alpha_to_the_yaw_stage():
    clock = Clock()
    corrector = TactileCorrector(Reconstructor(), Estimator(), CorrectorConfig(max_frame_age_s=10.0), clock=clock)
    plain = SlipCorrector(corrector, Shifter(), {"enabled": True})
    shifter = RegisteringShifter()
    registered = SlipCorrector(corrector, shifter, {"enabled": True, "register_yaw": True})
    clock.t += 0.1
    a, b = plain.correct(chunk(), frame(clock)), registered.correct(chunk(), frame(clock))
    assert shifter.seen == [0.3]  # the network's alpha_t, once
    assert b.alpha_t_rad == pytest.approx(a.alpha_t_rad + 0.05)
    assert b.estimate.confidence == a.estimate.confidence
    with pytest.raises(ConfigError, match="register_yaw"):
        SlipCorrector(corrector, Shifter(), {"enabled": True, "register_yaw": True})  # no refine()


def test_the_shipped_key_slid_and_turned_is_read_closer_with_the_yaw_registered():
    """The shipped bundle on a key turned 17 deg and slid 2.5 / -1.5 mm, the same frame on every call: the
    registered yaw is closer to the rendered one than the recentred network's, and the slip is still reached."""
    pytest.importorskip("taxim")
    from equitac_sdk.estimation.pad_shift import PadShiftConfig, PadShiftEstimator
    from equitac_sdk.sim.dataset import canonical_set, render_object_set

    canonical = canonical_set("key", progress=False)
    image = render_object_set("key", [0.3], [[2.5, -1.5]], allow_partial=True, progress=False).frames[0]
    errors, shifts = [], []
    for register in (False, True):
        clock = Clock()
        corrector = TactileCorrector.from_bundle(clock=clock)
        maps = np.stack([corrector.reconstructor.reconstruct(f).normals for f in canonical.frames])
        shifter = PadShiftEstimator(maps, canonical.mm_per_px,
                                    PadShiftConfig(max_shift_mm=6.5, near_half_only=True, yaw_window_deg=4.5))
        slip = SlipCorrector(corrector, shifter, {"enabled": True, "register_yaw": register, "max_shift_m": 0.007})
        for _ in range(40):
            clock.t += 0.1
            r = slip.correct(chunk(), TactileFrame(image, clock.t))
        assert r.applied, (register, r.status, r.message)
        errors.append(abs(math.degrees((r.alpha_t_rad + 0.3 + math.pi / 2) % math.pi - math.pi / 2)))
        shifts.append(r.shift_m)
    # the same frame every call: the recentring still follows the shift (4.2 deg at shift 0, 2.6 recentred; a
    # memo around the recentring stage once kept the first answer), and the registration reads it within 1 deg
    assert 2.0 < errors[0] < 3.2 and errors[1] < 1.0, errors
    np.testing.assert_allclose(shifts[1], [0.0025, -0.0015], atol=1e-4)


def test_an_off_centre_canonical_grasp_keeps_the_networks_yaw_and_says_why():
    """The registration turns the canonical field rigidly, which a domed gel allows about its centre only."""
    clock = Clock()
    corrector = TactileCorrector(Reconstructor(), Estimator(), CorrectorConfig(max_frame_age_s=10.0), clock=clock)
    off = RegisteringShifter()
    off.reference_centroid_mm = np.array([3.8, 0.1])
    slip = SlipCorrector(corrector, off, {"enabled": True, "register_yaw": True})
    clock.t += 0.1
    r = slip.correct(chunk(), frame(clock))
    assert off.seen == [] and r.alpha_t_rad == pytest.approx(0.3)  # the network's
    assert "3.8 mm off the pad centre" in slip.yaw_registration
    near = RegisteringShifter()
    near.reference_centroid_mm = np.array([0.3, -0.2])
    slip = SlipCorrector(corrector, near, {"enabled": True, "register_yaw": True, "max_registration_offset_mm": 1.0})
    assert slip.yaw_registration.startswith("on") and isinstance(slip.estimator, RefinedYawEstimator)
