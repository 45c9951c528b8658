"""TactileCorrector: frame -> normal map -> target yaw -> corrected chunk.

The corrector holds one piece of state, alpha (rad): the rotation about TCP z
it currently applies on top of the base policy. Each trusted frame moves alpha
towards the target, alpha <- alpha + K_p (alpha_t - alpha) (bounded), and the
returned chunk is base @ Rot_z(alpha) -- the same as right-multiplying the
chunk as corrected so far by the paper's T_r. The in-hand yaw persists across
chunks, so alpha does too; call reset() when a new grasp starts.

Pass the base policy's chunk (or its not-yet-executed remainder) as emitted,
uncorrected. A frame that cannot be trusted (disabled, stale, no contact, low
confidence) returns that chunk object unchanged and leaves alpha as it was.
"""
from __future__ import annotations

import enum
import time
from dataclasses import dataclass, field

import numpy as np

from equitac_sdk.chunk import ActionChunk
from equitac_sdk.correction.config import CorrectorConfig
from equitac_sdk.correction.protocols import NormalReconstructor, ResidualPolicy, YawEstimate, YawEstimator
from equitac_sdk.correction.residual import ProportionalResidual, apply_yaw_in_tcp_frame
from equitac_sdk.errors import ChunkError, ConfigError, InputError
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.tactile import TactileFrame, check_rgb_image


class CorrectionStatus(str, enum.Enum):
    APPLIED = "applied"
    DISABLED = "disabled"
    STALE_FRAME = "stale_frame"
    NO_CONTACT = "no_contact"
    LOW_CONFIDENCE = "low_confidence"
    UNKNOWN_OBJECT = "unknown_object"  # contact unlike the estimator's training object (equitac_sdk.guards)
    BACKGROUND_MISMATCH = "background_mismatch"  # the background is not this sensor's (equitac_sdk.guards)

    @property
    def applied(self) -> bool:
        return self is CorrectionStatus.APPLIED


