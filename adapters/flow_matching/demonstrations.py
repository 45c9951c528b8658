"""A small demonstration set to train and check the reference flow-matching policy.

Task "draw_rectangle" (after the paper's Draw on Paper): the robot holds a
brush, reaches from a random start to a sheet of paper, lowers the brush,
traces a rectangle and lifts it again. Poses are TCP poses in the robot base
frame as UR / RTDE vectors [x, y, z, rx, ry, rz] (m, rad), the brush is held
with the gripper tilted 30 deg from vertical (so the rotation vector stays
well away from the half-turn where it is discontinuous), and the gripper
command is 1 (closed) throughout.

Per step t the observation is
    state     (8,)  [x, y, z, rx, ry, rz, gripper, phase = t / (T - 1)]
    image     (2,)  rectangle centre (x, y) in m: what a camera encoder would
                    tell the policy about where the paper is
    tactile   (2,)  double-angle code (cos -2 theta, sin -2 theta) of the in-hand yaw
                    theta, 0 in the demonstrations (canonical grasp)
and the action target is the next `chunk_size` poses (7 = 6 pose + gripper),
padded with the final pose at the end of an episode. Pure numpy.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from equitac_sdk.errors import ConfigError
from equitac_sdk.geometry import se3

#: brush tilt: TCP orientation R0 = Rx(pi - 0.5236) (30 deg off pointing straight down)
TILT_RAD = np.pi - np.radians(30.0)
PAPER_Z_M = 0.10      # brush tip on the paper
HOVER_Z_M = 0.14      # brush lifted
RECT_SIZE_M = (0.08, 0.05)
STATE_DIM, ACTION_DIM, IMAGE_DIM, TACTILE_DIM = 8, 7, 2, 2


@dataclass(frozen=True)
class DemonstrationSet:
    """Episodes of the draw task (all float64, SI units).

    poses: (E, T, 7) [x, y, z, rx, ry, rz, gripper] per step (UR / RTDE + gripper).
    image_features: (E, 2) rectangle centre (m). tactile_features: (E, 2) double-angle code.
    """

    poses: np.ndarray
    image_features: np.ndarray
    tactile_features: np.ndarray

    @property
    def n_episodes(self) -> int:
        return self.poses.shape[0]

    @property
    def n_steps(self) -> int:
        return self.poses.shape[1]

    def state(self, episode: int, t: int) -> np.ndarray:
        """(8,) observation.state at step t of an episode."""
        return np.concatenate([self.poses[episode, t], [t / (self.n_steps - 1)]])

    def chunk(self, episode: int, t: int, chunk_size: int) -> np.ndarray:
        """(chunk_size, 7) the next chunk_size actions after step t (padded with the last pose)."""
        idx = np.minimum(np.arange(t + 1, t + 1 + chunk_size), self.n_steps - 1)
        return self.poses[episode, idx]

    def training_arrays(self, chunk_size: int) -> dict:
        """Every (observation, chunk) pair: state (N, 8), image (N, 2), tactile (N, 2), action (N, m, 7)."""
        if chunk_size < 1:
            raise ConfigError(f"chunk_size = {chunk_size}; expected >= 1 steps")
        E, T = self.n_episodes, self.n_steps
        states, actions, image, tactile = [], [], [], []
        for e in range(E):
            for t in range(T - 1):
                states.append(self.state(e, t))
                actions.append(self.chunk(e, t, chunk_size))
                image.append(self.image_features[e])
                tactile.append(self.tactile_features[e])
        return {"observation.state": np.array(states), "observation.image_features": np.array(image),
                "observation.tactile_features": np.array(tactile), "action": np.array(actions)}


def _smooth(a: np.ndarray, b: np.ndarray, n: int) -> np.ndarray:
    """n points from a (excluded) to b (included), cosine-eased: (n, 3)."""
    s = 0.5 - 0.5 * np.cos(np.pi * np.arange(1, n + 1) / n)
    return a[None] + s[:, None] * (b - a)[None]


def draw_rectangle_episode(start_m, centre_xy_m, steps_per_edge: int = 12, reach_steps: int = 20) -> np.ndarray:
    """One demonstration: (T, 7) UR poses + gripper, T = reach + 5 + 4 edges + 7."""
    start = np.asarray(start_m, dtype=np.float64)
    cx, cy = centre_xy_m
    w, h = RECT_SIZE_M
    corners = np.array([[cx - w / 2, cy - h / 2], [cx + w / 2, cy - h / 2], [cx + w / 2, cy + h / 2],
                        [cx - w / 2, cy + h / 2], [cx - w / 2, cy - h / 2]])
    first_hover = np.array([corners[0, 0], corners[0, 1], HOVER_Z_M])
    path = [start[None], _smooth(start, first_hover, reach_steps)]
    path.append(_smooth(first_hover, np.array([*corners[0], PAPER_Z_M]), 5))
    for k in range(4):
        a, b = np.array([*corners[k], PAPER_Z_M]), np.array([*corners[k + 1], PAPER_Z_M])
        s = np.arange(1, steps_per_edge + 1)[:, None] / steps_per_edge
        path.append(a[None] + s * (b - a)[None])
    end = np.array([*corners[4], PAPER_Z_M])
    path.append(_smooth(end, np.array([*corners[4], HOVER_Z_M]), 7))
    p = np.concatenate(path)
    # the brush turns a little about the finger normal while drawing (a yaw the chunk carries)
    yaw = 0.1 * np.sin(np.linspace(0.0, 2.0 * np.pi, len(p)))
    R = se3.axis_angle_to_matrix(np.array([TILT_RAD, 0.0, 0.0]))[None] @ se3.rot_z(yaw)
    rotvec = se3.matrix_to_axis_angle(R)
    return np.concatenate([p, rotvec, np.ones((len(p), 1))], axis=1)


def make_draw_demonstrations(n_episodes: int = 20, seed: int = 0, vary_paper: bool = True) -> DemonstrationSet:
    """n_episodes demonstrations with random starts (+-4 cm, +-2 cm in z) and paper offsets (+-1 cm)."""
    if n_episodes < 1:
        raise ConfigError(f"n_episodes = {n_episodes}; expected >= 1")
    rng = np.random.default_rng(seed)
    poses, image = [], []
    for _ in range(n_episodes):
        start = np.array([0.40, -0.10, 0.20]) + rng.uniform([-0.04, -0.04, -0.02], [0.04, 0.04, 0.02])
        centre = np.array([0.45, 0.0]) + (rng.uniform(-0.01, 0.01, 2) if vary_paper else 0.0)
        poses.append(draw_rectangle_episode(start, centre))
        image.append(centre)
    tactile = np.tile([1.0, 0.0], (n_episodes, 1))  # canonical in-hand yaw 0: (cos 0, sin 0)
    return DemonstrationSet(np.array(poses), np.array(image), tactile)
