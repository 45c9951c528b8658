"""Straw: one of two straws with different surface textures goes into the cup for its texture.

Held: a straw, "straw_ribbed" or "straw_fluted" (drawn at reset, equally
likely); the two look the same to a camera, only touch tells them apart.
The ribbed straw belongs in cup A, the fluted one in cup B. Scene
observation: (cupA_x, cupA_y, cupB_x, cupB_y, rim_z) m. Success: the tip in
the right cup (insertion test, CUP_INNER_RADIUS_M); failures: the wrong cup,
a jam on a rim, a miss. task_error: the tip's radial distance from the right
cup's axis, m.
"""
from __future__ import annotations

import mujoco
import numpy as np

from equitac_sdk.sim.closed_loop.scene import ENV_DT_S, HingeParams
from equitac_sdk.sim.closed_loop.tasks.base import Episode, Keyframe, Layout, Outcome, SimState, Task
from equitac_sdk.sim.closed_loop.tasks.insertion import InsertionMonitor
from equitac_sdk.sim.closed_loop.tasks.parts import add_vessel

TIP_DISTANCE_M = 0.13
STRAW_RADIUS_M = 0.003
CUP_INNER_RADIUS_M = 0.022
CUP_RIM_Z_M = 0.08
INSERT_DEPTH_M = 0.045
#: texture -> cup
CUP_FOR_STRAW = {"straw_ribbed": "cup_a", "straw_fluted": "cup_b"}


class StrawTask(Task):
    name = "straw"
    time_limit_s = 4.0
    hinge = HingeParams(frictionloss_nm=0.03, damping_nms_per_rad=0.004)
    tool_distance_m = TIP_DISTANCE_M
    poke_window_s = (0.4, 1.1)
    scene_fields = ("cup_a_x_m", "cup_a_y_m", "cup_b_x_m", "cup_b_y_m", "rim_z_m")
    held_objects = ("straw_ribbed", "straw_fluted")

    def add_held_object(self, body) -> None:
        L = TIP_DISTANCE_M
        body.add_geom(name="straw", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, -0.06, 0, 0, L - STRAW_RADIUS_M, 0],
                      size=[STRAW_RADIUS_M, 0, 0], rgba=[0.95, 0.95, 0.97, 1], mass=0.004,
                      friction=[0.3, 0.005, 0.0001])
        body.add_site(name="tool", pos=[0, L, 0], size=[0.002, 0, 0], rgba=[0, 0, 1, 1])

    def add_fixtures(self, worldbody) -> None:
        for name, rgba in (("cup_a", [0.85, 0.45, 0.2, 1]), ("cup_b", [0.3, 0.45, 0.8, 1])):
            cup = worldbody.add_body(name=name, mocap=True, pos=[0.47, 0.03 if name == "cup_a" else 0.17, 0.0])
            add_vessel(cup, inner_radius_m=CUP_INNER_RADIUS_M, wall_m=0.004, height_m=CUP_RIM_Z_M, rgba=rgba, name=name)

    def sample_layout(self, rng) -> Layout:
        a = np.array([0.47, 0.03]) + rng.uniform(-0.015, 0.015, 2)
        b = np.array([0.47, 0.17]) + rng.uniform(-0.015, 0.015, 2)
        held = self.held_objects[int(rng.integers(2))]
        mid = 0.5 * (a + b)
        start = np.array([mid[0], mid[1], CUP_RIM_Z_M + TIP_DISTANCE_M + 0.05])
        start[:2] += rng.uniform(-0.02, 0.02, 2)
        return Layout(fixtures={"cup_a": np.r_[a, 0.0], "cup_b": np.r_[b, 0.0]}, held_object=held,
                      start_tcp_m=start, data={"cup_a": a, "cup_b": b})

    def scene_observation(self, layout) -> np.ndarray:
        a, b = layout.data["cup_a"], layout.data["cup_b"]
        return np.array([a[0], a[1], b[0], b[1], CUP_RIM_Z_M])

    def plan(self, layout, start_tcp_m) -> list[Keyframe]:
        c = layout.data[CUP_FOR_STRAW[layout.held_object]]
        above = np.array([c[0], c[1], CUP_RIM_Z_M + TIP_DISTANCE_M + 0.03])
        down = np.array([c[0], c[1], CUP_RIM_Z_M + TIP_DISTANCE_M - INSERT_DEPTH_M])
        return [Keyframe(0.0, np.asarray(start_tcp_m, float)), Keyframe(1.1, above), Keyframe(1.35, above),
                Keyframe(2.4, down), Keyframe(2.9, down)]

    def new_episode(self, layout) -> Episode:
        return _StrawEpisode(self, layout)


class _StrawEpisode(Episode):
    def __init__(self, task, layout):
        super().__init__(task, layout)
        self.right = CUP_FOR_STRAW[layout.held_object]
        self.wrong = "cup_b" if self.right == "cup_a" else "cup_a"
        self.monitors = {c: InsertionMonitor(ENV_DT_S) for c in ("cup_a", "cup_b")}
        self.last_error = float("nan")

    def update(self, s: SimState) -> Outcome:
        tip = s.tool_points_m[-1]
        verdicts = {}
        for cup, mon in self.monitors.items():
            verdicts[cup], err = mon.verdict(tip, self.layout.data[cup], CUP_RIM_Z_M, CUP_INNER_RADIUS_M,
                                             cup in s.held_fixture_contacts)
            if cup == self.right:
                self.last_error = err
        err = self.last_error
        if verdicts[self.right] == "in":
            return Outcome(True, "", err)
        if verdicts[self.wrong] == "in":
            return Outcome(False, f"placed the {self.layout.held_object} into the wrong cup", err)
        if "jammed" in verdicts.values():
            return Outcome(False, "jammed on a cup rim", err)
        if verdicts[self.right] == "missed" and verdicts[self.wrong] == "missed":
            return Outcome(False, "missed the cups: the straw tip went down outside both", err)
        return Outcome(False, "", err)

    def timeout_reason(self) -> str:
        return f"time limit: the straw is not in its cup (tip {self.last_error * 1000:.0f} mm from its axis)"
