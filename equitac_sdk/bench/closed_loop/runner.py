"""The closed-loop episode runner: a base policy at chunk rate, the corrector at sensor rate, on sim time.

    every replan_every_steps env steps:  chunk = policy.predict_action_chunk(batch)      (10 Hz)
        (an EquitacLeRobotPolicy corrects it with the newest frame and keeps the base chunk)
    every env step (dt_s = 1/30 s):       rest = base chunk minus the steps already executed
                                          rest = corrector.correct(rest, newest frame)     (30 Hz)
                                          env.step(rest[0])

This is TwoRateRunner's schedule (equitac_sdk.adapters.runner) run
synchronously on the env's clock instead of in two threads: the corrector's
clock is the simulated time and frames carry their simulated capture time,
so rate bounds and stale-frame checks mean what they mean on a robot. The
base chunk is never corrected in place: each correction turns the
not-yet-executed remainder of the base policy's own chunk by the current
alpha. A bare policy (no wrapper) runs the same schedule without corrections.

Any gymnasium env with the closed-loop observation dict and an (8,) TCP-target
action works (docs/closed_loop.md, "Your own task"); `batch_fn` turns an
observation into the policy's batch.
"""
from __future__ import annotations

import time
from collections import Counter
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from equitac_sdk.errors import ChunkError, ConfigError
from equitac_sdk.tactile import TactileFrame


class SimClock:
    """The corrector's clock in simulation: the env's time_s (s), set by the runner each step."""

    def __init__(self):
        self.now_s = 0.0

    def __call__(self) -> float:
        return self.now_s


class LatestFrame:
    """A FrameSource (latest()) holding the newest tactile observation, stamped with its sim time."""

    def __init__(self):
        self.frame: TactileFrame | None = None

    def latest(self) -> TactileFrame | None:
        return self.frame


@dataclass
class EpisodeOutcome:
    """What one episode did (arrays over env steps; frames only when recorded)."""

    seed: int
    success: bool
    failure_reason: str
    steps: int
    sim_time_s: float
    wall_s: float
    time_s: np.ndarray
    yaw_rad: np.ndarray
    alpha_rad: np.ndarray
    task_error: np.ndarray
    statuses: dict
    initial_yaw_rad: float = 0.0
    frames: list = field(default_factory=list)


def _to_numpy_2d(actions) -> np.ndarray:
    a = actions.detach().cpu().double().numpy() if hasattr(actions, "detach") else np.asarray(actions, np.float64)
    if a.ndim == 3:
        if a.shape[0] != 1:
            raise ChunkError(f"policy returned a batch of {a.shape[0]} chunks; the runner drives one env (B = 1)")
        a = a[0]
    if a.ndim != 2:
        raise ChunkError(f"policy returned actions of shape {a.shape}; expected (H, D) or (1, H, D)")
    return a


