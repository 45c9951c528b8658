"""Damped least-squares inverse kinematics on one frame of a Pinocchio model.

The residual is the frame error in the frame's own (LOCAL) coordinates,
r(q) = log6(oMf(q)^-1 oMdes), a 6-vector (linear m, angular rad). Its Jacobian is
-Jlog6(iMd^-1) @ J_local with J_local the LOCAL frame Jacobian, i.e. the error and
the Jacobian are expressed in the same frame. The step solves
(J J^T + lambda I) y = -r, dq = J^T y (Levenberg-Marquardt): lambda starts at
`damping`, halves after a step that lowers |r| and grows tenfold after one that
does not (the step is then rejected), so that full Gauss-Newton steps are taken
near the solution and short, safe ones near singularities. Steps are capped at
`max_step_rad` (max-norm) and, with `clip_to_limits`, every iterate is projected
onto the joint limits.

Failure is a result, not an exception: `IKResult.success` is False and
`message` says why (out of reach, singular, stuck at a joint limit, ...).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from equitac_sdk.errors import ConfigError

# Above this damping no step can make progress any more: the solver has stalled.
_MAX_DAMPING = 1e8


@dataclass(frozen=True)
class IKResult:
    """Outcome of one IK solve.

    q: (nq,) float64 read-only, the best joint positions found (rad), whether or
       not they reach the target.
    success: both errors are within tolerance (and, unless clipping was off,
       q is within the joint limits).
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
        if not (isinstance(value, (int, float)) and np.isfinite(value) and value > 0):
            raise ConfigError(f"{name} = {value!r}; expected a finite number > 0")
    if not (isinstance(damping, (int, float)) and np.isfinite(damping) and damping >= 0):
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
    """Solve oMf(q) = oMdes for q, starting at q_seed.

    model, data: a Pinocchio model and a data of it that this call may overwrite.
    frame_id: the frame to place (the TCP frame). oMdes: pin.SE3, its target in
    the world (model root) frame. q_seed, lower_rad, upper_rad: (nq,) float64,
    validated by the caller (the model must have nq == nv, revolute joints).
    """
    q = np.array(q_seed, dtype=np.float64)
    if clip_to_limits:
        q = np.clip(q, lower_rad, upper_rad)
    iMd, r, pos_err, rot_err = _frame_error(model, data, frame_id, q, oMdes)
    cost = float(r @ r)
    lam = float(damping)
    iterations = 0
    stalled = False
    eye6 = np.eye(6)
    while not (pos_err <= position_tol_m and rot_err <= rotation_tol_rad):
        if iterations >= max_iterations:
            break
        iterations += 1
        J_local = pin.computeFrameJacobian(model, data, q, frame_id, pin.LOCAL)
        J = -pin.Jlog6(iMd.inverse()) @ J_local
        # Retry with more damping until a step lowers the error (or give up).
        while True:
            dq = J.T @ np.linalg.solve(J @ J.T + lam * eye6, -r)
            step = float(np.max(np.abs(dq)))
            if step > max_step_rad:
                dq *= max_step_rad / step
            q_new = pin.integrate(model, q, dq)
            if clip_to_limits:
                q_new = np.clip(q_new, lower_rad, upper_rad)
            iMd_new, r_new, pos_new, rot_new = _frame_error(model, data, frame_id, q_new, oMdes)
            cost_new = float(r_new @ r_new)
            if cost_new < cost:
                q, iMd, r, pos_err, rot_err, cost = q_new, iMd_new, r_new, pos_new, rot_new, cost_new
                lam = max(lam * 0.5, float(damping))
                break
            lam = max(lam * 10.0, 1e-9)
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
        message = f"reached the pose only outside the joint limits (joints {', '.join(at_limit)}): {errors}"
    else:
        why = (f"stalled after {iterations} iteration(s) (no step lowers the error: a local minimum)"
               if stalled else f"did not converge in {iterations} iteration(s)")
        hint = "the pose may be out of reach, at a singularity, or need joints beyond their limits"
        if at_limit:
            hint += f"; at a limit: {', '.join(at_limit)}"
        message = f"{why}: {errors}; {hint}"
    q.setflags(write=False)
    return IKResult(q, success, pos_err, rot_err, iterations, within, message)
