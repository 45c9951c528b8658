"""What the base policy sees through the wrapper (issue 19): settling, proprioception, the tactile view, defaults.

Real parts: the shipped default bundle and Taxim frames of its object (the
simulated GelSight), the shipped UR5 kinematics (Pinocchio FK / IK), the
wrapper and runners as a user builds them.
"""
from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from equitac_sdk import TactileCorrector, TactileFrame
from equitac_sdk.adapters.action_layout import ActionLayoutConfig
from equitac_sdk.adapters.proprioception import CorrectionHistory, StatePresenter, reached_alpha_rad, remove_correction
from equitac_sdk.adapters.tactile_view import reshade_matrix, turn_back_contact, turn_back_image
from equitac_sdk.correction.residual import apply_yaw_in_tcp_frame
from equitac_sdk.correction.settling import SettleConfig, Settler
from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.geometry import se3
from equitac_sdk.kinematics import RobotKinematics

DEG = math.pi / 180.0


# -- settling ------------------------------------------------------------------------------------
def test_a_large_correction_opens_a_hold_that_ends_when_the_gap_closes():
    s = Settler(SettleConfig(threshold_deg=3.0, release_deg=1.0, max_settle_s=1.0))
    t, alpha, target = 0.0, 0.0, 30 * DEG
    held = []
    while t < 0.5:
        alpha += min(4 * DEG, target - alpha)  # the corrector's rate bound: 4 deg per 1/30 s step
        held.append(s.update(t, target, alpha))
        t += 1 / 30
    assert held[0] and not held[-1]
    assert len(s.events) == 1 and s.events[0].ended == "settled"
    n_held = sum(held)
    assert s.paused_s == pytest.approx(n_held / 30, abs=1e-9)  # the base policy's clock stood still that long
    assert s.summary() == {"holds": 1, "settled_s": pytest.approx(n_held / 30), "ended_at_bound": 0}


def test_a_hold_is_bounded_and_does_not_restart_before_the_gap_has_closed():
    s = Settler(SettleConfig(max_settle_s=0.2))
    times = np.arange(0, 1.0, 0.01)
    held = [s.update(t, 20 * DEG, 0.0) for t in times]  # a gap that never closes (a stuck wrist)
    assert sum(held) == 20 and s.events[0].ended == "max_settle_s"
    assert not s.update(1.0, 0.5 * DEG, 0.0)  # closed once: re-armed
    assert s.update(1.01, 20 * DEG, 0.0)


def test_a_refused_frame_neither_starts_nor_ends_a_hold():
    s = Settler()
    assert not s.update(0.0, None, 0.0)
    assert s.update(0.01, 20 * DEG, 0.0)
    assert s.update(0.02, None, 0.0)  # no estimate: the hold stays open
    assert s.update(0.03, 20 * DEG, 19.5 * DEG) is False  # gap 0.5 deg < release


def test_settling_config_and_clock_errors_are_typed():
    with pytest.raises(ConfigError):
        SettleConfig(threshold_deg=1.0, release_deg=2.0)
    s = Settler()
    s.update(1.0, None, 0.0)
    with pytest.raises(InputError):
        s.update(0.5, None, 0.0)
    with pytest.raises(InputError):
        s.update(float("nan"), None, 0.0)
    with pytest.raises(InputError):
        s.update(None, None, 0.0)
    for alpha_t, alpha in ((float("nan"), 0.0), (0.1, float("inf")), ("0.1", 0.0), (0.1, None)):
        with pytest.raises(InputError):
            s.update(2.0, alpha_t, alpha)


@settings(max_examples=150, deadline=None)
@given(st.lists(st.tuples(st.floats(1e-3, 0.1), st.floats(0.0, 45.0), st.booleans()), min_size=1, max_size=80),
       st.floats(0.05, 1.0))
def test_holds_obey_the_contract_over_any_sequence(steps, max_settle_s):
    """Over any sequence: a hold starts only above threshold_deg, lasts at most max_settle_s (to the call
    that ends it), the time paused is the sum of the holds, and after a bound no hold starts before the gap
    has closed below release_deg."""
    cfg = SettleConfig(threshold_deg=3.0, release_deg=1.0, max_settle_s=max_settle_s)
    s = Settler(cfg)
    t, was_holding, must_close = 0.0, False, False
    for dt, gap_deg, refused in steps:
        t += dt
        gap = None if refused else gap_deg * DEG
        n_events = len(s.events)
        holding = s.update(t, gap, 0.0)
        if holding and not was_holding:
            assert gap is not None and gap_deg > cfg.threshold_deg - 1e-9 and not must_close
        if len(s.events) > n_events:
            ev = s.events[-1]
            assert ev.duration_s <= max_settle_s + dt + 1e-9
            if ev.ended == "max_settle_s":
                must_close = True
        if gap is not None and gap_deg < cfg.release_deg + 1e-9:
            must_close = False
        was_holding = holding
    open_s = s.summary()["settled_s"] - sum(e.duration_s for e in s.events)
    assert s.paused_s == pytest.approx(sum(e.duration_s for e in s.events) + open_s)


