"""OpenCVSensorConfig: device, capture mode, crop and output size of a UVC tactile camera."""
from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from equitac_sdk.adapters.sensor_base import SensorConfig


class OpenCVSensorConfig(SensorConfig):
    """A UVC tactile camera read with cv2.VideoCapture.

    device: camera index (0, 1, ...), a device path ("/dev/video2"), or a
        video file (a recording; OpenCV reads it the same way).
    backend: OpenCV capture API ("any", "v4l2" on Linux, "ffmpeg" for files).
    capture_wh_px: (W, H) mode to request from the camera, or None to keep its default.
    capture_fps_hz: frame rate to request, or None. fourcc: e.g. "MJPG", or None.
    crop_border_fraction: cut this fraction of the height / width from every
        border before resizing (GelSight Mini: 1/7, the dark rim of its lens).
    crop_px: (top, left, height, width) in px of the captured image, applied
        after the border crop, or None.
    output_hw_px: (H, W) of the delivered frames, or None for the cropped size.
        The normal reconstructor was calibrated at one size: match it.
    Frames are converted BGR -> RGB (OpenCV delivers BGR).
    """

    device: int | str = 0
    backend: Literal["any", "v4l2", "ffmpeg"] = "any"
    capture_wh_px: tuple[int, int] | None = None
    capture_fps_hz: float | None = Field(default=None, gt=0.0)
    fourcc: str | None = Field(default=None, min_length=4, max_length=4)
    crop_border_fraction: float = Field(default=0.0, ge=0.0, lt=0.5)
    crop_px: tuple[int, int, int, int] | None = None
    output_hw_px: tuple[int, int] | None = None

    @model_validator(mode="after")
    def _check_sizes(self):
        for name in ("capture_wh_px", "output_hw_px"):
            v = getattr(self, name)
            if v is not None and min(v) < 1:
                raise ValueError(f"{name} = {v}; expected positive sizes in px")
        if self.crop_px is not None:
            top, left, h, w = self.crop_px
            if top < 0 or left < 0 or h < 1 or w < 1:
                raise ValueError(f"crop_px = {self.crop_px}; expected (top >= 0, left >= 0, height >= 1, width >= 1) px")
        return self

    @classmethod
    def gelsight_mini(cls, device: int | str = 0, **overrides) -> "OpenCVSensorConfig":
        """GelSight Mini: camera default mode, 1/7 border crop, 240x320 output (0.0634 mm/px).

        The crop and the output size are the usual processing of the Mini's
        stream; the camera mode is left at its default. Check yours with
        `v4l2-ctl -d /dev/videoN --list-formats-ext`.
        """
        values: dict[str, Any] = dict(device=device, crop_border_fraction=1.0 / 7.0, output_hw_px=(240, 320))
        values.update(overrides)
        return cls(**values)

    @classmethod
    def digit(cls, device: int | str = 0, **overrides) -> "OpenCVSensorConfig":
        """DIGIT: QVGA 320x240 at 60 Hz requested, no crop, frames as delivered (240x320).

        Nominal DIGIT streaming mode; some units only offer 30 Hz at this size.
        """
        values: dict[str, Any] = dict(device=device, capture_wh_px=(320, 240), capture_fps_hz=60.0)
        values.update(overrides)
        return cls(**values)
