"""The in-hand slip in the closed-loop scene (issue 23): slides on the pad beside the hinge, the Slip and
Slip + turn conditions, slid tactile frames, and the base policy's view with the shift taken out.

Real parts: MuJoCo physics of the shipped scene, Taxim renders of the slid object (a coarse 10 deg yaw grid,
as tests/test_closed_loop_env.py uses).
"""
import math

import mujoco
import numpy as np
from hypothesis import given, settings, strategies as st

import equitac_sdk.sim.closed_loop as cl
from equitac_sdk.adapters.proprioception import remove_shift_and_turn
from equitac_sdk.correction.slip import translated_in_tcp
from equitac_sdk.chunk import ActionChunk
from equitac_sdk.geometry import se3
from equitac_sdk.sim.closed_loop.env import pose_to_action
from equitac_sdk.sim.closed_loop.scene import site_pose

COARSE = {"tactile_step_deg": 10.0}


def _hold(env, steps):
    T = env.unwrapped.measured_T_world_tcp()
    info = None
    for _ in range(steps):
        _, _, _, _, info = env.step(pose_to_action(T))
    return info


def test_the_held_object_sits_at_trans_d_rot_theta_in_the_tcp_frame():
    env = cl.make_env("flower", "no_var", **COARSE)
    env.reset(seed=0)
    u = env.unwrapped
    d, theta = np.array([0.003, -0.002]), 0.4
    u.data.qpos[u.scene.slide_qpos_adr] = d
    u.data.qpos[u.scene.hinge_qpos_adr] = theta
    mujoco.mj_forward(u.model, u.data)
    T_tcp = site_pose(u.data, u.scene.tcp_site)
    T_held = np.eye(4)
    T_held[:3, :3] = u.data.xmat[u.scene.held_body].reshape(3, 3)
    T_held[:3, 3] = u.data.xpos[u.scene.held_body]
    expected = se3.homogeneous(se3.rot_z(theta), np.array([d[0], d[1], 0.0]))
    np.testing.assert_allclose(np.linalg.inv(T_tcp) @ T_held, expected, atol=1e-9)
    np.testing.assert_allclose(u.in_hand_shift_m, d)


def test_the_grip_holds_the_heaviest_object_against_gravity():
    """MuJoCo's soft dry friction creeps; the slides' impedance keeps the teacup (87 g) within 0.05 mm in 10 s."""
    env = cl.make_env("pour", "no_var", **COARSE)
    env.reset(seed=1000)
    info = _hold(env, 300)
    assert float(np.hypot(*info["in_hand_shift_m"])) < 5e-5
    assert info["slip"] is None


def test_a_slip_push_slides_the_object_as_drawn_and_changes_no_other_draw():
    for seed in (1000, 1001, 1002):
        env = cl.make_env("flower", "slip", **COARSE)
        _, info0 = env.reset(seed=seed)
        ref = cl.make_env("flower", "no_var", **COARSE)
        _, ref_info = ref.reset(seed=seed)
        assert info0["initial_yaw_rad"] == ref_info["initial_yaw_rad"]  # the slip has its own generator
        np.testing.assert_array_equal(env.unwrapped.layout.start_tcp_m, ref.unwrapped.layout.start_tcp_m)
        info = _hold(env, 75)
        slip = info["slip"]
        d, got = np.array(slip["intended_shift_m"]), np.array(slip["shift_change_m"])
        assert slip["done"] and 2e-3 <= np.hypot(*d) <= 6e-3
        assert 0.75 <= np.hypot(*got) / np.hypot(*d) <= 1.3, (d, got)
        turn = abs((math.atan2(got[1], got[0]) - math.atan2(d[1], d[0]) + math.pi) % (2 * math.pi) - math.pi)
        assert math.degrees(turn) < 15.0, (d, got)
        assert abs(info["in_hand_yaw_rad"] - info0["in_hand_yaw_rad"]) < math.radians(1.0)  # no turn in "slip"


