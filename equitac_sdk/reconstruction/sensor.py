"""Sensor model: what a camera delivers and how it becomes the SDK's RGB frame.

The reconstructor takes (H, W, 3) uint8 RGB frames of the gel area. A camera
may deliver a larger image (crop it) in BGR order (OpenCV / UVC capture): the
sensor model says so once, and `to_rgb` applies it, so that calibration and
runtime see exactly the same pixels.
"""
from __future__ import annotations

from typing import Literal, Optional

import numpy as np
from pydantic import ConfigDict, Field, model_validator
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.errors import ConfigError, FrameShapeError
from equitac_sdk.tactile import check_rgb_image


class CropPx(EquitacConfig):
    """A rectangle of the camera image, in px (top-left corner and size)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    top_px: int = Field(ge=0)
    left_px: int = Field(ge=0)
    height_px: int = Field(gt=0)
    width_px: int = Field(gt=0)


class SensorModel(EquitacConfig):
    """A vision-based tactile sensor as the camera delivers it.

    resolution_hw_px: (H, W) of the camera image before cropping.
    crop: the gel area inside it (None: the whole image).
    mm_per_px: pixel pitch on the gel of the cropped image at this resolution.
    colour_order: channel order the camera delivers ("BGR" for OpenCV capture,
    cv2.imread and the taxim data packs; "RGB" for most other libraries).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    resolution_hw_px: tuple[int, int]
    crop: Optional[CropPx] = None
    mm_per_px: float = Field(gt=0.0, lt=10.0)
    colour_order: Literal["RGB", "BGR"] = "RGB"

    @model_validator(mode="after")
    def _check(self):
        h, w = self.resolution_hw_px
        if h <= 0 or w <= 0:
            raise ValueError(f"resolution_hw_px {self.resolution_hw_px} must be positive")
        c = self.crop
        if c is not None and (c.top_px + c.height_px > h or c.left_px + c.width_px > w):
            raise ValueError(f"crop {c} does not fit in a {h}x{w} px image")
        return self

    @classmethod
    def from_json_file(cls, path) -> "SensorModel":
        """Read a sensor model from a JSON file (ConfigError if invalid)."""
        from pathlib import Path

        try:
            return cls.model_validate_json(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise ConfigError(f"sensor model {path} is unusable ({exc}); expected a JSON SensorModel") from exc

    @property
    def frame_hw_px(self) -> tuple[int, int]:
        """(H, W) of the frame after cropping: the size the reconstructor sees."""
        if self.crop is None:
            return tuple(self.resolution_hw_px)
        return (self.crop.height_px, self.crop.width_px)

    def to_rgb(self, camera_image: np.ndarray) -> np.ndarray:
        """Camera image -> cropped RGB frame, (H, W, 3) uint8, a new contiguous array.

        Raises FrameShapeError when the image is not resolution_hw_px, so a
        camera set to another mode is caught here rather than as wrong normals.
        """
        img = check_rgb_image(camera_image, name="camera image")
        if tuple(img.shape[:2]) != tuple(self.resolution_hw_px):
            raise FrameShapeError(
                f"camera image is {img.shape[0]}x{img.shape[1]} px; this sensor model expects "
                f"{self.resolution_hw_px[0]}x{self.resolution_hw_px[1]} px"
            )
        if self.crop is not None:
            c = self.crop
            img = img[c.top_px:c.top_px + c.height_px, c.left_px:c.left_px + c.width_px]
        if self.colour_order == "BGR":
            img = img[..., ::-1]
        return np.array(img, order="C", copy=True)
