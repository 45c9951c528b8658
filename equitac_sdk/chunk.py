"""Action chunks: m future TCP poses T_world_tcp in SE(3) plus gripper commands.

An ActionChunk is immutable: constructors copy and validate, exporters return
new arrays, and a corrected chunk is a new object. Formats (names accepted by
`from_array` / `to_array`):

=================  =========  ==============================================
format             width      layout per step
=================  =========  ==============================================
"matrix"           (4, 4)     homogeneous T_world_tcp
"pos_quat_xyzw"    7          x y z [m], qx qy qz qw (w >= 0 on export)
"pos_quat_wxyz"    7          x y z [m], qw qx qy qz (w >= 0 on export)
"pos_axis_angle"   6          x y z [m], rx ry rz [rad]: UR / RTDE pose
"pos_rot6d"        9          x y z [m], first two columns of R (col by col)
=================  =========  ==============================================

Joint-space chunks go through a kinematics object (`from_joint_positions`,
`to_joint_positions`), see equitac_sdk.kinematics.
"""
from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from numbers import Real
from typing import TYPE_CHECKING, cast

import numpy as np
import numpy.typing as npt

from equitac_sdk.errors import (ArgumentTypeError, ChunkError, ChunkIndexError, ChunkIndexTypeError, FormatTypeError,
                                NonFiniteError, UnknownFormatError, value_repr)
from equitac_sdk.geometry import se3

if TYPE_CHECKING:  # annotations only: the kinematics (Pinocchio) load lazily
    from equitac_sdk.kinematics import RobotKinematics

POSE_FORMATS = {
    "matrix": (4, 4),
    "pos_quat_xyzw": (7,),
    "pos_quat_wxyz": (7,),
    "pos_axis_angle": (6,),
    "pos_rot6d": (9,),
}


def as_float64_array(values: object, name: str) -> np.ndarray:
    """values as a float64 array (values itself when it already is one: callers copy), or ChunkError.

    Only real numbers are read: bool, int and float arrays (and nested lists of them). Strings (even
    "0.5"), complex numbers, objects (None, ints beyond int64 / uint64) and ragged lists are refused,
    never converted (numpy would drop an imaginary part with only a ComplexWarning).
    """
    try:
        a = np.asarray(values)
    except (TypeError, ValueError, OverflowError) as exc:  # ragged nesting
        raise ChunkError(f"{name} cannot be read as an array ({exc}); expected a rectangular numeric array") from None
    if a.dtype.kind not in "biuf":
        kind = {"c": "complex numbers", "U": "strings", "S": "bytes", "O": "Python objects",
                "M": "dates", "m": "time deltas", "V": "raw records"}.get(a.dtype.kind, "non-numbers")
        raise ChunkError(f"{name} holds {kind} (dtype {a.dtype}); expected real numbers (a bool, int or float "
                         "array, or nested lists of them, with ints within int64)")
    return np.asarray(a, dtype=np.float64)


