"""Translation mode (issue 23, item 3): correct the chunk for the object's slip on the pad too.

Off by default (`SlipCorrectionConfig.enabled = False`: the chunk is the yaw corrector's, unchanged).
It extends a TactileCorrector without touching the yaw contract: every call runs the yaw correct()
first (status, hold / decay as before; the yaw stage sees the map recentred by the commanded shift,
RecentringEstimator), then, on a frame the yaw stage applied, estimation.pad_shift's slip d (TCP frame, m, observable directions only) and a bounded
proportional step of the commanded shift `delta` towards it. The chunk sent is

    T_i @ Rot_z(alpha) @ Trans(-delta)

the exact inverse of the object's in-hand pose (R(theta), d) once alpha = -theta and delta = d: the
object back where the demonstrations held it, in the world. Any rigid motion of the object in the
pad plane is a turn about the pad centre (the TCP) followed by a translation, so a turn about an
off-centre contact pivot is included: its r x theta shows up in d.

Contract of the commanded shift (the yaw's, written for a vector, m):
* it moves by at most max_shift_step_m per call and max_shift_rate_m_s times the time since it last
  moved (a decay: since the previous call), Euclidean norm, whatever the statuses; |delta| <= max_shift_m;
* only observable directions move it: the component of (d - delta) along an unobservable axis is held,
  never guessed (a straw sliding along itself);
* a call whose yaw frame is refused, or whose slip is not measured (no observable direction, a poor
  match), holds delta; after the corrector's hold_s without a trusted slip, on_hold_expired applies
  ("hold" keeps it, "decay" moves it to 0 within the clamps, "reset" drops it, the corrector's setting).
SlipCorrector is a TactileCorrector (built from one's parts), so every adapter that takes a corrector
takes it: its results are CorrectionResults whose chunk carries the shift, and `shift_m` is what the
LeRobot adapter's proprioception takes out of the pose it shows the base policy beside alpha.
Thread-safe: a call holds the corrector's lock (reentrant) throughout.
"""
from __future__ import annotations

import enum
import math
import time
from dataclasses import dataclass, field
from dataclasses import fields as dataclass_fields
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import ConfigDict, Field

from equitac_sdk.chunk import ActionChunk
from equitac_sdk.configuration import EquitacConfig, coerce_config
from equitac_sdk.correction.corrector import CorrectionResult, TactileCorrector
from equitac_sdk.correction.frame_memo import memoize_stages
from equitac_sdk.errors import ConfigError
from equitac_sdk.estimation.pad_shift import PadShift
from equitac_sdk.estimation.refinement import RefinedYawEstimator
from equitac_sdk.tactile import NormalMap, TactileFrame


class SlipCorrectionConfig(EquitacConfig):
    """Settings of SlipCorrector (units in the names). enabled=False: the yaw corrector's chunk, unchanged."""

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    enabled: bool = Field(default=False, description="False: no translation is applied (delta stays 0).")
    k_p: float = Field(default=0.5, gt=0.0, lt=1.0, description="Proportional gain of the shift step, in (0, 1).")
    max_shift_step_m: float = Field(default=0.001, gt=0.0, le=0.01,
                                    description="Largest change of the commanded shift per call, m (norm).")
    max_shift_rate_m_s: float = Field(default=0.01, gt=0.0, le=0.1,
                                      description="Largest rate of change of the commanded shift, m/s (norm).")
    max_shift_m: float = Field(default=0.004, gt=0.0, le=0.02,
                               description="Largest commanded shift, m (norm): a slip beyond it is clipped.")
    min_match: float = Field(default=0.3, ge=-1.0, le=1.0,
                             description="A registration match (PadShift.match) below this is not applied.")
    recentre_yaw: bool = Field(default=True, description="The yaw stage estimates on the map recentred by the "
                                                        "commanded shift (RecentringEstimator); with the mode off "
                                                        "the shift is 0 and nothing changes.")
    register_yaw: bool = Field(default=False, description="The yaw stage's alpha_t refined by the (x, y, yaw) "
                                                          "registration (refinement.RefinedYawEstimator with the "
                                                          "shifter's refine(), PadShiftConfig.yaw_window_deg > 0).")
    max_registration_offset_mm: float = Field(
        default=1.0, gt=0.0, le=10.0,
        description="register_yaw applies only where the canonical contact's centroid (the shifter's "
                    "reference_centroid_mm) lies within this of the pad centre, mm: the registration turns the "
                    "canonical field rigidly, which a domed gel allows about its centre only (a stick grasped "
                    "2 / 4 mm off centre read 0.3-0.9 / 3-4 deg off; docs/slip.md). Beyond it the network's "
                    "yaw is kept and yaw_registration says why.")


