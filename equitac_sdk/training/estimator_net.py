"""The yaw estimator network: a C8-equivariant CNN (escnn) and its plain ablation.

Field types (declared once in `EstimatorFieldTypes`, gspace rot2dOnR2(N=8)):

    input   normals: [irrep(1), trivial]  channels (nx, ny_up, nz), sensor frame
            rgb:     [trivial] * 3        channels (r, g, b) in [0, 1] (ablation)
    block i [regular] * widths[i]         R2Conv(k, pad k//2) + InnerBatchNorm + ReLU + PointwiseMaxPool2D(2)
    head    [irrep(2)]                    R2Conv(head_k, pad head_k//2), no bias
    output  global spatial mean of the irrep(2) field -> (B, 2) double-angle vector

Under a rotation g of the input field (grid and vectors), the head's irrep(2)
field rotates by rho_2(g) = R(2g) and the spatial mean commutes with it, so
phi(g . N) = R(2g) phi(N): the double-angle vector (cos -2 alpha_t, sin -2 alpha_t)
turns by 2g, i.e. alpha_t -> alpha_t - g. Exact for multiples of 90 deg (the
grid permutes: odd kernels, symmetric padding, even sizes at every pooling),
approximate for 45 deg (grid interpolation). A field invariant under a 90 deg
turn (a flat gel) is therefore mapped to exactly 0: v = R(180 deg) v = -v.

Tensors are (B, C, H, W) float32 with H along -y (rows downwards) and W along
+x; escnn's vector fields use this y-up handedness (CONTEXT.md), which is the
SDK's sensor frame, so (nx, ny_up) feed the irrep(1) field without a sign flip.

`export()` turns either variant into a plain torch module (Conv2d, BatchNorm,
ReLU, MaxPool2d, mean) that torch.onnx can trace; call it in eval mode.
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from equitac_sdk.errors import ConfigError
from equitac_sdk.training.estimator_config import EstimatorArchitecture, InputKind, Variant

INPUT_CHANNELS = 3
OUTPUT_DIM = 2


def _escnn():
    """Import escnn lazily (its import is slow and warns about py3nj)."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        from escnn import gspaces, nn as enn
    return gspaces, enn


@dataclass(frozen=True)
class EstimatorFieldTypes:
    """The escnn field type of every stage; built once, read by the network and tests."""

    gspace: object
    input: object
    blocks: tuple
    head: object

    @classmethod
    def build(cls, arch: EstimatorArchitecture, input_kind: InputKind) -> "EstimatorFieldTypes":
        gspaces, enn = _escnn()
        gs = gspaces.rot2dOnR2(N=arch.group_order)
        if input_kind == "normals":
            # (nx, ny_up) is a vector (frequency-1) field, nz a scalar.
            in_type = enn.FieldType(gs, [gs.irrep(1), gs.trivial_repr])
        elif input_kind == "rgb":
            # Colours do not turn with the object: three scalar fields.
            in_type = enn.FieldType(gs, [gs.trivial_repr] * 3)
        else:
            raise ConfigError(f"input_kind {input_kind!r}; expected 'normals' or 'rgb'")
        blocks = tuple(enn.FieldType(gs, [gs.regular_repr] * w) for w in arch.widths)
        # The double-angle vector: irrep(2) turns by 2g under a rotation g.
        head = enn.FieldType(gs, [gs.irrep(2)])
        return cls(gs, in_type, blocks, head)


class SpatialMean(nn.Module):
    """(B, C, H, W) -> (B, C): mean over the grid; commutes with any per-pixel linear rep."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.mean(dim=(2, 3))


class EquivariantYawNet(nn.Module):
    """C8-equivariant estimator. forward: (B, 3, S, S) float32 -> (B, 2) double-angle vector."""

    def __init__(self, arch: EstimatorArchitecture, input_kind: InputKind = "normals"):
        super().__init__()
        _, enn = _escnn()
        self.arch = arch
        self.input_kind = input_kind
        self.field_types = EstimatorFieldTypes.build(arch, input_kind)
        ft = self.field_types
        layers = []
        prev = ft.input
        for out_type, k in zip(ft.blocks, arch.kernel_px):
            layers += [
                enn.R2Conv(prev, out_type, kernel_size=k, padding=k // 2, bias=False),
                enn.InnerBatchNorm(out_type),
                enn.ReLU(out_type, inplace=True),
                enn.PointwiseMaxPool2D(out_type, kernel_size=2, stride=2),
            ]
            prev = out_type
        k = arch.head_kernel_px
        layers.append(enn.R2Conv(prev, ft.head, kernel_size=k, padding=k // 2, bias=False))
        self.backbone = enn.SequentialModule(*layers)
        self.pool = SpatialMean()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        _, enn = _escnn()
        y = self.backbone(enn.GeometricTensor(x, self.field_types.input))
        return self.pool(y.tensor)

    def export(self) -> nn.Module:
        """Plain torch copy (eval mode required: batch norm is frozen into the export)."""
        if self.training:
            raise ConfigError("export() of a model in training mode; call .eval() first (batch-norm statistics)")
        return nn.Sequential(self.backbone.export(), SpatialMean()).eval()


class PlainYawNet(nn.Module):
    """Ablation: same backbone shape and channel count, ordinary convolutions (no equivariance).

    Block i has widths[i] * group_order channels, the channel count of the C8 net,
    so it has many more weights (fast preset: 12x, reference: 18x).
    """

    def __init__(self, arch: EstimatorArchitecture, input_kind: InputKind = "normals"):
        super().__init__()
        self.arch = arch
        self.input_kind = input_kind
        layers = []
        prev = INPUT_CHANNELS
        for w, k in zip(arch.widths, arch.kernel_px):
            c = w * arch.group_order
            layers += [
                nn.Conv2d(prev, c, k, padding=k // 2, bias=False),
                nn.BatchNorm2d(c),
                nn.ReLU(inplace=True),
                nn.MaxPool2d(2, 2),
            ]
            prev = c
        k = arch.head_kernel_px
        layers.append(nn.Conv2d(prev, OUTPUT_DIM, k, padding=k // 2, bias=False))
        self.backbone = nn.Sequential(*layers)
        self.pool = SpatialMean()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.pool(self.backbone(x))

    def export(self) -> nn.Module:
        """The module itself is already plain torch; returned in eval mode."""
        if self.training:
            raise ConfigError("export() of a model in training mode; call .eval() first (batch-norm statistics)")
        return self


def build_estimator_net(arch: EstimatorArchitecture, variant: Variant = "equivariant",
                        input_kind: InputKind = "normals", seed: int | None = None) -> nn.Module:
    """Build a freshly initialised estimator; `seed` makes the initial weights reproducible."""
    if seed is not None:
        torch.manual_seed(seed)
    if variant == "equivariant":
        return EquivariantYawNet(arch, input_kind)
    if variant == "plain":
        return PlainYawNet(arch, input_kind)
    raise ConfigError(f"variant {variant!r}; expected 'equivariant' or 'plain'")


def count_parameters(model: nn.Module) -> int:
    """Number of trainable scalars (for the equivariant net: the basis coefficients)."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)
