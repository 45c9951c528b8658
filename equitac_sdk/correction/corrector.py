"""TactileCorrector: frame -> normal map -> target yaw -> corrected chunk.

The corrector holds one piece of state, alpha (rad): the rotation about TCP z
it currently applies on top of the base policy. Each trusted frame moves alpha
towards the target, alpha <- alpha + K_p (alpha_t - alpha) (bounded), and the
returned chunk is base @ Rot_z(alpha) -- the same as right-multiplying the
chunk as corrected so far by the paper's T_r. The in-hand yaw persists across
chunks, so alpha does too; call reset() when a new grasp starts.

The refusal contract (docs/frames.md, "Faults"): a frame that cannot be
trusted (stale, no contact, implausible contact, low confidence, ...) keeps
the correction already applied: the returned chunk is the base chunk turned
by the current alpha and the status says why. The object is still in the
hand; losing one frame is no reason to turn the wrist back. So the commanded
yaw never moves by more than max_step_rad / max_rate_rad_s from one call to
the next, whatever the status. The base chunk object itself comes back only
while alpha is 0 (and always when the corrector is disabled, when alpha is 0
by construction). After hold_s without a trusted frame, config.on_hold_expired
decides: keep holding, decay to 0 within the clamps (default), or reset to 0.

One caller at a time: correct() takes the corrector's lock, so concurrent
callers are serialised (each sees the state the previous one left).

The clock: every reading must be a finite number of seconds that never goes
back (time.monotonic guarantees both). A reading that is not a number, NaN /
Inf, or earlier than the latest time the state records (the last call, the
last change of alpha, the last trusted frame) is a ClockError and changes
nothing; the same reading twice is fine (the rate bound then allows no
motion). So alpha never moves by more than max_step_rad per call, nor by more
than max_rate_rad_s times the clock time since it last moved, over any
sequence of calls. reset() starts a new time line (no rate history), so it is
also how a corrector continues after its clock was replaced or stepped back.
"""
from __future__ import annotations

import enum
import math
import threading
import time
from dataclasses import dataclass, field
from numbers import Real
from typing import Any, Callable

import numpy as np

from equitac_sdk.chunk import ActionChunk
from equitac_sdk.correction.config import CorrectorConfig
from equitac_sdk.correction.protocols import NormalReconstructor, ResidualPolicy, YawEstimate, YawEstimator
from equitac_sdk.correction.residual import ProportionalResidual, clamp_increment
from equitac_sdk.errors import (ArgumentTypeError, ChunkError, ClockError, ConcurrencyError, ConfigError, InputError,
                                NonFiniteError, value_repr)
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.tactile import MIN_FRAME_PX, NormalMap, TactileFrame, check_rgb_image


class CorrectionStatus(str, enum.Enum):
    """Why a call did or did not apply a new estimate (the value is the log string)."""

    APPLIED = "applied"
    DISABLED = "disabled"
    NO_FRAME = "no_frame"
    STALE_FRAME = "stale_frame"
    NO_CONTACT = "no_contact"
    CONTACT_IMPLAUSIBLE = "contact_implausible"
    LOW_CONFIDENCE = "low_confidence"
    UNKNOWN_OBJECT = "unknown_object"  # contact unlike the estimator's training object (equitac_sdk.guards)
    BACKGROUND_MISMATCH = "background_mismatch"  # the background is not this sensor's (equitac_sdk.guards)

    @property
    def applied(self) -> bool:
        return self is CorrectionStatus.APPLIED


class Fallback(str, enum.Enum):
    """What a refused call did with the correction already applied."""

    HOLD = "hold"      # kept as it was
    DECAY = "decay"    # turned towards 0 within the clamps (hold_s expired)
    RESET = "reset"    # dropped to 0 (hold_s expired, on_hold_expired='reset')


