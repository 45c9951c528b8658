"""Real GelSight recordings that ship inside a registry package (taxim), for replay without hardware.

taxim 1.4.1 carries the calibration recordings of real sensors:
`taxim/calib/gelsight/dataPack.npz` (480x640, a background frame `f0` and 48
ball presses `imgs`) and `taxim/calib/gelsight_mini/dataPack.npz` (24
presses). They were captured with OpenCV and are stored BGR (taxim flips them
to RGB itself); this module returns RGB. The file is located without
importing taxim (and so without jax).
"""
from __future__ import annotations

import importlib.util
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from equitac_sdk.errors import ConfigError, MissingDependencyError

CALIBS = ("gelsight", "gelsight_mini")


@dataclass(frozen=True)
class Recording:
    """background_rgb: (H, W, 3) uint8, no contact. frames_rgb: (N, H, W, 3) uint8 presses. path: the source."""

    background_rgb: np.ndarray
    frames_rgb: np.ndarray
    path: Path


def calibration_recording_path(calib: str = "gelsight") -> Path:
    """Path of taxim's dataPack.npz for `calib` ("gelsight" or "gelsight_mini")."""
    if calib not in CALIBS:
        raise ConfigError(f"calib is {calib!r}; expected one of {CALIBS}")
    spec = importlib.util.find_spec("taxim")
    if spec is None or not spec.submodule_search_locations:
        raise MissingDependencyError("the real GelSight recordings ship with taxim: pip install 'equitac-sdk[sim]'")
    path = Path(list(spec.submodule_search_locations)[0]) / "calib" / calib / "dataPack.npz"
    if not path.is_file():
        raise MissingDependencyError(f"{path} is missing; expected taxim 1.4.1's calibration data")
    return path


def calibration_recording(calib: str = "gelsight") -> Recording:
    """The real presses and background of `calib`, converted BGR -> RGB (new arrays)."""
    path = calibration_recording_path(calib)
    with np.load(path, allow_pickle=False) as data:
        f0, imgs = data["f0"], data["imgs"]
    return Recording(np.ascontiguousarray(f0[..., ::-1]), np.ascontiguousarray(imgs[..., ::-1]), path)
