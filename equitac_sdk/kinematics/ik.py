"""Damped least-squares inverse kinematics on one frame of a Pinocchio model.

The residual is the frame error in the frame's own (LOCAL) coordinates,
r(q) = log6(oMf(q)^-1 oMdes), a 6-vector (linear m, angular rad). Its Jacobian is
-Jlog6(iMd^-1) @ J_local with J_local the LOCAL frame Jacobian, i.e. the error and
the Jacobian are expressed in the same frame. The step solves
(J J^T + lambda I) y = -r, dq = J^T y, i.e. dq = argmin |r + J dq|^2 + lambda |dq|^2,
the damped least-squares step. lambda follows Levenberg-Marquardt with Nielsen's
gain-ratio rule: it starts at `damping` * max_j |J[:, j]|^2, shrinks when a step
lowers |r| about as much as the linear model predicted, and grows (the step
being rejected) when it does not. Near the solution this gives Gauss-Newton
steps (quadratic convergence down to 1e-7 m / 1e-7 rad); far from it, or near a
singularity, it gives short gradient-like steps that stay on the seed's branch
instead of jumping to another solution. Steps are capped at `max_step_rad`
(max-norm) and, with `clip_to_limits`, stop at the first joint limit; a joint
sitting at a limit that the step would push further out is frozen for that step
(an active-set rule), so the other joints make up for it.

Failure is a result, not an exception: `IKResult.success` is False and
`message` says why (out of reach, singular, stuck at a joint limit, ...).
"""
from __future__ import annotations

from dataclasses import dataclass
from numbers import Real

import numpy as np
import pinocchio as pin

from equitac_sdk.errors import ConfigError

