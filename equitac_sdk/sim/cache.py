"""Where simulated sets are cached on disk, and the key that names them.

Directory: $EQUITAC_CACHE/sim when EQUITAC_CACHE is set (the SDK's cache
root), else ~/.cache/equitac/sim. Key: SHA-256 of every input that changes
the pixels (object parameters, yaws, offsets, press depth, noise, seed,
renderer configuration including the taxim version, file format), so a
changed parameter can never return a stale set.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np

from equitac_sdk.sim.tactile_set import SET_FORMAT_VERSION


def default_cache_dir() -> Path:
    """$EQUITAC_CACHE/sim, or ~/.cache/equitac/sim."""
    root = os.environ.get("EQUITAC_CACHE")
    base = Path(root).expanduser() if root else Path.home() / ".cache" / "equitac"
    return base / "sim"


def _digest(array: np.ndarray) -> str:
    a = np.ascontiguousarray(array, dtype="<f8")
    return hashlib.sha256(a.tobytes() + str(a.shape).encode()).hexdigest()


def set_cache_key(*, spec_json: str, yaws_rad: np.ndarray, offsets_mm: np.ndarray, press_depth_mm: float,
                  noise_std: float, seed: int, renderer_config: dict) -> str:
    """Hex SHA-256 of everything that determines a TactileSet's arrays."""
    payload = {
        "format": SET_FORMAT_VERSION,
        "spec": spec_json,
        "yaws_rad": _digest(yaws_rad),
        "offsets_mm": _digest(offsets_mm),
        "press_depth_mm": repr(float(press_depth_mm)),
        "noise_std": repr(float(noise_std)),
        "seed": int(seed),
        "renderer": renderer_config,
    }
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def cache_path(cache_dir, object_name: str, n: int, key: str) -> Path:
    """File of a cached set: <dir>/<object>-n<count>-<key prefix>.npz."""
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in object_name)
    return Path(cache_dir) / f"{safe}-n{n}-{key[:20]}.npz"
