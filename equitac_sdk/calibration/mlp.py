"""The per-pixel gradient MLP (torch) and its training loop.

Training-only: imports torch, and nothing in equitac_sdk.reconstruction imports
this module (the runtime runs the ONNX export). Input: (N, 5) features
[dR, dG, dB, U, V] (colour difference in uint8 levels, normalised pixel
centre) or (N, 8) [R, G, B, U, V, bgR, bgG, bgB] (absolute colours, see
build_mlp); output (N, 2) image gradients (gx, gy), v down.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from equitac_sdk.errors import MissingDependencyError
from equitac_sdk.progress import progress_bar

# Colour differences span about +-100 levels: scaling them to ~unit range
# keeps Adam's steps balanced with U, V in (-1, 1). Folded into the first
# layer at export, so the ONNX graph takes raw levels.
COLOUR_SCALE = 1.0 / 64.0
# Absolute colours (features="absolute") are centred on mid-grey before scaling.
COLOUR_CENTRE = 128.0


def _torch():
    try:
        import torch
    except ImportError as exc:  # pragma: no cover - exercised only without the train extra
        raise MissingDependencyError("calibration needs torch: pip install 'equitac-sdk[train]'") from exc
    return torch


def build_mlp(hidden_sizes, seed: int = 0, position_scale: float = 1.0, features: str = "difference"):
    """A torch.nn.Module mapping (N, C) features to (N, 2) gradients (see module docstring).

    features: "difference" (C = 5: dR, dG, dB, U, V) or "absolute" (C = 8:
    R, G, B, U, V, bgR, bgG, bgB); absolute colours are centred on
    COLOUR_CENTRE so that, like differences, they enter near zero.
    position_scale multiplies U, V (CalibrationConfig.position_scale). The
    centring and all scales are folded into the first layer by linear_layers().
    """
    torch = _torch()
    nn = torch.nn

    module_base: Any = nn.Module  # torch is imported lazily, so the base class is a runtime value

    class GradientMLP(module_base):
        def __init__(self):
            super().__init__()
            self.hidden_sizes = tuple(int(h) for h in hidden_sizes)
            absolute = features == "absolute"
            n = 8 if absolute else 5
            self.register_buffer("input_scale", torch.tensor([COLOUR_SCALE] * 3 + [float(position_scale)] * 2
                                                             + [COLOUR_SCALE] * (n - 5)))
            centre = COLOUR_CENTRE if absolute else 0.0
            self.register_buffer("input_offset", torch.tensor([centre] * 3 + [0.0, 0.0] + [centre] * (n - 5)))
            layers, width = [], n
            for h in self.hidden_sizes:
                layers += [nn.Linear(width, h), nn.ReLU()]
                width = h
            layers.append(nn.Linear(width, 2))
            self.net = nn.Sequential(*layers)

        def forward(self, x):
            return self.net((x - self.input_offset) * self.input_scale)

        def linear_layers(self):
            """[(weight (out, in) float64, bias (out,) float64)], input offset and scale folded into the first:
            W ((x - o) * s) + b = (W s) x + (b - (W s) o)."""
            out = []
            for k, m in enumerate(m for m in self.net if isinstance(m, nn.Linear)):
                w = m.weight.detach().double().numpy().copy()
                b = m.bias.detach().double().numpy().copy()
                if k == 0:
                    w = w * self.input_scale.double().numpy()[None, :]
                    b = b - w @ self.input_offset.double().numpy()
                out.append((w, b))
            return out

    torch.manual_seed(seed)
    return GradientMLP()


def _normals(g, torch):
    """Sensor-frame unit normals (-gx, gy, 1)/|.| of (N, 2) gradients, as in reconstruction.gradients."""
    n = torch.stack([-g[:, 0], g[:, 1], torch.ones_like(g[:, 0])], dim=1)
    return n / torch.linalg.vector_norm(n, dim=1, keepdim=True)


def rim_weights(targets, rim_weight: float) -> np.ndarray:
    """(N,) float32 loss weights 1 + rim_weight * sin^2(tilt) of (N, 2) target gradients (gx, gy).

    sin^2(tilt) = |g|^2 / (1 + |g|^2): 0 on flat gel, -> 1 at a vertical wall,
    so the weight grows towards the steep rim of a press and stays bounded.
    """
    g = np.asarray(targets, dtype=np.float64)
    g2 = (g * g).sum(axis=-1)
    return (1.0 + rim_weight * g2 / (1.0 + g2)).astype(np.float32)


def angular_error_deg_torch(pred, target):
    """(N,) angle in degrees between the normals of two (N, 2) gradient tensors."""
    torch = _torch()
    a, b = _normals(pred, torch), _normals(target, torch)
    return torch.rad2deg(torch.atan2(torch.linalg.vector_norm(torch.linalg.cross(a, b), dim=1), (a * b).sum(1)))


def train_gradient_mlp(features, targets, config, *, validation=None, progress=print):
    """Train build_mlp(config.hidden_sizes) on (N, 5) features -> (N, 2) targets.

    validation: optional (features, targets) of held-out presses; their mean
    angular error (deg) is shown each epoch (not used for model selection).
    progress: callable taking one line of text per epoch (None: silent).
    Returns the model in eval mode and a list of per-epoch dicts.
    """
    torch = _torch()
    torch.set_num_threads(config.threads)
    x = torch.from_numpy(np.ascontiguousarray(features, dtype=np.float32))
    y = torch.from_numpy(np.ascontiguousarray(targets, dtype=np.float32))
    w = torch.from_numpy(rim_weights(targets, config.rim_weight))
    w = w / w.mean()  # the mean weight is 1: the learning rate keeps its meaning
    model = build_mlp(config.hidden_sizes, config.seed, config.position_scale, config.features)
    opt = torch.optim.Adam(model.parameters(), lr=config.learning_rate, weight_decay=config.weight_decay)
    steps_per_epoch = max(1, math.ceil(len(x) / config.batch_size))
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=config.learning_rate, total_steps=config.epochs *
                                                steps_per_epoch, pct_start=0.15)
    gen = torch.Generator().manual_seed(config.seed)
    history = []
    t0 = time.perf_counter()
    bar = progress_bar(config.epochs * steps_per_epoch, "calibrating", unit="step", enabled=progress is not None)
    for epoch in range(config.epochs):
        model.train()
        perm = torch.randperm(len(x), generator=gen)
        total = 0.0
        for k in range(steps_per_epoch):
            idx = perm[k * config.batch_size:(k + 1) * config.batch_size]
            pred = model(x[idx])
            if config.loss == "normal":
                per_pixel = ((_normals(pred, torch) - _normals(y[idx], torch)) ** 2).sum(1)
            else:
                per_pixel = ((pred - y[idx]) ** 2).sum(1)
            loss = (w[idx] * per_pixel).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * len(idx)
            bar.update(1)
        row = {"epoch": epoch + 1, "train_loss": total / len(x)}
        if validation is not None:
            row["holdout_mean_deg"] = evaluate_mean_angle(model, *validation)
        history.append(row)
        if progress is not None:
            extra = f"  held-out mean {row['holdout_mean_deg']:.2f} deg" if "holdout_mean_deg" in row else ""
            progress(f"  epoch {epoch + 1:3d}/{config.epochs}  loss {row['train_loss']:.5f}{extra}  "
                     f"({time.perf_counter() - t0:.0f} s)")
    bar.close()
    model.eval()
    return model, history


def evaluate_mean_angle(model, features, targets, batch: int = 65536) -> float:
    """Mean angular error (deg) of the model's normals on (N, 5) features vs (N, 2) target gradients."""
    torch = _torch()
    was_training = model.training
    model.eval()
    errs = []
    with torch.no_grad():
        for k in range(0, len(features), batch):
            f = torch.from_numpy(np.ascontiguousarray(features[k:k + batch], dtype=np.float32))
            t = torch.from_numpy(np.ascontiguousarray(targets[k:k + batch], dtype=np.float32))
            errs.append(angular_error_deg_torch(model(f), t).numpy())
    model.train(was_training)
    return float(np.concatenate(errs).mean()) if errs else float("nan")


def predict_gradients(model, features) -> np.ndarray:
    """(..., C) float32 features -> (..., 2) float32 gradients with the torch model (no grad)."""
    torch = _torch()
    f = np.asarray(features, dtype=np.float32)
    with torch.no_grad():
        out = model(torch.from_numpy(np.ascontiguousarray(f.reshape(-1, f.shape[-1])))).numpy()
    return out.reshape(f.shape[:-1] + (2,))
