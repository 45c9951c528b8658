"""FlowMatchingPolicy: a conditional velocity field v_theta(x, t, c) sampled with N Euler steps.

As in the paper (Sec. "Flow Matching Policy"): x_0 ~ N(0, sigma^2 I) is
transported to an action chunk x_1 by integrating dx/dt = v_theta(x, t, c)
from t = 0 to 1 with N Euler steps, x_{i+1} = x_i + v_theta(x_i, i/N, c) / N;
training minimises E || v_theta(x_t, t, c) - (x_1 - x_0) ||^2 with
x_t = (1 - t) x_0 + t x_1 (training.py). c encodes proprioception and,
optionally, image and tactile feature vectors. Actions and states are
normalised with the demonstration statistics kept in the module's buffers,
so inputs and outputs are in physical units (m, rad, gripper units).

Interface: LeRobot's. `predict_action_chunk(batch)` -> (B, m, D);
`select_action(batch)` -> (B, D) served from an internal queue of
n_action_steps actions per chunk; `reset()` empties the queue;
`forward(batch)` -> (loss, info) for training. Batches are dicts of float
tensors: "observation.state" (B, state_dim), optional
"observation.image_features" (B, k), "observation.tactile_features" (B, k),
and "action" (B, m, D) for training.
"""
from __future__ import annotations

import math
from collections import deque

import torch
from torch import nn

from equitac_sdk.adapters.flow_matching.configuration_flow_matching import FlowMatchingConfig
from equitac_sdk.errors import ConfigError, InputError

STATE, IMAGE, TACTILE, ACTION = ("observation.state", "observation.image_features",
                                 "observation.tactile_features", "action")


def sinusoidal_embedding(t: torch.Tensor, dim: int) -> torch.Tensor:
    """(B,) flow times in [0, 1] -> (B, dim) [sin, cos] of t at log-spaced frequencies 1..50 rad."""
    half = dim // 2
    freqs = torch.exp(torch.linspace(0.0, math.log(50.0), half, device=t.device, dtype=t.dtype))
    angles = t[:, None] * freqs[None]
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


def _mlp(d_in: int, hidden: int, d_out: int, n_layers: int) -> nn.Sequential:
    layers, d = [], d_in
    for _ in range(n_layers):
        layers += [nn.Linear(d, hidden), nn.SiLU()]
        d = hidden
    layers.append(nn.Linear(d, d_out))
    return nn.Sequential(*layers)


