"""The scripted expert: the operator's plan with operator-like noise, as (H, 8) chunks.

Stands in for the paper's SpaceMouse operator. At reset it reads the task's
layout (privileged: the operator sees the table and, in Straw, knows which
straw was grasped) and the measured start pose, and builds the task's plan
(keyframes of TCP poses in the canonical grasp, tasks/*.py). The reference
pose at time t interpolates the keyframes with an ease-in-out profile; the
operator's noise is a per-episode time scale (speed), a constant offset and
a smooth wobble (sum of random sinusoids), all seeded. The expert never looks
at the in-hand yaw: like the paper's demonstrations, its plan assumes the
canonical grasp, so it succeeds in No Var. and is what a policy trained on it
imitates. A Disturbance (DART) pushes the arm off the plan while demonstrating
and keeps the operator's own targets as the labels, so the demonstrations show
the way back from the small errors a learned policy makes.

act(obs) returns the next H targets spaced dt_s after obs["time_s"] (the
harness replans every `replan_every` steps, 10 Hz at 30 Hz).
collect_demonstrations runs it in the env and keeps the successful episodes.
"""
from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Any

import numpy as np

from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.sim.closed_loop.env import pose_to_action
from equitac_sdk.sim.closed_loop.tasks import TASKS
from equitac_sdk.sim.closed_loop.tasks.base import R_WORLD_TCP_CANONICAL, interpolate_keyframes, rot_tcp_z

DEFAULT_HORIZON = 16
DEFAULT_REPLAN_EVERY = 3
#: Demonstration counts of the paper (Table III).
PAPER_DEMO_COUNTS = {"draw": 20, "flower": 10, "straw": 40, "pour": 10}


@dataclass(frozen=True)
class OperatorNoise:
    """Operator-like deviations: speed scale half-range (fraction), offset and wobble amplitudes (m)."""

    speed_scale_half_range: float = 0.08
    offset_m: float = 0.001
    wobble_m: float = 0.0012
    wobble_hz: tuple[float, float] = (0.3, 1.5)


@dataclass(frozen=True)
class Disturbance:
    """Pushes on the arm while a demonstration is recorded, which the operator corrects (DART).

    Laskey et al. 2017, "DART: Noise Injection for Robust Imitation Learning":
    the executed target is the operator's target plus a smooth random offset
    (per axis two random sinusoids, frequencies in hz, each of amplitude
    0.5 .. 1 x amplitude_m / sqrt 2: RMS about amplitude_m / 2, peaks up to
    sqrt 2 x amplitude_m), while the recorded label stays the operator's own target. The
    demonstrations then show the way back from poses a little off the plan,
    the states a learned policy drifts into. The in-hand yaw is never touched:
    the demonstrations stay canonical. amplitude_m 0 disables it.
    """

    amplitude_m: float = 0.0
    hz: tuple[float, float] = (0.2, 0.8)


