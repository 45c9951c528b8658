"""Policy wrappers are drop-in: same methods, shapes, dtypes; bit for bit without contact or disabled.

Real parts only: the corrector is the shipped default bundle
(TactileCorrector.from_bundle()), the tactile frames are Taxim renders of the
bundle's demo object from the real GelSight calibration (the simulated
sensor), the base policy is the reference flow-matching policy (a real torch
policy with LeRobot's interface and action queue) or a plain function, and
joint-space chunks go through the shipped UR5 kinematics.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the torch half of the drop-in contract needs torch")
torch.set_num_threads(1)
pytest.importorskip("taxim", reason="contact frames are rendered with the sim extra (taxim + jax)")

from equitac_sdk import ActionChunk, TactileCorrector, TactileFrame  # noqa: E402
from equitac_sdk.adapters import make_policy_adapter  # noqa: E402
from equitac_sdk.adapters.action_layout import ActionLayoutConfig  # noqa: E402
from equitac_sdk.adapters.flow_matching import FlowMatchingConfig, FlowMatchingPolicy, make_draw_demonstrations  # noqa: E402
from equitac_sdk.adapters.flow_matching.training import observation_batch  # noqa: E402
from equitac_sdk.adapters.generic import EquitacCallablePolicy  # noqa: E402
from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy  # noqa: E402
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor  # noqa: E402
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest  # noqa: E402
from equitac_sdk.errors import ChunkError, ConfigError, InputError  # noqa: E402
from equitac_sdk.geometry import se3  # noqa: E402
from equitac_sdk.sim import DEMO_OBJECT  # noqa: E402

_, MANIFEST = read_manifest(DEFAULT_BUNDLE)
DEMOS = make_draw_demonstrations(4, seed=0)
FM_CFG = FlowMatchingConfig(n_action_steps=3)
YAW_RAD = math.radians(25.0)


SIM = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": tuple(MANIFEST.frame_hw_px),
                              "render_hw_px": tuple(MANIFEST.frame_hw_px), "yaw_grid_rad": 0.0})


@pytest.fixture(scope="module")
def scene():
    """Clean frames of the demo object (in contact at a yaw, and lifted off) at the bundle's frame size."""
    return {"contact": SIM.render_clean(yaw_rad=YAW_RAD, contact=True),
            "background": SIM.render_clean(contact=False)}


def fresh(image):
    """A frame captured now (a source returning it is a sensor that just delivered it)."""
    return lambda: TactileFrame(image)


def corrector(**overrides):
    """The shipped bundle, given this sensor's own background (as the integration guide does)."""
    c = TactileCorrector.from_bundle(**overrides)
    c.reconstructor.set_background(SIM.render_clean(contact=False))
    return c


def fm_policy(seed=0):
    torch.manual_seed(seed)
    p = FlowMatchingPolicy(FM_CFG)
    p.set_normalization(DEMOS.training_arrays(FM_CFG.chunk_size))
    return p.eval()


def fm_batch(b=1, t=5):
    episodes = np.arange(b) % DEMOS.n_episodes
    states = np.stack([DEMOS.state(e, t) for e in episodes])
    return observation_batch(DEMOS, episodes, states, FM_CFG)


def noise(b=1, seed=1):
    return torch.randn(b, FM_CFG.chunk_size, FM_CFG.action_dim, generator=torch.Generator().manual_seed(seed))


def rotations(actions):
    a = actions.detach().double().numpy() if torch.is_tensor(actions) else np.asarray(actions, np.float64)
    return se3.axis_angle_to_matrix(a[..., 3:6])


# -- bit for bit when nothing is applied ---------------------------------------------------------------
@pytest.mark.parametrize("case", ["no_contact", "disabled", "stale_frame"])
def test_outputs_are_the_base_policys_bit_for_bit_when_nothing_is_applied(scene, case):
    image = scene["background"] if case == "no_contact" else scene["contact"]
    source = fresh(image) if case != "stale_frame" else (lambda: TactileFrame(image, TactileFrame(image).timestamp_s - 1.0))
    c = corrector(enabled=False) if case == "disabled" else corrector()
    base, twin = fm_policy(), fm_policy()
    wrapped = EquitacLeRobotPolicy(base, c, frame_source=source)
    batch = fm_batch()
    chunk = wrapped.predict_action_chunk(batch, noise=noise())
    assert torch.equal(chunk, twin.predict_action_chunk(batch, noise=noise()))
    assert wrapped.last_reports[0].status == case and not wrapped.last_reports[0].applied
    for k in range(2 * FM_CFG.n_action_steps):  # across a queue refill
        a = wrapped.select_action(batch, noise=noise(seed=k))
        b = twin.select_action(batch, noise=noise(seed=k))
        assert torch.equal(a, b) and a.dtype == b.dtype and a.shape == b.shape == (1, FM_CFG.action_dim)
    assert c.alpha_rad == 0.0


