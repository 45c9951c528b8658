"""Draw: a brush held by its handle draws a rectangle on paper.

Held: the brush (tactile object "brush"), tip TIP_DISTANCE_M below the TCP.
Scene observation: (rect_cx, rect_cy, paper_z) m. Success: the tip's contact
path (tip within CONTACT_HEIGHT_M of the paper: the bristles' reach) covers at
least COVERAGE_FOR_SUCCESS of the rectangle's perimeter within
PATH_TOLERANCE_M, while at most OFF_PATH_FRACTION_MAX of the drawn path lies
farther than PATH_TOLERANCE_M from it. task_error: the perimeter fraction not
yet covered (0..1).
"""
from __future__ import annotations

import mujoco
import numpy as np

from equitac_sdk.sim.closed_loop.scene import HingeParams
import dataclasses

from equitac_sdk.sim.closed_loop.tasks.base import (Episode, Keyframe, Layout, Outcome, SimState, Task,
                                                    grasp_offset_world_m)
from equitac_sdk.sim.closed_loop.tasks.parts import visual

TIP_DISTANCE_M = 0.10
RECT_SIZE_M = (0.04, 0.06)             # (along world x, along world y)
PAPER_TOP_Z_M = 0.001
CONTACT_HEIGHT_M = 0.002
PATH_TOLERANCE_M = 0.006              # a brush line is several mm wide
COVERAGE_FOR_SUCCESS = 0.9
OFF_PATH_FRACTION_MAX = 0.15
MIN_POINTS_FOR_OFF_PATH_TEST = 30
PRESS_M = 0.0                          # the operator aims the tip at the paper surface (the bristles give)
SPEED_M_S = 0.08


def rectangle_corners(cx: float, cy: float) -> np.ndarray:
    """(5, 2) closed corner path of the rectangle, m, world xy (counter-clockwise from the -x, -y corner)."""
    hx, hy = 0.5 * RECT_SIZE_M[0], 0.5 * RECT_SIZE_M[1]
    return np.array([[cx - hx, cy - hy], [cx - hx, cy + hy], [cx + hx, cy + hy], [cx + hx, cy - hy],
                     [cx - hx, cy - hy]])


def perimeter_samples(corners: np.ndarray, spacing_m: float = 0.002) -> np.ndarray:
    """(n, 2) points along the closed corner path every spacing_m."""
    pts = []
    for a, b in zip(corners[:-1], corners[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / spacing_m)))
        pts.append(a + (b - a) * (np.arange(n)[:, None] / n))
    return np.concatenate(pts)


