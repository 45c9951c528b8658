"""Training and checking the reference flow-matching policy on demonstrations.

train_flow_matching: Adam on the velocity-matching loss, minibatches drawn
from every (observation, chunk) pair of the demonstrations.
evaluate_reproduction: sampled chunks vs the demonstrated ones (open loop),
and closed-loop rollouts from each demonstration's start state vs the
demonstrated trajectory; errors in mm and deg.
"""
from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import torch

from equitac_sdk.adapters.flow_matching.configuration_flow_matching import FlowMatchingConfig
from equitac_sdk.adapters.flow_matching.demonstrations import DemonstrationSet
from equitac_sdk.adapters.flow_matching.modeling_flow_matching import IMAGE, STATE, TACTILE, FlowMatchingPolicy
from equitac_sdk.geometry import se3


@dataclass(frozen=True)
class TrainReport:
    steps: int
    wall_s: float
    first_loss: float
    final_loss: float  # mean of the last 100 steps


def train_flow_matching(demos: DemonstrationSet, config: FlowMatchingConfig | None = None,
                        log=None) -> tuple[FlowMatchingPolicy, TrainReport]:
    """Train a FlowMatchingPolicy on all (observation, chunk) pairs of `demos` (CPU, seconds).

    log: callable(str) for progress lines, or None.
    """
    cfg = config if config is not None else FlowMatchingConfig()
    return train_on_arrays(demos.training_arrays(cfg.chunk_size), cfg, log)


def train_on_arrays(arrays: dict, config: FlowMatchingConfig, log=None) -> tuple[FlowMatchingPolicy, TrainReport]:
    """Train on (observation, chunk) pairs given as arrays, keys as in a batch (any demonstration source).

    arrays: "observation.state" (N, state_dim), "action" (N, m, D), and the
    feature entries the config uses ("observation.image_features" (N, k),
    "observation.tactile_features" (N, k)); numpy or tensors, physical units.
    """
    cfg = config
    torch.manual_seed(cfg.seed)
    gen = torch.Generator().manual_seed(cfg.seed)
    arrays = {k: torch.as_tensor(v, dtype=torch.float32) for k, v in arrays.items()}
    policy = FlowMatchingPolicy(cfg)
    policy.set_normalization(arrays)
    opt = torch.optim.Adam(policy.parameters(), lr=cfg.learning_rate)
    sched = torch.optim.lr_scheduler.CosineAnnealingLR(opt, cfg.training_steps)
    n = arrays["action"].shape[0]
    losses = []
    t0 = time.perf_counter()
    policy.train()
    for step in range(cfg.training_steps):
        idx = torch.randint(0, n, (min(cfg.batch_size, n),), generator=gen)
        loss, _ = policy({k: v[idx] for k, v in arrays.items()}, generator=gen)
        opt.zero_grad()
        loss.backward()
        opt.step()
        sched.step()
        losses.append(float(loss.detach()))
        if log is not None and (step + 1) % max(cfg.training_steps // 5, 1) == 0:
            log(f"step {step + 1}/{cfg.training_steps}: loss {np.mean(losses[-100:]):.4f}")
    policy.eval()
    return policy, TrainReport(cfg.training_steps, time.perf_counter() - t0, losses[0], float(np.mean(losses[-100:])))


def observation_batch(demos: DemonstrationSet, episodes, states: np.ndarray, config: FlowMatchingConfig) -> dict:
    """Batch dict for episodes (B,) at states (B, state_dim)."""
    batch = {STATE: torch.as_tensor(states, dtype=torch.float32)}
    if config.image_feature_dim:
        batch[IMAGE] = torch.as_tensor(demos.image_features[episodes], dtype=torch.float32)
    if config.tactile_feature_dim:
        batch[TACTILE] = torch.as_tensor(demos.tactile_features[episodes], dtype=torch.float32)
    return batch


def _pose_errors(a: np.ndarray, b: np.ndarray):
    """Position error (mm) and rotation error (deg) between UR pose arrays (..., >= 6)."""
    pos = np.linalg.norm(a[..., :3] - b[..., :3], axis=-1) * 1e3
    Ra, Rb = se3.axis_angle_to_matrix(a[..., 3:6]), se3.axis_angle_to_matrix(b[..., 3:6])
    cos = (np.trace(np.swapaxes(Ra, -1, -2) @ Rb, axis1=-2, axis2=-1) - 1.0) / 2.0
    return pos, np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))


