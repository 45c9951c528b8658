"""OpenCVTactileSensor: a UVC tactile camera (GelSight Mini, DIGIT) as timestamped RGB frames.

cv2.VideoCapture.read() blocks until the camera delivers a frame, so it runs
in the TactileSensor capture thread; a disconnect (read() returns False, or
the device raises) becomes SensorError, and a camera that stops delivering
makes read() raise SensorError after stall_timeout_s instead of hanging (a
camera that never delivers a first frame: after start_timeout_s).
"""
from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from equitac_sdk.adapters.opencv.configuration_opencv import OpenCVSensorConfig
from equitac_sdk.adapters.sensor_base import TactileSensor
from equitac_sdk.configuration import coerce_config
from equitac_sdk.errors import FrameDtypeError, FrameShapeError, SensorError

_BACKENDS = {"any": cv2.CAP_ANY, "v4l2": cv2.CAP_V4L2, "ffmpeg": cv2.CAP_FFMPEG}


def process_bgr_frame(frame_bgr: np.ndarray, config: OpenCVSensorConfig) -> np.ndarray:
    """Crop, resize and convert one OpenCV frame: (Hc, Wc, 3) uint8 BGR -> (H, W, 3) uint8 RGB.

    A new C-contiguous array; the input is not modified. Raises
    FrameShapeError / FrameDtypeError for a frame that is not 3-channel uint8
    (e.g. a camera left in a raw YUYV mode) or a crop outside the image.
    """
    if not isinstance(frame_bgr, np.ndarray) or frame_bgr.dtype != np.uint8:
        raise FrameDtypeError(f"camera frame is {getattr(frame_bgr, 'dtype', type(frame_bgr).__name__)}; "
                              "expected uint8 BGR (set CAP_PROP_CONVERT_RGB, or another fourcc)")
    if frame_bgr.ndim != 3 or frame_bgr.shape[2] != 3:
        raise FrameShapeError(f"camera frame has shape {frame_bgr.shape}; expected (H, W, 3) BGR")
    img = frame_bgr
    if config.crop_border_fraction > 0:
        h, w = img.shape[:2]
        bh, bw = int(h * config.crop_border_fraction), int(w * config.crop_border_fraction)
        img = img[bh:h - bh, bw:w - bw]
    if config.crop_px is not None:
        top, left, ch, cw = config.crop_px
        if top + ch > img.shape[0] or left + cw > img.shape[1]:
            raise FrameShapeError(f"crop_px {config.crop_px} does not fit a {img.shape[0]}x{img.shape[1]} px image; "
                                  "expected top + height <= H and left + width <= W")
        img = img[top:top + ch, left:left + cw]
    if config.output_hw_px is not None and tuple(img.shape[:2]) != tuple(config.output_hw_px):
        h, w = config.output_hw_px
        img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
    return cv2.cvtColor(img, cv2.COLOR_BGR2RGB)  # a new contiguous array


class OpenCVTactileSensor(TactileSensor):
    """GelSight Mini / DIGIT / any UVC tactile camera through OpenCV.

    config: OpenCVSensorConfig (or a dict of its fields); see its presets
    `OpenCVSensorConfig.gelsight_mini()` and `.digit()`.
    capture_factory: callable (device, api) -> an object with the
    cv2.VideoCapture methods (isOpened, read, set, get, release); default
    cv2.VideoCapture. Frames: (H, W, 3) uint8 RGB, monotonic timestamps.
    """

    config: OpenCVSensorConfig

    def __init__(self, config: OpenCVSensorConfig | dict | None = None, capture_factory=None, **kwargs):
        super().__init__(coerce_config(config, OpenCVSensorConfig), **kwargs)
        self._factory = capture_factory or cv2.VideoCapture
        self._cap: Any = None  # cv2.VideoCapture (or the factory's object) while open

    @property
    def name(self) -> str:
        return f"OpenCVTactileSensor({self.config.device!r})"

    def _open(self) -> None:
        cfg = self.config
        cap = self._factory(cfg.device, _BACKENDS[cfg.backend])
        if cap is None or not cap.isOpened():
            raise SensorError(f"cannot open tactile camera {cfg.device!r} (backend {cfg.backend}); expected a "
                              "connected UVC device index, a /dev/video path, or a readable video file")
        if cfg.fourcc is not None:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*cfg.fourcc))
        if cfg.capture_wh_px is not None:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, cfg.capture_wh_px[0])
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, cfg.capture_wh_px[1])
        if cfg.capture_fps_hz is not None:
            cap.set(cv2.CAP_PROP_FPS, cfg.capture_fps_hz)
        self._cap = cap

    def _grab(self) -> np.ndarray:
        ok, frame = self._cap.read()
        if not ok or frame is None:
            raise SensorError(f"tactile camera {self.config.device!r} delivered no frame after "
                              f"{self.frames_captured} frames: disconnected, or the recording ended")
        return process_bgr_frame(frame, self.config)

    def _close(self) -> None:
        if self._cap is not None:
            self._cap.release()
            self._cap = None
