"""What the base policies see: observation dicts of the closed-loop envs -> policy inputs (numpy).

State (9,) float64, the LeRobot "observation.state":
    [x, y, z (m, world), qx, qy, qz, qw (measured T_world_tcp), gripper (0..1), time_s (s)]
The quaternion is put in the hemisphere of a reference orientation (the
task's demonstrated TCP orientation): q and -q are the same rotation, and a
TCP pointing down sits right at qw = 0, where "w >= 0" flips sign at random.
Scene (k,): the env's "scene" entry, what a camera-based tracker gives
(positions of the task's targets and objects, m; never the in-hand yaw),
expressed relative to the TCP position (scene_relative_to_tcp: field
"glass_x_m" becomes glass x - TCP x), the way a wrist camera sees the scene.
A policy then learns "move towards the vase" once instead of for every vase
position, which 10 demonstrations cannot cover.
Tactile features (FM w/T): a linear encoder (PCA) of the tactile RGB frame's
30x40 thumbnail, fitted on the training demonstrations' frames.
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.errors import InputError

#: state layout for the adapters' proprioception option: pose pos_quat_xyzw at 0, gripper at 7
STATE_DIM = 9
ACTION_DIM = 8


def align_quaternions(q_xyzw, q_reference_xyzw) -> np.ndarray:
    """(..., 4) quaternions with the sign that has a non-negative dot with the reference (4,). New array."""
    q = np.array(q_xyzw, dtype=np.float64, copy=True)
    ref = np.asarray(q_reference_xyzw, dtype=np.float64)
    flip = np.sum(q * ref, axis=-1) < 0
    q[flip] *= -1.0
    return q


def state_vector(tcp_pose, gripper, time_s, q_reference_xyzw) -> np.ndarray:
    """tcp_pose (7,) [pos m, quat xyzw], gripper (1,), time_s (1,) -> (9,) float64 state."""
    pose = np.asarray(tcp_pose, dtype=np.float64).reshape(-1)
    if pose.shape != (7,):
        raise InputError(f"tcp_pose has shape {pose.shape}; expected (7,) [x, y, z, qx, qy, qz, qw]")
    q = align_quaternions(pose[3:7], q_reference_xyzw)
    return np.concatenate([pose[:3], q, np.asarray(gripper, np.float64).reshape(1),
                           np.asarray(time_s, np.float64).reshape(1)])


def scene_axes(field_names) -> tuple[int, ...]:
    """Per scene field, the TCP axis (0 x, 1 y, 2 z) its value is a coordinate along; from names '*_x_m' etc."""
    axes = []
    for name in field_names:
        for axis, suffix in enumerate(("x_m", "y_m", "z_m")):  # vase_x_m, rect_cx_m, rim_z_m
            if name.endswith(suffix):
                axes.append(axis)
                break
        else:
            raise InputError(f"scene field {name!r} is not a coordinate; expected names ending in x_m, y_m or z_m")
    return tuple(axes)


def scene_relative_to_tcp(scene, tcp_position_m, axes) -> np.ndarray:
    """(k,) scene coordinates (m, world) minus the TCP's coordinate along each field's axis. New array."""
    s = np.asarray(scene, dtype=np.float64).reshape(-1)
    p = np.asarray(tcp_position_m, dtype=np.float64).reshape(-1)
    if len(axes) != len(s):
        raise InputError(f"scene has {len(s)} fields and {len(axes)} axes; expected one axis per field")
    return s - p[list(axes)]


def align_actions(actions, q_reference_xyzw) -> np.ndarray:
    """(..., 8) [pos, quat xyzw, gripper] actions with quaternions in the reference hemisphere. New array."""
    a = np.array(actions, dtype=np.float64, copy=True)
    a[..., 3:7] = align_quaternions(a[..., 3:7], q_reference_xyzw)
    return a


def normalize_action_quaternions(actions) -> np.ndarray:
    """(..., 8) actions with unit quaternions (a policy's raw output is only close to unit). New array."""
    a = np.array(actions, dtype=np.float64, copy=True)
    n = np.linalg.norm(a[..., 3:7], axis=-1, keepdims=True)
    if np.any(n < 1e-6):
        raise InputError("an action quaternion has norm ~0; expected the policy to emit near-unit quaternions")
    a[..., 3:7] /= n
    return a


THUMBNAIL_FACTOR = 8


def tactile_thumbnail(frames, factor: int = THUMBNAIL_FACTOR) -> np.ndarray:
    """(..., H, W, 3) uint8 frames -> (..., H/f, W/f, 3) uint8 block means (what FM w/T's encoder reads).

    Demonstrations store thumbnails instead of full frames (a 240x320 frame is
    230 kB, its 30x40 thumbnail 3.6 kB).
    """
    f = np.asarray(frames)
    if f.ndim < 3 or f.shape[-1] != 3:
        raise InputError(f"tactile frames have shape {f.shape}; expected (..., H, W, 3)")
    h, w = f.shape[-3] // factor, f.shape[-2] // factor
    x = f[..., :h * factor, :w * factor, :].astype(np.float32)
    x = x.reshape(*f.shape[:-3], h, factor, w, factor, 3).mean(axis=(-4, -2))
    return np.rint(x).astype(np.uint8)


class TactilePCAEncoder:
    """Linear tactile encoder: thumbnail (tactile_thumbnail) -> top `dim` principal components.

    fit(thumbnails) learns the mean and components from training thumbnails
    (N, h, w, 3) uint8; transform(thumbnails) -> (N, dim) float64. Scikit-learn
    style: nothing is learned in __init__.
    """

    def __init__(self, dim: int = 8, max_fit_frames: int = 3000, seed: int = 0):
        self.dim, self.max_fit_frames, self.seed = int(dim), int(max_fit_frames), int(seed)
        self.mean_ = None
        self.components_ = None

    @staticmethod
    def _flat(thumbnails) -> np.ndarray:
        t = np.asarray(thumbnails)
        if t.ndim != 4 or t.shape[-1] != 3:
            raise InputError(f"thumbnails have shape {t.shape}; expected (N, h, w, 3)")
        return t.reshape(len(t), -1).astype(np.float64) / 255.0

    def fit(self, thumbnails) -> "TactilePCAEncoder":
        x = self._flat(thumbnails)
        if len(x) > self.max_fit_frames:
            x = x[np.random.default_rng(self.seed).choice(len(x), self.max_fit_frames, replace=False)]
        self.mean_ = x.mean(axis=0)
        _, _, vt = np.linalg.svd(x - self.mean_, full_matrices=False)
        comps = vt[: self.dim]
        if len(comps) < self.dim:  # fewer frames than components: pad with zeros (constant features)
            comps = np.concatenate([comps, np.zeros((self.dim - len(comps), comps.shape[1]), comps.dtype)])
        self.components_ = comps
        return self

    def transform(self, thumbnails) -> np.ndarray:
        if self.components_ is None:
            raise InputError("TactilePCAEncoder is not fitted; call fit(thumbnails) on training frames first")
        return (self._flat(thumbnails) - self.mean_) @ self.components_.T