def test_the_very_object_is_returned_when_nothing_is_applied(scene):
    out = torch.randn(1, 4, 7, dtype=torch.float64)
    policy = EquitacCallablePolicy(lambda: out, corrector(), frame_source=fresh(scene["background"]))
    assert policy() is out
    arr = np.asarray(out[0].numpy(), dtype=np.float32)
    assert EquitacCallablePolicy(lambda: arr, corrector(enabled=False), frame_source=fresh(scene["contact"]))() is arr


# -- with contact: only the yaw about TCP z changes ---------------------------------------------------------
def test_with_contact_only_the_rotation_dims_change_by_the_reported_yaw(scene):
    base, twin = fm_policy(), fm_policy()
    c = corrector()
    wrapped = EquitacLeRobotPolicy(base, c, ActionLayoutConfig.ur_rtde(), frame_source=fresh(scene["contact"]))
    batch = fm_batch()
    want = twin.predict_action_chunk(batch, noise=noise())
    before = {k: v.clone() for k, v in batch.items()}
    got = wrapped.predict_action_chunk(batch, noise=noise())
    report = wrapped.last_reports[0]
    assert report.applied and report.status == "applied", report.message
    assert got.shape == want.shape and got.dtype == want.dtype and got.device == want.device
    assert torch.equal(got[..., :3], want[..., :3]) and torch.equal(got[..., 6], want[..., 6])
    alpha = report.correction.alpha_rad
    assert abs(alpha) > 1e-3
    R_want = rotations(want)[0] @ se3.rot_z(alpha)
    np.testing.assert_allclose(rotations(got)[0], R_want, atol=2e-6)  # float32 round trip
    for k in batch:
        assert torch.equal(batch[k], before[k])  # observations untouched


def test_select_action_keeps_the_base_queue_and_corrects_each_served_action(scene):
    base, twin = fm_policy(), fm_policy()
    c = corrector()
    # settling off: every call serves the base policy's next action (settling is tested below)
    wrapped = EquitacLeRobotPolicy(base, c, {"settle": {"enabled": False}}, frame_source=fresh(scene["contact"]))
    batch = fm_batch()
    alphas = []
    for k in range(2 * FM_CFG.n_action_steps):
        a = wrapped.select_action(batch, noise=noise(seed=k))
        b = twin.select_action(batch, noise=noise(seed=k))
        assert a.shape == b.shape == (1, FM_CFG.action_dim) and a.dtype == b.dtype
        assert torch.equal(a[:, :3], b[:, :3]) and torch.equal(a[:, 6], b[:, 6])
        alphas.append(wrapped.last_reports[0].correction.alpha_rad)
        np.testing.assert_allclose(rotations(a)[0], rotations(b)[0] @ se3.rot_z(alphas[-1]), atol=2e-6)
    assert len(base._queue) == len(twin._queue)
    # the proportional update moves alpha monotonically towards its target
    assert np.all(np.diff(np.abs(alphas)) > 0)
    wrapped.reset()
    assert c.alpha_rad == 0.0 and len(base._queue) == 0


def test_while_a_correction_settles_select_action_holds_the_base_queue_and_resumes(scene):
    """Settling: the base policy is not called (its queue stands still) until |alpha_t - alpha| is small."""
    base, twin = fm_policy(), fm_policy()
    c = corrector()
    wrapped = EquitacLeRobotPolicy(base, c, {"settle": {"threshold_deg": 1.0, "release_deg": 0.5}},
                                   frame_source=fresh(scene["contact"]))
    batch = fm_batch()
    first = wrapped.select_action(batch, noise=noise(seed=0))
    twin.select_action(batch, noise=noise(seed=0))
    gap = abs(wrapped.last_reports[0].correction.alpha_t_rad - c.alpha_rad)
    assert np.degrees(gap) > 1.0 and wrapped.settling  # the first step of a large correction opens a hold
    queue_during_hold, held_calls = len(base._queue), 0
    while wrapped.settling:
        a = wrapped.select_action(batch, noise=noise(seed=99))
        held_calls += 1
        assert len(base._queue) == queue_during_hold  # the base policy was not asked
        assert torch.equal(a[:, :3], first[:, :3])  # the same base action, re-corrected
        np.testing.assert_allclose(rotations(a)[0], rotations(wrapped.last_base_actions)[0] @ se3.rot_z(c.alpha_rad),
                                   atol=2e-6)
        assert held_calls < 100
    assert held_calls >= 1 and np.degrees(abs(wrapped.last_reports[0].correction.alpha_t_rad - c.alpha_rad)) < 0.5
    wrapped.select_action(batch, noise=noise(seed=1))  # settled: the base queue moves on
    assert len(base._queue) == queue_during_hold - 1
    assert wrapped.settlers[0].events and wrapped.settlers[0].events[0].ended == "settled"