# -- proprioception ------------------------------------------------------------------------------
def test_the_reached_correction_is_read_off_the_sent_history():
    R0 = se3.rot_z(0.0) @ se3.axis_angle_to_matrix(np.array([math.pi, 0.0, 0.0]))
    alphas = np.radians([0.0, 4.0, 8.0, 12.0])
    R_sent = np.stack([R0 @ se3.rot_z(a) for a in alphas])
    assert reached_alpha_rad(R_sent[2], R_sent, alphas, default=0.5) == pytest.approx(alphas[2])
    midway = R0 @ se3.rot_z(np.radians(6.0))  # the wrist half way between two sent targets
    assert reached_alpha_rad(midway, R_sent, alphas, default=0.5) == pytest.approx(np.radians(6.0), abs=1e-6)
    assert reached_alpha_rad(midway, R_sent[:0], alphas[:0], default=0.5) == 0.5  # no history: commanded


def test_the_pose_shown_removes_what_the_wrist_reached_not_what_was_commanded():
    layout = ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7, action_dim=8)
    T_base = se3.homogeneous(se3.axis_angle_to_matrix(np.array([math.pi, 0.0, 0.0])), np.array([0.4, 0.0, 0.2]))
    history = CorrectionHistory()

    class Sent:  # what a CorrectionResult carries: its chunk and alpha
        def __init__(self, alpha):
            from equitac_sdk import ActionChunk

            self.alpha_rad = alpha
            self.chunk = ActionChunk.from_matrices(apply_yaw_in_tcp_frame(T_base, alpha)[None])

    for a in np.radians([0.0, 5.0, 10.0, 15.0]):
        history.record(Sent(a))
    T_measured = apply_yaw_in_tcp_frame(T_base, np.radians(10.0))  # the wrist trails the commanded 15 deg
    state = np.concatenate([T_measured[:3, 3], se3.matrix_to_quat_xyzw(T_measured[:3, :3]), [1.0]])[None]
    shown = {}
    for mode in ("correction_reached", "correction_removed"):
        out = StatePresenter(layout, mode).present({"observation.state": state}, [np.radians(15.0)], [history])
        q = out["observation.state"][0, 3:7]
        shown[mode] = se3.quat_xyzw_to_matrix(q)
    np.testing.assert_allclose(shown["correction_reached"], T_base[:3, :3], atol=1e-9)  # the canonical pose
    lag = se3.rotation_angle(T_base[:3, :3], shown["correction_removed"])
    assert np.degrees(lag) == pytest.approx(5.0, abs=1e-6)  # commanded: the lag shows as a 5 deg error


def test_joint_space_proprioception_round_trips_through_fk_and_ik_on_the_ur5():
    kin = RobotKinematics.ur5()
    q = np.array([0.1, -1.4, 1.6, -1.8, -1.5, 0.3])
    alpha = np.radians(20.0)
    T = kin.forward_kinematics(q)
    turned = kin.inverse_kinematics(apply_yaw_in_tcp_frame(T, alpha), q, position_tol_m=1e-10,
                                    rotation_tol_rad=1e-10)
    assert turned.success
    layout = ActionLayoutConfig.ur5_joints()
    state = np.concatenate([turned.q, [1.0]])[None]
    before = state.copy()
    out = StatePresenter(layout, "correction_removed", kinematics=kin).present({"observation.state": state}, [alpha])
    q_shown = out["observation.state"][0, :6]
    np.testing.assert_array_equal(state, before)  # the input is not modified
    np.testing.assert_allclose(kin.forward_kinematics(q_shown), remove_correction(kin.forward_kinematics(turned.q), alpha),
                               atol=1e-7)
    np.testing.assert_allclose(q_shown, q, atol=1e-6)  # the joints the robot had before the correction
    assert out["observation.state"][0, 6] == 1.0  # the gripper untouched


