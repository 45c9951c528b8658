"""Ball-press recordings: a background frame plus presses of a ball of known radius.

Two sources give the same PressSet: a taxim-style data pack (`dataPack.npz`:
`f0`, `imgs`, `touch_center`, `touch_radius`) and a folder of PNG presses with a
background frame, for a user's own sensor. Everything in a PressSet is RGB:
the taxim data packs hold OpenCV (BGR) frames, like cv2.imread gives for a PNG
file, and both are converted here, once.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import cv2
import numpy as np

from equitac_sdk.errors import CalibrationError, FrameShapeError
from equitac_sdk.tactile import check_rgb_image

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp")


@dataclass(frozen=True)
class PressSet:
    """Calibration presses of one sensor.

    background: (H, W, 3) uint8 RGB, no contact. images: (N, H, W, 3) uint8 RGB.
    centres_xy_px: (N, 2) float64 labelled contact-circle centres (x = column,
    y = row, px) or None; radii_px: (N,) float64 labelled contact radii or None.
    mm_per_px: pitch at this resolution; ball_radius_mm: calibration ball.
    """

    background: np.ndarray
    images: np.ndarray
    names: tuple
    mm_per_px: float
    ball_radius_mm: float
    centres_xy_px: Optional[np.ndarray] = None
    radii_px: Optional[np.ndarray] = None
    source: str = ""

    def __post_init__(self):
        check_rgb_image(self.background, name="background")
        if self.images.ndim != 4 or self.images.shape[1:] != self.background.shape or self.images.dtype != np.uint8:
            raise FrameShapeError(
                f"press images are {self.images.shape} {self.images.dtype}; expected (N, "
                f"{self.background.shape[0]}, {self.background.shape[1]}, 3) uint8 like the background"
            )
        if len(self.names) != len(self.images):
            raise CalibrationError(f"{len(self.names)} names for {len(self.images)} presses")
        if not (self.mm_per_px > 0 and self.ball_radius_mm > 0):
            raise CalibrationError(
                f"mm_per_px={self.mm_per_px}, ball_radius_mm={self.ball_radius_mm}; expected both > 0"
            )
        for name, arr, shape in (("centres_xy_px", self.centres_xy_px, (len(self.images), 2)),
                                 ("radii_px", self.radii_px, (len(self.images),))):
            if arr is not None and arr.shape != shape:
                raise CalibrationError(f"{name} has shape {arr.shape}; expected {shape}")

    @property
    def hw_px(self) -> tuple[int, int]:
        h, w = self.background.shape[:2]
        return (h, w)

    @property
    def ball_radius_px(self) -> float:
        return self.ball_radius_mm / self.mm_per_px

    @property
    def has_labels(self) -> bool:
        return self.centres_xy_px is not None and self.radii_px is not None

    def __len__(self) -> int:
        return len(self.images)


def _to_rgb(arr, colour_order):
    if colour_order == "BGR":
        return np.ascontiguousarray(arr[..., ::-1])
    if colour_order == "RGB":
        return np.array(arr, copy=True)
    raise CalibrationError(f"colour_order {colour_order!r}; expected 'RGB' or 'BGR'")


def load_datapack(path, *, ball_radius_mm: float = 2.0, mm_per_px: float = 0.0295,
                  colour_order: str = "BGR") -> PressSet:
    """Read a taxim-style dataPack.npz (frames stored in OpenCV BGR order by default).

    Raises CalibrationError for a missing file, missing keys or inconsistent shapes.
    """
    p = Path(path)
    if not p.is_file():
        raise CalibrationError(f"data pack {p} does not exist; expected a dataPack.npz file")
    try:
        data = np.load(p, allow_pickle=False)
        keys = set(data.files)
    except (OSError, ValueError) as exc:
        raise CalibrationError(f"data pack {p} is not a readable .npz ({exc})") from exc
    missing = {"f0", "imgs"} - keys
    if missing:
        raise CalibrationError(f"data pack {p} lacks {sorted(missing)}; expected f0, imgs, touch_center, touch_radius")
    f0 = np.asarray(data["f0"])
    imgs = np.asarray(data["imgs"])
    if f0.dtype != np.uint8 or f0.ndim != 3 or imgs.ndim != 4 or imgs.shape[1:] != f0.shape:
        raise CalibrationError(f"data pack {p}: f0 {f0.shape} {f0.dtype}, imgs {imgs.shape}; expected (H, W, 3) "
                               "uint8 and (N, H, W, 3)")
    n = len(imgs)
    centres = radii = None
    if {"touch_center", "touch_radius"} <= keys:
        centres = np.asarray(data["touch_center"], dtype=np.float64).reshape(n, 2)
        radii = np.asarray(data["touch_radius"], dtype=np.float64).reshape(n)
    names = tuple(f"press_{i:02d}" for i in range(n))
    return PressSet(_to_rgb(f0, colour_order), _to_rgb(imgs, colour_order), names, float(mm_per_px),
                    float(ball_radius_mm), centres, radii, source=str(p))


def read_rgb_image(path) -> np.ndarray:
    """An image file -> (H, W, 3) uint8 RGB (cv2.imread gives BGR; converted here)."""
    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise CalibrationError(f"{path} is not a readable image; expected a PNG/JPEG colour image")
    return np.ascontiguousarray(bgr[..., ::-1])


def load_press_folder(directory, *, ball_radius_mm: float, mm_per_px: float,
                      background: str = "background.png", sensor=None) -> PressSet:
    """Read every image in `directory` as a press, except the background file.

    directory: folder with the presses (sorted by file name) and the background
    frame (a file name inside the folder, or a path). sensor: optional
    SensorModel whose crop is applied to every image (files are RGB on disk,
    so its colour_order is not used here). The presses carry no labels: their
    contact circles are detected automatically.
    """
    d = Path(directory)
    if not d.is_dir():
        raise CalibrationError(f"press folder {d} does not exist; expected a folder of PNG presses")
    bg_path = Path(background) if Path(background).is_absolute() or Path(background).exists() else d / background
    if not bg_path.is_file():
        raise CalibrationError(f"background frame {bg_path} not found; expected a no-contact frame "
                               f"(pass its name with --background)")
    files = sorted(f for f in d.iterdir() if f.suffix.lower() in IMAGE_SUFFIXES and f.resolve() != bg_path.resolve())
    if not files:
        raise CalibrationError(f"no press images ({', '.join(IMAGE_SUFFIXES)}) in {d}")

    def load(path):
        img = read_rgb_image(path)
        if sensor is not None:
            if tuple(img.shape[:2]) != tuple(sensor.resolution_hw_px):
                raise FrameShapeError(f"{path} is {img.shape[0]}x{img.shape[1]} px; the sensor model expects "
                                      f"{tuple(sensor.resolution_hw_px)}")
            if sensor.crop is not None:
                c = sensor.crop
                img = np.ascontiguousarray(img[c.top_px:c.top_px + c.height_px, c.left_px:c.left_px + c.width_px])
        return img

    bg = load(bg_path)
    imgs = []
    for f in files:
        img = load(f)
        if img.shape != bg.shape:
            raise FrameShapeError(f"{f} is {img.shape}; expected {bg.shape} like the background {bg_path.name}")
        imgs.append(img)
    return PressSet(bg, np.stack(imgs), tuple(f.name for f in files), float(mm_per_px), float(ball_radius_mm),
                    source=str(d))


def taxim_datapack_path(sensor: str = "gelsight") -> Path:
    """Path of a real calibration recording shipped inside the `taxim` package ("gelsight" or "gelsight_mini")."""
    import importlib.util

    from equitac_sdk.errors import MissingDependencyError

    spec = importlib.util.find_spec("taxim")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError("the taxim data packs need taxim: pip install 'equitac-sdk[sim]'")
    path = Path(list(spec.submodule_search_locations)[0]) / "calib" / sensor / "dataPack.npz"
    if not path.is_file():
        raise CalibrationError(f"taxim has no data pack for {sensor!r} ({path}); "
                               "expected 'gelsight' or 'gelsight_mini'")
    return path