def test_generic_callable_numpy_in_numpy_out_and_chunks_in_chunks_out(scene):
    rng = np.random.default_rng(0)
    T = se3.homogeneous(se3.axis_angle_to_matrix(rng.normal(size=(6, 3))), rng.uniform(-0.3, 0.3, (6, 3)))
    actions = np.concatenate([ActionChunk.from_matrices(T).to_pos_axis_angle(), rng.uniform(0, 1, (6, 1))], 1)
    actions = actions.astype(np.float32)
    keep = actions.copy()
    policy = make_policy_adapter("callable", lambda obs: {"action": actions, "obs": obs}, corrector(),
                                 {"output_key": "action"}, frame_source=fresh(scene["contact"]))
    out = policy("o")
    assert out["obs"] == "o" and isinstance(out["action"], np.ndarray) and out["action"].dtype == np.float32
    np.testing.assert_array_equal(actions, keep)
    np.testing.assert_array_equal(out["action"][:, [0, 1, 2, 6]], actions[:, [0, 1, 2, 6]])
    assert policy.last_reports[0].applied
    chunk = ActionChunk.from_matrices(T)
    chunk_policy = EquitacCallablePolicy(lambda: chunk, corrector(), frame_source=fresh(scene["contact"]))
    corrected = chunk_policy()
    assert isinstance(corrected, ActionChunk) and not corrected.equals(chunk)
    np.testing.assert_array_equal(corrected.T_world_tcp[:, :3, 3], chunk.T_world_tcp[:, :3, 3])
    none_yet = EquitacCallablePolicy(lambda: chunk, corrector(), frame_source=lambda: None)
    assert none_yet() is chunk and none_yet.last_reports[0].status == "no_frame"


def test_a_batch_gets_one_corrector_and_one_sensor_per_robot(scene):
    base, twin = fm_policy(), fm_policy()
    # both frames are read at once and corrected one after the other: not a staleness test
    wrapped = EquitacLeRobotPolicy(base, [corrector(max_frame_age_s=2.0), corrector(max_frame_age_s=2.0)],
                                   frame_source=[fresh(scene["contact"]), fresh(scene["background"])])
    batch = fm_batch(b=2)
    got = wrapped.predict_action_chunk(batch, noise=noise(b=2))
    want = twin.predict_action_chunk(batch, noise=noise(b=2))
    assert [r.status for r in wrapped.last_reports] == ["applied", "no_contact"]
    assert torch.equal(got[1], want[1]) and not torch.equal(got[0], want[0])
    with pytest.raises(ConfigError, match="a batch of 2 needs 2 correctors"):
        EquitacLeRobotPolicy(fm_policy(), corrector(), frame_source=[fresh(scene["contact"])] * 2) \
            .predict_action_chunk(batch, noise=noise(b=2))


def test_tactile_frames_can_ride_in_the_batch_as_lerobot_images(scene):
    base = fm_policy()
    wrapped = EquitacLeRobotPolicy(base, corrector(), {"tactile_key": "observation.images.tactile"})
    batch = fm_batch()
    batch["observation.images.tactile"] = torch.from_numpy(scene["contact"]).permute(2, 0, 1)[None].float() / 255.0
    wrapped.predict_action_chunk(batch, noise=noise())
    assert wrapped.last_reports[0].applied
    with pytest.raises(InputError, match="observation.images.tactile"):
        wrapped.predict_action_chunk(fm_batch(), noise=noise())


# -- joint space: FK -> correct -> IK, never a failed step ----------------------------------------------------
def _ur5():
    from equitac_sdk.kinematics.robot import RobotKinematics
    from equitac_sdk.kinematics.tcp import TcpConfig

    return RobotKinematics.ur5(TcpConfig.identity())  # TCP on the flange: TCP z = wrist 3 axis


def _joint_chunk(q_last):
    q0 = np.array([0.1, -1.4, 1.6, -1.8, -1.57, q_last])
    q = q0[None] + np.linspace(0, 0.05, 5)[:, None] * np.array([1, 0.5, -0.5, 0.3, 0.2, 0.0])
    return np.concatenate([q, np.full((5, 1), 0.8)], axis=1)


