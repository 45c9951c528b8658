"""Load a folder of canonical training frames for the yaw estimator.

A folder holds one file per frame. Each file type is handled by a FrameSource
(suffixes + load(path) -> (H, W, 3) float32 unit normals, sensor frame, y up).
Built in: `.npy` normal maps, and tactile PNG frames turned into normal maps by
a normal reconstructor (`ReconstructedPngSource`). A file named
`background.png` is the no-contact frame for the reconstructor, not a frame.

Labels: optional JSON file {"frame_file_name": alpha_t_rad, ...}; frames it does
not list get alpha_t = 0 (canonical orientation).
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from equitac_sdk.errors import FrameDtypeError, FrameShapeError, InputError, NonFiniteError

UNIT_NORM_TOLERANCE = 0.05


@runtime_checkable
class FrameSource(Protocol):
    """Turns one file into an (H, W, 3) float32 normal map (sensor frame, y up)."""

    suffixes: tuple[str, ...]

    def load(self, path: Path) -> np.ndarray:
        ...


class NpyNormalSource:
    """`.npy` files holding (H, W, 3) float unit normals (nx, ny_up, nz)."""

    suffixes = (".npy",)

    def load(self, path: Path) -> np.ndarray:
        try:
            arr = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as exc:
            raise InputError(f"{path} could not be read as .npy ({exc}); expected an (H, W, 3) float array") from exc
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise FrameShapeError(f"{path} holds shape {arr.shape}; expected an (H, W, 3) normal map")
        if not np.issubdtype(arr.dtype, np.floating):
            raise FrameDtypeError(f"{path} holds dtype {arr.dtype}; expected float unit normals")
        if not np.all(np.isfinite(arr)):
            raise NonFiniteError(f"{path} contains NaN or Inf; expected finite unit normals")
        dev = float(np.abs(np.linalg.norm(arr, axis=-1) - 1.0).max())
        if dev > UNIT_NORM_TOLERANCE:
            raise InputError(f"{path}: vectors deviate from unit length by up to {dev:.3f}; "
                             "expected unit normals (nx, ny_up, nz)")
        return arr.astype(np.float32)


class ReconstructedPngSource:
    """Tactile `.png` frames (as cv2.imwrite wrote them: BGR on disk) -> normal maps.

    reconstructor: anything with reconstruct(rgb_uint8) -> NormalMap, e.g.
    OnnxNormalReconstructor, already given its background.
    """

    suffixes = (".png",)

    def __init__(self, reconstructor):
        self.reconstructor = reconstructor

    def load(self, path: Path) -> np.ndarray:
        import cv2

        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f"{path} could not be read as an image; expected an RGB tactile frame saved as PNG")
        return self.reconstructor.reconstruct(np.ascontiguousarray(bgr[..., ::-1])).normals.astype(np.float32)


class RgbPngSource:
    """Tactile `.png` frames as raw RGB in [0, 1] (H, W, 3) float32: the RGB-input ablation's training input."""

    suffixes = (".png",)

    def load(self, path: Path) -> np.ndarray:
        import cv2

        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f"{path} could not be read as an image; expected an RGB tactile frame saved as PNG")
        return np.ascontiguousarray(bgr[..., ::-1]).astype(np.float32) / np.float32(255.0)


BACKGROUND_FILE = "background.png"

DEFAULT_SOURCES: tuple = (NpyNormalSource(),)


@dataclass(frozen=True)
class CanonicalFrames:
    """fields: (n, H, W, 3) float32 normals; alpha_t_rad: (n,) float64; names: file names, sorted."""

    fields: np.ndarray
    alpha_t_rad: np.ndarray
    names: tuple[str, ...]


def load_labels(path) -> dict:
    """JSON {file name: alpha_t_rad} -> dict of floats."""
    p = Path(path)
    try:
        raw = json.loads(p.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise InputError(f"labels file {p} could not be read ({exc}); expected JSON {{\"frame.npy\": alpha_t_rad}}") from exc
    if not isinstance(raw, dict) or not all(isinstance(v, (int, float)) for v in raw.values()):
        raise InputError(f"labels file {p} must map file names to numbers (alpha_t in rad)")
    return {str(k): float(v) for k, v in raw.items()}


def load_canonical_frames(directory, labels_path=None, sources: Sequence[FrameSource] = DEFAULT_SOURCES,
                          ) -> CanonicalFrames:
    """Read every file of `directory` that a source handles (sorted by name).

    All frames must share one (H, W). Raises InputError for an empty folder, a
    label naming a missing frame, or frames of different sizes.
    """
    d = Path(directory)
    if not d.is_dir():
        raise InputError(f"frames folder {d} does not exist; expected a folder of canonical frames")
    by_suffix = {sfx: src for src in sources for sfx in src.suffixes}
    files = sorted(p for p in d.iterdir()
                   if p.is_file() and p.suffix.lower() in by_suffix and p.name != BACKGROUND_FILE)
    if not files:
        raise InputError(f"{d} holds no frames; expected files with suffix {sorted(by_suffix)}")
    labels = load_labels(labels_path) if labels_path is not None else {}
    names = tuple(p.name for p in files)
    unknown = sorted(set(labels) - set(names))
    if unknown:
        raise InputError(f"labels name frames {unknown} that are not in {d}; expected names among {list(names)}")
    fields = [by_suffix[p.suffix.lower()].load(p) for p in files]
    shapes = {f.shape for f in fields}
    if len(shapes) != 1:
        raise FrameShapeError(f"frames in {d} have different shapes {sorted(shapes)}; expected one (H, W, 3)")
    alpha = np.array([labels.get(n, 0.0) for n in names], dtype=np.float64)
    return CanonicalFrames(np.stack(fields), alpha, names)
