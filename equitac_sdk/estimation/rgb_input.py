"""The RGB-input ablation as corrector stages (paper Table IV: EquiTac (RGB) vs EquiTac (Normal)).

TactileCorrector runs reconstruct(image) -> NormalMap -> estimate(normal_map).
An estimator trained on raw tactile RGB (input_kind "rgb") needs the image,
not the normals, so these two stages carry it through:
RgbCarryingReconstructor runs the real reconstructor (the contact mask, and
with it the no-contact refusal, is the same as in the normal-map pipeline)
and attaches the RGB frame; RgbYawEstimator estimates from that frame.
Everything else in the corrector (gain, bounds, refusals) is unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.tactile import NormalMap


@dataclass(frozen=True)
class RgbNormalMap(NormalMap):
    """A NormalMap that also holds the RGB frame it came from: image (H, W, 3) uint8."""

    image: np.ndarray | None = None


class RgbCarryingReconstructor:
    """reconstruct(image) -> RgbNormalMap: the wrapped reconstructor's normals and mask, plus the image."""

    def __init__(self, reconstructor):
        self.reconstructor = reconstructor

    def reconstruct(self, image: np.ndarray) -> RgbNormalMap:
        nm = self.reconstructor.reconstruct(image)
        return RgbNormalMap(nm.normals, nm.contact_mask, nm.mm_per_px, image=image)


class RgbYawEstimator:
    """estimate(rgb_normal_map) with an OnnxYawEstimator of input_kind 'rgb' (on the carried frame)."""

    def __init__(self, onnx_estimator):
        if getattr(onnx_estimator, "input_kind", None) != "rgb":
            raise ConfigError(f"estimator takes {getattr(onnx_estimator, 'input_kind', None)!r} input; expected an "
                              "rgb model (train-estimator --input rgb)")
        self.onnx_estimator = onnx_estimator

    def estimate(self, normal_map):
        image = getattr(normal_map, "image", None)
        if image is None:
            raise InputError("the RGB estimator got a NormalMap without its frame; expected the output of "
                             "RgbCarryingReconstructor")
        return self.onnx_estimator.estimate_rgb(image)