@dataclass(frozen=True)
class CorrectorState:
    """The corrector's whole state, as a value (see TactileCorrector.commit).

    alpha_rad: correction applied on top of the base chunk (rad, TCP z).
    last_update_s: corrector clock (monotonic s) when alpha last changed; the rate limit counts from it.
    last_trusted_s: when a frame was last applied (or reset() set a non-zero alpha); hold_s counts from it.
    version: number of state changes so far; a result can only be committed onto the state it was computed from.
    last_call_s: when correct() last ran; a decay moves at most max_rate_rad_s times the time since then.
    """

    alpha_rad: float = 0.0
    last_update_s: float | None = None
    last_trusted_s: float | None = None
    version: int = 0
    last_call_s: float | None = None

    @property
    def latest_s(self) -> float | None:
        """The latest clock time the state records (s), None after reset(0): the clock may not read earlier."""
        times = [t for t in (self.last_call_s, self.last_update_s, self.last_trusted_s) if t is not None]
        return max(times) if times else None


@dataclass(frozen=True)
class CorrectionResult:
    """What correct() did, and why.

    chunk: the chunk to send: base @ Rot_z(alpha_rad) (world frame, m); the
        input chunk object itself when alpha_rad is 0 and nothing was applied.
    status: why (APPLIED, or the reason the frame was refused).
    alpha_t_rad: target yaw about TCP z (rad, [-pi/2, pi/2)), None if not estimated.
    residual_rad: change of the correction made by this call (rad): the bounded
        K_p step when applied, the decay step (or reset) when refused after hold_s, else 0.
    alpha_rad: total correction about TCP z now applied on top of the base chunk (rad).
    fallback: for a refused frame, what happened to the correction (Fallback); None when applied.
    limited: a per-call or rate bound clipped the residual.
    timings_ms: per stage ("reconstruct", "guard" (frame guards), "estimate", "correct", "total"), ms.
    computed_at_s: corrector clock (monotonic s) when computed.
    state: the corrector state after this call (what commit() adopts).
    """

    chunk: ActionChunk
    status: CorrectionStatus
    alpha_t_rad: float | None
    residual_rad: float
    alpha_rad: float
    confidence: float | None
    contact: bool | None
    contact_fraction: float | None
    limited: bool
    message: str
    timings_ms: dict = field(default_factory=dict)
    estimate: YawEstimate | None = None
    computed_at_s: float | None = None
    fallback: Fallback | None = None
    state: CorrectorState | None = None

    @property
    def applied(self) -> bool:
        return self.status.applied


def check_alpha_rad(alpha_rad: Any, name: str = "alpha_rad") -> float:
    """A correction angle: a finite real number in [-pi/2, pi/2] rad (the range of alpha_t)."""
    if isinstance(alpha_rad, bool) or not isinstance(alpha_rad, (Real, np.floating, np.integer)):
        raise InputError(f"{name} is a {type(alpha_rad).__name__}; expected a number of rad in [-pi/2, pi/2]")
    try:
        value = float(alpha_rad)
    except OverflowError:
        value = math.inf
    if not math.isfinite(value):
        raise NonFiniteError(f"{name} is {value_repr(alpha_rad)}; expected a finite angle in [-pi/2, pi/2] rad")
    if not -math.pi / 2 <= value <= math.pi / 2:
        raise InputError(f"{name} = {value:.6g} rad; expected an in-hand yaw correction in [-pi/2, pi/2] rad "
                         "(the range of the double-angle estimate)")
    return value


