"""Pour: a teacup held by its handle is tilted so that its spout pours into a glass.

Held: the teacup (tactile object "teacup_handle"), the cup body beside the
grasp along TCP x, its spout SPOUT_IN_HELD_M. Scene observation:
(glass_x, glass_y, rim_z) m. Geometric pour test (no liquid particles): the
cup pours once its axis tilts more than POUR_START_RAD from vertical; the
liquid leaves at the lowest rim point (the spout when the cup leans towards
it, the back rim otherwise). Success: POUR_TIME_FOR_SUCCESS_S of pouring
with that point over the glass opening (within GLASS_RADIUS_M of its axis,
between the rim and POUR_HEIGHT_MAX_M above it); failure: SPILL_TIME_S of
pouring anywhere else. task_error: horizontal distance of the pour point
from the glass axis, m.
"""
from __future__ import annotations

import math

import mujoco
import numpy as np

from equitac_sdk.sim.closed_loop.scene import ENV_DT_S, HingeParams
from equitac_sdk.sim.closed_loop.tasks.base import (
    R_WORLD_TCP_CANONICAL, Episode, Keyframe, Layout, Outcome, SimState, Task, rot_tcp_z)
from equitac_sdk.sim.closed_loop.tasks.parts import add_vessel, visual

CUP_CENTER_IN_HELD_M = np.array([0.055, 0.015, 0.0])
CUP_RADIUS_M = 0.032
CUP_HEIGHT_M = 0.055
SPOUT_IN_HELD_M = np.array([0.055 + CUP_RADIUS_M + 0.006, 0.015 - 0.5 * CUP_HEIGHT_M, 0.0])
BACK_RIM_IN_HELD_M = np.array([0.055 - CUP_RADIUS_M, 0.015 - 0.5 * CUP_HEIGHT_M, 0.0])
CUP_AXIS_IN_HELD = np.array([0.0, -1.0, 0.0])   # the cup's opening direction
GLASS_RADIUS_M = 0.02
GLASS_RIM_Z_M = 0.10
POUR_START_RAD = math.radians(60.0)
POUR_TILT_RAD = math.radians(95.0)    # the operator's pour pose: a turn about TCP z
POUR_HEIGHT_M = 0.025                 # the operator holds the spout this far above the rim
POUR_HEIGHT_MAX_M = 0.08
POUR_TIME_FOR_SUCCESS_S = 0.5
SPILL_TIME_S = 0.1


def tcp_position_for_spout(spout_target_m: np.ndarray, phi_rad: float) -> np.ndarray:
    """(3,) TCP position (m) that puts the spout at spout_target with the TCP turned by phi (canonical grasp)."""
    return spout_target_m - R_WORLD_TCP_CANONICAL @ rot_tcp_z(phi_rad) @ SPOUT_IN_HELD_M