class ScriptedExpert:
    """Chunks of TCP targets following a task's plan (see module docstring)."""

    def __init__(self, task: str, horizon: int = DEFAULT_HORIZON, noise: OperatorNoise = OperatorNoise(),
                 disturbance: Disturbance = Disturbance()):
        if task not in TASKS:
            raise ConfigError(f"task {task!r} is unknown; expected one of {sorted(TASKS)}")
        if isinstance(horizon, bool) or not isinstance(horizon, int) or horizon < 1:
            raise ConfigError(f"horizon is {horizon!r}; expected an int >= 1 (steps)")
        if not (disturbance.amplitude_m >= 0 and 0 < disturbance.hz[0] <= disturbance.hz[1]):
            raise ConfigError(f"disturbance {disturbance}; expected amplitude_m >= 0 m and 0 < hz[0] <= hz[1]")
        self.task_name, self.horizon, self.noise, self.disturbance = task, horizon, noise, disturbance
        self._plan: Any = None  # list of keyframes after reset()

    def reset(self, env, seed: int) -> None:
        """Plan for the episode env was just reset into (reads env.unwrapped's layout and start pose)."""
        u = env.unwrapped
        if u.task.name != self.task_name:
            raise ConfigError(f"expert for {self.task_name!r} reset on a {u.task.name!r} env")
        self.dt_s = u.dt_s
        start = u.measured_T_world_tcp()[:3, 3]
        self._plan = u.task.plan(u.layout, start)
        rng = np.random.default_rng([int(seed), 3])
        n = self.noise
        self._speed = 1.0 + rng.uniform(-n.speed_scale_half_range, n.speed_scale_half_range)
        self._offset = rng.uniform(-n.offset_m, n.offset_m, 3)
        self._wob_amp = rng.uniform(0.3, 1.0, (3, 3)) * n.wobble_m / math.sqrt(3.0)
        self._wob_hz = rng.uniform(*n.wobble_hz, (3, 3))
        self._wob_phase = rng.uniform(0, 2 * math.pi, (3, 3))
        d = np.random.default_rng([int(seed), 5])
        self._push_amp = d.uniform(0.5, 1.0, (3, 2)) * self.disturbance.amplitude_m / math.sqrt(2.0)
        self._push_hz = d.uniform(*self.disturbance.hz, (3, 2))
        self._push_phase = d.uniform(0, 2 * math.pi, (3, 2))

    def push_m(self, t_s: float) -> np.ndarray:
        """(3,) m offset the disturbance adds to the executed target at t_s (zeros without a disturbance)."""
        ramp = min(1.0, t_s / 0.5)
        return ramp * np.sum(self._push_amp * np.sin(2 * math.pi * self._push_hz * t_s + self._push_phase), axis=1)

    def reference_pose(self, t_s: float) -> np.ndarray:
        """(4, 4) T_world_tcp the operator aims at at time t_s (noise included)."""
        if self._plan is None:
            raise ConfigError("expert.act/reference_pose before expert.reset(env, seed)")
        p, phi = interpolate_keyframes(self._plan, t_s * self._speed)
        ramp = min(1.0, t_s / 0.3)  # the noise fades in, so the first target is the measured start
        wobble = np.sum(self._wob_amp * np.sin(2 * math.pi * self._wob_hz * t_s + self._wob_phase), axis=1)
        T = np.eye(4)
        T[:3, :3] = R_WORLD_TCP_CANONICAL @ rot_tcp_z(phi)
        T[:3, 3] = p + ramp * (self._offset + wobble)
        return T

    def act(self, obs: dict) -> np.ndarray:
        """(H, 8) float64 chunk [x, y, z, qx, qy, qz, qw, gripper] for the H steps after obs["time_s"]."""
        try:
            t0 = float(np.asarray(obs["time_s"]).reshape(-1)[0])
        except (KeyError, IndexError, TypeError, ValueError) as exc:
            raise InputError(f"obs has no usable 'time_s' ({exc}); expected the env's observation dict") from exc
        return np.stack([pose_to_action(self.reference_pose(t0 + (k + 1) * self.dt_s)) for k in range(self.horizon)])

    @property
    def plan_duration_s(self) -> float:
        return self._plan[-1].t_s / self._speed


def make_expert(task: str, horizon: int = DEFAULT_HORIZON, noise: OperatorNoise = OperatorNoise(),
                disturbance: Disturbance = Disturbance()) -> ScriptedExpert:
    """The scripted expert of a task (draw, flower, straw, pour)."""
    return ScriptedExpert(task, horizon, noise, disturbance)


