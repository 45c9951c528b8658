"""Load a folder of canonical training frames for the yaw estimator.

A folder holds one file per frame. Each file type is handled by a FrameSource
(suffixes + load(path) -> (H, W, 3) float32 unit normals, sensor frame, y up).
Built in: `.npy` normal maps, and tactile PNG frames turned into normal maps by
a normal reconstructor (`ReconstructedPngSource`). A file named
`background.png` is the no-contact frame for the reconstructor, not a frame.

Labels: optional JSON file {"frame_file_name": alpha_t_rad, ...}; frames it does
not list get alpha_t = 0 (canonical orientation).

What the runtime will refuse cannot be learned from, so `check_canonical_frames`
applies the corrector's own contact rule to every frame before training: the
share of the pad in contact must lie within CorrectorConfig's default
min_contact_fraction (below: `no_contact`) and the stricter of its
max_contact_fraction and the bundle's whole-pad guard (above:
`contact_implausible` / `background_mismatch`). The contact is the
reconstructor's contact mask for `.png` frames; a `.npy` normal map carries
no mask, so its contact is the pixels whose normal is not the flat (0, 0, 1)
(in-plane part above NPY_CONTACT_INPLANE, what the reconstructor writes
outside its mask). Two frames with the same normal map are refused too.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol, Sequence, runtime_checkable

import numpy as np

from equitac_sdk.errors import (CanonicalFrameError, FrameDtypeError, FrameShapeError, InputError,
                                NoContactFrameError, NonFiniteError)

UNIT_NORM_TOLERANCE = 0.05
#: A `.npy` pixel is in contact when nx^2 + ny^2 exceeds this (a tilt above ~0.06 deg): the reconstructor
#: writes exactly (0, 0, 1) outside its contact mask, so this recovers the mask of the maps it wrote.
NPY_CONTACT_INPLANE = 1e-6
#: A frame with less than this multiple of the runtime's min_contact_fraction is accepted with a note.
CONTACT_MARGIN = 2.0


@runtime_checkable
class FrameSource(Protocol):
    """Turns one file into an (H, W, 3) float32 normal map (sensor frame, y up).

    A source may also define `load_with_contact(path) -> (normals, contact_mask (H, W) bool)` and
    `contact_rule` (a phrase saying where the mask comes from): then the frame's contact is checked
    against the runtime's limits (check_canonical_frames). Sources without it are not checked.
    """

    suffixes: tuple[str, ...]

    def load(self, path: Path) -> np.ndarray:
        ...


def inplane_contact_mask(normals: np.ndarray) -> np.ndarray:
    """(H, W) bool: pixels whose normal is not the flat (0, 0, 1) (nx^2 + ny^2 > NPY_CONTACT_INPLANE)."""
    n = np.asarray(normals, dtype=np.float32)
    return (n[..., 0] * n[..., 0] + n[..., 1] * n[..., 1]) > NPY_CONTACT_INPLANE


class NpyNormalSource:
    """`.npy` files holding (H, W, 3) float unit normals (nx, ny_up, nz)."""

    suffixes = (".npy",)
    contact_rule = "pixels whose normal is not the flat (0, 0, 1)"

    def load_with_contact(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        normals = self.load(path)
        return normals, inplane_contact_mask(normals)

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
    contact_rule = "the reconstructor's contact mask"

    def __init__(self, reconstructor):
        self.reconstructor = reconstructor

    def load_with_contact(self, path: Path) -> tuple[np.ndarray, np.ndarray]:
        import cv2

        bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
        if bgr is None:
            raise InputError(f"{path} could not be read as an image; expected an RGB tactile frame saved as PNG")
        nm = self.reconstructor.reconstruct(np.ascontiguousarray(bgr[..., ::-1]))
        return nm.normals.astype(np.float32), np.asarray(nm.contact_mask, dtype=bool)

    def load(self, path: Path) -> np.ndarray:
        return self.load_with_contact(path)[0]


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
    """fields: (n, H, W, 3) float32 normals; alpha_t_rad: (n,) float64; names: file names, sorted.

    sha256: hex digest of each file's bytes (what a bundle's canonical frames are matched against);
    contact_fractions: (n,) share of the pad in contact per frame, NaN where the source has no
    contact rule; contact_rules: how each frame's contact was measured (FrameSource.contact_rule).
    """

    fields: np.ndarray
    alpha_t_rad: np.ndarray
    names: tuple[str, ...]
    sha256: tuple[str, ...] = ()
    contact_fractions: np.ndarray | None = None
    contact_rules: tuple[str, ...] = ()
    folder: Path | None = None

    def records(self) -> list[dict]:
        """[{"name", "sha256"}] of the frames, in name order (the estimator's `canonical_frames` metadata)."""
        return [{"name": n, "sha256": h} for n, h in zip(self.names, self.sha256)]


def file_sha256(path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def array_sha256(array: np.ndarray) -> str:
    """Hex sha256 of an array's dtype, shape and C-order bytes (frames that exist only in memory)."""
    a = np.ascontiguousarray(array)
    digest = hashlib.sha256(f"{a.dtype.str}{a.shape}".encode())
    digest.update(a.tobytes())
    return digest.hexdigest()


def runtime_contact_limits() -> tuple[float, float]:
    """(lowest, highest) share of the pad in contact that a bundle's corrector applies, with default settings.

    Below CorrectorConfig().min_contact_fraction a frame is `no_contact`; above the stricter of
    CorrectorConfig().max_contact_fraction (`contact_implausible`) and the whole-pad guard every
    bundle runs (guards.background.DEFAULT_MAX_CONTACT_FRACTION, `background_mismatch`) it is refused.
    """
    from equitac_sdk.correction.config import CorrectorConfig
    from equitac_sdk.guards.background import DEFAULT_MAX_CONTACT_FRACTION

    cfg = CorrectorConfig()
    return float(cfg.min_contact_fraction), float(min(cfg.max_contact_fraction, DEFAULT_MAX_CONTACT_FRACTION))


def check_canonical_frames(names, fields: np.ndarray, contact_fractions=None, contact_rules=(),
                           where: str = "", limits: tuple[float, float] | None = None) -> list[str]:
    """Refuse canonical frames the runtime would refuse, or that repeat another frame; returns notes.

    names: (n,) frame names for the messages; fields: (n, H, W, 3) normal maps; contact_fractions:
    (n,) share of the pad in contact (NaN / None: not measured); contact_rules: how each was measured;
    where: the folder, for the messages; limits: (min, max) fractions (default runtime_contact_limits()).
    Raises NoContactFrameError (contact below the minimum: `no_contact` at run time) or
    CanonicalFrameError (contact above the maximum, or two frames with the same normal map), naming
    every such frame and its measured contact. Returns one note per frame with less than
    CONTACT_MARGIN times the minimum (accepted, but close to being refused at run time).
    """
    names = [str(n) for n in names]
    lo, hi = runtime_contact_limits() if limits is None else limits
    prefix = f"{where}/" if where else ""
    notes: list[str] = []
    if contact_fractions is not None:
        fr = np.asarray(contact_fractions, dtype=np.float64)
        rules = list(contact_rules) or ["the contact mask"] * len(names)
        measured = [i for i in range(len(names)) if np.isfinite(fr[i])]
        low = [i for i in measured if fr[i] < lo]
        if low:
            listed = "; ".join(f"{prefix}{names[i]}: contact on {fr[i]:.2%} of the pad ({rules[i]})" for i in low)
            flat = len(low) == len(names) and all(fr[i] < 0.1 * lo for i in low)
            hint = (" Every frame is (nearly) flat: the background was probably captured with the object already "
                    "pressed into the gel (capture it with nothing on the gel), or the frames were taken without a "
                    "press." if flat else " Press the object harder (or with a larger contact) and capture these "
                    "frames again, or leave them out.")
            raise NoContactFrameError(
                f"{len(low)} of {len(names)} canonical frames have no contact by the runtime's rule (contact on less "
                f"than CorrectorConfig.min_contact_fraction {lo:.2%} of the pad: the corrector would refuse them "
                f"as no_contact): {listed}.{hint}")
        high = [i for i in measured if fr[i] > hi]
        if high:
            listed = "; ".join(f"{prefix}{names[i]}: contact on {fr[i]:.1%} of the pad ({rules[i]})" for i in high)
            raise CanonicalFrameError(
                f"{len(high)} of {len(names)} canonical frames have implausible contact (more than {hi:.0%} of the "
                f"pad, which the corrector refuses as contact_implausible / background_mismatch): {listed}. Expected "
                "a press of the object on the gel with this sensor's own no-contact background")
        for i in measured:
            if fr[i] < CONTACT_MARGIN * lo:
                notes.append(f"note: {prefix}{names[i]}: contact on {fr[i]:.2%} of the pad ({rules[i]}), less than "
                             f"{CONTACT_MARGIN:g} x the runtime's no_contact limit {lo:.2%}: a lighter press of this "
                             "object will be refused at run time")
    seen: dict[str, str] = {}
    for name, f in zip(names, fields):
        key = array_sha256(np.asarray(f))
        if key in seen:
            raise CanonicalFrameError(
                f"canonical frames {prefix}{seen[key]} and {prefix}{name} have identical normal maps: a duplicate "
                "teaches nothing and makes the held-out check meaningless (a replay sensor read faster than it "
                "serves, or a copied file?); expected distinct presses")
        seen[key] = name
    return notes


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
    fields, fractions, rules = [], [], []
    for p in files:
        src = by_suffix[p.suffix.lower()]
        load_with_contact = getattr(src, "load_with_contact", None)  # optional (FrameSource docstring)
        if callable(load_with_contact):
            normals, mask = load_with_contact(p)
            fractions.append(float(np.count_nonzero(mask)) / max(mask.size, 1))
            rules.append(str(getattr(src, "contact_rule", "the contact mask")))
        else:
            normals = src.load(p)
            fractions.append(float("nan"))
            rules.append("not measured")
        fields.append(normals)
    shapes = {f.shape for f in fields}
    if len(shapes) != 1:
        raise FrameShapeError(f"frames in {d} have different shapes {sorted(shapes)}; expected one (H, W, 3)")
    alpha = np.array([labels.get(n, 0.0) for n in names], dtype=np.float64)
    return CanonicalFrames(np.stack(fields), alpha, names, sha256=tuple(file_sha256(p) for p in files),
                           contact_fractions=np.array(fractions), contact_rules=tuple(rules), folder=d)