def test_slip_turn_slides_and_turns_at_once():
    env = cl.make_env("flower", "slip_turn", **COARSE)
    _, info0 = env.reset(seed=1000)
    info = _hold(env, 75)
    assert info["poke"]["start_s"] == info["slip"]["start_s"]
    assert abs(info["poke"]["yaw_change_rad"]) > math.radians(10.0)
    assert float(np.hypot(*info["in_hand_shift_m"])) > 1.5e-3


def test_a_slid_object_is_rendered_where_it_slid_and_pressed_as_firmly():
    env = cl.make_env("flower", "no_var", **COARSE)
    env.reset(seed=0)
    cache = env.unwrapped.tactile["stem"]
    bg = cache.background.astype(int)
    centred = np.abs(cache.clean_frame(0.0).astype(int) - bg).sum(-1) > 12
    slid_frame = cache.slid_frame(0.0, (4.0, 0.0))
    slid = np.abs(slid_frame.astype(int) - bg).sum(-1) > 12
    cols = np.arange(bg.shape[1])
    moved_px = (cols[None, :] * slid).sum() / slid.sum() - (cols[None, :] * centred).sum() / centred.sum()
    assert abs(moved_px * cache.renderer.mm_per_px - 4.0) < 0.3  # sensor x = image columns
    assert slid.sum() > 0.7 * centred.sum()  # the dome's drop made up by the grip: the contact stays
    assert cache.slid_frame(0.0, (4.01, 0.0)) is slid_frame  # memoised on the 0.05 mm grid
    frame = cache.frame(0.0, None, (4.0, 0.0))
    np.testing.assert_array_equal(frame, slid_frame)
    assert frame is not slid_frame


@settings(max_examples=40, deadline=None)
@given(st.floats(-1.5, 1.5), st.floats(-0.01, 0.01), st.floats(-0.01, 0.01), st.floats(-3.0, 3.0))
def test_the_base_policy_is_shown_the_pose_without_the_shift_and_the_turn(alpha, dx, dy, yaw):
    T_i = se3.homogeneous(se3.rot_z(yaw), np.array([0.4, -0.1, 0.2]))
    sent = translated_in_tcp(ActionChunk.from_matrices(T_i[None]).turned_about_tcp_z(alpha), np.array([dx, dy]))
    np.testing.assert_allclose(remove_shift_and_turn(sent.T_world_tcp, alpha, (dx, dy)), T_i[None], atol=1e-12)


def test_an_object_slid_off_the_pad_leaves_no_contact():
    env = cl.make_env("flower", "no_var", **COARSE)
    env.reset(seed=0)
    cache = env.unwrapped.tactile["stem"]
    frame = cache.slid_frame(0.0, (12.0, 0.0))  # beyond the pad's 9.4 mm half width: the stem is off it
    np.testing.assert_array_equal(frame, cache.background)
    partly = cache.slid_frame(0.0, (0.0, -7.5))  # past the dome's steep edge along the stem: what is left shows
    assert partly.shape == cache.background.shape


def test_a_run_with_slips_trains_on_slid_canonical_frames_too():
    from equitac_sdk.bench.closed_loop.estimator import slid_canonical_frames
    from equitac_sdk.bench.closed_loop.protocol import FULL_PROTOCOL, SLIP_SLID_FRAMES

    assert FULL_PROTOCOL.estimator.slid_frames == 0
    assert FULL_PROTOCOL.with_selection(conditions=["pert"]).estimator.slid_frames == 0
    assert FULL_PROTOCOL.with_selection(conditions=["no_var", "slip"]).estimator.slid_frames == SLIP_SLID_FRAMES
    env = cl.make_env("flower", "no_var", **COARSE)
    env.reset(seed=0)
    cache = env.unwrapped.tactile["stem"]
    frames = slid_canonical_frames(cache, 2, seed=0)
    assert frames.shape == (2,) + cache.background.shape
    centred = cache.clean_frame(0.0).astype(int)
    assert all(np.abs(f.astype(int) - centred).mean() > 1.0 for f in frames)  # moved, not the centred grasp
    np.testing.assert_array_equal(frames, slid_canonical_frames(cache, 2, seed=0))  # seeded


