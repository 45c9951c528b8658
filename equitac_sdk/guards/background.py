"""Is the background this sensor's? Two checks, one at set-up and one per frame.

* compare_background(): a live no-contact frame against the statistics of
  the calibration's background stored in the model (per-channel mean and std,
  uint8 levels; reconstruction.background.background_statistics). Another
  sensor, other LEDs or another exposure move the channel means by tens of
  levels; one sensor's drift over a day moves them by a few.
* WholeFrameContactGuard: a frame whose "contact" covers most of the pad is a
  background of another sensor (or lighting) far more often than a real
  contact, so correct() refuses it as `background_mismatch` instead of
  estimating a yaw from it.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from equitac_sdk.errors import BackgroundMismatchError, BackgroundMissingError, ConfigError
from equitac_sdk.guards.verdict import GuardVerdict
from equitac_sdk.reconstruction.background import background_statistics
from equitac_sdk.tactile import check_rgb_image

#: Largest |mean difference| of any channel (uint8 levels) still taken as the same sensor.
DEFAULT_MAX_MEAN_SHIFT_LEVELS = 12.0
#: Contact on more than this fraction of the pad is refused as a background mismatch.
DEFAULT_MAX_CONTACT_FRACTION = 0.6


class BackgroundMismatchWarning(UserWarning):
    """A background differs from the calibration's more than one sensor drifts."""


@dataclass(frozen=True)
class BackgroundComparison:
    """Live no-contact frame vs the calibration's background statistics.

    mean_shift_levels: (3,) live mean - calibration mean per RGB channel (uint8 levels).
    std_ratio: (3,) live std / calibration std per channel.
    matches: every |mean shift| <= max_mean_shift_levels.
    """

    mean_shift_levels: tuple
    std_ratio: tuple
    max_mean_shift_levels: float
    matches: bool

    @property
    def message(self) -> str:
        shift = ", ".join(f"{v:+.1f}" for v in self.mean_shift_levels)
        verdict = "matches" if self.matches else "does NOT match"
        return (f"background {verdict} the calibration sensor's: channel mean shift (R, G, B) {shift} levels "
                f"(limit {self.max_mean_shift_levels:.0f})")


def compare_background(calibration_stats: dict, frame_rgb, *,
                       max_mean_shift_levels: float = DEFAULT_MAX_MEAN_SHIFT_LEVELS) -> BackgroundComparison:
    """Compare a no-contact (H, W, 3) uint8 RGB frame with stored stats {"mean_rgb": [3], "std_rgb": [3]}."""
    img = check_rgb_image(frame_rgb, name="no-contact frame")
    try:
        ref_mean = np.asarray(calibration_stats["mean_rgb"], float).reshape(3)
        ref_std = np.asarray(calibration_stats["std_rgb"], float).reshape(3)
    except (KeyError, TypeError, ValueError) as exc:
        raise ConfigError(f"background statistics {calibration_stats!r} are unusable ({exc}); expected "
                          "{'mean_rgb': [r, g, b], 'std_rgb': [r, g, b]}") from exc
    live = background_statistics(img)
    shift = np.asarray(live["mean_rgb"]) - ref_mean
    ratio = np.asarray(live["std_rgb"]) / np.maximum(ref_std, 1e-6)
    return BackgroundComparison(tuple(round(float(v), 2) for v in shift), tuple(round(float(v), 3) for v in ratio),
                                float(max_mean_shift_levels), bool(np.all(np.abs(shift) <= max_mean_shift_levels)))


def check_reconstructor_background(reconstructor, frame_rgb=None, *, strict: bool = False,
                                   max_mean_shift_levels: float = DEFAULT_MAX_MEAN_SHIFT_LEVELS):
    """Check the background a reconstructor uses (or `frame_rgb`, a live no-contact frame) against its calibration.

    Returns the BackgroundComparison, or None when the model stores no statistics.
    Mismatch: BackgroundMismatchError if strict, else a BackgroundMismatchWarning.
    A reconstructor still on its calibration background is only compared when
    frame_rgb is given (the stored frame trivially matches itself).
    """
    stats = getattr(reconstructor, "calibration_background_stats", None)
    if stats is None:
        return None
    frame = frame_rgb if frame_rgb is not None else reconstructor.background
    if frame is None:
        raise BackgroundMissingError("no background frame to check: set_background(frame) first, or pass a live "
                                     "no-contact frame")
    comparison = compare_background(stats, frame, max_mean_shift_levels=max_mean_shift_levels)
    if not comparison.matches:
        text = (f"{comparison.message}: a background from another sensor or other lighting; capture one on this "
                "sensor (`equitac capture --background`) and use a calibration of this sensor")
        if strict:
            raise BackgroundMismatchError(text)
        warnings.warn(text, BackgroundMismatchWarning, stacklevel=2)
    return comparison


class BackgroundCheckGuard:
    """Refuses every frame while the reconstructor's background failed its check against the calibration.

    reconstructor: an OnnxNormalReconstructor (its `background_check`, set by set_background).
    """

    status = "background_mismatch"

    def __init__(self, reconstructor):
        self.reconstructor = reconstructor

    def check(self, normal_map) -> GuardVerdict | None:
        comparison = getattr(self.reconstructor, "background_check", None)
        if comparison is None or comparison.matches:
            return None
        worst = max(abs(v) for v in comparison.mean_shift_levels)
        return GuardVerdict(self.status, f"{comparison.message}: this calibration is not this sensor's (or the "
                                         "background was captured under other lighting)", worst)


class WholeFrameContactGuard:
    """Refuses frames whose contact mask covers more than max_contact_fraction of the pad."""

    status = "background_mismatch"

    def __init__(self, max_contact_fraction: float = DEFAULT_MAX_CONTACT_FRACTION):
        if not 0.0 < float(max_contact_fraction) <= 1.0:
            raise ConfigError(f"max_contact_fraction is {max_contact_fraction}; expected a fraction in (0, 1]")
        self.max_contact_fraction = float(max_contact_fraction)

    def check(self, normal_map) -> GuardVerdict | None:
        f = normal_map.contact_fraction
        if f <= self.max_contact_fraction:
            return None
        return GuardVerdict(self.status, f"contact on {f:.0%} of the pad > {self.max_contact_fraction:.0%}: the "
                                         "background is not this sensor's (capture one with `equitac capture "
                                         "--background` and call reconstructor.set_background)", f)
