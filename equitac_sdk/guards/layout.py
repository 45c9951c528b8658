"""Layout guard: does the frame, turned back by its yaw estimate, show the canonical contact's layout?

Why: the contact-feature signature (guards.unknown_object) summarises a contact by ten shape numbers.
Objects of one family share them at some grip force (a 4 mm brush handle and a 3.4 mm stem, screws of
one diameter), and the grip presses that let a signature accept every force of the task let those
through too. This guard compares the whole in-plane normal field: the frame turned back by the yaw
the estimator read, registered against the canonical normal maps (and each grip press, registered on
its own) at every shift up to max_shift_mm, scored by the normalised correlation
(estimation.pad_shift.PadShiftEstimator.similarity). A deeper or lighter press scales the normals and
widens or narrows the contact, which the correlation tolerates; a ferrule band where a node and a thorn
should be, or another thread pitch, it does not. Measured with `equitac bench unknown-object --layout`
(docs/gelsight_mini.md).

It needs the yaw, so it runs after the estimator: check_estimate(normal_map, estimate), status
`unknown_object` as the signature's (TactileCorrector calls it on frames the estimator read with enough
confidence). Runtime code: numpy + OpenCV only.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import ConfigDict, Field

from equitac_sdk.configuration import EquitacConfig, coerce_config
from equitac_sdk.estimation.pad_shift import PadShiftEstimator
from equitac_sdk.geometry.so2 import wrap_to_half_pi_float
from equitac_sdk.guards.unknown_object import FrameGuards
from equitac_sdk.guards.verdict import GuardVerdict


class LayoutGuardConfig(EquitacConfig):
    """Settings of LayoutGuard (stored in a bundle's manifest as `layout_guard`).

    min_similarity: a frame whose best normalised correlation with the canonical (or a grip press's) field is
        below this is refused (-1..1). The default is from exploratory runs on the library objects; `equitac bench
        unknown-object --layout` with grip presses: no own frame refused over 0.5-1.2 mm presses, offsets up to
        1 mm and all yaws, 96.8 % of other objects' frames refused (docs/gelsight_mini.md).
    max_shift_mm: the largest slide of the contact on the pad the registration searches, mm (a slide further than
        this is matched on what of it is still in reach; estimation.pad_shift.PadShiftConfig.max_shift_mm).
    reference_yaw_rad: the estimator's alpha_t that means "as in the canonical frames" (CorrectorConfig's).
    yaw_window_deg / yaw_step_deg: the frame is also turned back by the estimate +-k yaw_step_deg up to
        yaw_window_deg, nearest first, and the best correlation counts: the guard asks whether this is the object,
        not whether the estimate is exact (the shipped key estimator reads a 0.6 mm press 6 deg off, which the
        correlation at the estimate alone refused). 0: at the estimate only.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    min_similarity: float = Field(default=0.75, ge=-1.0, le=1.0)
    max_shift_mm: float = Field(default=3.2, gt=0.0, le=20.0)
    reference_yaw_rad: float = Field(default=0.0, ge=-math.pi / 2, lt=math.pi / 2)
    yaw_window_deg: float = Field(default=6.0, ge=0.0, le=45.0)
    yaw_step_deg: float = Field(default=3.0, gt=0.0, le=45.0)

    def yaw_offsets_rad(self) -> np.ndarray:
        """(m,) the offsets about the estimate the frame is scored at, rad: 0, then +-step, +-2 step, ..."""
        k = int(math.floor(self.yaw_window_deg / self.yaw_step_deg + 1e-9))
        steps = [0] + [s * j for j in range(1, k + 1) for s in (1, -1)]
        return np.radians(np.asarray(steps, dtype=np.float64) * self.yaw_step_deg)


class LayoutGuard:
    """Refuses frames whose turned-back normal field does not correlate with the canonical one (module docstring).

    references: (n, H, W, 3) canonical normal maps (or their centred squares, with frame_hw_px), sensor frame;
    mm_per_px: their pitch; grip_presses: optional (m, ...) maps of the object at the canonical yaw pressed at
    other grip forces, each a reference of its own; trained_on: the object's name, for messages.
    """

    status = "unknown_object"

    def __init__(self, references, mm_per_px: float, config: LayoutGuardConfig | dict | None = None, *,
                 grip_presses=None, frame_hw_px: tuple[int, int] | None = None, trained_on: str = "unnamed"):
        self.config = coerce_config(config, LayoutGuardConfig)
        refs = np.asarray(references)
        grips = None if grip_presses is None or len(grip_presses) == 0 else np.asarray(grip_presses)
        self._parts = (refs, float(mm_per_px), grips, frame_hw_px)  # widened() rebuilds the registration from them
        self.registration = PadShiftEstimator(
            refs, mm_per_px, {"max_shift_mm": self.config.max_shift_mm,
                              "reference_yaw_rad": self.config.reference_yaw_rad},
            frame_hw_px=frame_hw_px, alternates=grips)
        self.references = int(refs.shape[0])
        self.grip_presses = 0 if grips is None else int(grips.shape[0])
        self.trained_on = str(trained_on)
        self._offsets = tuple(float(d) for d in self.config.yaw_offsets_rad())

    def widened(self, max_shift_mm: float) -> "LayoutGuard":
        """This guard searching slides up to max_shift_mm (itself where it already does): the translation mode's
        slides (2-6 mm) reach past the yaw-only default, and a frame slid beyond the search is matched on
        what of it is still in reach (the simulated key slid 4.5 mm correlated 0.24 at 3.2 mm, 0.89 at 6.5)."""
        if max_shift_mm <= self.config.max_shift_mm:
            return self
        refs, mm_per_px, grips, hw = self._parts
        return LayoutGuard(refs, mm_per_px, self.config.model_copy(update={"max_shift_mm": float(max_shift_mm)}),
                           grip_presses=grips, frame_hw_px=hw, trained_on=self.trained_on)

    def similarity(self, normal_map, alpha_t_rad: float) -> float:
        """The best correlation over the yaw offsets about alpha_t_rad (config), stopping at the first that passes."""
        floor = self.config.min_similarity
        best = -1.0
        for d in self._offsets:
            best = max(best, self.registration.similarity(normal_map, wrap_to_half_pi_float(alpha_t_rad + d),
                                                          stop_at=floor))
            if best >= floor:
                break
        return best

    def check(self, normal_map) -> GuardVerdict | None:
        """Nothing before the yaw is known (FrameGuards' first pass): check_estimate decides."""
        return None

    def check_estimate(self, normal_map, estimate) -> GuardVerdict | None:
        """None (accepted) or the refusal, for a frame with contact and the estimator's YawEstimate of it."""
        if not normal_map.contact_mask.any():
            return None  # the no-contact check owns empty frames
        alpha = float(estimate.alpha_t_rad)
        if not math.isfinite(alpha):
            return None  # the corrector refuses a non-finite estimate itself
        similarity = self.similarity(normal_map, alpha)
        floor = self.config.min_similarity
        if similarity >= floor:
            return None
        refs = f"{self.references} canonical maps" + (f" and {self.grip_presses} grip presses"
                                                      if self.grip_presses else "")
        near = f" +-{self.config.yaw_window_deg:g}" if self.config.yaw_window_deg > 0 else ""
        return GuardVerdict(self.status, f"contact's layout does not look like {self.trained_on!r} at the estimated "
                                         f"yaw {math.degrees(alpha):+.1f}{near} deg (best correlation with its {refs} "
                                         f"{similarity:.2f} < min_similarity {floor:.2f})", similarity)


def widen_layout_guards(guard, max_shift_mm: float):
    """The guard (a LayoutGuard, FrameGuards of guards, anything else) with every layout guard searching slides up
    to max_shift_mm (LayoutGuard.widened); other guards as they are. A new FrameGuards where one changed."""
    if isinstance(guard, LayoutGuard):
        return guard.widened(max_shift_mm)
    if isinstance(guard, FrameGuards):
        members = tuple(widen_layout_guards(g, max_shift_mm) for g in guard.guards)
        return guard if all(a is b for a, b in zip(members, guard.guards)) else FrameGuards(members)
    return guard