# -- the tactile view ----------------------------------------------------------------------------
def test_turning_an_image_back_moves_a_known_contact_to_where_it_was():
    img = np.zeros((121, 161, 3), np.uint8)
    r, angle = 40.0, math.radians(30.0)
    cx, cy = 80.0, 60.0
    # a contact at 30 deg counter-clockwise (as shown: y up) from the +x direction of the pad centre
    px, py = cx + r * math.cos(angle), cy - r * math.sin(angle)
    yy, xx = np.mgrid[:121, :161]
    img[(xx - px) ** 2 + (yy - py) ** 2 < 25] = 200
    back = turn_back_image(img, -angle)
    ys, xs = np.nonzero(back[..., 0] > 100)
    assert abs(xs.mean() - (cx + r)) < 1.0 and abs(ys.mean() - cy) < 1.0
    assert turn_back_image(img, 0.0) is not img and np.array_equal(turn_back_image(img, 0.0), img)


def test_reshading_turns_gradients_with_the_contact():
    J = np.array([[2.0, 0.0], [0.0, 3.0], [1.0, 1.0]])
    g = np.array([0.3, -0.2])
    M = reshade_matrix(J, math.radians(40.0))
    np.testing.assert_allclose(M @ (J @ g), J @ (se3.rot_z(math.radians(40.0))[:2, :2] @ g), atol=1e-12)
    np.testing.assert_allclose(reshade_matrix(J, 0.0), np.eye(3), atol=1e-12)


def _spy_policy(seen: dict, key: str):
    """A LeRobot-interface base policy that keeps what it was shown in batch[key] (seen[key]) and holds still."""

    class Spy:
        def reset(self):
            pass

        def select_action(self, batch):
            return self.predict_action_chunk(batch)[:, 0]

        def predict_action_chunk(self, batch):
            seen[key] = np.array(batch[key])
            return np.tile(np.array([0.4, 0.0, 0.2, math.pi, 0.0, 0.0, 1.0]), (1, 4, 1))

    return Spy


@pytest.fixture(scope="module")
def key_frames():
    pytest.importorskip("taxim", reason="contact frames are rendered with the sim extra (taxim + jax)")
    from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor
    from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
    from equitac_sdk.sim import DEMO_OBJECT

    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sim = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw, "yaw_grid_rad": 0.0})
    return {"turned": sim.render_clean(yaw_rad=math.radians(25.0), contact=True),
            "canonical": sim.render_clean(yaw_rad=0.0, contact=True),
            "background": sim.render_clean(contact=False)}


def test_the_base_policy_sees_the_contact_turned_back_by_the_estimate_and_the_corrector_the_raw_frame(key_frames):
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy

    corrector = TactileCorrector.from_bundle()
    corrector.reconstructor.set_background(key_frames["background"])
    seen = {}
    Spy = _spy_policy(seen, "observation.images.tactile")

    raw = key_frames["turned"][None]
    batch = {"observation.images.tactile": raw.copy()}
    cfg = {"tactile_view": "canonical", "tactile_key": "observation.images.tactile",
           "proprioception": "as_measured", "settle": {"enabled": False}}
    wrapped = EquitacLeRobotPolicy(Spy(), corrector, cfg)
    wrapped.predict_action_chunk(batch)
    assert np.array_equal(batch["observation.images.tactile"], raw)  # the input batch is untouched
    report = wrapped.last_reports[0]
    assert report.applied and report.correction.alpha_t_rad == pytest.approx(-math.radians(25.0), abs=math.radians(2))
    canonical, shown = key_frames["canonical"].astype(float), seen["observation.images.tactile"][0].astype(float)
    err_shown = np.abs(shown - canonical).mean()
    err_raw = np.abs(raw[0].astype(float) - canonical).mean()
    assert err_shown < 0.5 * err_raw, (err_shown, err_raw)
    # the contact only: a whole-frame turn would also turn the gel's fixed shading
    whole = np.abs(turn_back_image(raw[0], report.correction.alpha_t_rad).astype(float) - canonical).mean()
    assert err_shown < whole
    # and with the raw view the policy sees the frame as it came
    raw_view = EquitacLeRobotPolicy(Spy(), TactileCorrector.from_bundle(), {**cfg, "tactile_view": "raw"})
    raw_view.predict_action_chunk(batch)
    assert np.array_equal(seen["observation.images.tactile"], raw)
    # without an estimate (no contact) nothing is turned
    contact_free = {"observation.images.tactile": key_frames["background"][None].copy()}
    EquitacLeRobotPolicy(Spy(), corrector, cfg).predict_action_chunk(contact_free)
    assert np.array_equal(seen["observation.images.tactile"], contact_free["observation.images.tactile"])


