"""FrameFeed: where a policy wrapper's tactile frames come from, one per batch element.

Either frame sources (sensor adapters, or callables returning the newest
TactileFrame) or a key of the observation batch that carries the tactile
image, as LeRobot datasets do ("observation.images.tactile": (B, 3, H, W)
float in [0, 1], or (B, H, W, 3) uint8). A batch image has no capture time:
it is taken as captured now (stale frames cannot be detected then), unless
`timestamp_key` names a (B,) entry of monotonic capture times in s.
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.adapters.action_layout.arrays import is_torch_tensor
from equitac_sdk.adapters.interface import as_frame_source
from equitac_sdk.errors import ConfigError, FrameDtypeError, FrameShapeError, InputError
from equitac_sdk.tactile import TactileFrame


def image_batch_to_rgb_uint8(images) -> np.ndarray:
    """(B, 3, H, W) float in [0, 1] or uint8, or (B, H, W, 3) uint8 -> (B, H, W, 3) uint8 RGB (new array).

    Float images are scaled by 255 and rounded (LeRobot stores uint8 camera
    frames as float / 255, so this is exact for them).
    """
    a = images.detach().cpu().numpy() if is_torch_tensor(images) else np.asarray(images)
    if a.ndim != 4:
        raise FrameShapeError(f"tactile batch entry has shape {a.shape}; expected (B, 3, H, W) or (B, H, W, 3)")
    if a.shape[1] == 3 and a.shape[-1] != 3:
        a = np.transpose(a, (0, 2, 3, 1))
    elif a.shape[-1] != 3:
        raise FrameShapeError(f"tactile batch entry has shape {a.shape}; expected 3 colour channels (RGB)")
    if a.dtype == np.uint8:
        return np.ascontiguousarray(a)
    if not np.issubdtype(a.dtype, np.floating):
        raise FrameDtypeError(f"tactile batch entry has dtype {a.dtype}; expected uint8 or float in [0, 1]")
    if not np.all(np.isfinite(a)) or a.min() < 0.0 or a.max() > 1.0:
        raise InputError("tactile batch entry has values outside [0, 1] (or NaN); expected float images in [0, 1]")
    return np.ascontiguousarray(np.rint(a * 255.0).astype(np.uint8))


class FrameFeed:
    """Frames for a wrapper: from sources (one per batch element) or from a batch key.

    sources: None, one FrameSource / callable, or a sequence of them (one per
        robot in the batch). tactile_key / timestamp_key: batch entries used
        when no sources are given.
    """

    def __init__(self, sources=None, tactile_key: str | None = None, timestamp_key: str | None = None):
        if sources is None:
            self.sources = None
        elif isinstance(sources, (list, tuple)):
            self.sources = [as_frame_source(s) for s in sources]
        else:
            self.sources = [as_frame_source(sources)]
        if self.sources is None and tactile_key is None:
            raise ConfigError("no tactile frames: expected a frame source (a sensor adapter or a callable) "
                              "or the batch key that carries the tactile image (tactile_key)")
        self.tactile_key, self.timestamp_key = tactile_key, timestamp_key

    def frames(self, batch_size: int, batch=None) -> list:
        """batch_size frames (TactileFrame, or None where a source has none yet)."""
        if self.sources is not None:
            if len(self.sources) != batch_size:
                raise ConfigError(f"a batch of {batch_size} needs {batch_size} frame sources (one per sensor); "
                                  f"got {len(self.sources)}")
            return [s.latest() for s in self.sources]
        if batch is None or self.tactile_key not in batch:
            raise InputError(f"the batch has no {self.tactile_key!r} entry; expected the tactile image there "
                             "(or give the wrapper a frame source)")
        images = image_batch_to_rgb_uint8(batch[self.tactile_key])
        if len(images) != batch_size:
            raise FrameShapeError(f"{self.tactile_key!r} holds {len(images)} images; expected {batch_size}")
        if self.timestamp_key is None:
            return [TactileFrame(img) for img in images]
        stamps = batch[self.timestamp_key]
        stamps = stamps.detach().cpu().numpy() if is_torch_tensor(stamps) else np.asarray(stamps)
        stamps = np.asarray(stamps, dtype=np.float64).reshape(-1)
        if stamps.shape != (batch_size,):
            raise InputError(f"{self.timestamp_key!r} has shape {stamps.shape}; expected ({batch_size},) monotonic s")
        return [TactileFrame(img, float(t)) for img, t in zip(images, stamps)]
