"""ReplaySensorConfig: which recording to replay, how fast, and in which colour order it is stored."""
from __future__ import annotations

from typing import Literal

from pydantic import Field

from equitac_sdk.adapters.sensor_base import SensorConfig


class ReplaySensorConfig(SensorConfig):
    """Recorded frames served like a live camera.

    path: a folder of images (.png/.jpg/.bmp, replayed in name order), a video
        file (.mp4/.avi/.mkv), or an .npz / .npy file of (N, H, W, 3) uint8 arrays.
    array_key: the .npz entry holding the frames (e.g. "imgs" in taxim's
        GelSight calibration dataPack.npz).
    array_color_order: colour order of .npz / .npy arrays. Images and videos
        are decoded by OpenCV and are BGR by definition. Recordings made with
        OpenCV (like taxim's dataPack.npz) are "bgr".
    rate_hz: frames per second to serve (sleeps between frames).
    loop: start over at the end; if False the end is a SensorError ("replay ended").
    output_hw_px: (H, W) to resize every frame to, or None.
    Frames are stamped with the monotonic time they are served at.
    """

    path: str
    array_key: str = "imgs"
    array_color_order: Literal["bgr", "rgb"] = "bgr"
    rate_hz: float = Field(default=30.0, gt=0.0)
    loop: bool = True
    output_hw_px: tuple[int, int] | None = None
