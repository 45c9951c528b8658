"""What a frame guard says about a frame it refuses."""
from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class GuardVerdict:
    """A refusal: status is a CorrectionStatus value ("unknown_object", "background_mismatch"),
    message says why, score is the guard's own measure (e.g. the signature distance)."""

    status: str
    message: str
    score: float
