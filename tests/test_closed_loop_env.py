"""Closed-loop tasks: MuJoCo vs Pinocchio, the gymnasium API, conditions, the poke, success tests.

Real parts: MuJoCo physics, the shipped UR5 URDF through both MuJoCo and Pinocchio,
Taxim frames from the real GelSight calibration (a coarse 10 deg cache grid here, so
a fresh machine builds it in seconds; the envs default to 0.5 deg).
"""
import math

import gymnasium as gym
import mujoco
import numpy as np
import pytest

import equitac_sdk.sim.closed_loop as cl
from equitac_sdk.errors import ConfigError, InputError, NonFiniteError
from equitac_sdk.kinematics import RobotKinematics
from equitac_sdk.sim.closed_loop.env import action_to_pose, pose_to_action
from equitac_sdk.sim.closed_loop.expert import make_expert, run_episode
from equitac_sdk.sim.closed_loop.scene import build_scene, site_pose
from equitac_sdk.sim.closed_loop.tasks import TASKS
from equitac_sdk.sim.closed_loop.tasks.base import rot_tcp_z

COARSE = {"tactile_step_deg": 10.0}


def _env(task, condition="no_var", **kw):
    return cl.make_env(task, condition, **{**COARSE, **kw})


def test_mujoco_and_pinocchio_ur5_agree_on_the_tcp_to_1e_6_m():
    scene = build_scene(TASKS["flower"]())
    data = mujoco.MjData(scene.model)
    kin = RobotKinematics.ur5()
    rng = np.random.default_rng(0)
    worst_p, worst_r = 0.0, 0.0
    for _ in range(200):
        q = rng.uniform(kin.lower_limits_rad * 0.5, kin.upper_limits_rad * 0.5)
        data.qpos[scene.arm_qpos_adr] = q
        mujoco.mj_kinematics(scene.model, data)
        T_mj = site_pose(data, scene.tcp_site)
        T_pin = kin.forward_kinematics(q)
        worst_p = max(worst_p, float(np.linalg.norm(T_mj[:3, 3] - T_pin[:3, 3])))
        worst_r = max(worst_r, float(np.abs(T_mj[:3, :3] - T_pin[:3, :3]).max()))
    assert worst_p < 1e-6 and worst_r < 1e-6, (worst_p, worst_r)


@pytest.mark.parametrize("env_id", sorted(cl.ENV_IDS))
def test_registered_ids_follow_the_gymnasium_api(env_id):
    env = gym.make(env_id, condition="var_init", **COARSE)
    obs, info = env.reset(seed=3)
    u = env.unwrapped
    assert u.dt_s == pytest.approx(1 / 30)
    assert env.observation_space.contains(obs), {k: (v.shape, v.dtype) for k, v in obs.items()}
    assert obs["scene"].shape == (len(u.task.scene_fields),)
    assert obs["tactile"].shape == (240, 320, 3) and obs["tactile"].dtype == np.uint8
    assert set(info) >= {"in_hand_yaw_rad", "success", "failure_reason", "task_error"}
    assert 15 <= abs(math.degrees(info["in_hand_yaw_rad"])) <= 40  # var_init range
    hold = pose_to_action(u.measured_T_world_tcp())
    obs, reward, terminated, truncated, info = env.step(hold)
    assert env.observation_space.contains(obs)
    assert obs["time_s"][0] == pytest.approx(1 / 30)
    assert not terminated and not truncated and reward == 0.0
    env.close()


def test_same_seed_same_episode_and_the_layout_is_shared_across_conditions():
    a, b = _env("straw"), _env("straw")
    oa, _ = a.reset(seed=5)
    ob, _ = b.reset(seed=5)
    act = pose_to_action(a.measured_T_world_tcp())
    for _ in range(5):
        oa, *_ , ia = a.step(act)
        ob, *_ , ib = b.step(act)
    for k in oa:
        np.testing.assert_array_equal(oa[k], ob[k])
    assert ia["in_hand_yaw_rad"] == ib["in_hand_yaw_rad"]
    c = _env("straw", "var_init")
    oc, _ = c.reset(seed=5)
    np.testing.assert_array_equal(oc["scene"], a.task.scene_observation(a.layout))
    assert c.layout.held_object == a.layout.held_object


