"""TaximSimSensorConfig: which object the simulated sensor touches, at what rate and resolution."""
from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from equitac_sdk.adapters.sensor_base import SensorConfig


class TaximSimSensorConfig(SensorConfig):
    """A Taxim-simulated tactile sensor with the real GelSight calibration (equitac_sdk.sim).

    object_name: a name in equitac_sdk.sim.OBJECTS (default "key", the demo object).
    calib: taxim calibration, "gelsight" (480x640 source) or "gelsight_mini".
    out_hw_px: (H, W) of the frames; render_hw_px: (H, W) Taxim renders at
        (None: the calibration's full resolution; lower is faster).
    rate_hz: frames per second served (a simulated 60 Hz sensor by default).
    yaw_grid_rad: in-hand yaws are rounded to this grid, and each grid yaw is
        rendered once and cached (Taxim takes tens of ms a frame on a CPU, more
        than a 60 Hz period). 0 renders every requested yaw exactly.
    initial_yaw_rad: in-hand yaw of the object (CCW about sensor +z) at start.
    offset_mm: (x, y) of the object centre in the sensor frame, mm.
    press_depth_mm: how far the object is pressed into the gel, mm (the grip
        force); unset, the object's reference press (its spec's press_depth_mm).
    noise_std: Gaussian sensor noise (0..255 levels), a different noise field on
        every frame (from a bank drawn once), as a real camera's; must be > 0
        unless max_identical_frames = 0.
    seed: seed of the noise generator (reproducible runs).
    """

    object_name: str = "key"
    calib: Literal["gelsight", "gelsight_mini"] = "gelsight"
    out_hw_px: tuple[int, int] = (240, 320)
    render_hw_px: tuple[int, int] | None = (240, 320)
    rate_hz: float = Field(default=60.0, gt=0.0)
    yaw_grid_rad: float = Field(default=math.radians(2.0), ge=0.0)
    initial_yaw_rad: float = Field(default=0.0, allow_inf_nan=False)
    offset_mm: tuple[float, float] = (0.0, 0.0)
    press_depth_mm: float | None = Field(default=None, gt=0.0, allow_inf_nan=False)
    noise_std: float = Field(default=1.5, ge=0.0)
    seed: int = 0
