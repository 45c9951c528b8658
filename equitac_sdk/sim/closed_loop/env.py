"""EquitacTaskEnv: one gymnasium environment class for the four closed-loop tasks.

The API both the harness and any gymnasium user code against (issue 9):

  gymnasium.make("equitac/Flower-v0", condition="var_init", render_mode="rgb_array")
  equitac_sdk.sim.closed_loop.make_env("flower", "var_init", render_mode=None, **options)

Control: the env steps at the tactile sensor rate, `env.unwrapped.dt_s` = 1/30 s.
`step(action)`: action (8,) float64 [x, y, z (m, world), qx, qy, qz, qw
(T_world_tcp orientation; normalised here), gripper 0..1] is the TCP target for
the end of this step. The env solves IK with equitac_sdk.kinematics.RobotKinematics
(shipped UR5, default TcpConfig) seeded from the joints it commanded last,
interpolates the joint position targets linearly over the 16 MuJoCo substeps and
lets the physics run (servos, the in-hand hinge with friction and damping,
contacts, gravity, the poke torque).

Observation (dict): "q" (6,) rad measured joints; "tcp_pose" (7,) measured TCP
[pos m, quat xyzw]; "gripper" (1,) the commanded gripper value; "scene" (k,)
float64, what a camera-based tracker would report (task fixtures, m; the task's
`scene_fields`; never the in-hand yaw); "tactile" (240, 320, 3) uint8 RGB Taxim
frame of the current contact (nearest 0.5 deg cache frame + sensor noise);
"time_s" (1,). info: "in_hand_yaw_rad" (ground truth, logs only), "in_hand_shift_m" ((2,) the
object's slide on the pad along TCP x, y, ground truth, logs only), "pad_pose_shift_m" ((2,) the object's pose on
the pad against the canonical grasp as a turn about the pad centre and this shift: the slide, plus (I - R) p for an
off-centre grasp p, tasks.base.pad_pose_shift_m), "slip" (dict or None), "held_yaw_rad" (the
held object's world yaw against the canonical grasp's, held_yaw_rad()), "success",
"failure_reason" ("" while running or on success), "task_error" (task-specific,
unit in docs/closed_loop_envs.md), plus "held_object", "condition", "poke"
(dict or None), "ik_ok".
Episodes end: terminated on success or an irrecoverable failure, truncated at the
task's time limit (failure_reason then says what was missing). reward = 1 on the
step that succeeds, else 0.

Deviations from the issue's sketch, agreed by documenting them here:
- The grasp is not simulated: every episode starts with the object held on
  the hinge, and the gripper value is recorded, not acted on.
- Randomness: reset(seed=s) draws the layout from default_rng([s, 0]) and the
  condition's draws (initial yaw, poke) from default_rng([s, 1]), so one seed
  gives the same layout in every condition and for every method; sensor noise
  comes from default_rng([s, 2]), the slip push (slip, slip_turn) from default_rng([s, 3]).
- The in-hand slip (issue 23): the object slides on the pad along TCP x, y
  (scene.SlideParams: the grip's friction holds it); the tactile frame of a slid
  object is rendered by Taxim at its pose (TactileYawCache.slid_frame, memoised).
- options: tactile_step_deg (cache grid step, 0.5), tactile_noise (True),
  condition_options (dict of ConditionConfig overrides), camera ("overview" or
  "closeup"), render_hw_px ((240, 320)).
"""
from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, cast

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from equitac_sdk.errors import ConfigError, InputError, NonFiniteError
from equitac_sdk.geometry import se3
from equitac_sdk.kinematics import RobotKinematics, TcpConfig
from equitac_sdk.sim.closed_loop import conditions as cond
from equitac_sdk.sim.closed_loop.scene import ENV_DT_S, SUBSTEPS_PER_STEP, build_scene, site_pose
from equitac_sdk.sim.closed_loop.tactile_cache import DEFAULT_STEP_DEG, load_or_build
from equitac_sdk.sim.closed_loop.tasks import TASKS
from equitac_sdk.sim.closed_loop.tasks.base import (Q_HOME_RAD, R_WORLD_TCP_CANONICAL, SimState, Task,
                                                     interpolate_keyframes, pad_pose_shift_m)

TACTILE_HW_PX = (240, 320)
#: After the poke's push the object coasts; at rest (below this hinge speed) its turn is recorded.
POKE_REST_RAD_S = 0.02
#: After the slip push the object coasts; at rest (below this slide speed) its slide is recorded.
SLIP_REST_M_S = 0.002
#: Tool point samples per env step (every 4th substep), for path-based success tests.
TOOL_SAMPLES_PER_STEP = 4


