"""Fixture parts shared by the tasks: an open vessel built from wall boxes.

MuJoCo has no hollow primitive; a ring of n boxes approximates a tube wall,
so a stem or straw can go inside and hits the rim when it is off.
"""
from __future__ import annotations

import math

import mujoco

from equitac_sdk.sim.closed_loop.scene import FIXTURE_CONTYPE, HELD_CONTYPE


def add_vessel(body, *, inner_radius_m: float, wall_m: float, height_m: float, rgba, n_walls: int = 20,
               name: str = "vessel") -> None:
    """Open-topped vessel on the body origin (its floor at z = 0, rim at z = height_m)."""
    r = inner_radius_m + 0.5 * wall_m
    half_chord = r * math.tan(math.pi / n_walls) + 0.5 * wall_m
    for k in range(n_walls):
        a = 2 * math.pi * k / n_walls
        body.add_geom(name=f"{name}_wall{k}", type=mujoco.mjtGeom.mjGEOM_BOX,
                      size=[0.5 * wall_m, half_chord, 0.5 * height_m],
                      pos=[r * math.cos(a), r * math.sin(a), 0.5 * height_m],
                      quat=[math.cos(0.5 * a), 0, 0, math.sin(0.5 * a)], rgba=rgba,
                      contype=FIXTURE_CONTYPE, conaffinity=HELD_CONTYPE, friction=[0.3, 0.005, 0.0001])
    body.add_geom(name=f"{name}_floor", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[inner_radius_m + wall_m, 0.002, 0], pos=[0, 0, 0.002], rgba=rgba,
                  contype=FIXTURE_CONTYPE, conaffinity=HELD_CONTYPE)


def visual(body, **kw) -> None:
    """A geom that is seen but never touched."""
    body.add_geom(contype=0, conaffinity=0, **kw)
