"""The paper's residual rotation, as pure vectorised functions.

T_r = Rot_z(K_p (alpha_t - alpha)) in the gripper (TCP) frame, applied by
right multiplication T_i @ T_r. alpha_t is the target in-hand yaw decoded from
the double-angle code, in [-pi/2, pi/2); alpha is the correction applied so far.
"""
from __future__ import annotations

import numpy as np
import numpy.typing as npt

from equitac_sdk.errors import ConfigError
from equitac_sdk.geometry.se3 import transform_rot_z, turn_about_local_z


def residual_angle(alpha_t_rad: npt.ArrayLike, alpha_rad: npt.ArrayLike, k_p: float) -> np.ndarray:
    """K_p (alpha_t - alpha) in rad. K_p must lie in (0, 1) (paper, Sec. IV-E)."""
    if not 0.0 < k_p < 1.0:
        raise ConfigError(f"k_p = {k_p}; expected a proportional gain in (0, 1)")
    return k_p * (np.asarray(alpha_t_rad, dtype=np.float64) - np.asarray(alpha_rad, dtype=np.float64))


def residual_transform(alpha_t_rad: npt.ArrayLike, alpha_rad: npt.ArrayLike, k_p: float) -> np.ndarray:
    """(..., 4, 4) T_r = Rot_z(K_p (alpha_t - alpha)), gripper frame."""
    return transform_rot_z(residual_angle(alpha_t_rad, alpha_rad, k_p))


def apply_yaw_in_tcp_frame(T_world_tcp: npt.ArrayLike, yaw_rad: npt.ArrayLike) -> np.ndarray:
    """T_world_tcp @ Rot_z(yaw): rotate every pose about its own TCP z axis.

    T_world_tcp: (m, 4, 4); yaw_rad: scalar or (m,). Position is unchanged
    (the rotation is about the TCP origin). Returns a new array.
    """
    T = np.asarray(T_world_tcp, dtype=np.float64)
    yaw = np.asarray(yaw_rad, dtype=np.float64)
    if yaw.ndim == 0:
        return turn_about_local_z(T, float(yaw))  # the corrector's case: one alpha for the whole chunk
    return T @ transform_rot_z(np.broadcast_to(yaw, T.shape[:-2]))


def clamp_increment(increment_rad: float, max_step_rad: float, max_rate_rad_s: float,
                    dt_s: float | None) -> tuple[float, bool]:
    """Bound a yaw increment by a per-call limit and a rate limit.

    dt_s: time since the last applied correction (None on the first call: only
    the per-call limit applies). Returns (bounded_increment_rad, limited).
    """
    bound = float(max_step_rad)
    if dt_s is not None:
        bound = min(bound, float(max_rate_rad_s) * max(float(dt_s), 0.0))
    bounded = float(np.clip(increment_rad, -bound, bound))
    return bounded, bounded != float(increment_rad)


class ProportionalResidual:
    """The paper's proportional update with safety bounds (rad, rad/s)."""

    def __init__(self, k_p: float, max_step_rad: float, max_rate_rad_s: float):
        residual_angle(0.0, 0.0, k_p)  # validates k_p
        self.k_p, self.max_step_rad, self.max_rate_rad_s = k_p, max_step_rad, max_rate_rad_s

    def increment(self, alpha_t_rad: float, alpha_rad: float, dt_s: float | None) -> tuple[float, bool]:
        raw = float(residual_angle(alpha_t_rad, alpha_rad, self.k_p))
        return clamp_increment(raw, self.max_step_rad, self.max_rate_rad_s, dt_s)
