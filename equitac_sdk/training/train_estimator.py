"""Train the yaw estimator from a handful of canonical-orientation frames.

The paper trains on a single object orientation and relies on equivariance
(plus rotation augmentation, to cover the gaps of the discretised C8) for all
others. Here: n (3-10 typical) frames, each with its label alpha_t (0 for a
canonical frame), are squared once by estimation.preprocess (the runtime's own
code), then every step draws a batch with replacement, rotates each sample by a
uniform angle (if augment) and shifts it a few px, and regresses the
double-angle vector with a mean squared error (targets on the unit circle, so
the output norm learns to be ~1 on seen geometry: the runtime's confidence).

Reproducible: one numpy Generator and torch.manual_seed from config.seed; with
threads=1 the same config gives bit-identical weights.

Two checks after training, both in the TrainingLog:
* held out (`holdout`, the measure of accuracy): frames kept out of training,
  each turned to `sweep_angles` angles 360/n deg apart starting at 120/n deg
  (16 angles: 7.5, 30, 52.5, ... deg; none a multiple of 45 deg, where the C8
  network is exact by construction), scored against their turned labels;
* rotation sweep (self-consistency only): the training frames themselves,
  turned to k * 360/n deg. A model that memorised its frames passes it.
This function writes nothing and gates nothing: `equitac train-estimator`
refuses to write a model whose check exceeds its limit; callers of this API
(the benches, which train small models on purpose) read the log and decide.
"""
from __future__ import annotations

import math
import time
from typing import Callable, Sequence

import numpy as np
import torch
from pydantic import BaseModel

from equitac_sdk.errors import FrameDtypeError, FrameShapeError, InputError, NoContactFrameError, NonFiniteError
from equitac_sdk.estimation.preprocess import square_normals, square_rgb01
from equitac_sdk.geometry.so2 import decode_double_angle, wrap_to_half_pi
from equitac_sdk.training.adam import Adam
from equitac_sdk.training.augmentation import (augment_batch, background_rgb, held_out_angles_rad, rotate_label,
                                               sample_augmentation)
from equitac_sdk.training.estimator_config import EstimatorTrainConfig
from equitac_sdk.training.estimator_net import build_estimator_net, count_parameters
from equitac_sdk.progress import progress_bar

UNIT_NORM_TOLERANCE = 0.05
#: First words of the two check lines `progress` gets (a caller that prints its own can drop them).
CHECK_LINE_PREFIXES = ("rotation sweep of the training frames", "held-out frames")
#: In-plane |n|^2 above which a normal counts as tilted; a normal-map frame with no such pixel is flat.
FLAT_INPLANE = 1e-6


class EpochRecord(BaseModel):
    epoch: int
    loss: float
    lr: float
    elapsed_s: float


class TrainingLog(BaseModel):
    """What a run did. rotation_sweep_error_deg: mean |alpha error| over the training frames each
    rotated to `sweep_angles` evenly spaced angles (a self-consistency check, not a test set).
    holdout_frames: indices (into the given fields) of the frames kept out of training;
    holdout_error_deg / holdout_max_error_deg: mean / max |alpha error| over them, each turned
    to `sweep_angles` angles (held_out_angles_rad), the accuracy measure when there is one.
    sweep_confidence_median / holdout_confidence_median: the median output norm over the same turned
    frames (the runtime's confidence; below CorrectorConfig.min_confidence an estimate is refused).
    build_seconds / sweep_seconds: building the network and running both checks (train_seconds is
    the optimisation alone), so a user sees where the time of a new object goes."""

    config: EstimatorTrainConfig
    n_frames: int
    parameter_count: int
    epochs: list[EpochRecord]
    train_seconds: float
    sweep_angles: int
    rotation_sweep_error_deg: float | None
    build_seconds: float | None = None
    sweep_seconds: float | None = None
    holdout_frames: list[int] = []
    holdout_error_deg: float | None = None
    holdout_max_error_deg: float | None = None
    sweep_confidence_median: float | None = None
    holdout_confidence_median: float | None = None

    @property
    def check_error_deg(self) -> float | None:
        """The figure a gate should use: the held-out mean error if frames were held out, else the sweep's."""
        return self.holdout_error_deg if self.holdout_frames else self.rotation_sweep_error_deg

    @property
    def check_confidence_median(self) -> float | None:
        """Median output norm (the runtime's confidence) over the frames check_error_deg is measured on."""
        return self.holdout_confidence_median if self.holdout_frames else self.sweep_confidence_median