def test_joint_space_chunks_are_corrected_through_the_kinematics(scene):
    kin = _ur5()
    actions = _joint_chunk(0.3)
    policy = EquitacCallablePolicy(lambda: actions, corrector(), {"layout": ActionLayoutConfig.ur5_joints()},
                                   frame_source=fresh(scene["contact"]), kinematics=kin)
    out = policy()
    report = policy.last_reports[0]
    assert report.applied, report.message
    alpha = report.correction.alpha_rad
    T_base = kin.forward_kinematics_batch(actions[:, :6])
    T_new = kin.forward_kinematics_batch(out[:, :6])
    np.testing.assert_allclose(T_new, T_base @ se3.transform_rot_z(alpha), atol=1e-6)
    np.testing.assert_array_equal(out[:, 6], actions[:, 6])


def test_a_step_whose_ik_would_leave_the_limits_leaves_the_chunk_unchanged(scene):
    kin = _ur5()
    probe = corrector()
    alpha = probe.correct(ActionChunk.from_joint_positions(_joint_chunk(0.0)[:, :6], kin),
                          TactileFrame(scene["contact"]), commit=False).alpha_rad
    # wrist 3 sits at the limit the correction would have to cross
    limit = kin.upper_limits_rad[5] if alpha > 0 else kin.lower_limits_rad[5]
    actions = _joint_chunk(limit)
    c = corrector()
    policy = EquitacCallablePolicy(lambda: actions, c, {"layout": ActionLayoutConfig.ur5_joints()},
                                   frame_source=fresh(scene["contact"]), kinematics=kin)
    out = policy()
    report = policy.last_reports[0]
    assert out is actions and not report.applied and report.status == "ik_refused"
    assert report.failed_steps and "IK refused" in report.message
    assert c.alpha_rad == 0.0  # the corrector's state did not advance


# -- drop-in details and typed errors -----------------------------------------------------------------------
def test_the_wrapper_forwards_everything_else_to_the_base_policy(scene):
    base = fm_policy()
    wrapped = EquitacLeRobotPolicy(base, corrector(), frame_source=fresh(scene["contact"]))
    assert wrapped.config is base.config  # the base policy's own config, as code around it expects
    assert wrapped.eval() is wrapped and wrapped.to("cpu") is wrapped
    assert sum(p.numel() for p in wrapped.parameters()) == sum(p.numel() for p in base.parameters())
    wrapped.some_flag = 3
    assert base.some_flag == 3


def test_bad_wiring_is_a_typed_error(scene):
    with pytest.raises(ConfigError, match="lacks"):
        EquitacLeRobotPolicy(object(), corrector(), frame_source=fresh(scene["contact"]))
    with pytest.raises(ConfigError, match="expected a TactileCorrector"):
        EquitacLeRobotPolicy(fm_policy(), "corrector", frame_source=fresh(scene["contact"]))
    with pytest.raises(ConfigError, match="no tactile frames"):
        EquitacLeRobotPolicy(fm_policy(), corrector())
    with pytest.raises(ConfigError, match="invalid LeRobotAdapterConfig"):
        EquitacLeRobotPolicy(fm_policy(), corrector(), {"layout": {"gripper_index": 4}},
                             frame_source=fresh(scene["contact"]))
    bad = EquitacCallablePolicy(lambda: np.zeros((3, 5)), corrector(), frame_source=fresh(scene["contact"]))
    with pytest.raises(ChunkError, match="width 5"):
        bad()
    with pytest.raises(ConfigError, match="unknown policy adapter"):
        make_policy_adapter("tensorflow", fm_policy(), corrector())


def test_a_disconnected_sensor_is_an_error_from_the_policy_call_not_stale_actions(tmp_path, scene):
    from equitac_sdk.adapters.replay import ReplayTactileSensor, write_frame_folder
    from equitac_sdk.errors import SensorError

    write_frame_folder([scene["contact"], scene["contact"]], tmp_path)
    sensor = ReplayTactileSensor({"path": str(tmp_path), "rate_hz": 100.0, "loop": False})
    wrapped = EquitacLeRobotPolicy(fm_policy(), corrector(), frame_source=sensor)
    with sensor:
        with pytest.raises(SensorError, match="ended after 2 frames"):
            for _ in range(50):  # the recording ends within 2 frames; the capture thread then reports it
                sensor.read(1.0)
        with pytest.raises(SensorError, match="ended after 2 frames"):
            wrapped.select_action(fm_batch(), noise=noise())