def test_the_tactile_frame_follows_the_hinge_and_the_scene_never_shows_it():
    env = _env("flower")
    env.reset(seed=0)
    f0 = env._observation()["tactile"].astype(int)
    scene0 = env._observation()["scene"].copy()
    env.data.qpos[env.scene.hinge_qpos_adr] = math.radians(30.0)
    mujoco.mj_forward(env.model, env.data)
    obs = env._observation()
    assert np.abs(obs["tactile"].astype(int) - f0).mean() > 1.0
    np.testing.assert_array_equal(obs["scene"], scene0)


def test_turning_the_tcp_by_minus_the_yaw_puts_the_object_back_where_it_was():
    env = _env("draw", "var_init")
    env.reset(seed=1)
    theta = env.in_hand_yaw_rad
    tip = env.data.site_xpos[env.scene.sites["tool"]].copy()
    T = env.measured_T_world_tcp()
    T_corr = T.copy()
    T_corr[:3, :3] = T[:3, :3] @ rot_tcp_z(-theta)
    # canonical tip: where the tip would be at hinge 0
    env.data.qpos[env.scene.hinge_qpos_adr] = 0.0
    mujoco.mj_forward(env.model, env.data)
    tip_canonical = env.data.site_xpos[env.scene.sites["tool"]].copy()
    env.data.qpos[env.scene.hinge_qpos_adr] = theta
    mujoco.mj_forward(env.model, env.data)
    assert np.linalg.norm(tip - tip_canonical) > 0.03
    for _ in range(20):
        *_, info = env.step(pose_to_action(T_corr))
    tip_after = env.data.site_xpos[env.scene.sites["tool"]]
    assert np.linalg.norm(tip_after - tip_canonical) < 0.003


def test_the_poke_turns_the_object_by_about_the_intended_angle():
    env = _env("flower", "pert")
    obs, info = env.reset(seed=2)
    hold = pose_to_action(env.measured_T_world_tcp())
    for _ in range(int(env.poke["start_s"] / env.dt_s) + 30):
        obs, _, term, trunc, info = env.step(hold)
    p = info["poke"]
    assert p["applied"] and p["done"] and p["end_s"] - p["start_s"] < 0.3  # a short pulse
    assert 15 <= abs(math.degrees(p["intended_delta_rad"])) <= 35
    # the recorded change is the one the object kept, close to the intended one
    turned = info["in_hand_yaw_rad"] - info["initial_yaw_rad"]
    assert p["yaw_change_rad"] == pytest.approx(turned, abs=math.radians(0.5))
    assert turned == pytest.approx(p["intended_delta_rad"], rel=0.15)


def test_the_object_holds_its_in_hand_yaw_against_gravity():
    env = _env("pour", "var_init")  # the heaviest, off-axis object
    _, info = env.reset(seed=0)
    hold = pose_to_action(env.measured_T_world_tcp())
    for _ in range(60):
        *_, info2 = env.step(hold)
    assert abs(info2["in_hand_yaw_rad"] - info["in_hand_yaw_rad"]) < math.radians(0.5)


@pytest.mark.slow
@pytest.mark.parametrize("task", sorted(TASKS))
def test_the_expert_succeeds_in_no_var_and_fails_with_an_unseen_in_hand_yaw(task):
    expert = make_expert(task)
    ok = run_episode(_env(task), expert, seed=0, keep_tactile=False)
    assert ok["success"], ok["failure_reason"]
    assert ok["actions"].shape[1] == 8 and ok["chunks"].shape[1:] == (16, 8)
    bad = run_episode(_env(task, "var_init"), expert, seed=0, keep_tactile=False)
    assert not bad["success"] and bad["failure_reason"]


