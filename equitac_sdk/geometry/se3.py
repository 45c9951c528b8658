"""Rotations and rigid transforms as (..., 3, 3) / (..., 4, 4) float64 arrays.

Quaternions are (x, y, z, w) unless a function says otherwise and are returned
with w >= 0. Axis-angle vectors are r = theta * axis with theta in [0, pi].
The 6D rotation is the first two columns of R, stacked column by column:
(r11, r21, r31, r12, r22, r32) (Zhou et al., CVPR 2019).
"""
from __future__ import annotations

import math

import numpy as np

from equitac_sdk.errors import NonFiniteError, RotationError

ORTHONORMAL_TOL = 1e-6


def rot_z(angle_rad):
    """(..., 3, 3) rotations about +z by angle_rad."""
    a = np.asarray(angle_rad, dtype=np.float64)
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack(
        [np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2
    )


def homogeneous(R, p=None):
    """Build (..., 4, 4) transforms from rotations (..., 3, 3) and translations (..., 3)."""
    R = np.asarray(R, dtype=np.float64)
    T = np.zeros(R.shape[:-2] + (4, 4))
    T[..., :3, :3] = R
    if p is not None:
        T[..., :3, 3] = np.asarray(p, dtype=np.float64)
    T[..., 3, 3] = 1.0
    return T


def transform_rot_z(angle_rad):
    """(..., 4, 4) pure rotation about +z: the paper's residual T^r."""
    return homogeneous(rot_z(angle_rad))


def turn_about_local_z(T, angle_rad: float) -> np.ndarray:
    """T @ Rot_z(angle) for (..., 4, 4) transforms and one angle: each frame turned about its own z.

    Only the first two columns change (x' = c x + s y, y' = -s x + c y), so
    this is a few vector operations instead of a batched 4x4 product. New array.
    """
    out = np.array(T, dtype=np.float64, copy=True)
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    x, y = out[..., :3, 0].copy(), out[..., :3, 1]
    out[..., :3, 0] = c * x + s * y
    out[..., :3, 1] = c * y - s * x
    return out


def invert_transform(T):
    """Inverse of (..., 4, 4) rigid transforms (R^T, -R^T p)."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return homogeneous(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def rotation_error(R):
    """Per-matrix deviation from SO(3): max |R^T R - I| and |det R - 1|."""
    R = np.asarray(R, dtype=np.float64)
    eye = np.eye(3)
    ortho = np.abs(np.swapaxes(R, -1, -2) @ R - eye).max(axis=(-1, -2))
    return np.maximum(ortho, np.abs(np.linalg.det(R) - 1.0))


def check_finite(name, array):
    """Raise NonFiniteError naming the array if any element is NaN or Inf."""
    a = np.asarray(array)
    if not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))
        raise NonFiniteError(
            f"{name} contains NaN or Inf at index {tuple(int(i) for i in bad[0])} "
            f"({len(bad)} element(s)); expected finite values"
        )


def check_rotations(name, R, tol=ORTHONORMAL_TOL):
    """Raise RotationError if any (..., 3, 3) matrix is not in SO(3) within tol."""
    check_finite(name, R)
    err = np.atleast_1d(rotation_error(R))
    if np.any(err > tol):
        i = int(np.argmax(err))
        raise RotationError(
            f"{name}[{i}] is not a rotation: max |R^T R - I|, |det R - 1| = {err.max():.3g} "
            f"> tolerance {tol:g}; expected an orthonormal matrix with det +1"
        )


def check_transforms(name, T, tol=ORTHONORMAL_TOL):
    """Validate (..., 4, 4) rigid transforms: finite, bottom row 0 0 0 1, SO(3) block."""
    T = np.asarray(T)
    if T.shape[-2:] != (4, 4):
        raise RotationError(f"{name} has shape {T.shape}; expected (..., 4, 4)")
    check_finite(name, T)
    if np.any(np.abs(T[..., 3, :] - np.array([0.0, 0.0, 0.0, 1.0])) > tol):
        raise RotationError(f"{name} has a bottom row other than [0, 0, 0, 1]")
    check_rotations(name, T[..., :3, :3], tol)


# -- quaternions -------------------------------------------------------------------
def quat_xyzw_to_matrix(q):
    """Unit quaternions (..., 4) in (x, y, z, w) order -> (..., 3, 3)."""
    q = np.asarray(q, dtype=np.float64)
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(np.abs(n - 1.0) > 1e-6):
        raise RotationError(f"quaternion norm {float(np.max(np.abs(n - 1))) + 1:.6g}; expected unit quaternions")
    x, y, z, w = np.moveaxis(q / n, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
            np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
            np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
        ],
        -2,
    )


def matrix_to_quat_xyzw(R):
    """(..., 3, 3) rotations -> unit quaternions (x, y, z, w) with w >= 0.

    Shepperd's method: pick the largest of w, x, y, z to divide by, which keeps
    the conversion accurate to ~1e-15 for every rotation, 180 deg included.
    """
    R = np.asarray(R, dtype=np.float64)
    shape = R.shape[:-2]
    R = R.reshape(-1, 3, 3)
    tr = np.trace(R, axis1=1, axis2=2)
    cand = np.stack([tr, R[:, 0, 0], R[:, 1, 1], R[:, 2, 2]], -1)
    k = np.argmax(cand, axis=-1)
    q = np.empty((R.shape[0], 4))
    for i in range(R.shape[0]):
        m = R[i]
        if k[i] == 0:
            s = 2.0 * np.sqrt(1.0 + tr[i])
            q[i] = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
        elif k[i] == 1:
            s = 2.0 * np.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
            q[i] = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
        elif k[i] == 2:
            s = 2.0 * np.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
            q[i] = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
        else:
            s = 2.0 * np.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
            q[i] = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    q = np.where(q[:, 3:4] < 0, -q, q)
    return q.reshape(shape + (4,))


# -- axis-angle (rotation vectors) ---------------------------------------------------
def axis_angle_to_matrix(r):
    """Rotation vectors (..., 3) (rad) -> (..., 3, 3), Rodrigues' formula."""
    r = np.asarray(r, dtype=np.float64)
    theta = np.linalg.norm(r, axis=-1)
    small = theta < 1e-12
    safe = np.where(small, 1.0, theta)
    k = r / safe[..., None]
    K = np.zeros(r.shape[:-1] + (3, 3))
    K[..., 0, 1], K[..., 0, 2] = -k[..., 2], k[..., 1]
    K[..., 1, 0], K[..., 1, 2] = k[..., 2], -k[..., 0]
    K[..., 2, 0], K[..., 2, 1] = -k[..., 1], k[..., 0]
    s, c = np.sin(theta)[..., None, None], (1 - np.cos(theta))[..., None, None]
    R = np.eye(3) + s * K + c * (K @ K)
    return np.where(small[..., None, None], np.eye(3), R)


def matrix_to_axis_angle(R):
    """(..., 3, 3) -> rotation vectors (..., 3) with angle in [0, pi].

    Goes through the quaternion (w >= 0), which is accurate near 0 and near pi
    where the trace formula loses precision.
    """
    q = matrix_to_quat_xyzw(R)
    v, w = q[..., :3], q[..., 3]
    sn = np.linalg.norm(v, axis=-1)
    theta = 2.0 * np.arctan2(sn, w)
    scale = np.where(sn < 1e-12, 2.0, theta / np.where(sn < 1e-12, 1.0, sn))
    return v * scale[..., None]


# -- 6D rotation -------------------------------------------------------------------
def matrix_to_rot6d(R):
    """(..., 3, 3) -> (..., 6): first column then second column of R."""
    R = np.asarray(R, dtype=np.float64)
    return np.concatenate([R[..., :, 0], R[..., :, 1]], -1)


def rot6d_to_matrix(d6):
    """(..., 6) -> (..., 3, 3) by Gram-Schmidt; exact for the output of matrix_to_rot6d."""
    d6 = np.asarray(d6, dtype=np.float64)
    a, b = d6[..., :3], d6[..., 3:]
    na = np.linalg.norm(a, axis=-1, keepdims=True)
    if np.any(na < 1e-9):
        raise RotationError("6D rotation has a zero first column; expected two independent 3-vectors")
    x = a / na
    b = b - np.sum(x * b, -1, keepdims=True) * x
    nb = np.linalg.norm(b, axis=-1, keepdims=True)
    if np.any(nb < 1e-9):
        raise RotationError("6D rotation has parallel columns; expected two independent 3-vectors")
    y = b / nb
    z = np.cross(x, y)
    return np.stack([x, y, z], -1)


def yaw_of(R):
    """Heading of the x axis of (..., 3, 3) rotations in the parent's xy plane (rad)."""
    R = np.asarray(R, dtype=np.float64)
    return np.arctan2(R[..., 1, 0], R[..., 0, 0])


def rotation_angle(R_a, R_b):
    """Angle (rad, [0, pi]) of the rotation R_a^T R_b between (..., 3, 3) rotations (the geodesic distance)."""
    cos = (np.einsum("...ij,...ij->...", np.asarray(R_a, dtype=np.float64), np.asarray(R_b, dtype=np.float64))
           - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def twist_about_z(R):
    """Angle (rad, in (-pi, pi]) of the twist about the local z axis in the swing-twist split of (..., 3, 3) R.

    R = R_swing @ Rot_z(twist) with R_swing tilting z without turning about it:
    the part of a relative orientation that is a turn about the finger normal
    (a held object's yaw), with any tilt of the normal left out. Equal to the
    angle for a pure Rot_z; from the quaternion, 2 atan2(q_z, q_w).
    """
    q = matrix_to_quat_xyzw(R)
    return 2.0 * np.arctan2(q[..., 2], q[..., 3])
