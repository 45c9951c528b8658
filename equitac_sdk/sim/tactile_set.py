"""A set of simulated tactile frames with their ground truth, and its .npz file format.

The container the estimator and benchmark code consume: frames, the in-hand
yaws and contact offsets they were rendered at, the ground-truth normal
maps and contact masks, the sensor's no-contact background, and metadata
(object, parameters, renderer, taxim version) as JSON. Saved with
np.savez_compressed and read back without pickle.
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from equitac_sdk.errors import FrameDtypeError, FrameShapeError, InputError, ModelFileError
from equitac_sdk.tactile import NormalMap, TactileFrame

#: Bumped whenever the file layout or the meaning of a field changes.
SET_FORMAT_VERSION = 1
_ARRAYS = ("frames", "yaws_rad", "offsets_mm", "normals", "contact_masks", "background")


@dataclass(frozen=True, eq=False)
class TactileSet:
    """n simulated frames of one object.

    frames: (n, H, W, 3) uint8 RGB.
    yaws_rad: (n,) float64, in-hand yaw of each frame (rad, CCW about sensor +z).
    offsets_mm: (n, 2) float64, contact offset (x, y) from the sensor centre, mm.
    normals: (n, H, W, 3) float32 unit ground-truth normals, sensor frame
        (x along +W, y up, z towards the camera); (0, 0, 1) off contact.
    contact_masks: (n, H, W) bool.
    background: (H, W, 3) uint8 RGB no-contact frame of the same sensor.
    mm_per_px: pixel pitch, mm.
    meta: JSON-able dict (object name and parameters, press depth, noise,
        seed, renderer configuration, taxim version, cache key).
    """

    frames: np.ndarray
    yaws_rad: np.ndarray
    offsets_mm: np.ndarray
    normals: np.ndarray
    contact_masks: np.ndarray
    background: np.ndarray
    mm_per_px: float
    meta: dict = field(default_factory=dict)

    def __post_init__(self):
        f = self.frames
        if not isinstance(f, np.ndarray) or f.ndim != 4 or f.shape[-1] != 3:
            raise FrameShapeError(f"frames have shape {getattr(f, 'shape', None)}; expected (n, H, W, 3)")
        if f.dtype != np.uint8:
            raise FrameDtypeError(f"frames have dtype {f.dtype}; expected uint8 RGB")
        n, h, w, _ = f.shape
        expect = {"yaws_rad": ((n,), np.float64), "offsets_mm": ((n, 2), np.float64),
                  "normals": ((n, h, w, 3), np.float32), "contact_masks": ((n, h, w), np.bool_),
                  "background": ((h, w, 3), np.uint8)}
        for name, (shape, dtype) in expect.items():
            a = getattr(self, name)
            if not isinstance(a, np.ndarray) or a.shape != shape:
                raise FrameShapeError(f"{name} has shape {getattr(a, 'shape', None)}; expected {shape}")
            if a.dtype != dtype:
                raise FrameDtypeError(f"{name} has dtype {a.dtype}; expected {np.dtype(dtype).name}")
        try:
            json.dumps(self.meta)  # must be JSON-able to be saved
        except (TypeError, ValueError) as exc:
            raise InputError(f"meta is not JSON-able ({exc}); expected str/number/list/dict values") from exc

    def __len__(self) -> int:
        return self.frames.shape[0]

    @property
    def object_name(self) -> str:
        return str(self.meta.get("object", "?"))

    def frame(self, i: int) -> TactileFrame:
        """Frame i as a TactileFrame (timestamp 0.0: simulated frames have no capture time)."""
        return TactileFrame(self.frames[i], timestamp_s=0.0)

    def normal_map(self, i: int) -> NormalMap:
        """Ground truth of frame i as a NormalMap."""
        return NormalMap(normals=self.normals[i], contact_mask=self.contact_masks[i], mm_per_px=self.mm_per_px)

    # -- file format ---------------------------------------------------------------
    def save(self, path) -> Path:
        """Write a compressed .npz (atomically: a partial file never has the final name)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
        header = {"format_version": SET_FORMAT_VERSION, "mm_per_px": self.mm_per_px, "meta": self.meta}
        np.savez_compressed(tmp, header=np.array(json.dumps(header)),
                            **{k: getattr(self, k) for k in _ARRAYS})
        os.replace(tmp, path)
        return path

    @classmethod
    def load(cls, path) -> "TactileSet":
        """Read a file written by `save`; raises ModelFileError if it is not one."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as z:
                header = json.loads(str(z["header"]))
                arrays = {k: z[k] for k in _ARRAYS}
        except FileNotFoundError:
            raise
        except (OSError, KeyError, ValueError) as exc:
            raise ModelFileError(f"{path} is not a TactileSet file ({exc}); expected one written by "
                                 "TactileSet.save") from exc
        if header.get("format_version") != SET_FORMAT_VERSION:
            raise ModelFileError(f"{path} has TactileSet format {header.get('format_version')}; expected "
                                 f"{SET_FORMAT_VERSION} (regenerate it)")
        return cls(mm_per_px=float(header["mm_per_px"]), meta=header["meta"], **arrays)