class SlipStatus(str, enum.Enum):
    """What the call did with the commanded shift."""

    DISABLED = "disabled"            # the mode is off: delta 0
    APPLIED = "applied"              # a measured slip moved delta (observable directions only)
    YAW_REFUSED = "yaw_refused"      # the corrector refused the frame: delta held (or decayed after hold_s)
    UNOBSERVABLE = "unobservable"    # no direction of the slip observable: delta held
    LOW_MATCH = "low_match"          # the registration does not match the canonical grasp: delta held


@dataclass(frozen=True)
class SlipState:
    """The commanded shift and its timers (corrector clock, s). shift_m: (2,) TCP frame x, y, m."""

    shift_m: tuple[float, float] = (0.0, 0.0)
    last_update_s: float | None = None
    last_trusted_s: float | None = None
    last_call_s: float | None = None


@dataclass(frozen=True)
class SlipCorrectionResult(CorrectionResult):
    """A CorrectionResult (status, alpha, ... are the yaw's) whose chunk also carries the shift.

    chunk: T_i @ Rot_z(alpha) @ Trans(-shift_m), (m, 4, 4) world, m: the chunk to send.
    yaw: the yaw stage's own CorrectionResult (its chunk is the yaw-only one, T_i @ Rot_z(alpha)).
    slip_status: SlipStatus (status is the yaw's). shift_m: (2,) commanded shift now, TCP frame, m.
    step_m: its change by this call. pad_shift: the slip measured on this frame (None: not measured). shift_limited: a clamp cut
    the step. slip_message: why. slip_state: the SlipState after this call (what commit() adopts).
    """

    yaw: CorrectionResult | None = None
    slip_status: SlipStatus = SlipStatus.DISABLED
    shift_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    step_m: np.ndarray = field(default_factory=lambda: np.zeros(2))
    pad_shift: PadShift | None = None
    shift_limited: bool = False
    slip_message: str = ""
    slip_state: SlipState | None = None


def clamp_shift_step(step_m: np.ndarray, max_step_m: float, max_rate_m_s: float,
                     dt_s: float | None) -> tuple[np.ndarray, bool]:
    """A (2,) shift step bounded in norm by max_step_m and max_rate_m_s * dt_s (dt None: the per-call bound only)."""
    bound = float(max_step_m)
    if dt_s is not None:
        bound = min(bound, float(max_rate_m_s) * max(float(dt_s), 0.0))
    norm = float(np.hypot(step_m[0], step_m[1]))
    if norm <= bound:
        return np.array(step_m, dtype=np.float64), False
    return np.asarray(step_m, dtype=np.float64) * (bound / norm), True


def step_fraction_within(old_m: np.ndarray, step_m: np.ndarray, radius_m: float) -> float:
    """The largest s in [0, 1] with |old_m + s step_m| <= radius_m ((2,) m; |old_m| <= radius_m, rounding aside).

    The absolute bound shortens the step along itself, so a component the step does not have (an
    unobservable direction) stays as it was; scaling old + step back onto the disc would move it.
    """
    a = float(step_m[0] * step_m[0] + step_m[1] * step_m[1])
    if a == 0.0:
        return 0.0
    b = float(old_m[0] * step_m[0] + old_m[1] * step_m[1])
    c = min(float(old_m[0] * old_m[0] + old_m[1] * old_m[1]) - float(radius_m) ** 2, 0.0)  # old on the disc
    s = (-b + math.sqrt(b * b - a * c)) / a  # the root of a s^2 + 2 b s + c = 0 that is >= 0
    return min(max(s, 0.0), 1.0)


