"""Real frames and small helpers shared by the fault tests and the fuzz suite.

Frames: the shipped default bundle's demo frames (Taxim renderings of the key
from the real GelSight calibration) and its no-contact background; the
corrector is the shipped bundle, run through onnxruntime.
"""
from __future__ import annotations

import math

import cv2
import numpy as np

from equitac_sdk import ActionChunk, TactileCorrector
from equitac_sdk.bundle import DEFAULT_BUNDLE
from equitac_sdk.geometry import se3

_DEMO = np.load(DEFAULT_BUNDLE / "demo_frames.npz")
DEMO_FRAMES = _DEMO["frames"]          # (n, 240, 320, 3) uint8 RGB
DEMO_YAWS = _DEMO["yaws_rad"]          # in-hand yaw of each frame, rad
FRAME_HW = DEMO_FRAMES.shape[1:3]
BACKGROUND = cv2.resize(cv2.imread(str(DEFAULT_BUNDLE / "background.png"))[..., ::-1],
                        (FRAME_HW[1], FRAME_HW[0]), interpolation=cv2.INTER_AREA)


class Clock:
    """A monotonic clock the test advances by hand (s)."""

    def __init__(self, t: float = 100.0):
        self.t = t

    def __call__(self) -> float:
        return self.t


class FaultyClock(Clock):
    """A Clock whose next readings can be replaced one at a time (NaN, None, a string, an earlier time, ...).

    pending: one-shot readings, consumed in order by the next calls: ("value", v) reads v, ("offset", d)
    reads t + d. Once they are used up it reads t again.
    """

    def __init__(self, t: float = 100.0):
        super().__init__(t)
        self.pending: list = []

    def peek(self):
        """The reading the next call will get, without consuming it."""
        if not self.pending:
            return self.t
        kind, v = self.pending[0]
        return v if kind == "value" else self.t + v

    def __call__(self):
        reading = self.peek()
        if self.pending:
            self.pending.pop(0)
        return reading


def base_chunk(m: int = 16, yaw_rad: float = 0.4) -> ActionChunk:
    T = se3.homogeneous(np.repeat(se3.rot_z(yaw_rad)[None], m, 0),
                        np.stack([np.linspace(0.3, 0.4, m), np.full(m, 0.1), np.full(m, 0.25)], -1))
    return ActionChunk.from_matrices(T, np.linspace(0, 1, m))


def chunk_yaw_offset_rad(result_chunk: ActionChunk, base: ActionChunk) -> np.ndarray:
    """Per step, the rotation about TCP z that turns base into result (rad); positions must match."""
    R = np.swapaxes(base.T_world_tcp[:, :3, :3], -1, -2) @ result_chunk.T_world_tcp[:, :3, :3]
    return np.arctan2(R[:, 1, 0], R[:, 0, 0])


def most_rotated_frame() -> np.ndarray:
    return DEMO_FRAMES[int(np.argmax(np.abs(DEMO_YAWS)))]


def corrector_at_alpha(clock: Clock, min_alpha_deg: float = 15.0, **overrides) -> TactileCorrector:
    """The shipped bundle's corrector after enough trusted frames that |alpha| > min_alpha_deg."""
    c = TactileCorrector.from_bundle(clock=clock, **overrides)
    frame = most_rotated_frame()
    from equitac_sdk import TactileFrame

    for _ in range(40):
        clock.t += 1 / 30
        c.correct(base_chunk(), TactileFrame(frame, clock()))
        if abs(c.alpha_rad) > math.radians(min_alpha_deg):
            return c
    raise AssertionError(f"alpha stayed at {math.degrees(c.alpha_rad):.1f} deg")
