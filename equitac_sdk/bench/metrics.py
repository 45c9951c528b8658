"""Angle error of an in-hand yaw estimate, and its summary statistics.

Why pi-periodic: the estimator outputs the double angle, so alpha_t and
alpha_t + pi are one answer (docs/frames.md). A frame at in-hand yaw theta
needs alpha_t = wrap_to_half_pi(-theta); the error is the distance on that
half circle, |wrap_to_half_pi(alpha_pred - alpha_true)|, in [0, 90] deg.

The signed error wrap_to_half_pi(alpha_pred - alpha_true), in [-90, 90) deg,
is kept too: its mean (bias_deg) shows a systematic offset that the absolute
mean hides (a +0.4 deg bias and zero-mean noise give similar absolute means).
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.errors import InputError, NonFiniteError
from equitac_sdk.geometry.so2 import wrap_to_half_pi


def true_alpha_t_rad(in_hand_yaw_rad) -> np.ndarray:
    """Target yaw that undoes an in-hand yaw theta: wrap_to_half_pi(-theta)."""
    return wrap_to_half_pi(-np.asarray(in_hand_yaw_rad, dtype=np.float64))


def signed_angle_errors_deg(alpha_pred_rad, in_hand_yaw_rad) -> np.ndarray:
    """(n,) wrap_to_half_pi(alpha_pred - wrap_to_half_pi(-theta)) in deg, each in [-90, 90).

    Positive: the estimate is counter-clockwise of the truth (alpha_t too large).
    """
    pred = np.asarray(alpha_pred_rad, dtype=np.float64)
    theta = np.asarray(in_hand_yaw_rad, dtype=np.float64)
    if pred.shape != theta.shape:
        raise InputError(f"predictions have shape {pred.shape} and yaws {theta.shape}; expected one prediction "
                         "per test frame")
    if not (np.all(np.isfinite(pred)) and np.all(np.isfinite(theta))):
        raise NonFiniteError("predicted or true yaws contain NaN/Inf; expected finite angles in rad")
    return np.degrees(wrap_to_half_pi(pred - true_alpha_t_rad(theta)))


def angle_errors_deg(alpha_pred_rad, in_hand_yaw_rad) -> np.ndarray:
    """(n,) |wrap_to_half_pi(alpha_pred - wrap_to_half_pi(-theta))| in deg, each in [0, 90]."""
    return np.abs(signed_angle_errors_deg(alpha_pred_rad, in_hand_yaw_rad))


def error_summary(errors_deg, signed_errors_deg=None) -> dict:
    """n, mean, median, p95 and max of absolute errors (deg); the ErrorStats fields.

    signed_errors_deg: (n,) signed errors of the same frames (signed_angle_errors_deg); when given,
    bias_deg = their mean is added (None: no bias_deg key). Their absolute values must be errors_deg.
    """
    e = np.asarray(errors_deg, dtype=np.float64)
    if e.ndim != 1 or e.size == 0:
        raise InputError(f"errors have shape {e.shape}; expected (n,) with n >= 1")
    out = {"n": int(e.size), "mean_deg": float(e.mean()), "median_deg": float(np.median(e)),
           "p95_deg": float(np.percentile(e, 95)), "max_deg": float(e.max())}
    if signed_errors_deg is not None:
        s = np.asarray(signed_errors_deg, dtype=np.float64)
        if s.shape != e.shape:
            raise InputError(f"signed errors have shape {s.shape} and errors {e.shape}; expected one signed error "
                             "per absolute error")
        if not np.allclose(np.abs(s), e, atol=1e-9):
            raise InputError("|signed errors| differ from the absolute errors; expected the same frames' errors")
        out["bias_deg"] = float(s.mean())
    return out
