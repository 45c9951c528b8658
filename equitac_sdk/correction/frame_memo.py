"""Per-frame memo of the two tactile stages: an unchanged frame is not reconstructed and estimated twice.

Why: a policy wrapper corrects every `select_action` call, and LeRobot
policies call it at the control rate (ACT serves most calls from its action
queue in under a millisecond). When the control loop is faster than the
sensor (GelSight Mini: 25 Hz), consecutive calls see the same frame, and
re-running reconstruct + estimate on it repeats the most expensive work of
the call for the same answer. Both stages are deterministic, so handing back
the previous NormalMap / YawEstimate for identical pixels changes nothing
downstream: correct() still checks the frame's age, still steps alpha once
per call, and still applies every rule of the correction contract.

Pixels are compared (np.array_equal on (H, W, 3) uint8, ~0.1 ms at 240x320),
not object identity, so a caller that refills one buffer in place is safe.
"""
from __future__ import annotations

from typing import Any

import numpy as np

from equitac_sdk.correction.protocols import NormalReconstructor, YawEstimate, YawEstimator
from equitac_sdk.tactile import NormalMap


class MemoReconstructor:
    """A NormalReconstructor that returns its last NormalMap for an identical image.

    inner: the reconstructor that does the work. Every other attribute
    (contact_config, calibration_id, ...) is the inner one's; set_background
    forgets the memo (the same pixels then mean something else).
    """

    def __init__(self, inner: NormalReconstructor):
        self.__dict__["inner"] = inner
        self.hits = 0
        self.clear()

    def clear(self) -> None:
        """Forget the remembered frame."""
        self._image: np.ndarray | None = None
        self._normal_map: NormalMap | None = None

    def reconstruct(self, image: np.ndarray) -> NormalMap:
        """image: (H, W, 3) uint8 RGB -> NormalMap (the remembered one if the pixels are unchanged)."""
        last = self._image
        if (last is not None and self._normal_map is not None and isinstance(image, np.ndarray)
                and image.shape == last.shape and image.dtype == last.dtype and np.array_equal(image, last)):
            self.hits += 1
            return self._normal_map
        normal_map = self.inner.reconstruct(image)
        self._image = np.array(image, copy=True)  # a private copy: the caller may reuse its buffer
        self._normal_map = normal_map
        return normal_map

    def set_background(self, frame: np.ndarray) -> None:
        """Forward to the inner reconstructor and forget the memo."""
        self.inner.set_background(frame)
        self.clear()

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["inner"], name)


class MemoEstimator:
    """A YawEstimator that returns its last estimate for the very NormalMap object it last saw.

    Paired with MemoReconstructor, which hands back the same NormalMap object
    for an unchanged frame. Other attributes are the inner estimator's.
    """

    def __init__(self, inner: YawEstimator):
        self.__dict__["inner"] = inner
        self.hits = 0
        self._normal_map: NormalMap | None = None
        self._estimate: YawEstimate | None = None

    def estimate(self, normal_map: NormalMap) -> YawEstimate:
        """NormalMap -> YawEstimate (the remembered one for the same NormalMap object)."""
        if self._estimate is not None and normal_map is self._normal_map:
            self.hits += 1
            return self._estimate
        estimate = self.inner.estimate(normal_map)
        self._normal_map, self._estimate = normal_map, estimate
        return estimate

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["inner"], name)


def memoize_stages(corrector: Any) -> Any:
    """Put MemoReconstructor / MemoEstimator around a TactileCorrector's stages (once); returns it."""
    if not isinstance(corrector.reconstructor, MemoReconstructor):
        corrector.reconstructor = MemoReconstructor(corrector.reconstructor)
    if not isinstance(corrector.estimator, MemoEstimator):
        corrector.estimator = MemoEstimator(corrector.estimator)
    return corrector