@pytest.mark.slow
def test_an_oracle_correction_of_the_expert_succeeds_under_var_init():
    """The env is correctable the way EquiTac corrects: T_tcp @ Rot_z(-theta) restores the task."""
    env = _env("flower", "var_init")
    expert = make_expert("flower")
    obs, info = env.reset(seed=0)
    expert.reset(env, 0)
    done, k = False, 3
    while not done:
        if k >= 3:
            chunk, k = expert.act(obs), 0
        T, g = action_to_pose(chunk[k])
        k += 1
        T[:3, :3] = T[:3, :3] @ rot_tcp_z(-info["in_hand_yaw_rad"])
        obs, _, term, trunc, info = env.step(pose_to_action(T, g))
        done = term or trunc
    assert info["success"], info["failure_reason"]


def test_bad_input_raises_typed_errors():
    with pytest.raises(ConfigError):
        cl.make_env("juggle")
    with pytest.raises(ConfigError):
        cl.make_env("flower", "windy")
    with pytest.raises(ConfigError):
        cl.make_env("flower", render_mode="human")
    env = _env("flower")
    with pytest.raises(ConfigError):
        env.step(np.zeros(8))  # before reset
    env.reset(seed=0)
    good = pose_to_action(env.measured_T_world_tcp())
    with pytest.raises(InputError):
        env.step(good[:7])
    with pytest.raises(NonFiniteError):
        env.step(np.r_[good[:7], np.nan])
    with pytest.raises(InputError):
        env.step(np.r_[good[:3], 0, 0, 0, 0, 1.0])
    a = good.copy()
    env.step(a)
    np.testing.assert_array_equal(a, good)  # the action is not modified in place


def test_a_disturbance_pushes_the_executed_targets_and_keeps_the_operators_targets_as_labels():
    """DART: the robot is pushed off the plan, the recorded labels are where the operator wanted it."""
    from equitac_sdk.sim.closed_loop.expert import Disturbance

    env = _env("flower")
    clean = run_episode(env, make_expert("flower"), seed=0, keep_tactile=False)
    np.testing.assert_array_equal(clean["executed_actions"], clean["actions"])
    pushed_expert = make_expert("flower", disturbance=Disturbance(amplitude_m=0.004))
    pushed = run_episode(env, pushed_expert, seed=0, keep_tactile=False)
    push = pushed["executed_actions"][:, :3] - pushed["actions"][:, :3]
    assert 0.001 < np.abs(push).max() <= math.sqrt(2) * 0.004 + 1e-9       # pushes of the stated size
    np.testing.assert_array_equal(pushed["executed_actions"][:, 3:], pushed["actions"][:, 3:])  # never the yaw
    t = np.arange(len(push)) * env.unwrapped.dt_s + env.unwrapped.dt_s
    np.testing.assert_allclose(push, np.stack([pushed_expert.push_m(v) for v in t]), atol=1e-12)
    n = min(len(pushed["actions"]), len(clean["actions"]))  # the episodes end when the stem is in (step may differ)
    drift = np.abs(pushed["obs"]["tcp_pose"][:n, :3] - clean["obs"]["tcp_pose"][:n, :3]).max()
    assert drift > 0.001                                                   # the robot really went off the plan
    assert abs(pushed["in_hand_yaw_rad"][0]) <= math.radians(2)            # still a canonical demonstration


def test_collect_demonstrations_returns_successful_canonical_episodes():
    from equitac_sdk.sim.closed_loop.expert import collect_demonstrations

    eps = collect_demonstrations("straw", 2, seed=0, keep_tactile=lambda f: f[::40, ::40].copy(), progress=False,
                                 **COARSE)
    assert len(eps) == 2
    for ep in eps:
        T = len(ep["actions"])
        assert ep["success"] and ep["condition"] == "no_var"
        assert ep["obs"]["q"].shape == (T, 6) and ep["obs"]["tactile"].shape == (T, 6, 8, 3)
        assert ep["in_hand_yaw_rad"].shape == (T + 1,) and abs(ep["in_hand_yaw_rad"][0]) <= math.radians(2)
        np.testing.assert_array_equal(ep["chunk_steps"][:3], [0, 3, 6])
        np.testing.assert_array_equal(ep["actions"][0], ep["chunks"][0][0])