def observable_projection_tcp(pad_shift: PadShift, yaw_sign: int, sensor_yaw_in_tcp_rad: float) -> np.ndarray:
    """(2, 2) projector onto the observable directions of a PadShift, expressed in the TCP frame."""
    axes = np.stack([np.cos(pad_shift.axes_rad), np.sin(pad_shift.axes_rad)], -1)[np.asarray(pad_shift.observable)]
    c, s = math.cos(sensor_yaw_in_tcp_rad), math.sin(sensor_yaw_in_tcp_rad)
    m = np.array([[c, -s], [s, c]]) @ np.diag([1.0, float(yaw_sign)])  # sensor -> TCP (pad_shift.sensor_to_tcp_m)
    u = axes @ m.T
    return u.T @ u


def recentred(normal_map: NormalMap, shift_sensor_mm) -> NormalMap:
    """The map with its content moved by -shift_sensor_mm (sensor x right, y up; whole pixels): a contact
    slid by that much is put back where the canonical frames had it. Uncovered pixels are flat, out of
    contact. New arrays; the input is not modified."""
    dc = int(round(float(shift_sensor_mm[0]) / normal_map.mm_per_px))
    dr = int(round(float(shift_sensor_mm[1]) / normal_map.mm_per_px))  # y up: content moves down by -y
    if dc == 0 and dr == 0:
        return normal_map
    h, w = normal_map.contact_mask.shape
    normals = np.zeros_like(normal_map.normals)
    normals[..., 2] = 1.0
    mask = np.zeros_like(normal_map.contact_mask)
    if abs(dr) < h and abs(dc) < w:
        dst = (slice(max(dr, 0), h + min(dr, 0)), slice(max(-dc, 0), w + min(-dc, 0)))
        src = (slice(max(-dr, 0), h + min(-dr, 0)), slice(max(dc, 0), w + min(dc, 0)))
        normals[dst] = normal_map.normals[src]
        mask[dst] = normal_map.contact_mask[src]
    return NormalMap(normals, mask, normal_map.mm_per_px)


class RecentringEstimator:
    """The yaw stage on the map recentred by the commanded shift: the network sees the contact where the
    canonical frames had it, not slid (the default estimator read a stem slid 2 / 4 / 6 mm 3.1 / 4.8 / 6.9 deg
    off on average, against 1.0 deg in place). Other attributes are the inner estimator's."""

    def __init__(self, inner: Any, shift_sensor_mm):
        self.__dict__["inner"] = inner
        self.__dict__["shift_sensor_mm"] = shift_sensor_mm  # callable: () -> (2,) mm, the shift to undo

    def estimate(self, normal_map: NormalMap):
        return self.inner.estimate(recentred(normal_map, self.shift_sensor_mm()))

    def __getattr__(self, name: str) -> Any:
        return getattr(self.__dict__["inner"], name)


def tcp_to_sensor_mm(shift_tcp_m, yaw_sign: int, sensor_yaw_in_tcp_rad: float) -> np.ndarray:
    """(2,) TCP-frame shift, m -> (2,) sensor-frame shift, mm: the inverse of pad_shift.sensor_to_tcp_m."""
    c, s = math.cos(sensor_yaw_in_tcp_rad), math.sin(sensor_yaw_in_tcp_rad)
    x, y = float(shift_tcp_m[0]), float(shift_tcp_m[1])
    return np.array([c * x + s * y, float(yaw_sign) * (-s * x + c * y)]) * 1e3


def apply_shift_in_tcp_frame(T_world_tcp, shift_m) -> np.ndarray:
    """(..., 4, 4) T @ Trans(-shift_m): each pose moved by -shift_m (2,) along its own TCP x, y (m). New array."""
    T = np.array(T_world_tcp, dtype=np.float64)
    T[..., :3, 3] -= T[..., :3, :2] @ np.asarray(shift_m, dtype=np.float64)
    return T


def translated_in_tcp(chunk: ActionChunk, shift_m: np.ndarray) -> ActionChunk:
    """chunk @ Trans(-shift_m) (apply_shift_in_tcp_frame), a new chunk; the chunk itself for a zero shift."""
    if shift_m[0] == 0.0 and shift_m[1] == 0.0:
        return chunk
    return chunk.with_poses(apply_shift_in_tcp_frame(chunk.T_world_tcp, shift_m))


