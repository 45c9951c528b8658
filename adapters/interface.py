"""The two interfaces adapters are written against, as typing Protocols.

BasePolicy: what a LeRobot-style base policy offers (ACT, Diffusion, pi0,
SmolVLA, or a team's own): `select_action(batch)` returns one action per batch
element (B, D), `predict_action_chunk(batch)` a chunk (B, m, D), `reset()`
starts an episode. Wrappers keep exactly these methods, so they are drop-in.

FrameSource: anything that hands out the newest tactile frame without
waiting (a sensor adapter, or a plain callable): `latest()` returns a
TactileFrame (RGB uint8, monotonic capture time) or None before the first
frame, and raises SensorError once the sensor is gone. A frame that stopped
updating keeps its old timestamp, so the corrector reports it as
`stale_frame`; it is never passed off as new.

Nothing here imports torch: tensors are handled by duck typing.
"""
from __future__ import annotations

from typing import Protocol, runtime_checkable

from equitac_sdk.errors import ConfigError
from equitac_sdk.tactile import TactileFrame


@runtime_checkable
class BasePolicy(Protocol):
    """The LeRobot policy interface (duck-typed: lerobot itself is not needed)."""

    def select_action(self, batch, **kwargs):
        """batch: dict of observations (tensors (B, ...)) -> one action per element (B, D)."""
        ...

    def predict_action_chunk(self, batch, **kwargs):
        """batch -> action chunk (B, m, D)."""
        ...

    def reset(self) -> None:
        """Clear internal queues at the start of an episode."""
        ...


@runtime_checkable
class FrameSource(Protocol):
    """Newest tactile frame, without blocking."""

    def latest(self) -> TactileFrame | None:
        ...


class CallableFrameSource:
    """Wraps a callable `() -> TactileFrame | None` as a FrameSource."""

    def __init__(self, fn):
        if not callable(fn):
            raise ConfigError(f"frame source is a {type(fn).__name__}; expected a callable or an object with latest()")
        self._fn = fn

    def latest(self) -> TactileFrame | None:
        return self._fn()


def as_frame_source(source) -> FrameSource:
    """A FrameSource from a sensor adapter (has latest()) or a callable."""
    if isinstance(source, FrameSource):
        return source
    return CallableFrameSource(source)