def quat_xyzw(R: np.ndarray) -> np.ndarray:
    """(3, 3) rotation -> (4,) unit quaternion (x, y, z, w), w >= 0 (se3.matrix_to_quat_xyzw's
    convention, computed by MuJoCo's C routine: this runs several times per env step)."""
    q = np.empty(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).reshape(-1))
    out = np.array([q[1], q[2], q[3], q[0]])
    return -out if out[3] < 0 else out


def pose_to_action(T_world_tcp: np.ndarray, gripper: float = 1.0) -> np.ndarray:
    """(4, 4) T_world_tcp -> (8,) action [x, y, z, qx, qy, qz, qw, gripper]."""
    return np.concatenate([T_world_tcp[:3, 3], quat_xyzw(T_world_tcp[:3, :3]), [gripper]])


def action_to_pose(action) -> tuple[np.ndarray, float]:
    """(8,) action -> ((4, 4) T_world_tcp, gripper in [0, 1]); typed errors for bad input."""
    a = np.array(action, dtype=np.float64)
    if a.shape != (8,):
        raise InputError(f"action has shape {a.shape}; expected (8,) [x, y, z, qx, qy, qz, qw, gripper]")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"action contains NaN/Inf ({a.tolist()}); expected finite numbers")
    n = float(np.linalg.norm(a[3:7]))
    if n < 1e-6:
        raise InputError("action quaternion has zero norm; expected a unit quaternion (qx, qy, qz, qw)")
    T = np.eye(4)
    T[:3, :3] = se3.quat_xyzw_to_matrix(a[3:7] / n)
    T[:3, 3] = a[:3]
    return T, float(np.clip(a[7], 0.0, 1.0))


