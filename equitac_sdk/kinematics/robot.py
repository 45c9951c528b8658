"""RobotKinematics: a serial arm from a URDF, with the TCP as an explicit frame.

Pinocchio's split is kept: the pin.Model (joint tree, limits, the added TCP frame)
is built once and never changed; the pin.Data (scratch buffers every algorithm
writes into) is per thread. Every pose says its frame in its name:
T_world_tcp is the TCP in the world frame, and the world frame is the root link
of the URDF (base_link for the UR5).

Thread safety: one RobotKinematics may be shared by threads. Each thread gets
its own pin.Data on first use (threading.local), so concurrent FK / IK calls do
not write into shared buffers and need no lock. Do not modify `model`.
"""
from __future__ import annotations

import threading
from collections.abc import Mapping
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
from pydantic import ValidationError

from equitac_sdk.errors import ConfigError, IKError, JointLimitError, KinematicsError, RotationError
from equitac_sdk.geometry import se3
from equitac_sdk.kinematics.ik import IKResult, check_ik_settings, damped_least_squares_ik
from equitac_sdk.kinematics.tcp import TcpConfig

#: Name of the frame this class adds to the model for the TCP.
TCP_FRAME_NAME = "equitac_tcp"

# Pinocchio joint models with one rotational coordinate (q in rad, nq == nv == 1).
_REVOLUTE_JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def ur5_urdf_text() -> str:
    """The shipped kinematic-only UR5 URDF (equitac_sdk/kinematics/urdf/ur5.urdf) as text."""
    return resources.files("equitac_sdk.kinematics").joinpath("urdf", "ur5.urdf").read_text(encoding="utf-8")


def _as_tcp_config(tcp) -> TcpConfig:
    if isinstance(tcp, TcpConfig):
        return tcp
    if isinstance(tcp, Mapping):
        try:
            return TcpConfig.model_validate(dict(tcp))
        except ValidationError as exc:
            raise ConfigError(f"invalid TCP configuration: {exc.errors(include_url=False)}") from exc
    raise ConfigError(f"tcp is a {type(tcp).__name__}; expected a TcpConfig or a mapping of its fields")