class TactileCorrector:
    """The stable entry point: `correct(chunk, tactile_frame) -> CorrectionResult`.

    reconstructor / estimator: any objects with the NormalReconstructor /
    YawEstimator methods (the ONNX stages, or your own). residual_policy:
    defaults to the paper's proportional update; whatever it returns is bounded
    again by config's max_step_rad / max_rate_rad_s. clock: monotonic seconds,
    the clock TactileFrame timestamps use; a reading that is not a finite
    number, or earlier than the latest time the state records, is a ClockError
    and the call changes nothing (see the module docstring). Contract: alpha
    never moves by more than max_step_rad per call, nor by more than
    max_rate_rad_s times the clock time since it last moved (exceptions: reset()
    and on_hold_expired="reset", which the caller chose). Thread-safe: correct() serialises
    its callers with `lock` (an RLock; hold it to make a sequence of calls atomic).
    guard: optional equitac_sdk.guards object (unknown object, background mismatch),
    run after the contact checks (its check_estimate, where it has one, after the estimate's
    confidence check: the layout guard needs the yaw); its refusal is a status of its own (the
    correction held).
    """

    def __init__(self, reconstructor: NormalReconstructor, estimator: YawEstimator,
                 config: CorrectorConfig | None = None, residual_policy: ResidualPolicy | None = None,
                 clock: Callable[[], float] = time.monotonic, provenance: Any = None, guard: Any = None):
        config = config if config is not None else CorrectorConfig()
        if not isinstance(config, CorrectorConfig):
            raise ConfigError(f"config is a {type(config).__name__}; expected a CorrectorConfig")
        for name, stage, proto in (("reconstructor", reconstructor, NormalReconstructor),
                                   ("estimator", estimator, YawEstimator)):
            if not isinstance(stage, proto):
                raise ConfigError(f"{name} {type(stage).__name__} lacks the {proto.__name__} methods")
        if residual_policy is not None and not callable(getattr(residual_policy, "increment", None)):
            raise ConfigError(f"residual_policy {type(residual_policy).__name__} lacks increment(alpha_t, alpha, dt)")
        if not callable(clock):
            raise ConfigError(f"clock is a {type(clock).__name__}; expected a callable returning monotonic seconds")
        self._config = config
        self.reconstructor = reconstructor
        self.estimator = estimator
        self.residual_policy = residual_policy or ProportionalResidual(
            config.k_p, config.max_step_rad, config.max_rate_rad_s)
        self._clock = clock
        self.provenance = provenance  # e.g. the BundleManifest it was loaded from
        self.lock = threading.RLock()
        self._state = CorrectorState()
        # optional frame guard (equitac_sdk.guards): check(normal_map) -> GuardVerdict | None, and optionally
        # check_estimate(normal_map, estimate) -> GuardVerdict | None once the yaw is read
        self.guard = guard

    @classmethod
    def from_bundle(cls, path=None, clock=None, precision: str | None = None, **overrides) -> "TactileCorrector":
        """Load reconstructor + estimator + config from a bundle (default: the shipped one).

        precision: 'fp32' or 'int8' estimator; None = the one the bundle names (its estimator_precision).
        overrides: CorrectorConfig fields, e.g. from_bundle(k_p=0.3).
        """
        from equitac_sdk.bundle_format import bundle_parts

        return cls(**bundle_parts(path, clock=clock, precision=precision, **overrides))

    # -- state ---------------------------------------------------------------------
    @property
    def config(self) -> CorrectorConfig:
        """The configuration (read-only: build a new corrector to change it)."""
        return self._config

    @property
    def alpha_rad(self) -> float:
        """Correction about TCP z currently applied on top of the base chunk (rad)."""
        return self._state.alpha_rad

    @property
    def state(self) -> CorrectorState:
        """The whole state as a value (alpha, rate and hold timers, version)."""
        return self._state

    def reset(self, alpha_rad: float = 0.0) -> None:
        """Start over (new grasp): correction alpha_rad (default 0, in [-pi/2, pi/2] rad), no rate history.

        A non-zero alpha counts as trusted now (hold_s starts: the clock is read, ClockError if its reading
        is not a finite number); a disabled corrector only takes 0. The clock's time line starts over too:
        the next correct() may read any finite time.
        """
        alpha = check_alpha_rad(alpha_rad)
        if alpha != 0.0 and not self._config.enabled:
            raise ConfigError("this corrector is disabled (enabled=False): it applies no correction, so reset() "
                              f"takes only 0; got {alpha!r} rad")
        with self.lock:
            trusted = self._read_clock() if alpha != 0.0 else None  # a new time line: not checked against the old
            self._state = CorrectorState(alpha, None, trusted, self._state.version + 1)

    def commit(self, result: CorrectionResult) -> None:
        """Adopt the state of a result computed with correct(..., commit=False).

        Raises ConcurrencyError if another call changed the state since that result was computed.
        """
        if not isinstance(result, CorrectionResult) or result.state is None:
            raise InputError(f"commit() takes a CorrectionResult from this corrector's correct(); "
                             f"got a {type(result).__name__}")
        with self.lock:
            if result.state.version != self._state.version + 1:
                raise ConcurrencyError(
                    f"the result was computed on state version {result.state.version - 1}, the corrector is at "
                    f"{self._state.version}: another call changed it in between; compute the result again")
            self._state = result.state

    # -- the call ------------------------------------------------------------------
    def correct(self, chunk: ActionChunk, tactile_frame: TactileFrame | np.ndarray | None, *,
                commit: bool = True) -> CorrectionResult:
        """Correct `chunk` with one tactile frame.

        chunk: ActionChunk from the base policy, uncorrected (T_world_tcp, m).
        tactile_frame: TactileFrame ((H, W, 3) uint8 RGB + capture time in
        monotonic s on this corrector's clock), an (H, W, 3) uint8 RGB array
        taken as captured now, or None when no frame is available (status
        NO_FRAME: the correction is held like for any refused frame). commit=False computes the result without
        changing the corrector's state (see commit()); the joint-space path
        uses it to keep the state when IK refuses the corrected chunk.
        Returns a CorrectionResult; its chunk is always the one to send (see
        the module docstring for the refusal contract). Raises InputError
        subclasses for malformed input (ArgumentTypeError: commit is not True
        or False; ClockError: the clock's reading is not a finite number or is
        earlier than the state's latest time); nothing passed in is modified,
        and the state is unchanged when a call raises.
        """
        if commit is not True and commit is not False:
            raise ArgumentTypeError(f"commit is a {type(commit).__name__} ({value_repr(commit)}); "
                                    "expected True or False")
        with self.lock:
            return self._correct(chunk, tactile_frame, commit)

    def _correct(self, chunk, tactile_frame, commit: bool) -> CorrectionResult:
        t0 = time.perf_counter()
        if not isinstance(chunk, ActionChunk):
            raise ChunkError(f"chunk is a {type(chunk).__name__}; expected an ActionChunk "
                             "(see ActionChunk.from_array for the supported formats)")
        now = self._read_clock()
        state = self._state
        latest = state.last_call_s  # the latest time whenever set (each call records its own); else after reset()
        if latest is None:
            latest = state.latest_s
        if latest is not None and now < latest:
            raise ClockError(f"the corrector clock went back: it reads {now!r} s, earlier than {latest!r} s, the "
                             "latest time this corrector recorded; expected monotonic seconds that never decrease "
                             "(time.monotonic); reset() starts a new time line")
        if tactile_frame is None:
            image, stamp = None, now  # stamp unused: a missing frame is refused before its age is read
        elif isinstance(tactile_frame, TactileFrame):
            image, stamp = tactile_frame.image, tactile_frame.timestamp_s
        else:
            image, stamp = check_rgb_image(tactile_frame, min_px=MIN_FRAME_PX), now
        cfg = self._config
        timings: dict = {}

        def finish(status, chunk_out, alpha_new, message, *, residual=0.0, limited=False, fallback=None,
                   last_update=None, last_trusted=None, **extra):
            timings["total"] = (time.perf_counter() - t0) * 1e3
            values = dict(alpha_t_rad=None, confidence=None, contact=None, contact_fraction=None, estimate=None)
            values.update(extra)
            new_state = CorrectorState(alpha_new, last_update, last_trusted, state.version + 1, now)
            result = CorrectionResult(chunk=chunk_out, status=status, residual_rad=residual, alpha_rad=alpha_new,
                                      limited=limited, message=message, timings_ms=timings, computed_at_s=now,
                                      fallback=fallback, state=new_state, **values)
            if commit:
                self._state = new_state
            return result

        def refuse(status, message, **extra):
            alpha_new, fallback, note = self._fallback(now)
            changed = alpha_new != state.alpha_rad
            out = chunk if alpha_new == 0.0 else chunk.turned_about_tcp_z(alpha_new)
            return finish(status, out, alpha_new, f"{message}; {note}", residual=alpha_new - state.alpha_rad,
                          fallback=fallback, last_update=now if changed else state.last_update_s,
                          last_trusted=state.last_trusted_s, **extra)

        if not cfg.enabled:
            return finish(CorrectionStatus.DISABLED, chunk, 0.0, "corrector disabled; chunk passed through unchanged",
                          fallback=Fallback.HOLD, last_update=state.last_update_s, last_trusted=state.last_trusted_s)
        if image is None:
            return refuse(CorrectionStatus.NO_FRAME, "no tactile frame available (none yet, or the source has none)")
        age = now - stamp
        if age < -1e-3:
            raise InputError(f"tactile frame timestamp is {-age:.3f} s in the future; expected a "
                             "time.monotonic() capture time on the corrector's clock")
        if age > cfg.max_frame_age_s:
            return refuse(CorrectionStatus.STALE_FRAME,
                          f"frame is {age * 1e3:.1f} ms old > max_frame_age_s = {cfg.max_frame_age_s * 1e3:.1f} ms")

        t = time.perf_counter()
        normal_map = self.reconstructor.reconstruct(image)
        timings["reconstruct"] = (time.perf_counter() - t) * 1e3
        if not isinstance(normal_map, NormalMap):
            raise ConfigError(f"reconstructor returned a {type(normal_map).__name__}; expected a NormalMap")
        fraction = normal_map.contact_fraction
        if fraction < cfg.min_contact_fraction:
            return refuse(CorrectionStatus.NO_CONTACT,
                          f"contact on {fraction:.2%} of the pad < min_contact_fraction {cfg.min_contact_fraction:.2%}",
                          contact=False, contact_fraction=fraction)
        # the guard's diagnosis (background of another sensor, unknown object) is the more specific one
        t = time.perf_counter()
        verdict = None if self.guard is None else self.guard.check(normal_map)
        timings["guard"] = (time.perf_counter() - t) * 1e3
        if verdict is not None:
            return refuse(CorrectionStatus(verdict.status), verdict.message, contact=True, contact_fraction=fraction)
        if fraction > cfg.max_contact_fraction:
            return refuse(CorrectionStatus.CONTACT_IMPLAUSIBLE,
                          f"contact on {fraction:.2%} of the pad > max_contact_fraction {cfg.max_contact_fraction:.2%}: "
                          "not a grasp (a background of another sensor or lighting, a wrong colour order, a flooded "
                          "gel?); capture a background on this sensor (set_background)",
                          contact=True, contact_fraction=fraction)

        t = time.perf_counter()
        estimate = self.estimator.estimate(normal_map)
        timings["estimate"] = (time.perf_counter() - t) * 1e3
        seen = dict(contact=True, contact_fraction=fraction, estimate=estimate)
        if not (np.isfinite(estimate.alpha_t_rad) and np.isfinite(estimate.confidence)):
            return refuse(CorrectionStatus.LOW_CONFIDENCE, "estimator returned a non-finite estimate",
                          confidence=float("nan"), **seen)
        if estimate.confidence < cfg.min_confidence:
            return refuse(CorrectionStatus.LOW_CONFIDENCE,
                          f"confidence {estimate.confidence:.2f} < min_confidence {cfg.min_confidence:.2f}",
                          confidence=float(estimate.confidence), **seen)

        check_estimate = getattr(self.guard, "check_estimate", None)  # a guard that needs the yaw (guards.layout)
        if check_estimate is not None:
            t = time.perf_counter()
            verdict = check_estimate(normal_map, estimate)
            timings["guard"] = timings.get("guard", 0.0) + (time.perf_counter() - t) * 1e3
            if verdict is not None:
                return refuse(CorrectionStatus(verdict.status), verdict.message,
                              confidence=float(estimate.confidence), **seen)

        t = time.perf_counter()
        alpha_t = float(cfg.yaw_sign * wrap_to_half_pi(estimate.alpha_t_rad - cfg.reference_yaw_rad))
        dt = None if state.last_update_s is None else now - state.last_update_s
        raw, limited = self.residual_policy.increment(alpha_t, state.alpha_rad, dt)
        if not np.isfinite(raw):
            raise ConfigError(f"residual_policy returned {value_repr(raw)}; expected a finite increment in rad")
        residual, clipped = clamp_increment(float(raw), cfg.max_step_rad, cfg.max_rate_rad_s, dt)
        limited = bool(limited or clipped)
        alpha_new = state.alpha_rad + residual
        corrected = chunk.turned_about_tcp_z(alpha_new)
        timings["correct"] = (time.perf_counter() - t) * 1e3
        return finish(CorrectionStatus.APPLIED, corrected, alpha_new,
                      "applied" + (" (bounded by max_step_rad / max_rate_rad_s)" if limited else ""),
                      residual=residual, limited=limited, alpha_t_rad=alpha_t, confidence=float(estimate.confidence),
                      last_update=now, last_trusted=now, **seen)

    def _read_clock(self) -> float:
        """The clock's reading as a finite float (s), or ClockError."""
        raw = self._clock()
        if type(raw) is float:  # the usual case (time.monotonic): no conversion
            now = raw
        elif isinstance(raw, (bool, np.bool_)) or not isinstance(raw, (Real, np.floating, np.integer)):
            raise ClockError(f"the corrector clock returned a {type(raw).__name__} ({value_repr(raw)}); expected "
                             "monotonic seconds as a finite number (time.monotonic)")
        else:
            try:
                now = float(raw)
            except OverflowError:
                now = math.inf
        if not math.isfinite(now):
            raise ClockError(f"the corrector clock returned {value_repr(raw)}; expected monotonic seconds as a finite "
                             "number (time.monotonic)")
        return now

    def _fallback(self, now: float) -> tuple[float, Fallback, str]:
        """(alpha after a refused frame, what was done, a note for the message)."""
        cfg, state = self._config, self._state
        alpha = state.alpha_rad
        if alpha == 0.0:
            return 0.0, Fallback.HOLD, "no correction applied, chunk unchanged"
        held_for = math.inf if state.last_trusted_s is None else now - state.last_trusted_s
        if held_for <= cfg.hold_s or cfg.on_hold_expired == "hold":
            return alpha, Fallback.HOLD, (f"correction held at {math.degrees(alpha):+.2f} deg "
                                          f"({held_for:.2f} s since the last trusted frame, hold_s {cfg.hold_s:g} s)")
        if cfg.on_hold_expired == "reset":
            return 0.0, Fallback.RESET, (f"no trusted frame for {held_for:.2f} s > hold_s {cfg.hold_s:g} s: "
                                         "correction reset to 0 (on_hold_expired='reset')")
        # A decay is a continuous motion: bounded by the time since the previous call, not since the last
        # change, so it never jumps after the hold.
        since = state.last_call_s if state.last_call_s is not None else state.last_update_s
        dt = None if since is None else now - since
        step, _ = clamp_increment(-alpha, cfg.max_step_rad, cfg.max_rate_rad_s, dt)
        new = alpha + step
        new = 0.0 if abs(new) < 1e-12 else new
        return new, Fallback.DECAY, (f"no trusted frame for {held_for:.2f} s > hold_s {cfg.hold_s:g} s: correction "
                                     f"decaying, {math.degrees(alpha):+.2f} -> {math.degrees(new):+.2f} deg")
