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
from typing import Any

import numpy as np

from equitac_sdk.errors import ChunkError, ConfigError
from equitac_sdk.geometry.se3 import quat_xyzw_to_matrix, twist_about_z
from equitac_sdk.geometry.so2 import wrap_to_pi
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
    #: the held object's world yaw against where the demonstrations hold it (rad, per step):
    #: env.held_yaw_rad() minus the plan's turn at the base policy's time (0 except Pour's tilt)
    held_yaw_error_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the base policy's own commanded orientation (the uncorrected target sent this step) against
    #: the demonstrations' at its time (rad, per step): its drift, which no corrector undoes
    base_drift_rad: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: per step: True while the base chunk's progress was held for a settling correction
    settling: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    #: the settler's summary: holds, settled_s, ended_at_bound (zeros for a bare policy)
    settle: dict = field(default_factory=dict)
    #: (n, 2) the object's in-hand slide along TCP x, y (m, sim state; zeros where the env has no slides)
    shift_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: (n, 2) the shift the corrector commanded (m; zeros without the translation mode)
    commanded_shift_m: np.ndarray = field(default_factory=lambda: np.zeros((0, 2)))
    #: the translation mode's SlipStatus -> count over the per-step corrections (empty without it)
    slip_statuses: dict = field(default_factory=dict)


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
    logger: an equitac_sdk.viz.RerunLogger: the scene's bodies every step (sim_time) and, for a wrapped
        policy, every per-step re-correction with its frame, normal map and base rest, and the hinge's
        in-hand yaw as the true target (the wrapper logs its own calls when it was given the logger).
    """

    def __init__(self, env, policy, batch_fn, clock: SimClock | None = None, frames: LatestFrame | None = None,
                 replan_every_steps: int = 3, render_every_steps: int = 0, logger=None):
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
        self.logger = logger
        self._tap = None
        if logger is not None and self.wrapped:
            from equitac_sdk.viz.rerun_logger import NormalMapTap

            self._tap = NormalMapTap.install(policy.correctors[0])

    def _observe(self, obs) -> None:
        t = float(np.asarray(obs["time_s"]).reshape(-1)[0])
        if self.clock is not None:
            self.clock.now_s = t
        self.frames.frame = TactileFrame(np.asarray(obs["tactile"]), t)

    def run_episode(self, seed: int) -> EpisodeOutcome:
        """reset(seed) and step until terminated or truncated.

        Settling (a wrapped policy's adapter_config.settle): while the wrapper's
        settler holds, the executed index of the base chunk does not advance
        (the robot keeps the current target, re-corrected every step), no
        replan is made, and the base policy's clock (the observation's time_s)
        stands still: it is shown env time minus the time held so far.
        """
        t_wall = time.perf_counter()
        if hasattr(self.policy, "set_seed"):
            self.policy.set_seed(seed)
        self.policy.reset()
        obs, info = self.env.reset(seed=int(seed))
        env = self.env.unwrapped
        demo_yaw = getattr(env, "demonstrated_yaw_rad", lambda t_s: 0.0)  # a user's env may not have a plan
        from equitac_sdk.sim.closed_loop.tasks.base import R_WORLD_TCP_CANONICAL

        R_canonical_T = R_WORLD_TCP_CANONICAL.T
        initial_yaw = float(info.get("in_hand_yaw_rad", np.nan))
        self._observe(obs)
        corrector = self.policy.correctors[0] if self.wrapped else None
        layout = self.policy.layout if self.wrapped else None
        settler = self.policy.settlers[0] if self.wrapped and hasattr(self.policy, "settlers") else None
        times, yaws, alphas, errors, frames = [], [], [], [], []
        held_err, drift, holds, shifts, commanded = [], [], [], [], []
        statuses: Counter = Counter()
        slip_statuses: Counter = Counter()
        base: Any = None  # the base chunk being executed (H, D)
        executed, step = 0, 0
        terminated = truncated = False
        while not (terminated or truncated):
            paused = settler.paused_s if settler is not None else 0.0
            holding = settler is not None and settler.holding
            if not holding and (base is None or step % self.replan_every_steps == 0 or executed >= len(base)):
                policy_obs = obs if paused == 0.0 else {**obs, "time_s": np.asarray(obs["time_s"]) - paused}
                out = _to_numpy_2d(self.policy.predict_action_chunk(self.batch_fn(policy_obs)))
                base = _to_numpy_2d(self.policy.last_base_actions) if self.wrapped else out
                executed = 0
                action = out[0]
                if self.wrapped:
                    statuses[self.policy.last_reports[0].status] += 1
            else:
                executed = min(executed, len(base) - 1)
                action = base[executed]
                if layout is not None:
                    rest, reports = layout.correct(base[executed:], corrector, self.frames.frame)
                    statuses[reports[0].status] += 1
                    slip_status = getattr(reports[0].correction, "slip_status", None)
                    if slip_status is not None:  # the translation mode's own status, beside the yaw's
                        slip_statuses[slip_status.value] += 1
                    if self.logger is not None and reports[0].correction is not None:
                        self.logger.log_result(reports[0].correction, frame=self.frames.frame,
                                               normal_map=self._tap.take() if self._tap else None,
                                               base_chunk=layout.to_chunk(base[executed:]),
                                               true_alpha_t_rad=float(info.get("in_hand_yaw_rad", np.nan)))
                    action = np.asarray(rest, np.float64)[0]
                    if hasattr(self.policy, "note_corrections"):
                        self.policy.note_corrections(reports)
            held_now = settler is not None and settler.holding
            t_policy = float(np.asarray(obs["time_s"]).reshape(-1)[0]) - paused
            drift.append(_base_yaw_rad(base[min(executed, len(base) - 1)], R_canonical_T) - demo_yaw(t_policy))
            obs, _, terminated, truncated, info = self.env.step(np.asarray(action, dtype=np.float64))
            if not held_now:
                executed += 1
            step += 1
            self._observe(obs)
            times.append(float(np.asarray(obs["time_s"]).reshape(-1)[0]))
            if self.logger is not None and hasattr(env, "geom_boxes"):
                boxes = env.geom_boxes()
                self.logger.log_scene(times[-1], {k: v[0] for k, v in boxes.items()},
                                      {k: v[1] for k, v in boxes.items()} if step == 1 else None)
            yaws.append(float(info["in_hand_yaw_rad"]))
            alphas.append(corrector.alpha_rad if corrector is not None else 0.0)
            errors.append(float(info.get("task_error", np.nan)))
            paused_after = settler.paused_s if settler is not None else 0.0
            held_err.append(float(info.get("held_yaw_rad", np.nan)) - demo_yaw(times[-1] - paused_after))
            holds.append(held_now)
            # the object's pose on the pad as a turn about the pad centre and a shift: the slide, and for an
            # off-centre grasp the turn's (I - R) p, which the translation mode must take back too
            shifts.append(np.asarray(info.get("pad_pose_shift_m", info.get("in_hand_shift_m", (0.0, 0.0))), np.float64))
            commanded.append(getattr(corrector, "shift_m", None) if corrector is not None else None)
            if self.render_every_steps and step % self.render_every_steps == 1:
                frames.append(self.env.render())
        success = bool(info.get("success", False))
        reason = "" if success else (str(info.get("failure_reason", "")) or ("time_limit" if truncated else "unknown"))
        settle = settler.summary() if settler is not None else {"holds": 0, "settled_s": 0.0, "ended_at_bound": 0}
        return EpisodeOutcome(int(seed), success, reason, step, times[-1] if times else 0.0,
                              time.perf_counter() - t_wall, np.array(times), np.array(yaws), np.array(alphas),
                              np.array(errors), dict(statuses), initial_yaw, frames,
                              held_yaw_error_rad=wrap_to_pi(np.array(held_err)), base_drift_rad=wrap_to_pi(np.array(drift)),
                              settling=np.array(holds, dtype=bool), settle=settle,
                              shift_m=np.array(shifts).reshape(-1, 2), slip_statuses=dict(slip_statuses),
                              commanded_shift_m=np.array([np.zeros(2) if c is None else c for c in commanded]).reshape(-1, 2))



def _base_yaw_rad(action, R_canonical_world_T: np.ndarray) -> float:
    """Twist about TCP z of an (8,) action's target orientation against the canonical one (rad)."""
    q = np.asarray(action[3:7], dtype=np.float64)
    return float(twist_about_z(R_canonical_world_T @ quat_xyzw_to_matrix(q / np.linalg.norm(q))))