class SlipCorrector(TactileCorrector):
    """A TactileCorrector with the translation mode (module docstring): a drop-in wherever one is taken.

    corrector: the yaw corrector whose parts it is built from (stages, config, residual policy, clock,
        provenance, guard, state); that object itself is left as it is: use this one in its place.
        The stages get the frame memo, so the normal map the yaw stage reconstructed is handed to the
        slip stage without a second reconstruction.
    shifter: an estimation.pad_shift.PadShiftEstimator on the bundle's canonical normal maps (or any object
        with estimate(normal_map, alpha_t_rad) -> PadShift); its yaw_sign must be the corrector's.
    config: SlipCorrectionConfig (a dict of its fields, or None: the defaults, off).
    yaw_registration: a line saying whether the yaw stage is registered with the shift, and why not.
    correct() returns a SlipCorrectionResult; commit=False leaves both the yaw's and the shift's state as
    they are (commit(result) adopts both); reset() zeroes the shift too.
    """

    def __init__(self, corrector: TactileCorrector, shifter: Any, config: SlipCorrectionConfig | dict | None = None):
        if not isinstance(corrector, TactileCorrector):
            raise ConfigError(f"corrector is a {type(corrector).__name__}; expected a TactileCorrector")
        if not callable(getattr(shifter, "estimate", None)):
            raise ConfigError(f"shifter {type(shifter).__name__} lacks estimate(normal_map, alpha_t_rad)")
        slip_config = coerce_config(config, SlipCorrectionConfig)
        shifter_cfg = getattr(shifter, "config", None)
        yaw_sign = int(getattr(shifter_cfg, "yaw_sign", corrector.config.yaw_sign))
        if yaw_sign != corrector.config.yaw_sign:
            raise ConfigError(f"the shifter's yaw_sign {yaw_sign} differs from the corrector's "
                              f"{corrector.config.yaw_sign}; expected one sensor mount")
        guard = corrector.guard
        reach = getattr(shifter_cfg, "max_shift_mm", None)
        if slip_config.enabled and reach is not None:  # a layout guard must accept the slides the mode corrects
            from equitac_sdk.guards.layout import widen_layout_guards

            guard = widen_layout_guards(guard, float(reach))
        super().__init__(corrector.reconstructor, corrector.estimator, corrector.config, corrector.residual_policy,
                         corrector._clock, corrector.provenance, guard)
        self._state = corrector.state
        self.slip_config = slip_config
        self._yaw_sign = yaw_sign
        self._sensor_turn = float(getattr(shifter_cfg, "sensor_yaw_in_tcp_rad", 0.0))
        self.shifter = shifter
        self._slip = SlipState()
        # the memo first, around the network itself: a yaw stage that recentres by the commanded shift gives
        # another answer for the same frame once the shift moved (a memo around it would keep the first one)
        memoize_stages(self)
        if slip_config.recentre_yaw:
            self.estimator = RecentringEstimator(self.estimator, self._shift_sensor_mm)
        self.yaw_registration = "off (register_yaw False)"
        if slip_config.register_yaw:
            if not callable(getattr(shifter, "refine", None)) or not getattr(shifter_cfg, "yaw_window_deg", 1.0):
                raise ConfigError("register_yaw needs a shifter with refine() (PadShiftEstimator's: the yaw registered "
                                  "with the shift) and PadShiftConfig.yaw_window_deg > 0; expected e.g. "
                                  "PadShiftConfig(yaw_window_deg=4.5)")
            centroid = np.asarray(getattr(shifter, "reference_centroid_mm", (0.0, 0.0)), dtype=np.float64)
            off = float(np.hypot(centroid[0], centroid[1]))
            if off > slip_config.max_registration_offset_mm:
                self.yaw_registration = (f"off: the canonical contact sits {off:.1f} mm off the pad centre "
                                         f"(> max_registration_offset_mm {slip_config.max_registration_offset_mm:g}); "
                                         "the network's yaw is kept")
            else:
                self.estimator = RefinedYawEstimator(self.estimator, shifter)  # the network, then the registration
                self.yaw_registration = f"on (the canonical contact {off:.1f} mm off the pad centre)"

    def _shift_sensor_mm(self) -> np.ndarray:
        """The commanded shift in the sensor frame (mm): what the recentring yaw stage undoes."""
        return tcp_to_sensor_mm(self._slip.shift_m, self._yaw_sign, self._sensor_turn)

    @classmethod
    def from_bundle(cls, path=None, clock=None, precision: str | None = None, *, shifter: Any = None,
                    slip_config: SlipCorrectionConfig | dict | None = None, pad_shift: Any = None,
                    **overrides) -> "SlipCorrector":
        """TactileCorrector.from_bundle(path, clock, precision, **overrides) with the translation mode.

        shifter: a PadShiftEstimator, or None: one on the canonical normal maps the bundle stores
        (`equitac bundle --canonical DIR` writes them, manifest refinement_file), with pad_shift's settings
        (a PadShiftConfig or a dict of its fields; yaw_sign is the bundle's). ConfigError when neither is there.
        """
        corrector = TactileCorrector.from_bundle(path, clock=clock, precision=precision, **overrides)
        if shifter is None:
            shifter = bundle_shifter(path, corrector, pad_shift)
        return cls(corrector, shifter, slip_config)

    @property
    def slip_state(self) -> SlipState:
        return self._slip

    @property
    def shift_m(self) -> np.ndarray:
        """(2,) the commanded shift now, TCP frame x, y, m (a copy)."""
        return np.array(self._slip.shift_m)

    def reset(self, alpha_rad: float = 0.0) -> None:
        """New grasp: TactileCorrector.reset(alpha_rad) and the shift back to 0."""
        with self.lock:
            super().reset(alpha_rad)
            self._slip = SlipState()

    def commit(self, result: CorrectionResult) -> None:
        """Adopt the yaw's and the shift's state of a result computed with correct(..., commit=False)."""
        with self.lock:
            super().commit(result)
            if isinstance(result, SlipCorrectionResult) and result.slip_state is not None:
                self._slip = result.slip_state

    def correct(self, chunk: ActionChunk, tactile_frame: TactileFrame | np.ndarray | None, *,
                commit: bool = True) -> SlipCorrectionResult:
        """TactileCorrector.correct(), then the shift step; the result's chunk is always the one to send."""
        with self.lock:
            yaw = super().correct(chunk, tactile_frame, commit=commit)
            result = self._shift_step(tactile_frame, yaw)
            if commit:
                self._slip = result.slip_state if result.slip_state is not None else self._slip
            return result

    def _shift_step(self, tactile_frame, yaw: CorrectionResult) -> SlipCorrectionResult:
        cfg, state = self.slip_config, self._slip
        now = float(yaw.computed_at_s if yaw.computed_at_s is not None else time.monotonic())
        old = np.array(state.shift_m)
        if not cfg.enabled:
            return self._shift_result(yaw, SlipStatus.DISABLED, old, old, None, False, "translation mode off",
                                      state.last_update_s, state.last_trusted_s, now)
        pad_shift = None
        why = f"the yaw frame was refused ({yaw.status.value})"
        status = SlipStatus.YAW_REFUSED
        if yaw.applied and yaw.alpha_t_rad is not None and yaw.estimate is not None:
            image = tactile_frame.image if isinstance(tactile_frame, TactileFrame) else tactile_frame
            normal_map = self.reconstructor.reconstruct(image)  # the memo: the map the yaw stage used
            pad_shift = self.shifter.estimate(normal_map, float(yaw.estimate.alpha_t_rad))
            if not isinstance(pad_shift, PadShift):
                raise ConfigError(f"shifter returned a {type(pad_shift).__name__}; expected a PadShift")
            finite = (np.all(np.isfinite(pad_shift.shift_tcp_m)) and np.all(np.isfinite(pad_shift.axes_rad))
                      and math.isfinite(pad_shift.match))
            if not finite:  # a shifter's estimate that cannot be trusted: held, like a poor match
                status, why = SlipStatus.LOW_MATCH, "the slip estimate is not finite"
            elif not pad_shift.any_observable:
                status, why = SlipStatus.UNOBSERVABLE, "no direction of the slip observable"
            elif pad_shift.match < cfg.min_match:
                status, why = SlipStatus.LOW_MATCH, f"match {pad_shift.match:.2f} < min_match {cfg.min_match:.2f}"
            else:
                target = np.asarray(pad_shift.shift_tcp_m[:2], dtype=np.float64)
                norm = float(np.hypot(*target))
                if norm > cfg.max_shift_m:
                    target = target * (cfg.max_shift_m / norm)
                proj = observable_projection_tcp(pad_shift, self._yaw_sign, self._sensor_turn)
                raw = cfg.k_p * (proj @ (target - old))  # unobservable components of the error: held
                dt = None if state.last_update_s is None else now - state.last_update_s
                step, limited = clamp_shift_step(raw, cfg.max_shift_step_m, cfg.max_shift_rate_m_s, dt)
                new = old + step
                norm = float(np.hypot(*new))
                if norm > cfg.max_shift_m:  # never beyond the absolute bound (the step only shrinks, along itself)
                    new, limited = old + step * step_fraction_within(old, step, cfg.max_shift_m), True
                return self._shift_result(yaw, SlipStatus.APPLIED, old, new, pad_shift, limited,
                                          "slip applied" + (" (bounded)" if limited else ""), now, now, now)
        new, note, changed = self._shift_fallback(old, now)
        return self._shift_result(yaw, status, old, new, pad_shift, False, f"{why}; {note}",
                                  now if changed else state.last_update_s, state.last_trusted_s, now)

    def _shift_fallback(self, old: np.ndarray, now: float) -> tuple[np.ndarray, str, bool]:
        """(shift after an unapplied call, a note, whether it changed): hold, then the corrector's on_hold_expired."""
        cfg, ycfg, state = self.slip_config, self.config, self._slip
        if not old.any():
            return old, "no shift applied", False
        held_for = math.inf if state.last_trusted_s is None else now - state.last_trusted_s
        if held_for <= ycfg.hold_s or ycfg.on_hold_expired == "hold":
            return old, f"shift held at {old * 1e3} mm", False
        if ycfg.on_hold_expired == "reset":
            return np.zeros(2), "shift reset to 0 (on_hold_expired='reset')", True
        since = state.last_call_s if state.last_call_s is not None else state.last_update_s
        dt = None if since is None else now - since
        step, _ = clamp_shift_step(-old, cfg.max_shift_step_m, cfg.max_shift_rate_m_s, dt)
        new = old + step
        new = np.where(np.abs(new) < 1e-12, 0.0, new)
        return new, "shift decaying", bool(np.any(new != old))

    def _shift_result(self, yaw: CorrectionResult, status, old, new, pad_shift, limited, message, last_update,
                      last_trusted, now) -> SlipCorrectionResult:
        slip_state = SlipState((float(new[0]), float(new[1])), last_update, last_trusted, now)
        shift = np.array(new, dtype=np.float64)
        shift.setflags(write=False)
        step = np.array(new - old, dtype=np.float64)
        step.setflags(write=False)
        fields = {f.name: getattr(yaw, f.name) for f in dataclass_fields(CorrectionResult)}
        fields["chunk"] = translated_in_tcp(yaw.chunk, shift)
        return SlipCorrectionResult(**fields, yaw=yaw, slip_status=status, shift_m=shift,
                                    step_m=step, pad_shift=pad_shift, shift_limited=bool(limited),
                                    slip_message=message, slip_state=slip_state)


def bundle_shifter(path, corrector: TactileCorrector, pad_shift: Any = None):
    """A PadShiftEstimator on the canonical normal maps a bundle stores (its manifest's refinement_file)."""
    from equitac_sdk.bundle import DEFAULT_BUNDLE
    from equitac_sdk.bundle_format import maps_mm_per_px
    from equitac_sdk.estimation.pad_shift import PadShiftConfig, PadShiftEstimator
    from equitac_sdk.estimation.refinement import load_references

    folder = DEFAULT_BUNDLE if path is None else Path(path)
    name = getattr(corrector.provenance, "refinement_file", None)
    if name is None:
        raise ConfigError(f"bundle {folder} stores no canonical normal maps; expected a bundle made with `equitac "
                          "bundle --canonical DIR`, or shifter=PadShiftEstimator(canonical normal maps, mm_per_px)")
    refs = load_references(folder / name)
    hw = corrector.provenance.runtime_reconstruct_hw_px  # the size and pitch of the maps it reconstructs
    cfg = coerce_config(pad_shift, PadShiftConfig).model_copy(update={"yaw_sign": corrector.config.yaw_sign})
    return PadShiftEstimator(refs, maps_mm_per_px(corrector.reconstructor, hw), cfg, frame_hw_px=hw)