class FlowMatchingPolicy(nn.Module):
    """The reference base policy (see module docstring). config: FlowMatchingConfig."""

    # normalisation buffers (register_buffer in __init__), declared for type checkers
    state_mean: torch.Tensor
    action_mean: torch.Tensor
    action_std: torch.Tensor

    def __init__(self, config: FlowMatchingConfig | None = None):
        super().__init__()
        self.config = config if config is not None else FlowMatchingConfig()
        if not isinstance(self.config, FlowMatchingConfig):
            raise ConfigError(f"config is a {type(self.config).__name__}; expected a FlowMatchingConfig")
        c = self.config
        cond_in = c.state_dim + c.image_feature_dim + c.tactile_feature_dim
        self.condition_encoder = _mlp(cond_in, c.hidden_dim, c.hidden_dim, 1)
        self.velocity = _mlp(c.chunk_size * c.action_dim + c.time_embedding_dim + c.hidden_dim,
                             c.hidden_dim, c.chunk_size * c.action_dim, c.n_layers)
        for name, dim in (("state", c.state_dim), ("action", c.action_dim), ("image", c.image_feature_dim),
                          ("tactile", c.tactile_feature_dim)):
            self.register_buffer(f"{name}_mean", torch.zeros(dim))
            self.register_buffer(f"{name}_std", torch.ones(dim))
        self._queue: deque = deque()

    # -- normalisation ----------------------------------------------------------------------------
    def set_normalization(self, arrays: dict) -> None:
        """Mean / std per dim from training arrays (numpy or tensors, keys as in a batch).

        Dims that never change (a constant gripper command) get std 1, so they
        are centred but not blown up; the others at least config.min_std
        (config.state_min_std per state dim and config.tactile_min_std for the
        tactile features, if set).
        """
        for key, name in ((STATE, "state"), (ACTION, "action"), (IMAGE, "image"), (TACTILE, "tactile")):
            dim = getattr(self, f"{name}_mean").numel()
            if dim == 0 or key not in arrays:
                continue
            x = torch.as_tensor(arrays[key], dtype=torch.float32)
            if key == ACTION:
                x = self._to_relative(x, torch.as_tensor(arrays[STATE], dtype=torch.float32))
            x = x.reshape(-1, dim)
            std = x.std(0)
            getattr(self, f"{name}_mean").copy_(x.mean(0))
            floor = torch.full_like(std, self.config.min_std)
            if key == STATE and self.config.state_min_std is not None:
                floor = torch.tensor(self.config.state_min_std, dtype=std.dtype)
            if key == TACTILE and self.config.tactile_min_std is not None:
                floor = torch.full_like(std, self.config.tactile_min_std)
            std = torch.where(std > 1e-6, torch.maximum(std, floor), torch.ones_like(std))
            getattr(self, f"{name}_std").copy_(std)

    def _to_relative(self, actions: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """(B, m, D) physical actions -> the quantity the network models (offsets from the state)."""
        k = self.config.relative_dims
        if not k:
            return actions
        out = actions.clone()
        out[..., :k] = actions[..., :k] - state[:, None, :k]
        return out

    def _from_relative(self, x: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        k = self.config.relative_dims
        if not k:
            return x
        out = x.clone()
        out[..., :k] = x[..., :k] + state[:, None, :k]
        return out

    def _normalize(self, x, name):
        return (x - getattr(self, f"{name}_mean")) / getattr(self, f"{name}_std")

    # -- conditioning --------------------------------------------------------------------------
    def _input(self, batch, key: str, dim: int, name: str):
        if key not in batch:
            raise InputError(f"batch has no {key!r}; expected a (B, {dim}) float tensor "
                             f"(the policy was configured with {name} = {dim})")
        x = torch.as_tensor(batch[key], dtype=torch.float32, device=self.state_mean.device)
        if x.ndim != 2 or x.shape[1] != dim:
            raise InputError(f"{key!r} has shape {tuple(x.shape)}; expected (B, {dim})")
        if not torch.isfinite(x).all():
            raise InputError(f"{key!r} contains NaN/Inf; expected finite values")
        return x

    def encode_condition(self, batch) -> torch.Tensor:
        """Observation dict -> c (B, hidden_dim)."""
        c = self.config
        parts = [self._normalize(self._input(batch, STATE, c.state_dim, "state_dim"), "state")]
        if c.image_feature_dim:
            parts.append(self._normalize(self._input(batch, IMAGE, c.image_feature_dim, "image_feature_dim"), "image"))
        if c.tactile_feature_dim:
            parts.append(self._normalize(self._input(batch, TACTILE, c.tactile_feature_dim, "tactile_feature_dim"),
                                         "tactile"))
        return self.condition_encoder(torch.cat(parts, dim=-1))

    def velocity_field(self, x_t: torch.Tensor, t: torch.Tensor, cond: torch.Tensor) -> torch.Tensor:
        """v_theta(x_t, t, c): x_t (B, m, D) normalised actions, t (B,) -> (B, m, D)."""
        b = x_t.shape[0]
        h = torch.cat([x_t.reshape(b, -1), sinusoidal_embedding(t, self.config.time_embedding_dim), cond], dim=-1)
        return self.velocity(h).reshape(x_t.shape)

    # -- training --------------------------------------------------------------------------------
    def forward(self, batch, generator: torch.Generator | None = None):
        """Velocity-matching loss E || v(x_t, t, c) - (x_1 - x_0) ||^2 on a batch with "action" (B, m, D)."""
        c = self.config
        actions = torch.as_tensor(batch[ACTION], dtype=torch.float32, device=self.state_mean.device)
        if actions.ndim != 3 or actions.shape[1:] != (c.chunk_size, c.action_dim):
            raise InputError(f"'action' has shape {tuple(actions.shape)}; expected (B, {c.chunk_size}, {c.action_dim})")
        state = self._input(batch, STATE, c.state_dim, "state_dim")
        x1 = self._normalize(self._to_relative(actions, state), "action")
        cond = self.encode_condition(batch)
        b = x1.shape[0]
        x0 = torch.randn(x1.shape, generator=generator, device=x1.device) * c.noise_std
        t = torch.rand((b,), generator=generator, device=x1.device)
        x_t = (1.0 - t[:, None, None]) * x0 + t[:, None, None] * x1
        loss = ((self.velocity_field(x_t, t, cond) - (x1 - x0)) ** 2).mean()
        return loss, {"loss": float(loss.detach())}

    # -- sampling ----------------------------------------------------------------------------------
    @torch.no_grad()
    def predict_action_chunk(self, batch, noise: torch.Tensor | None = None,
                             generator: torch.Generator | None = None, noise_scale: float = 1.0) -> torch.Tensor:
        """(B, m, D) float32 action chunk in physical units: N Euler steps of the learned ODE.

        noise: x_0 (B, m, D) in normalised units, or None to draw N(0, (noise_scale sigma)^2 I);
        noise_scale 1 is the paper's sampling, 0 integrates from the mean (deterministic).
        """
        c = self.config
        cond = self.encode_condition(batch)
        b = cond.shape[0]
        if noise is None:
            x = torch.randn((b, c.chunk_size, c.action_dim), generator=generator, device=cond.device)
            x = x * (c.noise_std * float(noise_scale))
        else:
            x = torch.as_tensor(noise, dtype=torch.float32, device=cond.device).clone()
        dt = 1.0 / c.n_euler_steps
        for i in range(c.n_euler_steps):
            t = torch.full((b,), i * dt, device=cond.device)
            x = x + dt * self.velocity_field(x, t, cond)
        state = self._input(batch, STATE, c.state_dim, "state_dim")
        return self._from_relative(x * self.action_std + self.action_mean, state)

    @torch.no_grad()
    def select_action(self, batch, noise: torch.Tensor | None = None) -> torch.Tensor:
        """(B, D): the next action from the queue, refilled with n_action_steps of a new chunk."""
        if not self._queue:
            chunk = self.predict_action_chunk(batch, noise=noise)
            self._queue.extend(chunk[:, : self.config.n_action_steps].transpose(0, 1))
        return self._queue.popleft()

    def reset(self) -> None:
        """Empty the action queue (start of an episode)."""
        self._queue.clear()