def test_a_policy_fed_normal_maps_sees_the_map_turned_back_grid_and_vectors(key_frames):
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy

    corrector = TactileCorrector.from_bundle()
    corrector.reconstructor.set_background(key_frames["background"])
    turned = corrector.reconstructor.reconstruct(key_frames["turned"])
    canonical = corrector.reconstructor.reconstruct(key_frames["canonical"])
    seen = {}
    Spy = _spy_policy(seen, "observation.normals")

    batch = {"observation.images.tactile": key_frames["turned"][None],
             "observation.normals": turned.normals[None].copy()}
    cfg = {"tactile_view": "canonical", "tactile_key": "observation.images.tactile",
           "tactile_view_key": "observation.normals", "tactile_view_input": "normals",
           "proprioception": "as_measured", "settle": {"enabled": False}}
    EquitacLeRobotPolicy(Spy(), corrector, cfg).predict_action_chunk(batch)
    contact = canonical.contact_mask | turned.contact_mask

    def angle_deg(a, b):
        return np.degrees(np.arccos(np.clip(np.sum(a * b, -1), -1, 1)))[contact].mean()

    shown = seen["observation.normals"][0]
    assert np.allclose(np.linalg.norm(shown, axis=-1), 1.0, atol=1e-4)
    assert angle_deg(shown, canonical.normals) < 0.5 * angle_deg(turned.normals, canonical.normals)


def test_turn_back_contact_keeps_dtype_and_range_for_float_images(key_frames):
    img = key_frames["turned"].astype(np.float32) / 255.0
    out = turn_back_contact(img, 0.3, key_frames["background"])
    assert out.dtype == np.float32 and out.shape == img.shape and 0.0 <= out.min() and out.max() <= 1.05


# -- safe defaults -------------------------------------------------------------------------------
class _Policy:
    def __init__(self, config=None):
        self.config = config

    def reset(self):
        pass

    def select_action(self, batch):
        return np.zeros((1, 7))

    def predict_action_chunk(self, batch):
        return np.zeros((1, 4, 7))


class _Feature:
    def __init__(self, shape):
        self.shape = shape


class _Config:
    def __init__(self, state_width):
        self.input_features = {"observation.state": _Feature((state_width,))}


def test_a_wrapped_policy_with_a_pose_state_and_no_layout_warns_once():
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy, ProprioceptionWarning

    c = TactileCorrector.from_bundle()
    with pytest.warns(ProprioceptionWarning, match="state_layout"):
        EquitacLeRobotPolicy(_Policy(_Config(9)), c, ActionLayoutConfig.ur_rtde(), frame_source=lambda: None)
    w = EquitacLeRobotPolicy(_Policy(), c, ActionLayoutConfig.ur_rtde(), frame_source=lambda: None)
    batch = {"observation.state": np.zeros((1, 7))}
    with pytest.warns(ProprioceptionWarning, match="declares no input features"):
        w.predict_action_chunk(batch)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        w.predict_action_chunk(batch)  # once
        # an explicit choice is not warned about
        EquitacLeRobotPolicy(_Policy(), c, {"proprioception": "as_measured"}, frame_source=lambda: None
                             ).predict_action_chunk(batch)


def test_the_state_layout_is_inferred_when_the_state_mirrors_the_action():
    from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        w = EquitacLeRobotPolicy(_Policy(_Config(7)), TactileCorrector.from_bundle(), ActionLayoutConfig.ur_rtde(),
                                 frame_source=lambda: None)
    assert w.adapter_config.state_layout is not None and w.adapter_config.state_layout.action_dim == 7
    assert w.state_layout_source.startswith("inferred")
    assert w.presenter.active


def test_the_view_helpers_refuse_what_they_cannot_turn():
    from equitac_sdk.adapters.tactile_view import canonical_tactile_batch
    from equitac_sdk.errors import FrameDtypeError

    img = np.zeros((1, 24, 32, 3), np.uint8)
    for angle in (None, float("nan"), "0.3", True):
        with pytest.raises(InputError):
            turn_back_image(img[0], angle)
    with pytest.raises(InputError):
        canonical_tactile_batch(img, [0.3], backgrounds=[None, None])
    with pytest.raises(FrameDtypeError):
        canonical_tactile_batch(img, [0.3], kind="normals")  # camera pixels are not normals
    layout = ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7, action_dim=8)
    state = np.array([[0.4, 0.0, 0.2, 0.0, 0.0, 0.0, 1.0, 1.0]])
    with pytest.raises(InputError):
        StatePresenter(layout).present({"observation.state": state}, [0.1], [CorrectionHistory()] * 2)
