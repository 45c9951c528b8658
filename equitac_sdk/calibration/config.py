"""Calibration settings (validated once, at the CLI / API boundary)."""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, field_validator
from equitac_sdk.configuration import EquitacConfig


class CalibrationConfig(EquitacConfig):
    """How the per-pixel MLP (R, G, B, U, V) -> (gx, gy) is trained.

    hidden_sizes: widths of the hidden layers (ReLU). On the GelSight pack,
    (16, 16) / (32, 32) / (32, 32, 32) / (64, 64) gave about 6.0 / 5.6 / 5.2 /
    5.1 deg held-out error; the runtime evaluates the MLP on the contact's
    bounding box only, so the 3-layer default stays ~1 ms for a press.
    holdout_every: every k-th press (indices k-1, 2k-1, ...) is held out whole
    and never trained on; 0 holds out nothing.
    scales: downsampling factors of the training images; 2 adds the 2x-area-
    averaged presses the runtime sees at 240x320.
    flat_margin: flat (zero-gradient) samples are taken farther than
    flat_margin * contact radius from the centre; the ring in between (gel
    shading, shadow) has no known geometry and is not trained on.
    loss: "normal" compares unit normals (bounded, weights every pixel by its
    angular error, the figure reported) or "gradient" (MSE of gx, gy).
    rim_weight: dimensionless; a training pixel's loss is weighted by
    1 + rim_weight * sin^2(tilt of its target normal), so the steep rim, where
    the held-out error concentrates, counts more than the flat apex and gel.
    contact_target: "area" trains the pixels wholly inside the contact disc on
    area-mean gradients; "centre" trains every pixel whose centre lies in the
    disc on the ball's gradient there (what the held-out score compares with),
    including the pixels that straddle the rim at the 2x-downsampled scale.
    features: "difference" feeds the MLP the colour difference frame -
    background (dR, dG, dB, U, V); "absolute" feeds the frame's and the
    background's colours side by side (R, G, B, U, V, bgR, bgG, bgB, uint8
    levels), the runtime's absolute layout, so the MLP can learn how the
    shading of a slope depends on the local illumination and gel, not only on
    the change of colour.
    position_scale: dimensionless factor on the (U, V) inputs before the first
    layer (folded into it at export); below 1 the MLP leans less on where a
    pixel lies, which matters where the training presses do not reach (gel borders).
    On the GelSight pack, features="absolute" with position_scale=0.5 gave 4.86 / 5.27 /
    5.12 deg held-out (seeds 0 / 1 / 2) against 5.30 / 5.16 / 5.16 for the defaults
    (better away from the border, not on the border presses); rim_weight=2 and
    contact_target="centre" gave 5.38 and 5.44 (docs/normal_reconstruction.md).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    hidden_sizes: tuple[int, ...] = (32, 32, 32)
    epochs: int = Field(default=60, ge=1)
    batch_size: int = Field(default=4096, ge=16)
    learning_rate: float = Field(default=3e-3, gt=0.0)
    weight_decay: float = Field(default=0.0, ge=0.0)
    loss: Literal["normal", "gradient"] = "normal"
    rim_weight: float = Field(default=0.0, ge=0.0)
    position_scale: float = Field(default=1.0, ge=0.0)
    contact_target: Literal["area", "centre"] = "area"
    features: Literal["difference", "absolute"] = "difference"
    holdout_every: int = Field(default=6, ge=0)
    scales: tuple[int, ...] = (1, 2)
    contact_samples_per_press: int = Field(default=10000, ge=10)
    flat_samples_per_press: int = Field(default=3000, ge=0)
    flat_margin: float = Field(default=1.5, ge=1.0)
    use_labels: bool = True  # use a data pack's labelled circles (else detect them)
    seed: int = 0
    threads: int = Field(default=1, ge=1)

    @field_validator("hidden_sizes")
    @classmethod
    def _hidden(cls, v):
        if not v or any(h < 1 or h > 512 for h in v):
            raise ValueError(f"hidden_sizes {v}: expected 1..8 layers of 1..512 units")
        if len(v) > 8:
            raise ValueError(f"hidden_sizes {v}: at most 8 layers")
        return tuple(v)

    @field_validator("scales")
    @classmethod
    def _scales(cls, v):
        if not v or any(s < 1 or s > 8 for s in v):
            raise ValueError(f"scales {v}: expected integers 1..8")
        return tuple(v)


def holdout_indices(n_presses: int, holdout_every: int) -> list[int]:
    """Indices of the held-out presses: every holdout_every-th, spread over the recording."""
    if holdout_every <= 0:
        return []
    return [i for i in range(n_presses) if i % holdout_every == holdout_every - 1]