# Damping beyond which no step can make progress any more: the solver has stalled.
_MAX_DAMPING = 1e10
_MIN_DAMPING = 1e-12


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    q: (nq,) float64 read-only, the best joint positions found (rad), whether or
       not they reach the target.
    success: both errors are within tolerance and q is within the joint limits.
    position_error_m: |p_des - p(q)|, metres, world frame.
    rotation_error_rad: angle of R(q)^T R_des, radians.
    iterations: number of Jacobian evaluations.
    within_limits: q lies within the model's joint limits.
    message: one line for a log: how it converged or why it did not.
    """

    q: np.ndarray
    success: bool
    position_error_m: float
    rotation_error_rad: float
    iterations: int
    within_limits: bool
    message: str


def check_ik_settings(position_tol_m, rotation_tol_rad, max_iterations, damping, max_step_rad) -> None:
    """Raise ConfigError unless the IK settings are usable (all finite, positive)."""
    for name, value in (("position_tol_m", position_tol_m), ("rotation_tol_rad", rotation_tol_rad),
                        ("max_step_rad", max_step_rad)):
        if not (isinstance(value, Real) and not isinstance(value, bool) and np.isfinite(float(value)) and float(value) > 0):
            raise ConfigError(f"{name} = {value!r}; expected a finite number > 0")
    if not (isinstance(damping, Real) and not isinstance(damping, bool) and np.isfinite(float(damping)) and float(damping) >= 0):
        raise ConfigError(f"damping = {damping!r}; expected a finite number >= 0")
    if isinstance(max_iterations, bool) or not isinstance(max_iterations, (int, np.integer)) or max_iterations < 1:
        raise ConfigError(f"max_iterations = {max_iterations!r}; expected an integer >= 1")


def _frame_error(model, data, frame_id, q, oMdes):
    """(iMd, r (6,), position error m, rotation error rad) at q."""
    pin.forwardKinematics(model, data, q)
    oMf = pin.updateFramePlacement(model, data, frame_id)
    iMd = oMf.actInv(oMdes)
    r = pin.log6(iMd).vector
    return iMd, r, float(np.linalg.norm(iMd.translation)), float(np.linalg.norm(pin.log3(iMd.rotation)))


def _step(J, r, lam, q, lower_rad, upper_rad, clip_to_limits):
    """Damped least-squares step dq (nq,) for J dq = -r.

    With clip_to_limits, a joint that sits at a limit and would be pushed past
    it is taken out of the problem (its Jacobian column zeroed) and the step is
    solved again, so the other joints make up for it instead of the whole step
    being cut off by the clip (an active-set rule; at most nq passes).
    """
    free = np.ones(J.shape[1], dtype=bool)
    eye = np.eye(J.shape[0])
    while True:
        Jf = J * free
        dq = Jf.T @ np.linalg.solve(Jf @ Jf.T + lam * eye, -r)  # lam > 0: positive definite
        if not clip_to_limits:
            return dq
        blocked = free & (((q <= lower_rad) & (dq < 0)) | ((q >= upper_rad) & (dq > 0)))
        if not blocked.any():
            return dq
        free &= ~blocked


def damped_least_squares_ik(
    model,
    data,
    frame_id: int,
    oMdes,
    q_seed: np.ndarray,
    lower_rad: np.ndarray,
    upper_rad: np.ndarray,
    joint_names,
    *,
    position_tol_m: float,
    rotation_tol_rad: float,
    max_iterations: int,
    damping: float,
    max_step_rad: float,
    clip_to_limits: bool,
) -> IKResult:
    """Solve oMf(q) = oMdes for q, starting at q_seed (Levenberg-Marquardt DLS).

    model, data: a Pinocchio model and a data of it that this call may overwrite.
    frame_id: the frame to place (the TCP frame). oMdes: pin.SE3, its target in
    the world (model root) frame, with an exactly orthonormal rotation.
    q_seed, lower_rad, upper_rad: (nq,) float64, validated by the caller (the
    model must have nq == nv, revolute joints). joint_names: nq names, used in
    the message only. damping: Nielsen's tau (initial lambda relative to the
    largest squared Jacobian column).
    """
    q = np.array(q_seed, dtype=np.float64)
    if clip_to_limits:
        q = np.clip(q, lower_rad, upper_rad)
    iMd, r, pos_err, rot_err = _frame_error(model, data, frame_id, q, oMdes)
    cost = float(r @ r)
    lam = None
    nu = 2.0
    iterations = 0
    stalled = False
    while not (pos_err <= position_tol_m and rot_err <= rotation_tol_rad):
        if iterations >= max_iterations:
            break
        iterations += 1
        J = -pin.Jlog6(iMd.inverse()) @ pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
        if lam is None:
            lam = max(damping * float(np.max(np.sum(J * J, axis=0))), _MIN_DAMPING)
        # Retry with more damping until a step lowers the error (or give up).
        while True:
            dq = _step(J, r, lam, q, lower_rad, upper_rad, clip_to_limits)
            step = float(np.max(np.abs(dq)))
            if step > max_step_rad:
                dq *= max_step_rad / step
            if clip_to_limits:
                # Shorten the step (same direction) so that it stops at the first limit.
                with np.errstate(divide="ignore", invalid="ignore"):
                    room = np.where(dq > 0, (upper_rad - q) / dq, np.where(dq < 0, (lower_rad - q) / dq, np.inf))
                dq *= min(1.0, float(np.min(room)))
            q_new = pin.integrate(model, q, dq)
            if clip_to_limits:
                q_new = np.clip(q_new, lower_rad, upper_rad)
            iMd_new, r_new, pos_new, rot_new = _frame_error(model, data, frame_id, q_new, oMdes)
            cost_new = float(r_new @ r_new)
            predicted = cost - float(np.sum((r + J @ (q_new - q)) ** 2))
            gain = (cost - cost_new) / predicted if predicted > 0 else -1.0
            if gain > 0:
                q, iMd, r, pos_err, rot_err, cost = q_new, iMd_new, r_new, pos_new, rot_new, cost_new
                lam = max(lam * max(1.0 / 3.0, 1.0 - (2.0 * gain - 1.0) ** 3), _MIN_DAMPING)
                nu = 2.0
                break
            lam *= nu
            nu *= 2.0
            if lam > _MAX_DAMPING:
                stalled = True
                break
        if stalled:
            break

    within = bool(np.all(q >= lower_rad) and np.all(q <= upper_rad))
    converged = pos_err <= position_tol_m and rot_err <= rotation_tol_rad
    success = converged and within
    at_limit = [joint_names[i] for i in range(len(q)) if q[i] <= lower_rad[i] or q[i] >= upper_rad[i]]
    errors = (f"position error {pos_err:.3g} m (tol {position_tol_m:g}), "
              f"rotation error {rot_err:.3g} rad (tol {rotation_tol_rad:g})")
    if success:
        message = f"converged in {iterations} iteration(s): {errors}"
    elif converged:
        message = f"reached the pose only outside the joint limits ({', '.join(at_limit)}): {errors}"
    else:
        why = (f"stalled after {iterations} iteration(s): no step lowers the error further"
               if stalled else f"did not converge in {iterations} iteration(s)")
        hint = ("the pose is out of reach, or the seed leads to a local minimum "
                "(near a singularity or a joint limit)")
        if at_limit:
            hint += f"; at a limit: {', '.join(at_limit)}"
        message = f"{why}: {errors}; {hint}"
    q.setflags(write=False)
    return IKResult(q, success, pos_err, rot_err, iterations, within, message)