#: EquiTac's wrapper settings on top of the adapter's defaults (settling, the reached correction removed
#: from the pose): the base policy's tactile image turned back by the estimate (FM w/T reads it)
EQUITAC_OPTIONS: dict = {"tactile_view": "canonical",
                         "tactile_view_key": "observation.images.tactile"}  # policies.TACTILE_IMAGE
#: EquiTac (slip + yaw): the translation mode's settings (correction.slip.SlipCorrectionConfig) and the slip
#: estimator's (estimation.pad_shift.PadShiftConfig) for the closed loop's slips of up to 6 mm: a search of
#: 6.5 mm (docs/slip.md: 1.2 ms a frame against 0.97 ms at the default 3.2 mm), the canonical half only (the yaw
#: stage's own +-90 deg range), a commanded shift of up to 7 mm, and the yaw registered with the shift
#: (+-4.5 deg about the network's in 1.5 deg steps, once more about an edge: PadShiftEstimator.refine)
SLIP_OPTIONS: dict = {"correction": {"enabled": True, "max_shift_m": 0.007, "register_yaw": True},
                      "pad_shift": {"max_shift_mm": 6.5, "near_half_only": True, "yaw_window_deg": 4.5}}
#: method -> (proprioception mode or None for the default, adapter options replacing EQUITAC_OPTIONS' keys)
ABLATION_OPTIONS: dict = {
    "equitac": (None, {}),
    "equitac_no_settle": (None, {"settle": {"enabled": False}}),
    "equitac_commanded": ("correction_removed", {}),
    "equitac_as_measured": ("as_measured", {}),
    "equitac_raw_tactile": (None, {"tactile_view": "raw"}),
}


