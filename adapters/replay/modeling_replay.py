"""ReplayTactileSensor: recorded frames served at a fixed rate, with the live-camera contract.

Frames are decoded when served (folders, videos) or held in memory (arrays),
converted to RGB and stamped with the monotonic time they are served at.
A frame file that cannot be read, a video that cannot be decoded, or the end
of a non-looping recording is a SensorError, never a repeated old frame.
"""
from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from equitac_sdk.adapters.replay.configuration_replay import ReplaySensorConfig
from equitac_sdk.adapters.sensor_base import TactileSensor
from equitac_sdk.configuration import coerce_config
from equitac_sdk.errors import ConfigError, SensorError
from equitac_sdk.tactile import check_rgb_image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
VIDEO_SUFFIXES = (".mp4", ".avi", ".mkv", ".mov")


def write_frame_folder(frames_rgb, folder, prefix: str = "frame") -> list[Path]:
    """Write (N, H, W, 3) uint8 RGB frames as lossless PNGs (BGR on disk, as OpenCV stores them).

    Returns the paths in replay order. Used to make replay folders from real
    recordings; the frames are not modified.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for i, rgb in enumerate(frames_rgb):
        check_rgb_image(rgb, name=f"frame {i}")
        p = folder / f"{prefix}_{i:05d}.png"
        if not cv2.imwrite(str(p), cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)):
            raise SensorError(f"could not write {p}; expected a writable folder")
        paths.append(p)
    return paths


class ReplayTactileSensor(TactileSensor):
    """Replays a folder, video or array file as a TactileSensor (see ReplaySensorConfig)."""

    config: ReplaySensorConfig

    def __init__(self, config: ReplaySensorConfig | dict, **kwargs):
        super().__init__(coerce_config(config, ReplaySensorConfig), **kwargs)
        self._kind: str | None = None
        self._items: Any = None      # image paths, or the (N, H, W, 3) array
        self._video: Any = None      # cv2.VideoCapture while a video plays
        self._index = 0
        self._next_due_s: float | None = None

    @property
    def name(self) -> str:
        return f"ReplayTactileSensor({Path(self.config.path).name!r})"

    @property
    def n_frames(self) -> int | None:
        """Frames in the recording (None for videos until read through)."""
        return None if self._kind == "video" or self._items is None else len(self._items)

    def _open(self) -> None:
        cfg = self.config
        path = Path(cfg.path)
        if path.is_dir():
            items = sorted(p for p in path.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
            if not items:
                raise SensorError(f"replay folder {path} has no images; expected files ending in {IMAGE_SUFFIXES}")
            self._kind, self._items = "folder", items
        elif path.suffix.lower() in (".npz", ".npy"):
            if not path.is_file():
                raise SensorError(f"replay file {path} does not exist")
            data = np.load(path)
            if path.suffix.lower() == ".npz":
                if cfg.array_key not in data.files:
                    raise ConfigError(f"{path} has no array {cfg.array_key!r}; expected one of {data.files}")
                data = data[cfg.array_key]
            arr = np.asarray(data)
            if arr.ndim != 4 or arr.shape[-1] != 3 or arr.dtype != np.uint8 or len(arr) == 0:
                raise SensorError(f"{path} holds {arr.shape} {arr.dtype}; expected (N, H, W, 3) uint8 frames, N >= 1")
            self._kind, self._items = "array", arr
        elif path.suffix.lower() in VIDEO_SUFFIXES:
            self._kind = "video"
            self._open_video()
        else:
            raise SensorError(f"cannot replay {path}: expected a folder of images, a video {VIDEO_SUFFIXES} "
                              "or an .npz / .npy array file")
        self._index = 0
        self._next_due_s = None

    def _open_video(self) -> None:
        cap = cv2.VideoCapture(str(self.config.path))
        if not cap.isOpened():
            raise SensorError(f"cannot open video {self.config.path}; expected a file OpenCV can decode")
        self._video = cap

    def _next_bgr_or_rgb(self):
        """(image, is_rgb) of the next frame, or None at the end of the recording."""
        if self._kind == "video":
            ok, frame = self._video.read()
            if not ok:
                if not self.config.loop or self._index == 0:
                    return None
                self._video.release()
                self._open_video()
                self._index = 0
                ok, frame = self._video.read()
                if not ok:
                    return None
            self._index += 1
            return frame, False
        if self._index >= len(self._items):
            if not self.config.loop:
                return None
            self._index = 0
        item = self._items[self._index]
        self._index += 1
        if self._kind == "array":
            return np.array(item, copy=True), self.config.array_color_order == "rgb"
        img = cv2.imread(str(item), cv2.IMREAD_COLOR)
        if img is None:
            raise SensorError(f"cannot read replay frame {item}: the file vanished or is corrupt")
        return img, False

    def _grab(self) -> np.ndarray:
        period = 1.0 / self.config.rate_hz
        now = time.monotonic()
        if self._next_due_s is None:
            self._next_due_s = now
        wait = self._next_due_s - now
        if wait > 0:
            time.sleep(wait)
        self._next_due_s = max(self._next_due_s + period, time.monotonic() - period)
        got = self._next_bgr_or_rgb()
        if got is None:
            raise SensorError(f"replay of {self.config.path} ended after {self.frames_captured} frames "
                              "(loop=False); expected more frames")
        img, is_rgb = got
        if self.config.output_hw_px is not None and tuple(img.shape[:2]) != tuple(self.config.output_hw_px):
            h, w = self.config.output_hw_px
            img = cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)
        return np.ascontiguousarray(img if is_rgb else cv2.cvtColor(img, cv2.COLOR_BGR2RGB))

    def _close(self) -> None:
        if self._video is not None:
            self._video.release()
            self._video = None
