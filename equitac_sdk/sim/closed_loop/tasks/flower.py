"""Flower: a stem is inserted into a narrow vase opening.

Held: the stem (tactile object "stem"), its tip TIP_DISTANCE_M below the TCP.
Scene observation: (vase_x, vase_y, rim_z) m. Success: the tip deeper than
insertion.DEPTH_FOR_SUCCESS_M below the rim, inside the opening
(VASE_INNER_RADIUS_M), without a jam (the stem held on the vase with the tip
above the rim for insertion.JAM_TIME_S). task_error: the tip's radial
distance from the vase axis, m.
"""
from __future__ import annotations

import mujoco
import numpy as np

from equitac_sdk.sim.closed_loop.scene import ENV_DT_S, HingeParams
from equitac_sdk.sim.closed_loop.tasks.base import Episode, Keyframe, Layout, Outcome, SimState, Task
from equitac_sdk.sim.closed_loop.tasks.insertion import InsertionMonitor
from equitac_sdk.sim.closed_loop.tasks.parts import add_vessel, visual

TIP_DISTANCE_M = 0.15
STEM_RADIUS_M = 0.0025
VASE_INNER_RADIUS_M = 0.018
VASE_RIM_Z_M = 0.09
INSERT_DEPTH_M = 0.05      # the operator pushes the tip this far below the rim


class FlowerTask(Task):
    name = "flower"
    time_limit_s = 4.0
    hinge = HingeParams(frictionloss_nm=0.03, damping_nms_per_rad=0.004)
    tool_distance_m = TIP_DISTANCE_M
    poke_window_s = (0.4, 1.0)
    scene_fields = ("vase_x_m", "vase_y_m", "rim_z_m")
    held_objects = ("stem",)

    def add_held_object(self, body) -> None:
        L = TIP_DISTANCE_M
        body.add_geom(name="stem", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, -0.03, 0, 0, L - STEM_RADIUS_M, 0],
                      size=[STEM_RADIUS_M, 0, 0], rgba=[0.25, 0.6, 0.2, 1], mass=0.012, friction=[0.3, 0.005, 0.0001])
        visual(body, name="blossom", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.018, 0, 0], pos=[0, -0.045, 0],
               rgba=[0.9, 0.3, 0.5, 1], mass=0.004)
        body.add_site(name="tool", pos=[0, L, 0], size=[0.002, 0, 0], rgba=[0, 0, 1, 1])

    def add_fixtures(self, worldbody) -> None:
        vase = worldbody.add_body(name="vase", mocap=True, pos=[0.48, 0.1, 0.0])
        add_vessel(vase, inner_radius_m=VASE_INNER_RADIUS_M, wall_m=0.005, height_m=VASE_RIM_Z_M,
                   rgba=[0.35, 0.55, 0.75, 1], name="vase")

    def sample_layout(self, rng) -> Layout:
        v = np.array([0.48, 0.10]) + rng.uniform(-0.03, 0.03, 2)
        start = np.array([v[0], v[1], VASE_RIM_Z_M + TIP_DISTANCE_M + 0.05])
        start[:2] += rng.uniform(-0.03, 0.03, 2)
        return Layout(fixtures={"vase": np.array([v[0], v[1], 0.0])}, held_object="stem", start_tcp_m=start,
                      data={"vase_xy": v})

    def scene_observation(self, layout) -> np.ndarray:
        v = layout.data["vase_xy"]
        return np.array([v[0], v[1], VASE_RIM_Z_M])

    def plan(self, layout, start_tcp_m) -> list[Keyframe]:
        v = layout.data["vase_xy"]
        above = np.array([v[0], v[1], VASE_RIM_Z_M + TIP_DISTANCE_M + 0.03])
        down = np.array([v[0], v[1], VASE_RIM_Z_M + TIP_DISTANCE_M - INSERT_DEPTH_M])
        return [Keyframe(0.0, np.asarray(start_tcp_m, float)), Keyframe(1.0, above), Keyframe(1.3, above),
                Keyframe(2.5, down), Keyframe(3.0, down)]

    def new_episode(self, layout) -> Episode:
        return _FlowerEpisode(self, layout)


class _FlowerEpisode(Episode):
    def __init__(self, task, layout):
        super().__init__(task, layout)
        self.monitor = InsertionMonitor(ENV_DT_S)
        self.last_error = float("nan")

    def update(self, s: SimState) -> Outcome:
        tip = s.tool_points_m[-1]
        v, err = self.monitor.verdict(tip, self.layout.data["vase_xy"], VASE_RIM_Z_M, VASE_INNER_RADIUS_M,
                                      "vase" in s.held_fixture_contacts)
        self.last_error = err
        if v == "in":
            return Outcome(True, "", err)
        if v == "missed":
            return Outcome(False, "missed the vase: the stem tip went down outside the opening", err)
        if v == "jammed":
            return Outcome(False, "jammed on the vase rim", err)
        return Outcome(False, "", err)

    def timeout_reason(self) -> str:
        return f"time limit: the stem is not in the vase (tip {self.last_error * 1000:.0f} mm from its axis)"