def run_episode(env, expert: ScriptedExpert, seed: int, *, replan_every: int = DEFAULT_REPLAN_EVERY,
                keep_tactile=True) -> dict:
    """One expert episode: every obs before each action, the executed actions, the chunks and the outcome.

    keep_tactile: True keeps the (240, 320, 3) frames, False drops them, a
    callable frame -> array stores its result instead (e.g. an encoder).
    """
    obs, info = env.reset(seed=seed)
    expert.reset(env, seed)
    rec: dict[str, list] = {k: [] for k in obs}
    actions: list = []
    executed_actions: list = []
    chunks: list = []
    chunk_steps: list = []
    yaw: list = [info["in_hand_yaw_rad"]]
    err: list = []
    chunk, k = None, 0
    done = False
    while not done:
        if chunk is None or k >= replan_every:
            chunk, k = expert.act(obs), 0
            chunks.append(chunk)
            chunk_steps.append(len(actions))
        for key, v in obs.items():
            if key == "tactile":
                if keep_tactile is False:
                    continue
                v = keep_tactile(v) if callable(keep_tactile) else v
            rec[key].append(v)
        a = chunk[k]
        k += 1
        executed = a
        if expert.disturbance.amplitude_m > 0:
            executed = a.copy()
            executed[:3] += expert.push_m(float(np.asarray(obs["time_s"]).reshape(-1)[0]) + expert.dt_s)
        obs, _, term, trunc, info = env.step(executed)
        actions.append(a)
        executed_actions.append(executed)
        yaw.append(info["in_hand_yaw_rad"])
        err.append(info["task_error"])
        done = term or trunc
    out = {"seed": int(seed), "task": expert.task_name, "condition": info["condition"],
           "success": bool(info["success"]), "failure_reason": info["failure_reason"],
           "held_object": info["held_object"], "poke": info["poke"],
           "obs": {key: np.stack(v) for key, v in rec.items() if v},
           "actions": np.stack(actions), "executed_actions": np.stack(executed_actions),
           "chunks": np.stack(chunks), "chunk_steps": np.array(chunk_steps),
           "in_hand_yaw_rad": np.array(yaw), "task_error": np.array(err)}
    return out


def collect_demonstrations(task: str, n: int, seed: int = 0, condition: str = "no_var", *,
                           keep_tactile=True, replan_every: int = DEFAULT_REPLAN_EVERY,
                           horizon: int = DEFAULT_HORIZON, max_attempts: int | None = None,
                           progress: bool = True, env=None, disturbance: Disturbance = Disturbance(),
                           **env_options) -> list[dict]:
    """n successful expert episodes (seeds seed, seed + 1, ...; failed ones are skipped and counted).

    Each episode (dict): "obs" {key: (T, ...) arrays of the observation before each
    action}, "actions" (T, 8) the operator's targets (the labels), "executed_actions"
    (T, 8) what was sent (the same unless a Disturbance pushed), "chunks" (M, H, 8) and "chunk_steps" (M,)
    (the step each chunk was planned at, from obs[chunk_steps[i]]), "in_hand_yaw_rad"
    (T + 1,), "task_error" (T,), "seed", "success", "failure_reason", "held_object",
    "poke", "attempts_before" (failed seeds before it). Raises InputError if fewer than
    n succeed within max_attempts (default 3 n).
    """
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise InputError(f"n is {n!r}; expected an int >= 1 (demonstrations)")
    from equitac_sdk.sim.closed_loop import make_env

    env = make_env(task, condition, **env_options) if env is None else env
    expert = make_expert(task, horizon, disturbance=disturbance)
    episodes: list = []
    failed, s = 0, int(seed)
    limit = 3 * n if max_attempts is None else int(max_attempts)
    while len(episodes) < n:
        if s - seed >= limit:
            raise InputError(f"only {len(episodes)} of {n} {task} demonstrations succeeded in {limit} attempts; "
                             "expected the expert to succeed in no_var")
        ep = run_episode(env, expert, s, replan_every=replan_every, keep_tactile=keep_tactile)
        s += 1
        if ep["success"]:
            ep["attempts_before"] = failed
            episodes.append(ep)
        else:
            failed += 1
        if progress:
            print(f"[equitac closed-loop] {task} demonstrations: {len(episodes)}/{n} ({failed} failed)",
                  file=sys.stderr, flush=True)
    return episodes