@dataclass(frozen=True)
class CorrectionResult:
    """What correct() did, and why.

    chunk: the corrected chunk, or the input chunk object itself when not applied.
    alpha_t_rad: target yaw about TCP z (rad, [-pi/2, pi/2)), None if not estimated.
    residual_rad: change of the correction made by this call (0 if not applied).
    alpha_rad: total correction about TCP z now applied on top of the base chunk.
    limited: a per-call or rate bound clipped the residual.
    timings_ms: per stage ("reconstruct", "estimate", "correct", "total").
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
    computed_at_s: float | None = None  # corrector clock (monotonic s) when computed

    @property
    def applied(self) -> bool:
        return self.status.applied


class TactileCorrector:
    """The stable entry point: `correct(chunk, tactile_frame) -> CorrectionResult`.

    reconstructor / estimator: any objects with the NormalReconstructor /
    YawEstimator methods (the ONNX stages, or your own). residual_policy:
    defaults to the paper's proportional update bounded by config's limits.
    clock: monotonic seconds, the clock TactileFrame timestamps use.
    guard: optional equitac_sdk.guards object (unknown object, background mismatch),
    run after the no-contact check; its refusal is a status of its own.
    Not thread-safe: call correct() from one thread (the sensor loop).
    """

    def __init__(self, reconstructor: NormalReconstructor, estimator: YawEstimator,
                 config: CorrectorConfig | None = None, residual_policy: ResidualPolicy | None = None,
                 clock=time.monotonic, provenance=None, guard=None):
        self.config = config if config is not None else CorrectorConfig()
        if not isinstance(self.config, CorrectorConfig):
            raise ConfigError(f"config is a {type(self.config).__name__}; expected a CorrectorConfig")
        for name, stage, proto in (("reconstructor", reconstructor, NormalReconstructor),
                                   ("estimator", estimator, YawEstimator)):
            if not isinstance(stage, proto):
                raise ConfigError(f"{name} {type(stage).__name__} lacks the {proto.__name__} methods")
        self.reconstructor = reconstructor
        self.estimator = estimator
        self.residual_policy = residual_policy or ProportionalResidual(
            self.config.k_p, self.config.max_step_rad, self.config.max_rate_rad_s)
        self._clock = clock
        self.provenance = provenance  # e.g. the BundleManifest it was loaded from
        # optional frame guard (equitac_sdk.guards): check(normal_map) -> GuardVerdict | None
        self.guard = guard
        self.reset()

    @classmethod
    def from_bundle(cls, path=None, clock=None, **overrides) -> "TactileCorrector":
        """Load reconstructor + estimator + config from a bundle (default: the shipped one).

        overrides: CorrectorConfig fields, e.g. from_bundle(k_p=0.3).
        """
        from equitac_sdk.bundle import load_bundle

        return load_bundle(path, clock=clock, **overrides)

    # -- state ---------------------------------------------------------------------
    @property
    def alpha_rad(self) -> float:
        """Correction about TCP z currently applied on top of the base chunk (rad)."""
        return self._alpha

    def reset(self, alpha_rad: float = 0.0) -> None:
        """Start over (new grasp): no correction applied, no rate history."""
        self._alpha = float(alpha_rad)
        self._last_applied_s = None

    def commit(self, result: CorrectionResult) -> None:
        """Adopt the state of a result computed with correct(..., commit=False)."""
        if result.applied:
            self._alpha = result.alpha_rad
            self._last_applied_s = result.computed_at_s

    # -- the call ------------------------------------------------------------------
    def correct(self, chunk: ActionChunk, tactile_frame, *, commit: bool = True) -> CorrectionResult:
        """Correct `chunk` with one tactile frame.

        chunk: ActionChunk from the base policy (uncorrected). tactile_frame:
        TactileFrame (timestamped, RGB) or an (H, W, 3) uint8 RGB array taken
        as captured now. commit=False computes the result without changing the
        corrector's state (see commit()); the joint-space path uses it to keep
        state unchanged when IK refuses the corrected chunk.
        """
        t0 = time.perf_counter()
        if not isinstance(chunk, ActionChunk):
            raise ChunkError(f"chunk is a {type(chunk).__name__}; expected an ActionChunk "
                             "(see ActionChunk.from_array for the supported formats)")
        now = self._clock()
        if isinstance(tactile_frame, TactileFrame):
            image, stamp = tactile_frame.image, tactile_frame.timestamp_s
        else:
            image, stamp = check_rgb_image(tactile_frame), now
        cfg = self.config
        timings = {}

        def refuse(status, message, **extra):
            timings["total"] = (time.perf_counter() - t0) * 1e3
            values = dict(alpha_t_rad=None, confidence=None, contact=None, contact_fraction=None, estimate=None)
            values.update(extra)
            return CorrectionResult(chunk=chunk, status=status, residual_rad=0.0, alpha_rad=self._alpha,
                                    limited=False, message=message, timings_ms=timings, computed_at_s=now,
                                    **values)

        if not cfg.enabled:
            return refuse(CorrectionStatus.DISABLED, "corrector disabled; chunk passed through unchanged")
        age = now - stamp
        if age < -1e-3:
            raise InputError(f"tactile frame timestamp is {-age:.3f} s in the future; expected a "
                             "time.monotonic() capture time on the corrector's clock")
        if age > cfg.max_frame_age_s:
            return refuse(CorrectionStatus.STALE_FRAME,
                          f"frame is {age * 1e3:.1f} ms old > max_frame_age_s = {cfg.max_frame_age_s * 1e3:.1f} ms; "
                          "chunk unchanged")

        t = time.perf_counter()
        normal_map = self.reconstructor.reconstruct(image)
        timings["reconstruct"] = (time.perf_counter() - t) * 1e3
        fraction = normal_map.contact_fraction
        if fraction < cfg.min_contact_fraction:
            return refuse(CorrectionStatus.NO_CONTACT,
                          f"contact on {fraction:.2%} of the pad < min_contact_fraction {cfg.min_contact_fraction:.2%}; "
                          "chunk unchanged", contact=False, contact_fraction=fraction)
        verdict = None if self.guard is None else self.guard.check(normal_map)
        if verdict is not None:
            return refuse(CorrectionStatus(verdict.status), verdict.message, contact=True, contact_fraction=fraction)

        t = time.perf_counter()
        estimate = self.estimator.estimate(normal_map)
        timings["estimate"] = (time.perf_counter() - t) * 1e3
        seen = dict(contact=True, contact_fraction=fraction, estimate=estimate)
        if not (np.isfinite(estimate.alpha_t_rad) and np.isfinite(estimate.confidence)):
            return refuse(CorrectionStatus.LOW_CONFIDENCE, "estimator returned a non-finite estimate; chunk unchanged",
                          confidence=float("nan"), **seen)
        if estimate.confidence < cfg.min_confidence:
            return refuse(CorrectionStatus.LOW_CONFIDENCE,
                          f"confidence {estimate.confidence:.2f} < min_confidence {cfg.min_confidence:.2f}; chunk unchanged",
                          confidence=float(estimate.confidence), **seen)

        t = time.perf_counter()
        alpha_t = float(cfg.yaw_sign * wrap_to_half_pi(estimate.alpha_t_rad - cfg.reference_yaw_rad))
        dt = None if self._last_applied_s is None else now - self._last_applied_s
        residual, limited = self.residual_policy.increment(alpha_t, self._alpha, dt)
        alpha_new = self._alpha + residual
        corrected = chunk.with_poses(apply_yaw_in_tcp_frame(chunk.T_world_tcp, alpha_new))
        timings["correct"] = (time.perf_counter() - t) * 1e3
        timings["total"] = (time.perf_counter() - t0) * 1e3
        result = CorrectionResult(
            chunk=corrected, status=CorrectionStatus.APPLIED, alpha_t_rad=alpha_t, residual_rad=residual,
            alpha_rad=alpha_new, confidence=float(estimate.confidence), limited=limited,
            message="applied" + (" (bounded by max_step_rad / max_rate_rad_s)" if limited else ""),
            timings_ms=timings, computed_at_s=now, **seen)
        if commit:
            self.commit(result)
        return result