def _validate(fields, alpha_t_rad, input_kind):
    if not isinstance(fields, np.ndarray):
        raise FrameDtypeError(f"fields is a {type(fields).__name__}; expected a numpy.ndarray (n, H, W, 3)")
    if fields.ndim != 4 or fields.shape[3] != 3 or fields.shape[0] < 1:
        raise FrameShapeError(f"fields have shape {fields.shape}; expected (n, H, W, 3) with n >= 1")
    if not np.issubdtype(fields.dtype, np.floating):
        raise FrameDtypeError(f"fields have dtype {fields.dtype}; expected float32 "
                              "(unit normals, or RGB scaled to [0, 1] for input_kind 'rgb')")
    if not np.all(np.isfinite(fields)):
        raise NonFiniteError("fields contain NaN or Inf; expected finite values")
    alpha = np.asarray(alpha_t_rad, dtype=np.float64)
    if alpha.shape != (fields.shape[0],):
        raise InputError(f"alpha_t_rad has shape {alpha.shape}; expected ({fields.shape[0]},), one label per frame")
    if not np.all(np.isfinite(alpha)):
        raise NonFiniteError("alpha_t_rad contains NaN or Inf; expected finite angles in rad")
    if input_kind == "normals":
        dev = float(np.abs(np.linalg.norm(fields, axis=-1) - 1.0).max())
        if dev > UNIT_NORM_TOLERANCE:
            raise InputError(f"fields deviate from unit length by up to {dev:.3f}; expected unit normals "
                             f"(tolerance {UNIT_NORM_TOLERANCE}) for input_kind 'normals'")
        inplane = fields[..., 0].astype(np.float64) ** 2 + fields[..., 1].astype(np.float64) ** 2
        flat = [i for i in range(fields.shape[0]) if not np.any(inplane[i] > FLAT_INPLANE)]
        if flat:
            raise NoContactFrameError(
                f"{len(flat)} of {fields.shape[0]} frames (indices {flat}) are flat: every normal is (0, 0, 1), so "
                "there is no contact to learn from (a background captured with the object already pressed into "
                "the gel gives exactly this); expected normal maps of a press")
    else:
        if fields.min() < 0.0 or fields.max() > 1.0:
            raise InputError(f"RGB fields span [{fields.min():.3f}, {fields.max():.3f}]; expected values in [0, 1]")
    return wrap_to_half_pi(alpha)


def square_fields(fields: np.ndarray, input_px: int, input_kind: str) -> np.ndarray:
    """(n, H, W, 3) -> (n, S, S, 3) float32 through the runtime preprocessing."""
    fn = square_normals if input_kind == "normals" else square_rgb01
    return np.stack([fn(f, input_px) for f in fields])


def _lr_at(step, total, cfg):
    """Cosine decay from lr to lr * final_lr_fraction."""
    frac = cfg.final_lr_fraction + (1 - cfg.final_lr_fraction) * 0.5 * (1 + math.cos(math.pi * step / max(total, 1)))
    return cfg.lr * frac


def turned_check(model, squares, alpha, input_kind, fills, angles_rad) -> tuple[np.ndarray, np.ndarray]:
    """((n_frames, n_angles) |decoded yaw - turned label| in deg, (n_frames, n_angles) output norms).

    Every frame turned to every angle; the output norm is what the runtime reads as the confidence
    (CorrectorConfig.min_confidence refuses estimates below it).
    """
    angles = np.asarray(angles_rad, dtype=np.float64)
    k = len(angles)
    errs, norms = [], []
    model.eval()
    with torch.no_grad():
        for i in range(squares.shape[0]):
            x, _ = augment_batch(np.repeat(squares[i:i + 1], k, 0), np.full(k, alpha[i]), angles,
                                 np.zeros((k, 2), int), input_kind,
                                 None if fills is None else np.repeat(fills[i:i + 1], k, 0))
            y = model(torch.from_numpy(x)).numpy()
            truth = rotate_label(alpha[i], angles)
            errs.append(np.degrees(np.abs(wrap_to_half_pi(decode_double_angle(y) - truth))))
            norms.append(np.linalg.norm(y, axis=-1))
    if not errs:
        return np.zeros((0, k)), np.zeros((0, k))
    return np.stack(errs), np.stack(norms)


def turned_errors_deg(model, squares, alpha, input_kind, fills, angles_rad) -> np.ndarray:
    """(n_frames, n_angles) |decoded yaw - turned label| in deg of every frame turned to every angle."""
    return turned_check(model, squares, alpha, input_kind, fills, angles_rad)[0]


def rotation_sweep_error_deg(model, squares, alpha, input_kind, fills, n_angles: int) -> float:
    """Mean absolute decoded-yaw error (deg) over every frame rotated to n_angles angles k * 2 pi / n."""
    angles = np.arange(n_angles) * (2 * np.pi / n_angles)
    return float(turned_errors_deg(model, squares, alpha, input_kind, fills, angles).mean())


def _holdout_indices(holdout, n: int) -> list[int]:
    idx = sorted({int(i) for i in holdout})
    if any(i < 0 or i >= n for i in idx):
        raise InputError(f"holdout indices {idx} are out of range for {n} frames; expected indices in [0, {n - 1}]")
    if len(idx) >= n:
        raise InputError(f"holdout keeps all {n} frames out of training; expected at least one training frame")
    return idx