def distance_to_path(points: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(n,) distance (m) of xy points to the closed polyline."""
    d = np.full(len(points), np.inf)
    for a, b in zip(corners[:-1], corners[1:]):
        ab = b - a
        s = np.clip(((points - a) @ ab) / (ab @ ab), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(points - (a + s[:, None] * ab), axis=1))
    return d


class DrawTask(Task):
    name = "draw"
    time_limit_s = 5.0
    # a firm grip: the bristles' drag on the paper (friction x normal force x tip distance) must not turn it
    hinge = HingeParams(frictionloss_nm=0.15, damping_nms_per_rad=0.01)
    tool_distance_m = TIP_DISTANCE_M
    poke_window_s = (0.9, 1.8)
    scene_fields = ("rect_cx_m", "rect_cy_m", "paper_z_m")
    held_objects = ("brush",)

    def add_held_object(self, body) -> None:
        L = TIP_DISTANCE_M
        body.add_geom(name="brush_handle", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, -0.05, 0, 0, L - 0.022, 0],
                      size=[0.004, 0, 0], rgba=[0.75, 0.2, 0.15, 1], mass=0.015)
        body.add_geom(name="brush_ferrule", type=mujoco.mjtGeom.mjGEOM_CYLINDER, fromto=[0, L - 0.024, 0, 0, L - 0.012, 0],
                      size=[0.0045, 0, 0], rgba=[0.8, 0.8, 0.82, 1], mass=0.004)
        body.add_geom(name="brush_tip", type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=[0, L - 0.012, 0, 0, L - 0.003, 0],
                      size=[0.003, 0, 0], rgba=[0.1, 0.1, 0.1, 1], mass=0.001, friction=[0.1, 0.005, 0.0001],
                      solref=[0.02, 1.0])
        body.add_site(name="tool", pos=[0, L, 0], size=[0.002, 0, 0], rgba=[0, 0, 1, 1])

    def add_fixtures(self, worldbody) -> None:
        paper = worldbody.add_body(name="paper", mocap=True, pos=[0.48, 0.1, 0.0])
        paper.add_geom(name="paper_sheet", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.07, 0.09, 0.0005],
                       pos=[0, 0, 0.0005], rgba=[0.97, 0.97, 0.95, 1], contype=1, conaffinity=2,
                       friction=[0.1, 0.005, 0.0001], solref=[0.02, 1.0])
        hx, hy = 0.5 * RECT_SIZE_M[0], 0.5 * RECT_SIZE_M[1]
        for k, (px, py, sx, sy) in enumerate(((-hx, 0, 0.0006, hy), (hx, 0, 0.0006, hy),
                                              (0, -hy, hx, 0.0006), (0, hy, hx, 0.0006))):
            visual(paper, name=f"target_line{k}", type=mujoco.mjtGeom.mjGEOM_BOX, size=[sx, sy, 0.0002],
                   pos=[px, py, 0.0011], rgba=[0.2, 0.5, 0.9, 1])

    def sample_layout(self, rng) -> Layout:
        c = np.array([0.48, 0.10]) + rng.uniform(-0.02, 0.02, 2)
        corner0 = rectangle_corners(*c)[0]
        start = np.array([corner0[0], corner0[1], PAPER_TOP_Z_M + TIP_DISTANCE_M + 0.04])
        start[:2] += rng.uniform(-0.015, 0.015, 2)
        return Layout(fixtures={"paper": np.array([c[0], c[1], 0.0])}, held_object="brush", start_tcp_m=start,
                      data={"center": c})

    def scene_observation(self, layout) -> np.ndarray:
        c = layout.data["center"]
        return np.array([c[0], c[1], PAPER_TOP_Z_M])

    def plan(self, layout, start_tcp_m) -> list[Keyframe]:
        corners = rectangle_corners(*layout.data["center"])
        z_draw = PAPER_TOP_Z_M + TIP_DISTANCE_M - PRESS_M
        z_hover = z_draw + 0.03
        kf = [Keyframe(0.0, np.asarray(start_tcp_m, float))]
        kf.append(Keyframe(0.5, np.array([corners[0, 0], corners[0, 1], z_hover])))
        kf.append(Keyframe(0.9, np.array([corners[0, 0], corners[0, 1], z_draw])))
        t = 0.9
        for a, b in zip(corners[:-1], corners[1:]):
            t += float(np.linalg.norm(b - a)) / SPEED_M_S
            kf.append(Keyframe(t, np.array([b[0], b[1], z_draw])))
        # a short overlap past the first corner closes the line, then lift
        kf.append(Keyframe(t + 0.15, np.array([corners[0, 0], corners[0, 1] + 0.01, z_draw])))
        kf.append(Keyframe(t + 0.6, np.array([corners[0, 0], corners[0, 1] + 0.01, z_hover])))
        return kf

    def new_episode(self, layout) -> Episode:
        return _DrawEpisode(self, layout)


class _DrawEpisode(Episode):
    def __init__(self, task, layout):
        super().__init__(task, layout)
        self.corners = rectangle_corners(*layout.data["center"])
        self.samples = perimeter_samples(self.corners)
        self.covered = np.zeros(len(self.samples), bool)
        self.n_drawn = 0
        self.n_off = 0

    def update(self, s: SimState) -> Outcome:
        tips = s.tool_points_m
        drawn = tips[tips[:, 2] <= PAPER_TOP_Z_M + CONTACT_HEIGHT_M]
        if len(drawn):
            xy = drawn[:, :2]
            self.n_drawn += len(xy)
            self.n_off += int(np.sum(distance_to_path(xy, self.corners) > PATH_TOLERANCE_M))
            d = np.linalg.norm(self.samples[:, None, :] - xy[None, :, :], axis=-1).min(axis=1)
            self.covered |= d <= PATH_TOLERANCE_M
        coverage = float(self.covered.mean())
        err = 1.0 - coverage
        if self.n_drawn >= MIN_POINTS_FOR_OFF_PATH_TEST and self.n_off > OFF_PATH_FRACTION_MAX * self.n_drawn:
            return Outcome(False, f"drew off the rectangle ({self.n_off}/{self.n_drawn} path points "
                                  f"> {PATH_TOLERANCE_M * 1000:.0f} mm away)", err)
        if coverage >= COVERAGE_FOR_SUCCESS:
            return Outcome(True, "", err)
        return Outcome(False, "", err)

    def timeout_reason(self) -> str:
        cov = float(self.covered.mean())
        if self.n_drawn == 0:
            return "time limit: the brush never reached the paper"
        return f"time limit: {cov:.0%} of the rectangle drawn (need {COVERAGE_FOR_SUCCESS:.0%})"


#: Draw off-centre: the brush held 4 mm off the pad centre, across its handle (TCP x)
OFF_CENTRE_GRASP_M = (0.004, 0.0)


class DrawOffCentreTask(DrawTask):
    """Draw with the brush grasped OFF_CENTRE_GRASP_M off the pad centre (issue 23): its in-hand turn pivots
    about the grasp, not the TCP, so a turn by theta also moves the brush by (I - R(theta)) p on the pad; the
    operator's plan puts the tip on the same path (the TCP moved by -p)."""

    name = "draw_off_centre"
    grasp_offset_m = OFF_CENTRE_GRASP_M

    def sample_layout(self, rng) -> Layout:
        layout = super().sample_layout(rng)
        return dataclasses.replace(layout, start_tcp_m=layout.start_tcp_m - grasp_offset_world_m(self))

    def plan(self, layout, start_tcp_m) -> list[Keyframe]:
        centred = super().plan(layout, np.asarray(start_tcp_m, float) + grasp_offset_world_m(self))
        return [Keyframe(k.t_s, k.position_m - grasp_offset_world_m(self, k.phi_rad), k.phi_rad) for k in centred]