class EquitacTaskEnv(gym.Env):
    """A closed-loop task (draw, flower, straw, pour) under one condition (see module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 30}

    def __init__(self, task: str = "flower", condition: str = "no_var", render_mode: str | None = None, *,
                 tactile_step_deg: float = DEFAULT_STEP_DEG, tactile_noise: bool = True,
                 condition_options: dict | None = None, camera: str = "overview", render_hw_px=(240, 320)):
        if task not in TASKS:
            raise ConfigError(f"task {task!r} is unknown; expected one of {sorted(TASKS)}")
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode {render_mode!r}; expected None or 'rgb_array'")
        self.task: Task = cast(Callable[[], Task], TASKS[task])()  # a concrete Task subclass
        self.condition = cond.condition_config(condition, **(condition_options or {}))
        self.render_mode = render_mode
        self.dt_s = ENV_DT_S
        self.time_limit_s = self.task.time_limit_s
        self.scene = build_scene(self.task)
        self.model = self.scene.model
        self.data = mujoco.MjData(self.model)
        self.kinematics = RobotKinematics.ur5(TcpConfig())
        grasp_mm = tuple(1e3 * float(v) for v in self.task.grasp_offset_m)  # TCP x, y = sensor x, y (yaw_sign +1)
        self.tactile = {name: load_or_build(name, tactile_step_deg, grasp_offset_mm=grasp_mm)
                        for name in self.task.held_objects}
        self.tactile_noise = bool(tactile_noise)
        self._camera, self._render_hw = camera, tuple(render_hw_px)
        self._renderer = None
        self._tool_site = self.scene.sites["tool"]
        k = len(self.task.scene_fields)
        self.observation_space = spaces.Dict({
            "q": spaces.Box(-2 * np.pi, 2 * np.pi, (6,), np.float64),
            "tcp_pose": spaces.Box(-2.0, 2.0, (7,), np.float64),
            "gripper": spaces.Box(0.0, 1.0, (1,), np.float64),
            "scene": spaces.Box(-2.0, 2.0, (k,), np.float64),
            "tactile": spaces.Box(0, 255, TACTILE_HW_PX + (3,), np.uint8),
            "time_s": spaces.Box(0.0, np.inf, (1,), np.float64),
        })
        self.action_space = spaces.Box(np.array([-1.5, -1.5, -0.5, -1, -1, -1, -1, 0.0]),
                                       np.array([1.5, 1.5, 1.5, 1, 1, 1, 1, 1.0]), dtype=np.float64)
        self.layout: Any = None  # tasks.base.Layout after reset()
        self._episode: Any = None  # tasks.base.Episode after reset()
        self._plan: Any = None  # the task plan's keyframes after reset() (demonstrated_yaw_rad)

    # -- episode --------------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        s = int(self.np_random.integers(2**31)) if seed is None else int(seed)
        self.seed_value = s
        layout_rng, cond_rng = np.random.default_rng([s, 0]), np.random.default_rng([s, 1])
        self._noise_rng = np.random.default_rng([s, 2]) if self.tactile_noise else None
        self.layout = self.task.sample_layout(layout_rng)
        theta0 = cond.initial_yaw_rad(self.condition, cond_rng)
        plan = cond.poke_plan(self.condition, self.task.poke_window_s, cond_rng)
        self.poke = None if plan is None else {"start_s": plan[0], "intended_delta_rad": plan[1],
                                               "applied": False, "done": False, "yaw_before_rad": None,
                                               "yaw_change_rad": None, "end_s": None}
        slip = cond.slip_plan(self.condition, self.task.poke_window_s, np.random.default_rng([s, 3]),
                              start_s=None if plan is None else plan[0])
        self.slip = None if slip is None else {"start_s": slip[0], "intended_shift_m": slip[1].tolist(),
                                               "applied": False, "done": False, "shift_before_m": None,
                                               "shift_change_m": None, "end_s": None}
        mujoco.mj_resetData(self.model, self.data)
        for name, pos in self.layout.fixtures.items():
            self.data.mocap_pos[self.scene.mocap[name]] = pos
        T0 = np.eye(4)
        T0[:3, :3] = R_WORLD_TCP_CANONICAL
        T0[:3, 3] = self.layout.start_tcp_m
        ik = self.kinematics.inverse_kinematics(T0, Q_HOME_RAD, position_tol_m=1e-9, rotation_tol_rad=1e-9)
        if not ik.success:
            raise ConfigError(f"{self.task.name}: the start pose is out of reach ({ik.message})")
        q0 = np.array(ik.q)
        self.data.qpos[self.scene.arm_qpos_adr] = q0
        self.data.qpos[self.scene.hinge_qpos_adr] = theta0
        self.data.ctrl[self.scene.arm_actuators] = q0
        mujoco.mj_forward(self.model, self.data)
        self._q_cmd = q0
        self._gripper = 1.0
        self._t = 0.0
        self._steps = 0
        self._episode = self.task.new_episode(self.layout)
        self._plan = self.task.plan(self.layout, self.measured_T_world_tcp()[:3, 3])
        self.initial_yaw_rad = theta0
        return self._observation(), self._info(success=False, reason="", err=float("nan"), ik_ok=True)

    def step(self, action):
        if self._episode is None:
            raise ConfigError("step() before reset(); call env.reset(seed=...) first")
        T, grip = action_to_pose(action)
        ik = self.kinematics.inverse_kinematics(T, self._q_cmd, position_tol_m=1e-6, rotation_tol_rad=1e-6,
                                                max_iterations=60)
        q_target = np.array(ik.q)
        q_prev = self._q_cmd
        tool = []
        every = SUBSTEPS_PER_STEP // TOOL_SAMPLES_PER_STEP
        for k in range(1, SUBSTEPS_PER_STEP + 1):
            self.data.ctrl[self.scene.arm_actuators] = q_prev + (q_target - q_prev) * (k / SUBSTEPS_PER_STEP)
            t_sub = self._t + k * self.model.opt.timestep
            self.data.qfrc_applied[self.scene.hinge_dof_adr] = self._poke_torque(t_sub)
            self.data.qfrc_applied[self.scene.slide_dof_adr] = self._slip_force(t_sub)
            mujoco.mj_step(self.model, self.data)
            if k % every == 0:
                tool.append(self.data.site_xpos[self._tool_site].copy())
        self.data.qfrc_applied[self.scene.hinge_dof_adr] = 0.0
        self.data.qfrc_applied[self.scene.slide_dof_adr] = 0.0
        self._q_cmd, self._gripper = q_target, grip
        self._steps += 1
        self._t = self._steps * self.dt_s
        state = SimState(time_s=self._t, tool_points_m=np.array(tool),
                         R_world_held=self.data.xmat[self.scene.held_body].reshape(3, 3).copy(),
                         held_fixture_contacts=self._held_contacts())
        out = self._episode.update(state)
        terminated = bool(out.success or out.failure_reason)
        truncated = (not terminated) and self._t >= self.time_limit_s - 1e-9
        reason = out.failure_reason
        if truncated:
            reason = self._episode.timeout_reason()
        obs = self._observation()
        info = self._info(success=out.success, reason=reason, err=out.task_error, ik_ok=bool(ik.success))
        return obs, float(out.success), terminated, truncated, info

    # -- physics helpers --------------------------------------------------------------------------
    def _poke_torque(self, t_s: float) -> float:
        """Hinge torque of the poke at t_s (N m): push, then let the object coast to rest.

        Pushing with m times the hinge friction f and coasting against f alone, the
        object turns m times as far as it was pushed (push acceleration (m - 1) f / I,
        coasting deceleration f / I): without damping a push of |delta| / m would do.
        The hinge damping takes about a quarter of the coast (measured: 77 % of
        |delta| with m = 2), so the push lasts until poke_push_fraction (0.65) |delta|;
        gravity on the off-axis teacup changes it further. m, the fraction and the
        longest push are ConditionConfig fields. The recorded yaw change is the
        measured one, once the object is at rest again.
        """
        p = self.poke
        if p is None or t_s < p["start_s"] or p["done"]:
            return 0.0
        yaw = float(self.data.qpos[self.scene.hinge_qpos_adr])
        if p["yaw_before_rad"] is None:
            p["yaw_before_rad"], p["applied"] = yaw, True
        moved = yaw - p["yaw_before_rad"]
        d = p["intended_delta_rad"]
        c = self.condition
        m = c.poke_torque_friction_multiple
        if p["end_s"] is None:
            if abs(moved) < c.poke_push_fraction * abs(d) and t_s - p["start_s"] < c.poke_max_push_s:
                return math.copysign(m * self.task.hinge.frictionloss_nm, d)
            p["end_s"] = t_s
        if abs(float(self.data.qvel[self.scene.hinge_dof_adr])) < POKE_REST_RAD_S or t_s - p["end_s"] > 1.0:
            p["done"], p["yaw_change_rad"] = True, moved
        return 0.0

    def _slip_force(self, t_s: float) -> np.ndarray:
        """(2,) slide forces of the slip push (N, along TCP x, y): push, then let the object coast to rest.

        The poke's scheme, per slide (each has its own dry friction f): slip_force_friction_multiple
        times f along the intended component until the object has slid slip_push_fraction of that
        component (or slip_max_push_s), then nothing, so the object coasts about as far again
        against f; gravity along TCP y (down at the canonical pose) helps a downward push and works
        against an upward one. The recorded slide is the measured one, once both slides are at rest.
        """
        p = self.slip
        if p is None or t_s < p["start_s"] or p["done"]:
            return np.zeros(2)
        shift = self.in_hand_shift_m
        if p["shift_before_m"] is None:
            p["shift_before_m"], p["applied"], p["pushing"] = shift.tolist(), True, [True, True]
        moved = shift - np.asarray(p["shift_before_m"])
        d = np.asarray(p["intended_shift_m"])
        c = self.condition
        force = np.zeros(2)
        for i in range(2):
            if p["pushing"][i] and (abs(moved[i]) >= c.slip_push_fraction * abs(d[i])
                                    or t_s - p["start_s"] >= c.slip_max_push_s):
                p["pushing"][i] = False
            if p["pushing"][i]:
                force[i] = math.copysign(c.slip_force_friction_multiple * self.task.slide.frictionloss_n, d[i])
        if not any(p["pushing"]):
            if p["end_s"] is None:
                p["end_s"] = t_s
            speed = float(np.max(np.abs(self.data.qvel[self.scene.slide_dof_adr])))
            if speed < SLIP_REST_M_S or t_s - p["end_s"] > 1.0:
                p["done"], p["shift_change_m"] = True, moved.tolist()
        return force

    def _held_contacts(self) -> tuple:
        names = set()
        held, fixtures = self.scene.held_geoms, self.scene.fixture_geoms
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in held and g2 in fixtures:
                names.add(fixtures[g2])
            elif g2 in held and g1 in fixtures:
                names.add(fixtures[g1])
        return tuple(sorted(names))

    @property
    def in_hand_yaw_rad(self) -> float:
        """Ground-truth hinge angle (rad): for logs and tests, never for policies."""
        return float(self.data.qpos[self.scene.hinge_qpos_adr])

    @property
    def in_hand_shift_m(self) -> np.ndarray:
        """(2,) ground-truth slide of the object on the pad along TCP x, y (m): for logs and tests."""
        return self.data.qpos[self.scene.slide_qpos_adr].astype(np.float64)

    def held_yaw_rad(self) -> float:
        """The held object's world yaw (rad) about the finger normal, against the canonical grasp's.

        The twist about TCP z of R_canonical^T @ R_world_held (se3.twist_about_z):
        0 when the object sits in the world as the demonstrations hold it at the
        start (canonical TCP orientation, in-hand yaw 0), whatever the wrist and
        the hinge did to get there. Read from the sim state, for logs and metrics.
        """
        R = self.data.xmat[self.scene.held_body].reshape(3, 3)
        return float(se3.twist_about_z(R_WORLD_TCP_CANONICAL.T @ R))

    def geom_boxes(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every solid geom as a box, for viewers: "body/geom_k" -> ((4, 4) T_world_geom, (3,) half sizes, m).

        Boxes as they are; spheres, capsules, cylinders and ellipsoids by their bounding box; meshes by their
        bounding sphere's cube; planes left out. Read from the sim state, for logs (viz) only.
        """
        out = {}
        for g in range(self.model.ngeom):
            kind, size = int(self.model.geom_type[g]), self.model.geom_size[g]
            if kind == mujoco.mjtGeom.mjGEOM_PLANE or kind == mujoco.mjtGeom.mjGEOM_HFIELD:
                continue
            if kind == mujoco.mjtGeom.mjGEOM_BOX or kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
                half = size[:3]
            elif kind == mujoco.mjtGeom.mjGEOM_SPHERE:
                half = np.full(3, size[0])
            elif kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                half = np.array([size[0], size[0], size[1] + size[0]])
            elif kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
                half = np.array([size[0], size[0], size[1]])
            else:
                half = np.full(3, float(self.model.geom_rbound[g]) / math.sqrt(3.0))
            body = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, int(self.model.geom_bodyid[g])) or "world"
            T = np.eye(4)
            T[:3, :3] = self.data.geom_xmat[g].reshape(3, 3)
            T[:3, 3] = self.data.geom_xpos[g]
            out[f"{body}/geom_{g}"] = (T, np.asarray(half, dtype=np.float64).copy())
        return out

    def demonstrated_yaw_rad(self, t_s: float) -> float:
        """The turn about TCP z the demonstrations' plan has at task time t_s (rad): Pour's tilt, else 0."""
        if self._episode is None:
            raise ConfigError("demonstrated_yaw_rad() before reset(); call env.reset(seed=...) first")
        return float(interpolate_keyframes(self._plan, float(t_s))[1])

    def measured_T_world_tcp(self) -> np.ndarray:
        """(4, 4) TCP pose from MuJoCo (world = base_link), m."""
        return site_pose(self.data, self.scene.tcp_site)

    def _observation(self) -> dict:
        T = self.measured_T_world_tcp()
        theta = self.in_hand_yaw_rad
        d_mm = self.in_hand_shift_m * 1e3  # TCP x, y = sensor x, y (yaw_sign +1, tactile_cache docstring)
        frame = self.tactile[self.layout.held_object].frame(theta, self._noise_rng, (float(d_mm[0]), float(d_mm[1])))
        return {"q": self.data.qpos[self.scene.arm_qpos_adr].astype(np.float64),
                "tcp_pose": np.concatenate([T[:3, 3], quat_xyzw(T[:3, :3])]),
                "gripper": np.array([self._gripper]),
                "scene": self.task.scene_observation(self.layout).astype(np.float64),
                "tactile": frame, "time_s": np.array([self._t])}

    def _info(self, *, success: bool, reason: str, err: float, ik_ok: bool) -> dict:
        return {"in_hand_yaw_rad": self.in_hand_yaw_rad, "in_hand_shift_m": self.in_hand_shift_m,
                "pad_pose_shift_m": pad_pose_shift_m(self.task.grasp_offset_m, self.in_hand_shift_m,
                                                     self.in_hand_yaw_rad),
                "slip": None if self.slip is None else dict(self.slip), "held_yaw_rad": self.held_yaw_rad(), "success": bool(success), "failure_reason": reason,
                "task_error": float(err), "held_object": self.layout.held_object, "condition": self.condition.name,
                "initial_yaw_rad": self.initial_yaw_rad, "poke": None if self.poke is None else dict(self.poke),
                "ik_ok": ik_ok, "seed": self.seed_value}

    # -- rendering ------------------------------------------------------------------------------------
    def render(self):
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, self._render_hw[0], self._render_hw[1])
        self._renderer.update_scene(self.data, camera=self._camera)
        return self._renderer.render().copy()

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