def adapter_config(proprioception: str | None = None, **options):
    """The wrapper's settings for the closed-loop action (8,) and state (9,) layouts.

    proprioception: a LeRobotAdapterConfig.proprioception mode (None: the adapter's default).
    options: further LeRobotAdapterConfig fields (settle, tactile_view, ...), the adapter's defaults otherwise.
    """
    from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
    from equitac_sdk.adapters.lerobot.configuration_lerobot import LeRobotAdapterConfig

    fields: dict[str, Any] = dict(options)
    if proprioception is not None:
        fields["proprioception"] = proprioception
    return LeRobotAdapterConfig(
        layout=ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7, action_dim=8),
        state_layout=ActionLayoutConfig(pose_format="pos_quat_xyzw", pose_start_index=0, gripper_index=7,
                                        action_dim=9), **fields)


def slip_corrector(corrector, bundle, env, options: dict):
    """The bundle's corrector with the translation mode: a PadShiftEstimator on the canonical normal maps the
    bundle's estimator was trained on (bench.closed_loop.estimator writes them beside the bundle)."""
    from pathlib import Path

    from equitac_sdk.correction.slip import SlipCorrector
    from equitac_sdk.estimation.pad_shift import PadShiftConfig, PadShiftEstimator

    names = held_object_names(env)
    if len(names) != 1:
        raise ConfigError(f"the translation mode registers against one object's canonical grasp; this task holds "
                          f"{names}; expected one held object")
    paths = sorted((Path(bundle.folder).parent / "frames_normals").glob("canonical_*.npy"))
    if not paths:
        raise ConfigError(f"no canonical normal maps beside {bundle.folder}; expected frames_normals/canonical_*.npy "
                          "(bench.closed_loop.estimator.bundle_from_frames writes them)")
    pitch = corrector.reconstructor.reconstruct(env.unwrapped.tactile[names[0]].clean_frame(0.0)).mm_per_px
    cfg = PadShiftConfig(**{"yaw_sign": corrector.config.yaw_sign, **options.get("pad_shift", {})})
    shifter = PadShiftEstimator(np.stack([np.load(p) for p in paths]), pitch, cfg)
    return SlipCorrector(corrector, shifter, options.get("correction", {}))


def held_object_names(env) -> list[str]:
    """The tactile objects a closed-loop env's task may hold."""
    return list(env.unwrapped.task.held_objects)


def make_runner(env, base_policy, replan_every_steps: int, bundle=None,
                proprioception: str | None = None, render_every_steps: int = 0, adapter_options: dict | None = None,
                logger=None, slip: dict | None = None, **corrector_overrides):
    """A ClosedLoopRunner for a bare policy (bundle None) or EquiTac = base wrapped with the bundle's corrector.

    adapter_options: LeRobotAdapterConfig fields on top of adapter_config's (e.g. {"settle": {"enabled": False}}).
    slip: SLIP_OPTIONS-like dict: the corrector gets the translation mode (EquiTac (slip + yaw)).
    logger: an equitac_sdk.viz.RerunLogger for the episode (scene, and EquiTac's corrections), or None.
    """
    from equitac_sdk.adapters.lerobot.modeling_lerobot import EquitacLeRobotPolicy
    from equitac_sdk.bench.closed_loop.estimator import load_corrector
    from equitac_sdk.bench.closed_loop.policies import observation_batch

    q_ref = base_policy.q_reference_xyzw

    def batch_fn(obs):
        return {**observation_batch(obs, q_ref), "obs": obs}

    if bundle is None:
        return ClosedLoopRunner(env, base_policy, batch_fn, replan_every_steps=replan_every_steps,
                                render_every_steps=render_every_steps, logger=logger)
    clock, frames = SimClock(), LatestFrame()
    corrector = load_corrector(bundle, clock, **corrector_overrides)
    if slip is not None:
        corrector = slip_corrector(corrector, bundle, env, slip)
    policy = EquitacLeRobotPolicy(base_policy, corrector, adapter_config(proprioception, **(adapter_options or {})),
                                  frame_source=frames, logger=logger)
    return ClosedLoopRunner(env, policy, batch_fn, clock=clock, frames=frames, replan_every_steps=replan_every_steps,
                            render_every_steps=render_every_steps, logger=logger)
