"""What a closed-loop task is: held object, fixtures, layout, plan, success test.

A Task is a small stateless description over the shared scene
(closed_loop.scene): the held object's geometry (in TCP coordinates at hinge
0, i.e. hanging along TCP +y), its fixtures (mocap bodies moved at reset),
how a layout is drawn, what a camera-based tracker reports about it (the
"scene" observation: never the in-hand yaw), the operator's plan in the
canonical grasp (keyframes of TCP poses), and the success test. The test runs
on an Episode object (per-episode memory: coverage, timers) fed with the
simulated state after every env step. Every tolerance is a named constant
with its unit.
"""
from __future__ import annotations

import math
from abc import ABC, abstractmethod
from dataclasses import dataclass, field

import numpy as np

from equitac_sdk.sim.closed_loop.scene import HingeParams, SlideParams

#: The canonical TCP orientation (world from TCP): TCP x = world -y, TCP y = world -z
#: (towards the fingertips, down), TCP z = world +x (finger normal). The UR5 "home"
#: q = (0, -pi/2, pi/2, -pi/2, -pi/2, 0) has it.
R_WORLD_TCP_CANONICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: Joint seed of the home pose (rad); resets solve IK from here.
Q_HOME_RAD = np.array([0.0, -0.5 * math.pi, 0.5 * math.pi, -0.5 * math.pi, -0.5 * math.pi, 0.0])


def rot_tcp_z(phi_rad: float) -> np.ndarray:
    """(3, 3) rotation about TCP z by phi, to right-multiply R_world_tcp with."""
    c, s = math.cos(phi_rad), math.sin(phi_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Keyframe:
    """TCP target of the operator's plan: time (s from episode start), position (3,) m, world,
    and phi_rad, the turn about TCP z on top of the canonical orientation (pour tilt; 0 otherwise)."""

    t_s: float
    position_m: np.ndarray
    phi_rad: float = 0.0


def _ease(u: float) -> float:
    u = min(max(u, 0.0), 1.0)
    return u * u * (3.0 - 2.0 * u)


def interpolate_keyframes(keyframes: list[Keyframe], t_s: float) -> tuple[np.ndarray, float]:
    """(position (3,) m, phi rad) of the plan at t_s: ease-in-out between keyframes, held after the last."""
    if t_s <= keyframes[0].t_s:
        return np.array(keyframes[0].position_m, float), keyframes[0].phi_rad
    for a, b in zip(keyframes[:-1], keyframes[1:]):
        if t_s <= b.t_s:
            u = _ease((t_s - a.t_s) / max(b.t_s - a.t_s, 1e-9))
            return a.position_m + u * (b.position_m - a.position_m), a.phi_rad + u * (b.phi_rad - a.phi_rad)
    return np.array(keyframes[-1].position_m, float), keyframes[-1].phi_rad


@dataclass(frozen=True)
class Layout:
    """One episode's arrangement: fixture positions (mocap name -> (3,) m), the held
    object variant (tactile object name), the start TCP position (3,) m, and task data."""

    fixtures: dict
    held_object: str
    start_tcp_m: np.ndarray
    data: dict = field(default_factory=dict)


@dataclass(frozen=True)
class SimState:
    """What a success test reads after an env step (all world frame, m, s)."""

    time_s: float
    tool_points_m: np.ndarray      # (k, 3) tool point over the step's substeps (brush tip, stem tip, ...)
    R_world_held: np.ndarray       # (3, 3) held object's orientation at the end of the step
    held_fixture_contacts: tuple   # fixture names the held object touches at the end of the step


@dataclass
class Outcome:
    success: bool = False
    failure_reason: str = ""
    task_error: float = float("nan")


class Episode(ABC):
    """Per-episode memory of a success test; `update` is called once per env step."""

    def __init__(self, task: "Task", layout: Layout):
        self.task, self.layout = task, layout

    @abstractmethod
    def update(self, s: SimState) -> Outcome:
        """Outcome so far: success / failure (terminal) or neither, and the task error."""

    def timeout_reason(self) -> str:
        return "time limit reached"


class Task(ABC):
    """A task over the shared scene (see module docstring)."""

    name: str = "task"
    time_limit_s: float = 5.0
    hinge: HingeParams = HingeParams(frictionloss_nm=0.03, damping_nms_per_rad=0.004)
    #: the in-hand slides along TCP x, y (the grip's hold on the pad; issue 23's slip conditions push them)
    slide: SlideParams = SlideParams()
    #: Distance of the tool point from the TCP at hinge 0 (m), for docs and poke sizing.
    tool_distance_m: float = 0.1
    #: When a Pert. poke may start (s from episode start): before the critical phase.
    poke_window_s: tuple[float, float] = (0.5, 1.5)
    #: Scene observation fields, in order (docs).
    scene_fields: tuple[str, ...] = ()
    #: Held object variants (tactile objects); a layout picks one.
    held_objects: tuple[str, ...] = ()
    #: Where the grasp holds the object on the pad, TCP x, y (m): the held body's origin, which is the pivot of
    #: the in-hand turn (the contact turns about itself, not about the pad centre). (0, 0): a centred grasp.
    grasp_offset_m: tuple[float, float] = (0.0, 0.0)

    @abstractmethod
    def add_held_object(self, body) -> None:
        """Add geoms and the site "tool" to the held body (TCP coordinates at hinge 0)."""

    @abstractmethod
    def add_fixtures(self, worldbody) -> None:
        """Add the task's fixtures as mocap bodies (contype 1 for contact, 0 for visuals)."""

    @abstractmethod
    def sample_layout(self, rng: np.random.Generator) -> Layout:
        """A random arrangement (fixtures, variant, start pose)."""

    @abstractmethod
    def scene_observation(self, layout: Layout) -> np.ndarray:
        """(k,) float64: what a camera-based tracker reports (scene_fields), m."""

    @abstractmethod
    def plan(self, layout: Layout, start_tcp_m: np.ndarray) -> list[Keyframe]:
        """The operator's keyframes in the canonical grasp, from the start TCP position."""

    @abstractmethod
    def new_episode(self, layout: Layout) -> Episode:
        """Fresh success-test memory for one episode."""

    def tool_axis_in_held(self) -> np.ndarray:
        """(3,) unit axis of the held object, held-body frame (the object hangs along +y)."""
        return np.array([0.0, 1.0, 0.0])


def grasp_offset_world_m(task: "Task", phi_rad: float = 0.0) -> np.ndarray:
    """(3,) the task's grasp offset in the world, m, for a TCP at the canonical orientation turned by phi_rad."""
    px, py = task.grasp_offset_m
    return R_WORLD_TCP_CANONICAL @ rot_tcp_z(phi_rad) @ np.array([px, py, 0.0])


def pad_pose_shift_m(grasp_offset_m, slide_m, yaw_rad: float) -> np.ndarray:
    """(2,) the object's pose on the pad relative to its canonical grasp written as a turn by yaw_rad about the pad
    centre followed by this shift (TCP x, y, m): p + d - R(yaw) p for a turn about the grasp point p and a
    slide d. What a correction that turns the chunk about the TCP must also translate (0 = d for p = 0)."""
    p = np.asarray(grasp_offset_m, dtype=np.float64)
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return p + np.asarray(slide_m, dtype=np.float64) - np.array([c * p[0] - s * p[1], s * p[0] + c * p[1]])
