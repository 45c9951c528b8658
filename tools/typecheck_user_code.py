"""User code as an integrator writes it: `make typecheck` runs mypy on it with the package, so
the public API's types (py.typed, Field(default=...), annotated signatures) are what users get.
Never run; only type-checked.
"""
from __future__ import annotations

import numpy as np

from equitac_sdk import ActionChunk, CorrectionResult, CorrectorConfig, TactileCorrector, TactileFrame
from equitac_sdk.adapters.action_layout import ActionLayoutConfig
from equitac_sdk.adapters.lerobot import LeRobotAdapterConfig


def control_step(corrector: TactileCorrector, poses_rtde: np.ndarray, rgb: np.ndarray, t_s: float) -> np.ndarray:
    chunk = ActionChunk.from_pos_axis_angle(poses_rtde)               # (m, 6) [x y z rx ry rz], m and rad
    result: CorrectionResult = corrector.correct(chunk, TactileFrame(rgb, t_s))
    alpha_deg: float = float(np.degrees(result.alpha_rad))
    assert np.isfinite(alpha_deg)
    return result.chunk.to_pos_axis_angle()


config = CorrectorConfig(k_p=0.3)                                      # keyword fields, all optional
corrector = TactileCorrector.from_bundle(k_p=0.3)
adapter = LeRobotAdapterConfig(layout=ActionLayoutConfig.ur_rtde(), reuse_unchanged_frames=True)