def train_estimator(fields: np.ndarray, alpha_t_rad, config: EstimatorTrainConfig | None = None,
                    progress: Callable[[str], None] | None = print, sweep_angles: int = 16,
                    holdout: Sequence[int] = ()):
    """Train an estimator.

    fields: (n, H, W, 3) float32 canonical frames (unit normals in the sensor frame,
        or RGB in [0, 1] for config.input_kind "rgb"); any H, W (centre-cropped, resized).
        Normal-map frames that are entirely flat (no tilted normal) raise NoContactFrameError.
    alpha_t_rad: (n,) target yaw of each frame in rad (0 for canonical frames).
    progress: called with one line per epoch (None: silent).
    sweep_angles: rotations per frame for the final checks (0 to skip both).
    holdout: indices of frames kept out of training and scored afterwards, each turned to
        sweep_angles angles (held_out_angles_rad); () trains on every frame.
    Returns (model in eval mode, TrainingLog). The inputs are not modified; nothing is gated.
    """
    cfg = config if config is not None else EstimatorTrainConfig()
    alpha_all = _validate(fields, alpha_t_rad, cfg.input_kind)
    held = _holdout_indices(holdout, fields.shape[0])
    train_idx = [i for i in range(fields.shape[0]) if i not in held]
    arch = cfg.arch
    squares_all = square_fields(fields, arch.input_px, cfg.input_kind)
    fills_all = np.stack([background_rgb(s) for s in squares_all]) if cfg.input_kind == "rgb" else None
    squares, alpha = squares_all[train_idx], alpha_all[train_idx]
    fills = None if fills_all is None else fills_all[train_idx]

    old_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    try:
        rng = np.random.default_rng(cfg.seed)
        t_build = time.perf_counter()
        model = build_estimator_net(arch, cfg.variant, cfg.input_kind, seed=cfg.seed)
        build_s = time.perf_counter() - t_build
        opt = Adam(model.parameters(), weight_decay=cfg.weight_decay)
        total = cfg.epochs * cfg.steps_per_epoch
        records = []
        t0 = time.perf_counter()
        step = 0
        bar = progress_bar(total, "training estimator", unit="step", enabled=progress is not None)
        for epoch in range(1, cfg.epochs + 1):
            model.train()
            losses = []
            for _ in range(cfg.steps_per_epoch):
                lr = _lr_at(step, total, cfg)
                idx = rng.integers(0, squares.shape[0], size=cfg.batch_size)
                angles, shifts = sample_augmentation(rng, cfg.batch_size, cfg.augment, cfg.max_shift_px)
                x, target = augment_batch(squares[idx], alpha[idx], angles, shifts, cfg.input_kind,
                                          None if fills is None else fills[idx])
                y = model(torch.from_numpy(x))
                loss = ((y - torch.from_numpy(target)) ** 2).sum(dim=1).mean()
                opt.zero_grad()
                loss.backward()
                opt.step(lr)
                losses.append(float(loss.detach()))
                step += 1
                bar.update(1)
                bar.set_postfix_str(f"epoch {epoch}/{cfg.epochs} loss {losses[-1]:.4f}", refresh=False)
            rec = EpochRecord(epoch=epoch, loss=float(np.mean(losses)), lr=lr, elapsed_s=time.perf_counter() - t0)
            records.append(rec)
            if progress is not None:
                progress(f"epoch {epoch}/{cfg.epochs}  loss {rec.loss:.4f}  lr {lr:.2e}  {rec.elapsed_s:.1f} s")
        bar.close()
        train_s = time.perf_counter() - t0
        model.eval()
        sweep = held_mean = held_max = sweep_conf = held_conf = None
        t_sweep = time.perf_counter()
        if sweep_angles > 0:
            errs, norms = turned_check(model, squares, alpha, cfg.input_kind, fills,
                                       np.arange(sweep_angles) * (2 * np.pi / sweep_angles))
            sweep, sweep_conf = float(errs.mean()), float(np.median(norms))
            if progress is not None:
                progress(f"rotation sweep of the training frames ({sweep_angles} angles/frame, self-consistency): "
                         f"mean |error| {sweep:.2f} deg")
            if held:
                errs, norms = turned_check(model, squares_all[held], alpha_all[held], cfg.input_kind,
                                           None if fills_all is None else fills_all[held],
                                           held_out_angles_rad(sweep_angles))
                held_mean, held_max, held_conf = float(errs.mean()), float(errs.max()), float(np.median(norms))
                if progress is not None:
                    progress(f"held-out frames {held} ({sweep_angles} angles/frame): mean |error| {held_mean:.2f} deg, "
                             f"max {held_max:.2f} deg")
        sweep_s = time.perf_counter() - t_sweep
    finally:
        torch.set_num_threads(old_threads)
    log = TrainingLog(config=cfg, n_frames=int(squares.shape[0]), parameter_count=count_parameters(model),
                      epochs=records, train_seconds=train_s, sweep_angles=sweep_angles,
                      rotation_sweep_error_deg=sweep, build_seconds=build_s, sweep_seconds=sweep_s,
                      holdout_frames=held, holdout_error_deg=held_mean, holdout_max_error_deg=held_max,
                      sweep_confidence_median=sweep_conf, holdout_confidence_median=held_conf)
    return model, log
