"""Configuration of the C8 yaw estimator: architecture presets (data) and training.

Pure pydantic, no torch: the CLI and docs can read the presets without
loading the training stack. Units are in the field names (_px, _rad).

Presets
-------
reference
    The paper's network: 240 px input, four C8 blocks of 16/32/64/128 regular
    fields (the paper does not state kernel sizes; 7 px then 5 px here).
    About 0.7 s a frame on one CPU core here: an offline model.
fast
    The real-time CPU preset. Chosen by measuring onnxruntime at one thread
    (docs/estimator.md, "Choosing the fast preset"): 96 px input, 4/8/16/32
    regular fields, a 5 px first kernel and 3 px kernels after it (~3.3 ms p50).
    The input side must be a multiple of 2**len(widths) so every 2x max-pool
    sees an even size and 90 deg rotations stay exact.
"""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field, model_validator
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.errors import ConfigError

Variant = Literal["equivariant", "plain"]
InputKind = Literal["normals", "rgb"]


class EstimatorArchitecture(EquitacConfig):
    """Shape of the backbone shared by every variant.

    widths: number of C8 regular fields per block (each is group_order channels);
    the plain variant uses the same channel count, widths[i] * group_order.
    kernel_px: odd kernel side per block (symmetric padding kernel_px // 2).
    head_kernel_px: odd kernel of the head conv to the irrep(2) output field.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    input_px: int = Field(gt=0)
    group_order: int = Field(default=8, ge=2)
    widths: tuple[int, ...] = Field(min_length=1)
    kernel_px: tuple[int, ...] = Field(min_length=1)
    head_kernel_px: int = Field(default=3, gt=0)

    @model_validator(mode="after")
    def _check(self):
        if len(self.widths) != len(self.kernel_px):
            raise ConfigError(
                f"widths has {len(self.widths)} blocks and kernel_px {len(self.kernel_px)}; expected one kernel per block"
            )
        if any(w <= 0 for w in self.widths):
            raise ConfigError(f"widths {self.widths}: expected positive field counts")
        for k in (*self.kernel_px, self.head_kernel_px):
            if k % 2 != 1:
                raise ConfigError(
                    f"kernel size {k} px is even; expected odd kernels (symmetric padding keeps 90 deg rotations exact)"
                )
        step = 2 ** len(self.widths)
        if self.input_px % step:
            raise ConfigError(
                f"input_px {self.input_px} is not a multiple of {step}; expected a multiple of 2**blocks so every "
                "2x pooling sees an even size (exact 90 deg equivariance)"
            )
        return self

    @property
    def output_grid_px(self) -> int:
        """Side of the feature map the head sees, in px."""
        return self.input_px // 2 ** len(self.widths)


ESTIMATOR_PRESETS: dict[str, EstimatorArchitecture] = {
    "reference": EstimatorArchitecture(input_px=240, widths=(16, 32, 64, 128), kernel_px=(7, 5, 5, 5)),
    "fast": EstimatorArchitecture(input_px=96, widths=(4, 8, 16, 32), kernel_px=(5, 3, 3, 3)),
}


def architecture_for(preset: str) -> EstimatorArchitecture:
    """Look up a preset by name; ConfigError for an unknown one."""
    try:
        return ESTIMATOR_PRESETS[preset]
    except KeyError:
        raise ConfigError(f"unknown estimator preset {preset!r}; expected one of {sorted(ESTIMATOR_PRESETS)}") from None


class EstimatorTrainConfig(EquitacConfig):
    """Everything that determines a training run (same config + seed -> same weights).

    preset: architecture name in ESTIMATOR_PRESETS, or `architecture` to override.
    variant: "equivariant" (C8 escnn) or "plain" (ablation: ordinary CNN, same channels).
    input_kind: "normals" (nx, ny_up, nz) or "rgb" (ablation: raw RGB in [0, 1] as 3 scalars).
    augment: random rotation of the whole field by a uniform angle in [0, 2 pi) per sample
        (the paper's augmentation); False is the "no augmentation" ablation.
    max_shift_px: uniform integer translation jitter in [-max_shift_px, max_shift_px] (input px),
        applied in both cases; the canonical frames are few, small shifts stand in for placement noise.
    epochs x steps_per_epoch batches of batch_size samples drawn (with replacement) from the frames.
        The default, 8 x 15 batches of 8 at lr 1e-2 (~20 s on one core), is as accurate as the
        earlier 20 x 20 x 16 at 3e-3 (~90-170 s) on the four Table I objects over two seeds, with
        p95s as low or lower (docs/performance.md, "A new object: training time"): more, smaller
        steps at a higher rate, not more samples.
    lr: Adam learning rate, cosine-decayed to lr * final_lr_fraction.
    threads: torch intra-op threads during training.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    preset: str = "fast"
    architecture: EstimatorArchitecture | None = None
    variant: Variant = "equivariant"
    input_kind: InputKind = "normals"
    augment: bool = True
    max_shift_px: int = Field(default=3, ge=0)
    epochs: int = Field(default=8, gt=0)
    steps_per_epoch: int = Field(default=15, gt=0)
    batch_size: int = Field(default=8, gt=0)
    lr: float = Field(default=1e-2, gt=0)
    final_lr_fraction: float = Field(default=0.05, gt=0, le=1)
    weight_decay: float = Field(default=0.0, ge=0)
    seed: int = 0
    threads: int = Field(default=1, gt=0)
    training_object: str = "unnamed"

    @model_validator(mode="after")
    def _check_preset(self):
        if self.architecture is None:
            architecture_for(self.preset)
        return self

    @property
    def arch(self) -> EstimatorArchitecture:
        """The architecture in effect (override, else the preset)."""
        return self.architecture if self.architecture is not None else architecture_for(self.preset)