class RobotKinematics:
    """Forward / inverse kinematics of a fixed-base arm of revolute joints, to its TCP.

    Build with `RobotKinematics.ur5(tcp)` (the shipped UR5) or
    `RobotKinematics.from_urdf(path, tcp)`. Joint vectors q are (nq,) float64 in
    rad, in the order of `joint_names`; poses are (4, 4) float64 homogeneous
    transforms in metres, world = root link of the URDF.
    """

    def __init__(self, model: pin.Model, tcp: TcpConfig | Mapping = TcpConfig(), *, source: str = "<model>"):
        """Wrap a Pinocchio model (copied, then the TCP frame is added to the copy).

        Raises KinematicsError for joints other than 1-dof revolute ones, bad
        limits, or a TCP parent frame the model does not have (the message lists
        the frames it has), ConfigError for an invalid tcp.
        """
        tcp = _as_tcp_config(tcp)
        model = model.copy()
        bad = [(model.names[j], model.joints[j].shortname()) for j in range(1, model.njoints)
               if model.joints[j].shortname() not in _REVOLUTE_JOINTS]
        if bad or model.nq != model.nv:
            raise KinematicsError(
                f"{source}: unsupported joints {bad}; expected a fixed-base chain of 1-dof revolute joints "
                "(continuous, prismatic, planar and floating joints are not supported)"
            )
        if model.nq == 0:
            raise KinematicsError(f"{source}: the model has no moving joint; expected a robot arm")
        lower = np.array(model.lowerPositionLimit, dtype=np.float64)
        upper = np.array(model.upperPositionLimit, dtype=np.float64)
        if np.any(np.isnan(lower)) or np.any(np.isnan(upper)) or np.any(lower > upper):
            raise KinematicsError(f"{source}: joint limits lower={lower}, upper={upper}; expected lower <= upper")
        if model.existFrame(TCP_FRAME_NAME):
            raise KinematicsError(f"{source}: the model already has a frame named {TCP_FRAME_NAME!r}; rename it")
        if not model.existFrame(tcp.parent_frame):
            raise KinematicsError(
                f"TCP parent frame {tcp.parent_frame!r} is not in {source}; "
                f"expected one of {self._unique_frame_names(model)}"
            )
        parent_id = model.getFrameId(tcp.parent_frame)
        parent = model.frames[parent_id]
        # Pinocchio 3 names the frame's joint `parentJoint`; 2.x calls it `parent`.
        parent_joint = parent.parentJoint if hasattr(parent, "parentJoint") else parent.parent
        T_parent_tcp = tcp.T_parent_tcp
        placement = parent.placement * pin.SE3(T_parent_tcp[:3, :3].copy(), T_parent_tcp[:3, 3].copy())
        self._tcp_frame_id = model.addFrame(
            pin.Frame(TCP_FRAME_NAME, parent_joint, parent_id, placement, pin.FrameType.OP_FRAME)
        )
        self._model = model
        self._tcp = tcp
        self._source = source
        self._lower = lower
        self._upper = upper
        self._lower.setflags(write=False)
        self._upper.setflags(write=False)
        self._joint_names = tuple(model.names[j] for j in range(1, model.njoints))
        self._local = threading.local()

    # -- construction -------------------------------------------------------------------
    @classmethod
    def ur5(cls, tcp: TcpConfig | Mapping = TcpConfig()) -> "RobotKinematics":
        """The shipped UR5 (kinematic-only URDF, frames base_link ... tool0)."""
        return cls(pin.buildModelFromXML(ur5_urdf_text()), tcp, source="ur5.urdf (shipped)")

    @classmethod
    def from_urdf(cls, path, tcp: TcpConfig | Mapping = TcpConfig()) -> "RobotKinematics":
        """Load a fixed-base URDF from `path` (meshes are not read)."""
        p = Path(path)
        if not p.is_file():
            raise KinematicsError(f"URDF {str(p)!r} does not exist or is not a file; expected a path to a .urdf")
        try:
            model = pin.buildModelFromUrdf(str(p))
        except (RuntimeError, ValueError) as exc:
            raise KinematicsError(f"URDF {str(p)!r} cannot be parsed by Pinocchio: {exc}") from exc
        return cls(model, tcp, source=str(p))

    # -- description (immutable) -----------------------------------------------------------
    @property
    def model(self) -> pin.Model:
        """The Pinocchio model (with the TCP frame added). Treat it as read-only."""
        return self._model

    @property
    def tcp(self) -> TcpConfig:
        return self._tcp

    @property
    def T_parent_tcp(self) -> np.ndarray:
        """(4, 4) float64: the TCP in its parent frame (tcp.parent_frame), m."""
        return self._tcp.T_parent_tcp

    @property
    def nq(self) -> int:
        return int(self._model.nq)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._joint_names

    @property
    def lower_limits_rad(self) -> np.ndarray:
        """(nq,) float64 read-only lower joint limits, rad."""
        return self._lower

    @property
    def upper_limits_rad(self) -> np.ndarray:
        """(nq,) float64 read-only upper joint limits, rad."""
        return self._upper

    @property
    def frame_names(self) -> tuple[str, ...]:
        """Every frame name of the model (links, joints, the TCP frame), in model order."""
        return self._unique_frame_names(self._model)

    @staticmethod
    def _unique_frame_names(model) -> tuple[str, ...]:
        return tuple(dict.fromkeys(f.name for f in model.frames))

    def __repr__(self) -> str:
        return (f"RobotKinematics(source={self._source!r}, nq={self.nq}, "
                f"tcp_parent={self._tcp.parent_frame!r}, translation_m={self._tcp.translation_m}, "
                f"rpy_rad={self._tcp.rpy_rad})")

    # -- scratch (per thread) --------------------------------------------------------------
    def _data(self) -> pin.Data:
        data = getattr(self._local, "data", None)
        if data is None:
            data = self._model.createData()
            self._local.data = data
        return data

    # -- validation --------------------------------------------------------------------------
    def _joint_vector(self, q, name: str = "q") -> np.ndarray:
        """(nq,) float64 copy of q, or KinematicsError / NonFiniteError."""
        try:
            a = np.array(q, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise KinematicsError(f"{name} cannot be read as numbers ({exc}); expected {self.nq} joint positions in rad") from exc
        if a.shape != (self.nq,):
            raise KinematicsError(
                f"{name} has shape {a.shape}; expected ({self.nq},) joint positions in rad for {list(self._joint_names)}"
            )
        se3.check_finite(name, a)
        return a

    def _joint_matrix(self, q, name: str = "q") -> np.ndarray:
        try:
            a = np.array(q, dtype=np.float64)
        except (TypeError, ValueError) as exc:
            raise KinematicsError(f"{name} cannot be read as numbers ({exc}); expected (m, {self.nq}) in rad") from exc
        if a.ndim != 2 or a.shape[1] != self.nq:
            raise KinematicsError(f"{name} has shape {a.shape}; expected (m, {self.nq}) joint positions in rad")
        se3.check_finite(name, a)
        return a

    @staticmethod
    def _target_transform(T, name: str) -> pin.SE3:
        """pin.SE3 of a validated (4, 4) transform, its rotation projected onto SO(3).

        check_transforms accepts rotations off SO(3) by up to 1e-6; the projection
        (nearest rotation, by SVD) keeps that slack from putting a floor under the
        IK rotation error.
        """
        a = np.array(T, dtype=np.float64)
        if a.shape != (4, 4):
            raise RotationError(f"{name} has shape {a.shape}; expected (4, 4)")
        se3.check_transforms(name, a)
        U, _, Vt = np.linalg.svd(a[:3, :3])  # det(U Vt) = +1: det(R) is within 1e-6 of 1
        return pin.SE3(U @ Vt, a[:3, 3].copy())

    # -- joint limits --------------------------------------------------------------------------
    def within_joint_limits(self, q) -> bool:
        """True if lower <= q <= upper for every joint (q: (nq,) rad)."""
        a = self._joint_vector(q)
        return bool(np.all(a >= self._lower) and np.all(a <= self._upper))

    def check_joint_limits(self, q) -> None:
        """Raise JointLimitError naming every joint outside its limits (value and limits, rad)."""
        a = self._joint_vector(q)
        bad = np.flatnonzero((a < self._lower) | (a > self._upper))
        if bad.size:
            parts = [f"{self._joint_names[i]} = {a[i]:.6g} rad outside [{self._lower[i]:.6g}, {self._upper[i]:.6g}]"
                     for i in bad]
            raise JointLimitError("joint limits violated: " + "; ".join(parts) + "; expected every joint within its limits")

    # -- forward kinematics ----------------------------------------------------------------------
    def forward_kinematics(self, q) -> np.ndarray:
        """q (nq,) rad -> T_world_tcp (4, 4) float64, new array (m).

        Limits are not checked here (FK is defined everywhere); call
        check_joint_limits when q is a command.
        """
        a = self._joint_vector(q)
        model, data = self._model, self._data()
        pin.forwardKinematics(model, data, a)
        return np.array(pin.updateFramePlacement(model, data, self._tcp_frame_id).homogeneous)

    def forward_kinematics_batch(self, q) -> np.ndarray:
        """q (m, nq) rad -> T_world_tcp (m, 4, 4) float64, new array."""
        a = self._joint_matrix(q)
        model, data, fid = self._model, self._data(), self._tcp_frame_id
        out = np.empty((a.shape[0], 4, 4))
        for k in range(a.shape[0]):
            pin.forwardKinematics(model, data, a[k])
            out[k] = pin.updateFramePlacement(model, data, fid).homogeneous
        return out

    def frame_placement(self, q, frame_name: str) -> np.ndarray:
        """q (nq,) rad -> T_world_<frame> (4, 4) float64 for any model frame (e.g. "tool0", "base")."""
        a = self._joint_vector(q)
        if not self._model.existFrame(frame_name):
            raise KinematicsError(f"frame {frame_name!r} is not in the model; expected one of {self.frame_names}")
        model, data = self._model, self._data()
        pin.forwardKinematics(model, data, a)
        return np.array(pin.updateFramePlacement(model, data, model.getFrameId(frame_name)).homogeneous)

    # -- inverse kinematics ----------------------------------------------------------------------
    def inverse_kinematics(
        self,
        T_world_tcp,
        q_seed,
        *,
        position_tol_m: float = 1e-7,
        rotation_tol_rad: float = 1e-7,
        max_iterations: int = 100,
        damping: float = 1e-2,
        max_step_rad: float = 0.5,
        clip_to_limits: bool = True,
        raise_on_failure: bool = False,
    ) -> IKResult:
        """Joint positions that put the TCP at T_world_tcp, found near q_seed.

        T_world_tcp: (4, 4) rigid transform, m. q_seed: (nq,) rad, normally the
        current joints: the solver converges, as a rule, to a solution near the seed,
        which keeps the arm on its current branch (elbow up/down, wrist flip)
        and, with UR's +-2 pi joints, on the same turn.
        damping: Levenberg-Marquardt tau (>= 0): the initial lambda is
        damping * max_j |J[:, j]|^2; 0 starts from plain Gauss-Newton steps.
        max_step_rad: largest joint change per iteration.
        clip_to_limits: project every iterate onto the joint limits (then q is
        always within limits); if False, limits are only reported.
        A pose that cannot be reached gives success=False and a message; with
        raise_on_failure=True it raises IKError carrying that message instead.
        Raises RotationError / NonFiniteError for a bad transform,
        KinematicsError for a bad seed, ConfigError for bad settings.
        """
        oMdes = self._target_transform(T_world_tcp, "T_world_tcp")
        seed = self._joint_vector(q_seed, "q_seed")
        check_ik_settings(position_tol_m, rotation_tol_rad, max_iterations, damping, max_step_rad)
        result = damped_least_squares_ik(
            self._model, self._data(), self._tcp_frame_id, oMdes, seed, self._lower, self._upper,
            self._joint_names, position_tol_m=float(position_tol_m), rotation_tol_rad=float(rotation_tol_rad),
            max_iterations=int(max_iterations), damping=float(damping), max_step_rad=float(max_step_rad),
            clip_to_limits=bool(clip_to_limits),
        )
        if raise_on_failure and not result.success:
            raise IKError(f"inverse kinematics failed: {result.message}")
        return result

    def inverse_kinematics_chunk(self, T_world_tcp, q_seed, **ik_options) -> list[IKResult]:
        """IK of every pose of a chunk T_world_tcp (m, 4, 4), in order.

        Step k is seeded from the solution of step k-1 (step 0 from q_seed), so a
        smooth chunk stays on one branch. After a failed step the next one is
        seeded from the last successful solution (or q_seed), not from the
        failed iterate. ik_options: the keyword arguments of inverse_kinematics;
        with raise_on_failure=True the first failing step raises IKError naming it.
        """
        a = np.array(T_world_tcp, dtype=np.float64)
        if a.ndim != 3 or a.shape[1:] != (4, 4) or a.shape[0] == 0:
            raise RotationError(f"T_world_tcp has shape {a.shape}; expected (m, 4, 4) with m >= 1")
        se3.check_transforms("T_world_tcp", a)
        seed = self._joint_vector(q_seed, "q_seed")
        raise_on_failure = bool(ik_options.pop("raise_on_failure", False))
        results: list[IKResult] = []
        for k in range(a.shape[0]):
            res = self.inverse_kinematics(a[k], seed, **ik_options)
            if raise_on_failure and not res.success:
                raise IKError(f"inverse kinematics failed at chunk step {k} of {a.shape[0]}: {res.message}")
            results.append(res)
            if res.success:
                seed = res.q
        return results
