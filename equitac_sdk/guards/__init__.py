"""Guards: frames the corrector must not act on, told apart from frames it may.

* background (guards.background): the no-contact frame in use is another
  sensor's (set-up check against the calibration's stored statistics, and a
  per-frame refusal of whole-pad "contact", status `background_mismatch`);
* unknown object (guards.unknown_object): the contact does not match the
  signature of the estimator's training object stored in the bundle (status
  `unknown_object`);
* layout (guards.layout): the frame turned back by its yaw estimate does not
  correlate with the canonical normal maps (status `unknown_object`).

A guard has `check(normal_map) -> GuardVerdict | None`; TactileCorrector(guard=...)
runs it after the no-contact check, and a guard's optional
`check_estimate(normal_map, estimate)` once the estimator has read the yaw. Runtime code: numpy + OpenCV only.
"""
from equitac_sdk.guards.background import (BackgroundCheckGuard, BackgroundComparison, BackgroundMismatchError, BackgroundMismatchWarning,
                                           WholeFrameContactGuard, check_reconstructor_background,
                                           compare_background)
from equitac_sdk.guards.layout import LayoutGuard, LayoutGuardConfig
from equitac_sdk.guards.unknown_object import FrameGuards, ObjectSignature, UnknownObjectGuard, fit_signature
from equitac_sdk.guards.verdict import GuardVerdict

__all__ = ["BackgroundCheckGuard", "BackgroundComparison", "BackgroundMismatchError", "BackgroundMismatchWarning", "WholeFrameContactGuard",
           "check_reconstructor_background", "compare_background", "FrameGuards", "ObjectSignature",
           "UnknownObjectGuard", "fit_signature", "GuardVerdict", "LayoutGuard", "LayoutGuardConfig"]