class ClosedLoopRunner:
    """Runs episodes of `policy` in `env` (see module docstring).

    policy: LeRobot-style (predict_action_chunk(batch), reset()); an
        EquitacLeRobotPolicy gets per-step corrections of the rest of its chunk.
    batch_fn: observation dict -> batch for the policy.
    clock: the SimClock the wrapper's corrector was built with (None for bare policies).
    frames: the LatestFrame the wrapper reads its frames from (made here if None).
    replan_every_steps: env steps between base-policy calls.
    render_every_steps: keep env.render() every k steps in the outcome (0: none).
    """

    def __init__(self, env, policy, batch_fn, clock: SimClock | None = None, frames: LatestFrame | None = None,
                 replan_every_steps: int = 3, render_every_steps: int = 0):
        if replan_every_steps < 1:
            raise ConfigError(f"replan_every_steps = {replan_every_steps}; expected >= 1 env steps")
        self.env, self.policy, self.batch_fn = env, policy, batch_fn
        self.replan_every_steps, self.render_every_steps = int(replan_every_steps), int(render_every_steps)
        self.wrapped = hasattr(policy, "correctors") and hasattr(policy, "last_base_actions")
        if self.wrapped and clock is None:
            raise ConfigError("a wrapped policy needs the SimClock its corrector was built with "
                              "(TactileCorrector(..., clock=clock)); frames carry simulated time")
        self.clock = clock
        self.frames = frames if frames is not None else LatestFrame()

    def _observe(self, obs) -> None:
        t = float(np.asarray(obs["time_s"]).reshape(-1)[0])
        if self.clock is not None:
            self.clock.now_s = t
        self.frames.frame = TactileFrame(np.asarray(obs["tactile"]), t)

    def run_episode(self, seed: int) -> EpisodeOutcome:
        """reset(seed) and step until terminated or truncated."""
        t_wall = time.perf_counter()
        if hasattr(self.policy, "set_seed"):
            self.policy.set_seed(seed)
        self.policy.reset()
        obs, info = self.env.reset(seed=int(seed))
        initial_yaw = float(info.get("in_hand_yaw_rad", np.nan))
        self._observe(obs)
        corrector = self.policy.correctors[0] if self.wrapped else None
        layout = self.policy.layout if self.wrapped else None
        times, yaws, alphas, errors, frames = [], [], [], [], []
        statuses: Counter = Counter()
        base, executed, step = None, 0, 0
        terminated = truncated = False
        while not (terminated or truncated):
            if base is None or step % self.replan_every_steps == 0 or executed >= len(base):
                out = _to_numpy_2d(self.policy.predict_action_chunk(self.batch_fn(obs)))
                base = _to_numpy_2d(self.policy.last_base_actions) if self.wrapped else out
                executed = 0
                action = out[0]
                if self.wrapped:
                    statuses[self.policy.last_reports[0].status] += 1
            else:
                action = base[executed]
                if layout is not None:
                    rest, reports = layout.correct(base[executed:], corrector, self.frames.frame)
                    statuses[reports[0].status] += 1
                    action = np.asarray(rest, np.float64)[0]
            obs, _, terminated, truncated, info = self.env.step(np.asarray(action, dtype=np.float64))
            executed += 1
            step += 1
            self._observe(obs)
            times.append(float(np.asarray(obs["time_s"]).reshape(-1)[0]))
            yaws.append(float(info["in_hand_yaw_rad"]))
            alphas.append(corrector.alpha_rad if corrector is not None else 0.0)
            errors.append(float(info.get("task_error", np.nan)))
            if self.render_every_steps and step % self.render_every_steps == 1:
                frames.append(self.env.render())
        success = bool(info.get("success", False))
        reason = "" if success else (str(info.get("failure_reason", "")) or ("time_limit" if truncated else "unknown"))
        return EpisodeOutcome(int(seed), success, reason, step, times[-1] if times else 0.0,
                              time.perf_counter() - t_wall, np.array(times), np.array(yaws), np.array(alphas),
                              np.array(errors), dict(statuses), initial_yaw, frames)


def adapter_config(proprioception: Literal["correction_removed", "as_measured"] = "correction_removed"):
    """The wrapper's settings for the closed-loop action (8,) and state (9,) layouts."""
    from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
    from equitac_sdk.adapters.lerobot.configuration_lerobot import LeRobotAdapterConfig

    return LeRobotAdapterConfig(
        layout=ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7, action_dim=8),
        state_layout=ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7,
                                        action_dim=9),
        proprioception=proprioception)


def make_runner(env, base_policy, replan_every_steps: int, bundle=None,
                proprioception: Literal["correction_removed", "as_measured"] = "correction_removed",
                render_every_steps: int = 0, **corrector_overrides):
    """A ClosedLoopRunner for a bare policy (bundle None) or EquiTac = base wrapped with the bundle's corrector."""
    from equitac_sdk.adapters.lerobot.modeling_lerobot import EquitacLeRobotPolicy
    from equitac_sdk.bench.closed_loop.estimator import load_corrector
    from equitac_sdk.bench.closed_loop.policies import observation_batch

    q_ref, axes = base_policy.q_reference_xyzw, base_policy.scene_axes

    def batch_fn(obs):
        return {**observation_batch(obs, q_ref, axes), "obs": obs}

    if bundle is None:
        return ClosedLoopRunner(env, base_policy, batch_fn, replan_every_steps=replan_every_steps,
                                render_every_steps=render_every_steps)
    clock, frames = SimClock(), LatestFrame()
    corrector = load_corrector(bundle, clock, **corrector_overrides)
    policy = EquitacLeRobotPolicy(base_policy, corrector, adapter_config(proprioception), frame_source=frames)
    return ClosedLoopRunner(env, policy, batch_fn, clock=clock, frames=frames, replan_every_steps=replan_every_steps,
                            render_every_steps=render_every_steps)
