"""Sensor model: what a camera delivers and how it becomes the SDK's RGB frame.

The reconstructor takes (H, W, 3) uint8 RGB frames of the gel area. A camera
may deliver a larger image (crop it, resize it) in BGR order (OpenCV / UVC
capture): the sensor model says so once, and `to_rgb` applies it, so that
calibration and runtime see exactly the same pixels.

Presets for real devices (SensorModel.gelsight_mini(), .digit(), SENSOR_PRESETS)
and check_sensor_matches_calibration(), which a reconstructor runs at load
time: a model calibrated at another aspect or pitch than the sensor is refused
(ConfigError) or, for a small pitch difference, warned about (SensorMismatchWarning).
"""
from __future__ import annotations

import warnings
from typing import Literal, Optional

import cv2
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
    output_hw_px: (H, W) the cropped image is resized to (area averaging), None = no resize.
    mm_per_px: pixel pitch on the gel of the delivered frame (after crop and resize).
    colour_order: channel order the camera delivers ("BGR" for OpenCV capture,
    cv2.imread and the taxim data packs; "RGB" for most other libraries).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(default="custom", description="Device name, e.g. 'GelSight Mini'.")
    resolution_hw_px: tuple[int, int]
    crop: Optional[CropPx] = None
    output_hw_px: Optional[tuple[int, int]] = Field(
        default=None, description="(H, W) px the cropped image is resized to; None keeps the crop's size.")
    mm_per_px: float = Field(gt=0.0, lt=10.0, description="Pitch of the delivered frame, mm/px.")
    colour_order: Literal["RGB", "BGR"] = "RGB"

    @classmethod
    def gelsight_mini(cls, colour_order: Literal["RGB", "BGR"] = "BGR") -> "SensorModel":
        """GelSight Mini at its native 3280x2464 stream -> the usual 240x320 frame, 0.0634 mm/px.

        gs_sdk crops 1/7 of each border and resizes to 320x240; that crop
        (1760x2343 px, W/H 1.3312) is not exactly 4:3. This preset keeps gs_sdk's
        crop centre and takes the nearest exact 4:3 rectangle inside it,
        1758x2344 px at (top 353, left 468), so the resize to 240x320 is
        isotropic (7.325x) and the frame has the calibration's aspect exactly.
        0.0634 mm/px is the authors' value (their sensor.yaml `ppmm`, mm per px).
        """
        return cls(name="GelSight Mini", resolution_hw_px=(2464, 3280),
                   crop=CropPx(top_px=353, left_px=468, height_px=1758, width_px=2344),
                   output_hw_px=(240, 320), mm_per_px=0.0634, colour_order=colour_order)

    @classmethod
    def gelsight_mini_processed(cls, colour_order: Literal["RGB", "BGR"] = "BGR") -> "SensorModel":
        """GelSight Mini frames already processed to 240x320 (gs_sdk's camera stream, recordings), 0.0634 mm/px."""
        return cls(name="GelSight Mini", resolution_hw_px=(240, 320), mm_per_px=0.0634, colour_order=colour_order)

    @classmethod
    def digit(cls, colour_order: Literal["RGB", "BGR"] = "BGR") -> "SensorModel":
        """DIGIT: QVGA 240x320 frames as delivered, no crop.

        mm_per_px 0.0595 is nominal (the 19.05 mm wide sensing field over 320 px);
        measure your unit (press a caliper) and override it.
        """
        return cls(name="DIGIT", resolution_hw_px=(240, 320), mm_per_px=0.0595, colour_order=colour_order)

    @model_validator(mode="after")
    def _check(self):
        h, w = self.resolution_hw_px
        if h <= 0 or w <= 0:
            raise ValueError(f"resolution_hw_px {self.resolution_hw_px} must be positive")
        c = self.crop
        if c is not None and (c.top_px + c.height_px > h or c.left_px + c.width_px > w):
            raise ValueError(f"crop {c} does not fit in a {h}x{w} px image")
        if self.output_hw_px is not None and min(self.output_hw_px) <= 0:
            raise ValueError(f"output_hw_px {self.output_hw_px} must be positive")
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
        """(H, W) of the frame after cropping and resizing: the size the reconstructor sees."""
        if self.output_hw_px is not None:
            return (self.output_hw_px[0], self.output_hw_px[1])
        if self.crop is None:
            return (self.resolution_hw_px[0], self.resolution_hw_px[1])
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
        if self.output_hw_px is not None and tuple(img.shape[:2]) != tuple(self.output_hw_px):
            oh, ow = self.output_hw_px
            img = cv2.resize(np.ascontiguousarray(img), (ow, oh), interpolation=cv2.INTER_AREA)
        if self.colour_order == "BGR":
            img = img[..., ::-1]
        return np.array(img, order="C", copy=True)


#: name -> factory of the presets (used by the CLI's --sensor-preset)
SENSOR_PRESETS = {
    "gelsight_mini": SensorModel.gelsight_mini,
    "gelsight_mini_processed": SensorModel.gelsight_mini_processed,
    "digit": SensorModel.digit,
}


class SensorMismatchWarning(UserWarning):
    """A model's calibration pitch differs a little from the sensor's (within the error tolerance)."""


def check_sensor_matches_calibration(sensor: SensorModel, calibration_hw_px, calibration_mm_per_px: float, *,
                                     warn_rel: float = 0.01, error_rel: float = 0.05) -> float:
    """Check a sensor's frames against a calibration; return the relative pitch difference.

    ConfigError when the sensor's frame aspect differs from the calibration's
    (another crop or camera mode) or its pitch differs by more than error_rel;
    SensorMismatchWarning above warn_rel. The pitch compared is the
    calibration's at the sensor's frame size (reconstruction.resolution).
    """
    hw = tuple(int(v) for v in sensor.frame_hw_px)
    hc, wc = (int(v) for v in calibration_hw_px)
    if hw[0] * wc != hw[1] * hc:
        raise ConfigError(f"sensor {sensor.name!r} delivers {hw[0]}x{hw[1]} px frames (W/H {hw[1] / hw[0]:.4f}); the "
                          f"model was calibrated at {hc}x{wc} px (W/H {wc / hc:.4f}): expected the same aspect "
                          "(set the sensor's crop / output_hw_px)")
    expected = float(calibration_mm_per_px) * wc / hw[1]
    rel = abs(sensor.mm_per_px - expected) / expected
    if rel > error_rel:
        raise ConfigError(f"sensor {sensor.name!r} has {sensor.mm_per_px:.5f} mm/px at {hw[0]}x{hw[1]} px; the model "
                          f"was calibrated at {expected:.5f} mm/px there ({rel:.1%} off > {error_rel:.0%}): expected "
                          "the sensor the model was calibrated on")
    if rel > warn_rel:
        warnings.warn(f"sensor {sensor.name!r} pitch {sensor.mm_per_px:.5f} mm/px differs from the calibration's "
                      f"{expected:.5f} mm/px by {rel:.1%}", SensorMismatchWarning, stacklevel=2)
    return rel