# -- an off-centre grasp: the in-hand turn pivots about the grasp point, not the TCP (issue 23, item 4) -------
@settings(max_examples=40, deadline=None)
@given(st.floats(-0.006, 0.006), st.floats(-0.006, 0.006), st.floats(-0.005, 0.005), st.floats(-0.005, 0.005),
       st.floats(-1.5, 1.5), st.floats(-0.05, 0.05), st.floats(-0.05, 0.05))
def test_a_turn_about_the_grasp_point_is_a_turn_about_the_pad_centre_and_pad_pose_shift(px, py, dx, dy, theta, x, y):
    """Trans(p + d) Rot(theta) (the scene's chain for a grasp at p) = Trans(s) Rot(theta) Trans(p), s the
    pad_pose_shift_m: what the translation mode must take back after turning the chunk about the TCP."""
    from equitac_sdk.sim.closed_loop.tasks.base import pad_pose_shift_m

    s = pad_pose_shift_m((px, py), (dx, dy), theta)
    point = np.array([x, y, 0.0])
    scene = se3.homogeneous(se3.rot_z(theta), np.array([px + dx, py + dy, 0.0]))
    centred = se3.homogeneous(se3.rot_z(theta), np.array([s[0], s[1], 0.0])) @ se3.homogeneous(
        np.eye(3), np.array([px, py, 0.0]))
    np.testing.assert_allclose((scene @ np.append(point, 1.0))[:3], (centred @ np.append(point, 1.0))[:3], atol=1e-12)
    np.testing.assert_allclose(pad_pose_shift_m((0.0, 0.0), (dx, dy), theta), [dx, dy], atol=1e-15)


def test_draw_off_centre_holds_the_brush_off_the_pad_centre_and_turns_it_about_the_grasp():
    from equitac_sdk.sim.closed_loop.expert import make_expert, run_episode
    from equitac_sdk.sim.closed_loop.tasks.draw import OFF_CENTRE_GRASP_M

    env = cl.make_env("draw_off_centre", "no_var", **COARSE)
    _, info = env.reset(seed=0)
    u = env.unwrapped
    p = np.array(OFF_CENTRE_GRASP_M)
    u.data.qpos[u.scene.hinge_qpos_adr] = 0.5
    mujoco.mj_forward(u.model, u.data)
    T_held = np.eye(4)
    T_held[:3, :3] = u.data.xmat[u.scene.held_body].reshape(3, 3)
    T_held[:3, 3] = u.data.xpos[u.scene.held_body]
    expected = se3.homogeneous(se3.rot_z(0.5), np.array([p[0], p[1], 0.0]))  # the pivot stays at the grasp point
    np.testing.assert_allclose(np.linalg.inv(site_pose(u.data, u.scene.tcp_site)) @ T_held, expected, atol=1e-9)
    cache = u.tactile["brush"]
    np.testing.assert_allclose(cache.grasp_offset_mm, p * 1e3)
    contact = np.abs(cache.clean_frame(0.0).astype(int) - cache.background.astype(int)).sum(-1) > 12
    cols = np.arange(contact.shape[1]) - (contact.shape[1] - 1) / 2
    x_mm = (cols[None, :] * contact).sum() / contact.sum() * cache.renderer.mm_per_px
    assert abs(x_mm - p[0] * 1e3) < 0.6, x_mm  # the contact sits at the grasp (sensor x = TCP x)
    info = _hold(env, 1)  # the env reports the grasp's turn as the pad-centre shift the bench measures
    from equitac_sdk.sim.closed_loop.tasks.base import pad_pose_shift_m

    np.testing.assert_allclose(info["pad_pose_shift_m"],
                               pad_pose_shift_m(p, info["in_hand_shift_m"], info["in_hand_yaw_rad"]), atol=1e-12)
    assert np.linalg.norm(info["pad_pose_shift_m"]) > 0.001  # (I - R(0.5)) p: 2 mm for p = 4 mm
    env = cl.make_env("draw_off_centre", "no_var", **COARSE)
    result = run_episode(env, make_expert("draw_off_centre"), seed=3)  # the plan puts the tip on the rectangle
    assert result["success"], result["failure_reason"]