class PourTask(Task):
    name = "pour"
    time_limit_s = 4.5
    hinge = HingeParams(frictionloss_nm=0.12, damping_nms_per_rad=0.01)
    tool_distance_m = float(np.linalg.norm(SPOUT_IN_HELD_M))
    poke_window_s = (0.4, 1.2)
    scene_fields = ("glass_x_m", "glass_y_m", "rim_z_m")
    held_objects = ("teacup_handle",)

    def add_held_object(self, body) -> None:
        c = CUP_CENTER_IN_HELD_M
        half = 0.5 * CUP_HEIGHT_M
        body.add_geom(name="cup_body", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      fromto=[c[0], c[1] + half, 0, c[0], c[1] - half + 0.004, 0], size=[CUP_RADIUS_M, 0, 0],
                      rgba=[0.93, 0.93, 0.88, 1], mass=0.08)
        visual(body, name="tea", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
               fromto=[c[0], c[1] - half + 0.0045, 0, c[0], c[1] - half + 0.004, 0], size=[CUP_RADIUS_M - 0.003, 0, 0],
               rgba=[0.6, 0.35, 0.1, 1], mass=0.001)
        visual(body, name="handle", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5 * (c[0] - CUP_RADIUS_M) + 0.004, 0.012, 0.004],
               pos=[0.5 * (c[0] - CUP_RADIUS_M), c[1] - 0.005, 0], rgba=[0.93, 0.93, 0.88, 1], mass=0.005)
        visual(body, name="spout", type=mujoco.mjtGeom.mjGEOM_CAPSULE,
               fromto=[c[0] + CUP_RADIUS_M - 0.004, SPOUT_IN_HELD_M[1] + 0.008, 0, *SPOUT_IN_HELD_M[:2], 0],
               size=[0.004, 0, 0], rgba=[0.93, 0.93, 0.88, 1], mass=0.001)
        body.add_site(name="tool", pos=SPOUT_IN_HELD_M.tolist(), size=[0.003, 0, 0], rgba=[0, 0, 1, 1])
        body.add_site(name="back_rim", pos=BACK_RIM_IN_HELD_M.tolist(), size=[0.002, 0, 0], rgba=[0, 1, 1, 1])

    def add_fixtures(self, worldbody) -> None:
        glass = worldbody.add_body(name="glass", mocap=True, pos=[0.48, 0.16, 0.0])
        add_vessel(glass, inner_radius_m=GLASS_RADIUS_M, wall_m=0.003, height_m=GLASS_RIM_Z_M,
                   rgba=[0.7, 0.85, 0.9, 0.6], name="glass")

    def sample_layout(self, rng) -> Layout:
        g = np.array([0.48, 0.16]) + rng.uniform(-0.025, 0.025, 2)
        spout_above = np.array([g[0], g[1] + 0.10, GLASS_RIM_Z_M + 0.06])
        start = tcp_position_for_spout(spout_above, 0.0)
        start[:2] += rng.uniform(-0.02, 0.02, 2)
        return Layout(fixtures={"glass": np.r_[g, 0.0]}, held_object="teacup_handle", start_tcp_m=start,
                      data={"glass_xy": g})

    def scene_observation(self, layout) -> np.ndarray:
        g = layout.data["glass_xy"]
        return np.array([g[0], g[1], GLASS_RIM_Z_M])

    def plan(self, layout, start_tcp_m) -> list[Keyframe]:
        g = layout.data["glass_xy"]
        spout_pour = np.array([g[0], g[1], GLASS_RIM_Z_M + POUR_HEIGHT_M])
        # carry upright to a pre-pour pose beside the glass, then tilt while the spout moves over it
        pre_spout = spout_pour + np.array([0.0, 0.05, 0.03])
        kf = [Keyframe(0.0, np.asarray(start_tcp_m, float), 0.0),
              Keyframe(1.0, tcp_position_for_spout(pre_spout, 0.0), 0.0)]
        for k, frac in enumerate((0.25, 0.5, 0.75, 1.0)):
            phi = frac * POUR_TILT_RAD
            spout = pre_spout + (spout_pour - pre_spout) * min(1.0, frac * 1.5)
            kf.append(Keyframe(1.0 + 0.35 * (k + 1), tcp_position_for_spout(spout, phi), phi))
        kf.append(Keyframe(kf[-1].t_s + 1.0, tcp_position_for_spout(spout_pour, POUR_TILT_RAD), POUR_TILT_RAD))
        return kf

    def new_episode(self, layout) -> Episode:
        return _PourEpisode(self, layout)


class _PourEpisode(Episode):
    def __init__(self, task, layout):
        super().__init__(task, layout)
        self.poured_s = 0.0
        self.spilled_s = 0.0
        self.last_error = float("nan")

    def update(self, s: SimState) -> Outcome:
        # SimState.tool_points_m holds the spout; the back rim is derived from the held pose and the spout
        R = s.R_world_held
        spout = s.tool_points_m[-1]
        back = spout + R @ (BACK_RIM_IN_HELD_M - SPOUT_IN_HELD_M)
        axis = R @ CUP_AXIS_IN_HELD
        tilt = math.acos(float(np.clip(axis[2], -1.0, 1.0)))
        point = spout if spout[2] <= back[2] else back
        g = self.layout.data["glass_xy"]
        err = float(np.linalg.norm(spout[:2] - g))
        self.last_error = err
        if tilt > POUR_START_RAD:
            over = (np.linalg.norm(point[:2] - g) < GLASS_RADIUS_M
                    and GLASS_RIM_Z_M <= point[2] <= GLASS_RIM_Z_M + POUR_HEIGHT_MAX_M)
            if over:
                self.poured_s += ENV_DT_S
            else:
                self.spilled_s += ENV_DT_S
        if self.spilled_s >= SPILL_TIME_S:
            where = "over the back rim" if point is back else "from the spout"
            return Outcome(False, f"spilled outside the glass ({where}, pour point "
                                  f"{np.linalg.norm(point[:2] - g) * 1000:.0f} mm from its axis)", err)
        if self.poured_s >= POUR_TIME_FOR_SUCCESS_S:
            return Outcome(True, "", err)
        return Outcome(False, "", err)

    def timeout_reason(self) -> str:
        return f"time limit: poured {self.poured_s:.2f} s of {POUR_TIME_FOR_SUCCESS_S} s into the glass"
