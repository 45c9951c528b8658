"""The pluggable stages of the corrector.

TactileCorrector composes a NormalReconstructor (frame -> normal map), a
YawEstimator (normal map -> double-angle vector) and a ResidualPolicy (alpha_t,
alpha -> increment). Anything with these methods plugs in: the ONNX stages
(equitac_sdk.reconstruction, equitac_sdk.estimation), or a team's own.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from equitac_sdk.tactile import NormalMap


@dataclass(frozen=True)
class YawEstimate:
    """Output of a yaw estimator for one normal map.

    double_angle: (2,) float64 raw network output, ideally (cos -2 alpha_t, sin -2 alpha_t).
    alpha_t_rad: decoded target in-hand yaw in [-pi/2, pi/2), sensor frame.
    confidence: 0..1, from the norm of the raw vector (a well-seen object gives ~1).
    """

    double_angle: np.ndarray
    alpha_t_rad: float
    confidence: float


@runtime_checkable
class NormalReconstructor(Protocol):
    """Turns a raw RGB tactile image into a NormalMap."""

    def reconstruct(self, image: np.ndarray) -> NormalMap:
        """image: (H, W, 3) uint8 RGB -> NormalMap of the same H, W."""
        ...


@runtime_checkable
class YawEstimator(Protocol):
    """Predicts the target in-hand yaw from a normal map."""

    def estimate(self, normal_map: NormalMap) -> YawEstimate:
        ...


@runtime_checkable
class ResidualPolicy(Protocol):
    """Decides the yaw increment (rad) to add to the correction applied so far."""

    def increment(self, alpha_t_rad: float, alpha_rad: float, dt_s: float | None) -> tuple[float, bool]:
        """Return (increment_rad, limited) where limited says a bound clipped it."""
        ...