def _real_number(value: object, name: str) -> float:
    """A real number (not a bool, str or complex) as a float (inf if it overflows), or ArgumentTypeError."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (Real, np.floating, np.integer)):
        raise ArgumentTypeError(f"{name} is a {type(value).__name__} ({value_repr(value)}); expected a real number")
    try:
        return float(value)
    except OverflowError:  # an int beyond float range: not finite, whatever its sign
        return math.inf


def _readonly(a: npt.ArrayLike) -> np.ndarray:
    a = np.array(a, dtype=np.float64, copy=True)
    a.setflags(write=False)
    return a


def _check_format(fmt: str) -> tuple:
    if not isinstance(fmt, str):
        raise FormatTypeError(f"pose format is a {type(fmt).__name__} ({value_repr(fmt, 60)}); expected a format "
                              f"name, one of {sorted(POSE_FORMATS)}")
    if fmt not in POSE_FORMATS:
        raise UnknownFormatError(f"unknown pose format {value_repr(fmt, 60)}; expected one of {sorted(POSE_FORMATS)}")
    return POSE_FORMATS[fmt]


def _check_order(order: str) -> str:
    if not isinstance(order, str):
        raise FormatTypeError(f"quaternion order is a {type(order).__name__} ({value_repr(order, 60)}); "
                              "expected 'xyzw' or 'wxyz'")
    if order not in ("xyzw", "wxyz"):
        raise UnknownFormatError(f"quaternion order {value_repr(order, 60)}; expected 'xyzw' or 'wxyz'")
    return order


def _joined(position_m: npt.ArrayLike, rest: npt.ArrayLike, rest_name: str, width: int) -> np.ndarray:
    """[position_m | rest] as one (m, 3 + width) float64 array, or ChunkError."""
    p = as_float64_array(position_m, "position_m")
    r = as_float64_array(rest, rest_name)
    if p.ndim != 2 or p.shape[1] != 3 or r.ndim != 2 or r.shape[1] != width or len(p) != len(r):
        raise ChunkError(f"position_m has shape {p.shape} and {rest_name} {r.shape}; expected (m, 3) and "
                         f"(m, {width}) with the same m >= 1")
    return np.concatenate([p, r], -1)


def poses_from_array(array: npt.ArrayLike, fmt: str) -> np.ndarray:
    """(m, *width) array in `fmt` -> (m, 4, 4) float64 T_world_tcp (validated)."""
    width = _check_format(fmt)
    a = as_float64_array(array, f"{fmt} poses")
    if a.ndim != 1 + len(width) or a.shape[1:] != width or a.shape[0] == 0:
        raise ChunkError(f"{fmt} poses have shape {a.shape}; expected (m, {', '.join(map(str, width))}) with m >= 1")
    se3.check_finite(f"{fmt} poses", a)
    if fmt == "matrix":
        T = a.copy()
    else:
        p = a[:, :3]
        if fmt == "pos_quat_xyzw":
            R = se3.quat_xyzw_to_matrix(a[:, 3:7])
        elif fmt == "pos_quat_wxyz":
            R = se3.quat_xyzw_to_matrix(a[:, [4, 5, 6, 3]])
        elif fmt == "pos_axis_angle":
            R = se3.axis_angle_to_matrix(a[:, 3:6])
        else:
            R = se3.rot6d_to_matrix(a[:, 3:9])
        T = se3.homogeneous(R, p)
    se3.check_transforms(f"{fmt} poses", T)
    return T


def poses_to_array(T: npt.ArrayLike, fmt: str) -> np.ndarray:
    """(m, 4, 4) T_world_tcp -> new (m, *width) float64 array in `fmt`."""
    _check_format(fmt)
    T = as_float64_array(T, "T_world_tcp")
    if T.ndim != 3 or T.shape[1:] != (4, 4):
        raise ChunkError(f"T_world_tcp has shape {T.shape}; expected (m, 4, 4)")
    if fmt == "matrix":
        return T.copy()
    p, R = T[:, :3, 3], T[:, :3, :3]
    if fmt == "pos_quat_xyzw":
        return np.concatenate([p, se3.matrix_to_quat_xyzw(R)], -1)
    if fmt == "pos_quat_wxyz":
        q = se3.matrix_to_quat_xyzw(R)
        return np.concatenate([p, q[:, 3:4], q[:, :3]], -1)
    if fmt == "pos_axis_angle":
        return np.concatenate([p, se3.matrix_to_axis_angle(R)], -1)
    return np.concatenate([p, se3.matrix_to_rot6d(R)], -1)


@dataclass(frozen=True, eq=False)
class ActionChunk:
    """m steps of (T_world_tcp, gripper command).

    T_world_tcp: (m, 4, 4) float64, the TCP (fingertip/sensor centre) pose in the
    world (robot base) frame, m. gripper: (m,) float64 command in the base
    policy's own units (passed through untouched). Both are read-only copies.
    """

    T_world_tcp: np.ndarray
    gripper: np.ndarray

    def __post_init__(self) -> None:
        T = as_float64_array(self.T_world_tcp, "T_world_tcp")
        if T.ndim != 3 or T.shape[1:] != (4, 4) or T.shape[0] == 0:
            raise ChunkError(f"T_world_tcp has shape {T.shape}; expected (m, 4, 4) with m >= 1")
        se3.check_transforms("T_world_tcp", T)
        g = as_float64_array(self.gripper, "gripper")
        if g.shape != (T.shape[0],):
            raise ChunkError(f"gripper has shape {g.shape}; expected ({T.shape[0]},), one command per step")
        se3.check_finite("gripper", g)
        object.__setattr__(self, "T_world_tcp", _readonly(T))
        object.__setattr__(self, "gripper", _readonly(g))

    # -- constructors ----------------------------------------------------------------
    @classmethod
    def from_array(cls, poses: npt.ArrayLike, fmt: str = "matrix",
                   gripper: npt.ArrayLike | None = None) -> "ActionChunk":
        """From (m, width) poses in one of POSE_FORMATS; gripper (m,) or None (zeros)."""
        T = poses_from_array(poses, fmt)
        return cls(T, np.zeros(len(T)) if gripper is None else cast(np.ndarray, gripper))  # __post_init__ checks

    @classmethod
    def from_matrices(cls, T_world_tcp: npt.ArrayLike, gripper: npt.ArrayLike | None = None) -> "ActionChunk":
        return cls.from_array(T_world_tcp, "matrix", gripper)

    @classmethod
    def from_pos_quat(cls, position_m: npt.ArrayLike, quat: npt.ArrayLike, order: str = "xyzw",
                      gripper: npt.ArrayLike | None = None) -> "ActionChunk":
        """position_m (m, 3); quat (m, 4) in `order` "xyzw" (ROS, scipy) or "wxyz" (Eigen, MuJoCo)."""
        order = _check_order(order)
        return cls.from_array(_joined(position_m, quat, "quat", 4), f"pos_quat_{order}", gripper)

    @classmethod
    def from_pos_axis_angle(cls, poses: npt.ArrayLike, gripper: npt.ArrayLike | None = None) -> "ActionChunk":
        """UR / RTDE poses (m, 6): [x, y, z, rx, ry, rz] in m and rad."""
        return cls.from_array(poses, "pos_axis_angle", gripper)

    @classmethod
    def from_pos_rot6d(cls, position_m: npt.ArrayLike, rot6d: npt.ArrayLike,
                       gripper: npt.ArrayLike | None = None) -> "ActionChunk":
        return cls.from_array(_joined(position_m, rot6d, "rot6d", 6), "pos_rot6d", gripper)

    @classmethod
    def from_joint_positions(cls, q: npt.ArrayLike, kinematics: RobotKinematics,
                             gripper: npt.ArrayLike | None = None) -> "ActionChunk":
        """Joint positions (m, nq) rad -> TCP poses by forward kinematics."""
        q = as_float64_array(q, "joint chunk")
        if q.ndim != 2 or q.shape[0] == 0:
            raise ChunkError(f"joint chunk has shape {q.shape}; expected (m, nq) with m >= 1")
        return cls(kinematics.forward_kinematics_batch(q), np.zeros(len(q)) if gripper is None else cast(np.ndarray, gripper))

    # -- exporters -------------------------------------------------------------------
    def to_array(self, fmt: str = "matrix") -> np.ndarray:
        return poses_to_array(self.T_world_tcp, fmt)

    def to_matrices(self) -> np.ndarray:
        return self.to_array("matrix")

    def to_pos_quat(self, order: str = "xyzw") -> tuple[np.ndarray, np.ndarray]:
        """(position_m (m, 3), quat (m, 4) in `order`, w >= 0)."""
        order = _check_order(order)
        a = self.to_array(f"pos_quat_{order}")
        return a[:, :3], a[:, 3:]

    def to_pos_axis_angle(self) -> np.ndarray:
        return self.to_array("pos_axis_angle")

    def to_pos_rot6d(self) -> tuple[np.ndarray, np.ndarray]:
        a = self.to_array("pos_rot6d")
        return a[:, :3], a[:, 3:]

    def to_joint_positions(self, kinematics: RobotKinematics, q_seed: npt.ArrayLike) -> tuple[np.ndarray, list]:
        """IK of every step, each seeded from the previous solution.

        Returns (q (m, nq), results) where results are the kinematics' per-step
        IK reports; callers must check `all(r.success and r.within_limits ...)`
        before sending (see correction.joint_space for the checked path).
        """
        results = kinematics.inverse_kinematics_chunk(self.T_world_tcp, as_float64_array(q_seed, "q_seed"))
        return np.stack([r.q for r in results]), results

    # -- utilities ---------------------------------------------------------------------
    def __len__(self) -> int:
        return self.T_world_tcp.shape[0]

    def __getitem__(self, index: int | slice) -> "ActionChunk":
        """Steps as a new chunk: chunk[k:] is the part not yet executed, chunk[k] the one step k.

        index: an int (numpy ints too; not a bool) with -m <= k < m, or a slice of ints that selects at
        least one step. Anything else is a ChunkIndexError (ChunkIndexTypeError for a wrong type).
        """
        n = len(self)
        if isinstance(index, slice):
            try:
                selected = range(*index.indices(n))
            except TypeError:
                raise ChunkIndexTypeError(f"chunk slice {value_repr(index, 80)} has non-integer bounds; expected "
                                          "ints or None, e.g. chunk[k:]") from None
            except ValueError:
                raise ChunkIndexError(f"chunk slice {value_repr(index, 80)} has step 0; "
                                      "expected a non-zero step") from None
            if len(selected) == 0:
                raise ChunkIndexError(f"chunk slice {value_repr(index, 80)} selects no steps of a {n}-step chunk; "
                                      "expected at least one (an action chunk has m >= 1 steps)")
            steps = slice(selected.start, selected.stop if selected.stop >= 0 else None, selected.step)
            return ActionChunk(self.T_world_tcp[steps], self.gripper[steps])
        try:
            if isinstance(index, (bool, np.bool_)):
                raise TypeError
            i = operator.index(index)
        except TypeError:
            raise ChunkIndexTypeError(f"chunk index is a {type(index).__name__} ({value_repr(index)}); expected an int "
                                      f"step k with -{n} <= k < {n}, or a slice such as chunk[k:]") from None
        if not -n <= i < n:
            raise ChunkIndexError(f"chunk index {value_repr(i)} is out of range for a chunk of {n} steps; expected "
                                  f"-{n} <= k < {n}")
        i %= n
        return ActionChunk(self.T_world_tcp[i:i + 1], self.gripper[i:i + 1])

    def with_poses(self, T_world_tcp: npt.ArrayLike) -> "ActionChunk":
        """Same gripper commands, new poses (validated)."""
        return ActionChunk(cast(np.ndarray, T_world_tcp), self.gripper)  # __post_init__ checks and converts

    def turned_about_tcp_z(self, yaw_rad: float) -> "ActionChunk":
        """Every pose turned by yaw_rad about its own TCP z (T @ Rot_z(yaw)), the same gripper commands.

        The corrector's output. A rigid turn of poses this chunk already
        validated is a rigid transform again (to rounding), so the result is
        not validated a second time: that check was most of the correct stage. yaw_rad: a finite real
        number (ArgumentTypeError / NonFiniteError otherwise).
        """
        yaw = yaw_rad if type(yaw_rad) is float else _real_number(yaw_rad, "yaw_rad")
        if not math.isfinite(yaw):
            raise NonFiniteError(f"yaw_rad is {value_repr(yaw_rad)}; expected a finite angle in rad")
        poses = se3.turn_about_local_z(self.T_world_tcp, yaw)  # a new float64 array: no second copy
        poses.setflags(write=False)
        turned = object.__new__(ActionChunk)
        object.__setattr__(turned, "T_world_tcp", poses)
        object.__setattr__(turned, "gripper", self.gripper)  # read-only, shared
        return turned

    def equals(self, other: "ActionChunk") -> bool:
        """Bit-for-bit equality of poses and gripper commands."""
        return (
            isinstance(other, ActionChunk)
            and np.array_equal(self.T_world_tcp, other.T_world_tcp)
            and np.array_equal(self.gripper, other.gripper)
        )