@dataclass(frozen=True)
class ReproductionReport:
    """Errors of sampled chunks (open loop) and rollouts (closed loop) vs the demonstrations."""

    chunk_position_mm_mean: float
    chunk_position_mm_max: float
    chunk_rotation_deg_mean: float
    rollout_position_mm_mean: float
    rollout_position_mm_max: float
    rollout_final_position_mm_max: float
    n_chunks: int
    n_rollouts: int
    noise_scale: float = 1.0

    def format(self) -> str:
        how = "x0 ~ N(0, sigma^2 I)" if self.noise_scale == 1.0 else f"x0 ~ N(0, ({self.noise_scale:g} sigma)^2 I)"
        return (f"[{how}] open loop, {self.n_chunks} sampled chunks vs demonstrated: position error mean "
                f"{self.chunk_position_mm_mean:.2f} mm, max {self.chunk_position_mm_max:.2f} mm; rotation error mean "
                f"{self.chunk_rotation_deg_mean:.3f} deg\n"
                f"closed loop, {self.n_rollouts} rollouts from the demonstrations' starts: position error mean "
                f"{self.rollout_position_mm_mean:.2f} mm, max {self.rollout_position_mm_max:.2f} mm, "
                f"at the end max {self.rollout_final_position_mm_max:.2f} mm")


def evaluate_reproduction(policy: FlowMatchingPolicy, demos: DemonstrationSet, seed: int = 1,
                          noise_scale: float = 1.0) -> ReproductionReport:
    """Sample chunks at every demonstrated state, and roll the policy out from every start.

    noise_scale: 1 samples x_0 ~ N(0, sigma^2 I) as the paper; 0 integrates from x_0 = 0.
    Rollout: the executed pose is the action itself (a perfect position
    controller); the state is [pose, gripper, phase] as in the demonstrations.
    """
    cfg = policy.config
    gen = torch.Generator().manual_seed(seed)
    E, T = demos.n_episodes, demos.n_steps
    episodes = np.repeat(np.arange(E), T - 1)
    steps = np.tile(np.arange(T - 1), E)
    states = np.stack([demos.state(e, t) for e, t in zip(episodes, steps)])
    target = np.stack([demos.chunk(e, t, cfg.chunk_size) for e, t in zip(episodes, steps)])
    chunks = policy.predict_action_chunk(observation_batch(demos, episodes, states, cfg), generator=gen,
                                         noise_scale=noise_scale).numpy()
    pos, rot = _pose_errors(chunks.astype(np.float64), target)
    # closed loop: all episodes in one batch, n_action_steps executed per chunk
    ep = np.arange(E)
    current = demos.poses[:, 0].copy()
    traj = [current.copy()]
    t = 0
    while t < T - 1:
        states = np.concatenate([current, np.full((E, 1), t / (T - 1))], axis=1)
        chunk = policy.predict_action_chunk(observation_batch(demos, ep, states, cfg), generator=gen,
                                            noise_scale=noise_scale).numpy()
        for k in range(min(cfg.n_action_steps, T - 1 - t)):
            current = chunk[:, k].astype(np.float64)
            traj.append(current.copy())
            t += 1
    traj = np.stack(traj, axis=1)
    rpos, _ = _pose_errors(traj, demos.poses)
    return ReproductionReport(float(pos.mean()), float(pos.max()), float(rot.mean()), float(rpos.mean()),
                              float(rpos.max()), float(rpos[:, -1].max()), int(len(chunks)), E,
                              float(noise_scale))
