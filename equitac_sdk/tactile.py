"""Tactile data that crosses stage boundaries: raw frames and normal maps.

Colour order: the SDK takes RGB. OpenCV cameras deliver BGR; the sensor
adapters convert (`cv2.cvtColor(img, cv2.COLOR_BGR2RGB)`), and
`TactileFrame.from_bgr` does it for hand-written capture code.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from equitac_sdk.errors import FrameDtypeError, FrameShapeError, InputError, NonFiniteError, value_repr


MIN_FRAME_PX = 16  # smaller frames cannot hold a contact the estimator could read


def check_rgb_image(image: object, expected_hw: tuple[int, int] | None = None, name: str = "tactile frame",
                    min_px: int = 1) -> np.ndarray:
    """Validate an (H, W, 3) uint8 RGB image; return it as an ndarray (no copy).

    expected_hw: (H, W) in px the consumer was calibrated for, or None.
    min_px: smallest side accepted; tactile frames entering the corrector use
    MIN_FRAME_PX (FrameShapeError below it).
    """
    if not isinstance(image, np.ndarray):
        raise FrameDtypeError(f"{name} is a {type(image).__name__}; expected a numpy.ndarray (H, W, 3) uint8")
    if image.ndim != 3 or image.shape[2] != 3:
        raise FrameShapeError(f"{name} has shape {image.shape}; expected (H, W, 3) RGB")
    if image.dtype != np.uint8:
        raise FrameDtypeError(f"{name} has dtype {image.dtype}; expected uint8 (0..255 RGB)")
    if min(image.shape[:2]) < min_px:
        raise FrameShapeError(f"{name} is {image.shape[0]}x{image.shape[1]} px; expected at least "
                              f"{min_px} px on each side (a tactile frame, e.g. 240x320)")
    if expected_hw is not None and tuple(image.shape[:2]) != tuple(expected_hw):
        raise FrameShapeError(
            f"{name} is {image.shape[0]}x{image.shape[1]} px; expected "
            f"{expected_hw[0]}x{expected_hw[1]} px (the size the model was calibrated for)"
        )
    return image


@dataclass(frozen=True)
class TactileFrame:
    """One tactile image with the time it was captured.

    image: (H, W, 3) uint8, RGB. timestamp_s: time.monotonic() seconds at capture
    (the same clock the corrector uses to reject stale frames).
    """

    image: np.ndarray
    timestamp_s: float = field(default_factory=time.monotonic)

    def __post_init__(self) -> None:
        check_rgb_image(self.image, min_px=MIN_FRAME_PX)
        if isinstance(self.timestamp_s, bool) or not isinstance(self.timestamp_s, (int, float, np.floating, np.integer)):
            raise InputError(f"timestamp_s is a {type(self.timestamp_s).__name__}; expected time.monotonic() seconds "
                             "(a number)")
        try:
            stamp = float(self.timestamp_s)
        except OverflowError:
            stamp = float("inf")
        if not np.isfinite(stamp):
            raise NonFiniteError(f"timestamp_s is {value_repr(self.timestamp_s, 20)}; expected a finite time.monotonic() "
                                 "value")
        object.__setattr__(self, "timestamp_s", stamp)

    @classmethod
    def from_bgr(cls, image_bgr: np.ndarray, timestamp_s: float | None = None) -> "TactileFrame":
        """Build from an OpenCV (BGR) image; the stored image is RGB. timestamp_s: as for the constructor, None: now."""
        check_rgb_image(image_bgr, name="BGR frame")
        rgb = np.ascontiguousarray(image_bgr[..., ::-1])
        return cls(rgb, time.monotonic() if timestamp_s is None else timestamp_s)  # __post_init__ checks the stamp


@dataclass(frozen=True)
class NormalMap:
    """Per-pixel unit surface normals in the sensor frame.

    normals: (H, W, 3) float32, (nx, ny, nz) with x along +W (image columns),
    y up (along -H) and z out of the gel towards the camera; a flat gel is
    (0, 0, 1). This y-up handedness is the one escnn's vector fields use, so
    the channels feed the equivariant network without a sign flip. A numpy
    array of real numbers (FrameDtypeError for a list, complex, object or strings).
    contact_mask: (H, W) bool, pixels in contact. mm_per_px: pixel pitch.
    flat_outside_contact: True promises that every normal outside contact_mask
    is exactly (0, 0, 1) (what the ONNX reconstructor returns with the contact
    config's flatten_outside), so consumers may work on the contact's bounding
    box only; False (the default) promises nothing. A map built with True is
    checked here (InputError if the promise does not hold); the reconstructor,
    which keeps it by construction, uses `flat_outside` and skips the check.
    """

    normals: np.ndarray
    contact_mask: np.ndarray
    mm_per_px: float
    flat_outside_contact: bool = False

    def __post_init__(self) -> None:
        n, m = self.normals, self.contact_mask
        for name, a in (("normals", n), ("contact_mask", m)):
            if not isinstance(a, np.ndarray):
                raise FrameDtypeError(f"{name} is a {type(a).__name__}; expected a numpy.ndarray")
        if n.dtype.kind not in "fiu":
            raise FrameDtypeError(f"normals have dtype {n.dtype}; expected real numbers (float32 unit normals), "
                                  "not complex numbers, strings or objects")
        if n.ndim != 3 or n.shape[2] != 3:
            raise FrameShapeError(f"normals have shape {n.shape}; expected (H, W, 3)")
        if m.shape != n.shape[:2] or m.dtype != np.bool_:
            raise FrameShapeError(f"contact_mask is {m.shape} {m.dtype}; expected {n.shape[:2]} bool")
        if not isinstance(self.flat_outside_contact, bool):
            raise InputError(f"flat_outside_contact is a {type(self.flat_outside_contact).__name__}; expected "
                             "True or False")
        if self.flat_outside_contact:
            not_flat = (n[..., 0] != 0) | (n[..., 1] != 0) | (n[..., 2] != 1)
            count = int(np.count_nonzero(not_flat & ~m))
            if count:
                raise InputError(f"flat_outside_contact=True, but {count} normals outside contact_mask are not "
                                 "exactly (0, 0, 1); expected a flat gel outside the contact, or "
                                 "flat_outside_contact=False")

    @classmethod
    def flat_outside(cls, normals: np.ndarray, contact_mask: np.ndarray, mm_per_px: float) -> "NormalMap":
        """A map whose producer guarantees (0, 0, 1) outside contact_mask by construction: not re-checked.

        For reconstructors that write the flat normal outside the mask themselves (the check would cost
        a pass over the whole map on every frame).
        """
        nm = cls(normals, contact_mask, mm_per_px)
        object.__setattr__(nm, "flat_outside_contact", True)
        return nm

    @property
    def contact_fraction(self) -> float:
        """Fraction of pixels in contact, 0..1 (a count, not a mean: read on every frame, several times)."""
        return np.count_nonzero(self.contact_mask) / self.contact_mask.size
