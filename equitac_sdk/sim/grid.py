"""The sensor pixel grid in millimetres, in the sensor frame.

Sensor frame (equitac_sdk.tactile): x along +W (image columns), y up (along
-H), z out of the gel towards the camera; origin at the image centre, which
is where an in-hand yaw turns the object about. Pixel (row, col) has its
centre at

    x = (col - (W - 1) / 2) * mm_per_px,   y = ((H - 1) / 2 - row) * mm_per_px,

so the centred square crop of side min(H, W) maps pixel centres onto pixel
centres under a quarter turn (np.rot90), which is what the exact
vector-field checks rely on.
"""
from __future__ import annotations

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, field_validator
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.errors import ConfigError


class SensorGrid(EquitacConfig):
    """A regular pixel grid on the gel: shape_hw_px (H, W) and pixel pitch in mm.

    Immutable description; `coords_mm` builds the coordinates on demand.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    shape_hw_px: tuple[int, int]
    mm_per_px: float = Field(gt=0.0)

    def __init__(self, **data):
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise ConfigError(f"invalid SensorGrid: {exc}; expected shape_hw_px=(H, W) positive ints "
                              f"and mm_per_px > 0") from exc

    @field_validator("shape_hw_px")
    @classmethod
    def _positive_shape(cls, v):
        if v[0] < 2 or v[1] < 2:
            raise ValueError(f"shape_hw_px is {v}; expected at least 2x2 px")
        return v

    @property
    def height_px(self) -> int:
        return self.shape_hw_px[0]

    @property
    def width_px(self) -> int:
        return self.shape_hw_px[1]

    @property
    def size_mm(self) -> tuple[float, float]:
        """(height, width) of the imaged gel in mm."""
        return self.height_px * self.mm_per_px, self.width_px * self.mm_per_px

    @property
    def crop_side_px(self) -> int:
        """Side of the centred square crop (min(H, W)), px."""
        return min(self.shape_hw_px)

    @property
    def crop_half_side_mm(self) -> float:
        """Half the side of the centred square crop, mm: the radius of the
        largest circle about the centre that stays inside it, so an object
        whose bounding circle is smaller stays in the crop at every yaw."""
        return 0.5 * self.crop_side_px * self.mm_per_px

    def crop_slices(self) -> tuple[slice, slice]:
        """(row_slice, col_slice) of the centred square crop."""
        s = self.crop_side_px
        r0 = (self.height_px - s) // 2
        c0 = (self.width_px - s) // 2
        return slice(r0, r0 + s), slice(c0, c0 + s)

    def coords_mm(self) -> tuple[np.ndarray, np.ndarray]:
        """Pixel-centre coordinates (x_mm, y_mm), each (H, W) float64, sensor frame (y up)."""
        h, w = self.shape_hw_px
        cols = (np.arange(w, dtype=np.float64) - 0.5 * (w - 1)) * self.mm_per_px
        rows = (0.5 * (h - 1) - np.arange(h, dtype=np.float64)) * self.mm_per_px
        x, y = np.meshgrid(cols, rows, indexing="xy")
        return x, y

    def resized(self, shape_hw_px) -> "SensorGrid":
        """The same gel imaged at another resolution (the pitch scales with the width)."""
        shape_hw_px = (int(shape_hw_px[0]), int(shape_hw_px[1]))
        return SensorGrid(shape_hw_px=shape_hw_px,
                          mm_per_px=self.mm_per_px * self.width_px / shape_hw_px[1])
