"""Optional refinement of a network yaw estimate by local registration of the normal field.

Why: the C8 network is exact only at multiples of 45 deg and is trained on a
handful of frames, so its answer carries a few tenths of a degree of
structured error; an exhaustive registration of the normal field against a
canonical one is more accurate on textured, elongated contacts but costs a
few hundred rotations a frame (estimation.baselines.RegistrationYawEstimator).
Searched only in a small window around the network's estimate, registration
needs no rotations of the frame beyond one: the canonical references are
rotated once, at construction, to every offset of the window, and a frame is
turned once by the network's estimate, so that

    score(theta_net + d) = -|R(theta_net + d) . ref - frame|^2  ~  -|R(d) . ref - R(-theta_net) . frame|^2

is a dot product against a precomputed stack plus a precomputed norm (distances
are rotation invariant, up to resampling). The best offset d (vertex of a
parabola fitted to the 5 scores around the maximum) is added to the network's
in-hand yaw. Both halves theta_net and theta_net + pi are
searched (the double-angle output does not tell them apart) and the better
one is kept; the answer is the same alpha_t modulo pi either way.

Fields are prepared as the baselines do: centred square at input_px
(estimation.preprocess.square_normals), contact centroid moved to the grid
centre (translation does not matter, rotation about the contact does), and,
by default, the contact's mean in-plane normal removed (a sensor-fixed
offset of the reconstructor does not turn with the object, see
docs/estimator.md "Bias"). Only (nx, ny_up) enter the score, so only
tilted (contact) pixels count.

Measured (docs/estimator.md, `equitac bench estimator --refine`): it helps
where registration is accurate on the reconstructed normals (brush, key) and
hurts where the reconstruction biases registration itself (screw_train), so it
is off by default.

Units: angles in rad inside, the config's window and step in deg. Runtime
only: numpy and OpenCV, no torch, no escnn.
"""
from __future__ import annotations

import math

import cv2
import numpy as np
from pydantic import ConfigDict, Field, model_validator

from equitac_sdk.configuration import EquitacConfig
from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.errors import ConfigError, FrameShapeError
from equitac_sdk.estimation.baselines import centre_on_contact
from equitac_sdk.estimation.preprocess import center_square, square_normal_map, square_normals
from equitac_sdk.geometry.so2 import encode_double_angle, wrap_to_half_pi
from equitac_sdk.geometry.vector_field import rotate_vector_field
from equitac_sdk.tactile import NormalMap


class RefinementConfig(EquitacConfig):
    """Settings of RegistrationRefiner.

    window_deg: half-width of the search window around the network's estimate, deg.
    step_deg: spacing of the window's offsets, deg (the peak is refined by a parabola).
    input_px: side of the square grid the fields are registered on, px.
    remove_mean_tilt: subtract the contact's mean in-plane normal from frame and references.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    window_deg: float = Field(default=3.0, gt=0.0, le=45.0)
    step_deg: float = Field(default=0.5, gt=0.0, le=15.0)
    input_px: int = Field(default=96, ge=16, le=512)
    remove_mean_tilt: bool = True

    @model_validator(mode="after")
    def _check(self):
        if self.step_deg > self.window_deg:
            raise ConfigError(f"step_deg {self.step_deg} exceeds window_deg {self.window_deg}; expected at least "
                              "one offset on each side of the network's estimate")
        return self

    @property
    def offsets_rad(self) -> np.ndarray:
        """(2k + 1,) window offsets d, rad, symmetric about 0, spacing step_deg."""
        k = int(math.floor(self.window_deg / self.step_deg + 1e-9))
        return np.radians(np.arange(-k, k + 1) * self.step_deg)


def remove_mean_tilt(normals_sq: np.ndarray) -> np.ndarray:
    """(S, S, 3) unit normals -> new float32 array with the contact's mean (nx, ny_up) subtracted.

    Contact = pixels with a non-zero in-plane part; nz is recomputed so the
    vectors stay unit length. Equivariant: the mean of a turned field is the
    turned mean, so removing it commutes with rotating the object, while a
    constant sensor-fixed offset of the reconstruction is removed outright.
    """
    out = np.array(normals_sq, dtype=np.float32)
    x, y = out[..., 0], out[..., 1]
    mask = (x * x + y * y) > 1e-6
    count = int(np.count_nonzero(mask))
    if count:
        x -= np.float32(x[mask].sum() / count) * mask
        y -= np.float32(y[mask].sum() / count) * mask
        out[..., 2] = np.sqrt(np.clip(1.0 - (x * x + y * y), 0.0, 1.0))
    return out


def prepare_field(normals: np.ndarray, config: RefinementConfig) -> np.ndarray:
    """(H, W, 3) normal map -> (S, S, 3) float32 registration field (square, centred on contact)."""
    sq = square_normals(normals, config.input_px)
    if config.remove_mean_tilt:
        sq = remove_mean_tilt(sq)
    return centre_on_contact(sq).astype(np.float32)


#: The references are turned at this multiple of input_px before the area resize to input_px.
SUPERSAMPLE = 4


def _supersampled_square(normals: np.ndarray, side_px: int) -> np.ndarray:
    """(H, W, 3) -> (side_px, side_px, 3) float32 unit normals of the centred square (resized, renormalised)."""
    sq = np.ascontiguousarray(center_square(np.asarray(normals, dtype=np.float32)))
    if sq.shape[0] != side_px:
        interp = cv2.INTER_LINEAR if sq.shape[0] < side_px else cv2.INTER_AREA
        sq = cv2.resize(sq, (side_px, side_px), interpolation=interp)
    norm = np.linalg.norm(sq, axis=-1, keepdims=True)
    return np.where(norm > 1e-6, sq / np.maximum(norm, 1e-6), np.array([0.0, 0.0, 1.0], np.float32)).astype(np.float32)


def quadratic_peak(offsets_rad: np.ndarray, scores: np.ndarray, half_width: int = 2) -> float | None:
    """Peak offset, rad: vertex of the least-squares parabola through the 2 * half_width + 1 scores
    around the discrete maximum; None if that maximum is on the window's edge or the fit has no
    maximum there. More points than the classic 3: a broad, smooth contact gives a flat score whose
    small resampling ripples would otherwise decide the peak."""
    i = int(np.argmax(scores))
    if i == 0 or i == len(scores) - 1:
        return None
    lo, hi = max(0, i - half_width), min(len(scores), i + half_width + 1)
    x = offsets_rad[lo:hi] - offsets_rad[i]
    a2, a1, _ = np.polyfit(x, scores[lo:hi], 2)
    if a2 >= 0:
        return float(offsets_rad[i])
    step = float(offsets_rad[1] - offsets_rad[0])
    return float(offsets_rad[i] + np.clip(-a1 / (2.0 * a2), -step, step))


class RegistrationRefiner:
    """Refine a YawEstimate by registering the frame against canonical normal maps near the estimate.

    references: (n, H, W, 3) float unit normals of canonical frames (alpha_t = 0, in-hand yaw 0),
        sensor frame (y up), or (n, S, S, 3) squares already at config.input_px.
    config: RefinementConfig.
    """

    def __init__(self, references: np.ndarray, config: RefinementConfig | None = None):
        self.config = config if config is not None else RefinementConfig()
        refs = np.asarray(references, dtype=np.float32)
        if refs.ndim != 4 or refs.shape[-1] != 3 or refs.shape[0] < 1:
            raise FrameShapeError(f"references have shape {refs.shape}; expected (n, H, W, 3) with n >= 1")
        self._offsets = self.config.offsets_rad
        squares = [_supersampled_square(r, SUPERSAMPLE * self.config.input_px) for r in refs]
        # (m, S, S, 2): the mean of the references' in-plane fields, each turned by every window offset.
        # Turned at SUPERSAMPLE x S, then area-resized to S: bilinear resampling at S would blur every
        # offset but d = 0 (an exact copy), and that sharpness step alone pulls the peak to d = 0.
        self._stack = np.stack([np.mean([prepare_field(rotate_vector_field(q, float(d)), self.config)[..., :2]
                                         for q in squares], axis=0) for d in self._offsets]).astype(np.float32)
        self._flat = self._stack.reshape(len(self._offsets), -1)
        self._half_norm2 = 0.5 * np.einsum("ij,ij->i", self._flat, self._flat)

    @property
    def offsets_rad(self) -> np.ndarray:
        """(m,) window offsets searched, rad."""
        return self._offsets.copy()

    def _turned_target_xy(self, normal_map: NormalMap, in_hand_yaw_rad: float) -> np.ndarray:
        """(S, S, 2) in-plane field of the frame, contact centroid moved to the centre, turned by -theta.

        prepare_field followed by rotate_vector_field(-theta), in one warp (the shift and the turn
        composed), on the two in-plane channels only (nz does not enter the score).
        """
        sq = square_normal_map(normal_map, self.config.input_px)
        if self.config.remove_mean_tilt:
            sq = remove_mean_tilt(sq)
        xy = np.ascontiguousarray(sq[..., :2])
        s = xy.shape[0]
        c = (s - 1) / 2.0
        w = np.sqrt(xy[..., 0] ** 2 + xy[..., 1] ** 2)
        total = float(w.sum())
        idx = np.arange(s, dtype=np.float64)
        shift = np.zeros(2)
        if total > 0:
            shift = np.array([c - float(w.sum(axis=0) @ idx) / total, c - float(w.sum(axis=1) @ idx) / total])
        rot = np.asarray(cv2.getRotationMatrix2D((c, c), math.degrees(-in_hand_yaw_rad), 1.0), dtype=np.float64)
        m = rot.copy()  # turns by -theta (y up); first the shift, then the turn about the centre
        m[:, 2] = rot[:, 2] + rot[:, :2] @ shift
        warped = cv2.warpAffine(xy, m, (s, s), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                borderValue=(0.0, 0.0, 0.0, 0.0))
        cs, sn = math.cos(-in_hand_yaw_rad), math.sin(-in_hand_yaw_rad)
        x, y = warped[..., 0].copy(), warped[..., 1]
        warped[..., 0] = cs * x - sn * y
        warped[..., 1] = sn * x + cs * y
        return warped

    def scores(self, normal_map: NormalMap, in_hand_yaw_rad: float) -> np.ndarray:
        """(2, m) registration scores at theta + d and theta + pi + d for every window offset d."""
        turned = self._turned_target_xy(normal_map, float(in_hand_yaw_rad))
        flipped = -turned[::-1, ::-1]  # R(pi) . turned, exactly: grid half turn, vectors negated
        # <ref_d, frame> - |ref_d|^2 / 2 = (|frame|^2 - |ref_d - frame|^2) / 2: a least-squares match. The plain
        # correlation would favour the offsets whose resampled reference happens to be a little stronger.
        # einsum, not @: a BLAS GEMV of this size runs on every core with spinning threads (16 ms instead
        # of 1 when the other core is busy); einsum's own loop stays on the caller's core.
        both = np.stack([turned.reshape(-1), np.ascontiguousarray(flipped).reshape(-1)])
        return np.einsum("ij,kj->ki", self._flat, both) - self._half_norm2

    def refine(self, normal_map: NormalMap, estimate: YawEstimate) -> YawEstimate:
        """The estimate with alpha_t moved to the registration optimum in the window (confidence kept).

        The optimum is the vertex of a parabola fitted to the window's scores; when it has none inside
        the window (the answer is likely outside it), the network's alpha_t is kept.
        """
        theta = -float(estimate.alpha_t_rad)  # the in-hand yaw the estimate stands for (mod pi)
        s = self.scores(normal_map, theta)
        row = s[int(np.argmax(s.max(axis=1)))]
        d = quadratic_peak(self._offsets, row)
        if d is None:
            return estimate
        alpha_t = float(wrap_to_half_pi(estimate.alpha_t_rad - d))
        return YawEstimate(double_angle=encode_double_angle(alpha_t) * max(estimate.confidence, 0.0),
                           alpha_t_rad=alpha_t, confidence=estimate.confidence)


class RefinedYawEstimator:
    """A YawEstimator (estimate(NormalMap) -> YawEstimate) followed by a refiner (refine(NormalMap, YawEstimate)
    -> YawEstimate): a RegistrationRefiner, or a PadShiftEstimator (the yaw registered with the shift, the
    translation mode's register_yaw)."""

    def __init__(self, estimator, refiner):
        self.estimator = estimator
        self.refiner = refiner

    @classmethod
    def on_references(cls, estimator, references: np.ndarray,
                      config: RefinementConfig | None = None) -> "RefinedYawEstimator":
        """estimator refined against (n, H, W, 3) canonical normal maps (config: RefinementConfig())."""
        return cls(estimator, RegistrationRefiner(references, config))

    def __getattr__(self, name):  # metadata, input_px, ... of the wrapped estimator
        return getattr(self.estimator, name)

    def estimate(self, normal_map: NormalMap) -> YawEstimate:
        return self.refiner.refine(normal_map, self.estimator.estimate(normal_map))


#: Array name of the canonical normals in a bundle's refinement file (npz).
REFERENCES_KEY = "canonical_normals"


def save_references(path, normals: np.ndarray) -> None:
    """Write (n, H, W, 3) canonical unit normals (their centred squares, float16) to an .npz file."""
    refs = np.asarray(normals, dtype=np.float32)
    if refs.ndim != 4 or refs.shape[-1] != 3 or refs.shape[0] < 1:
        raise FrameShapeError(f"references have shape {refs.shape}; expected (n, H, W, 3) with n >= 1")
    squares = np.stack([center_square(r) for r in refs]).astype(np.float16)
    with open(path, "wb") as f:
        np.savez_compressed(f, **{REFERENCES_KEY: squares})


def load_references(path) -> np.ndarray:
    """(n, S, S, 3) float32 canonical normals from save_references' file (no pickles are read).

    Any unreadable file (missing, not an .npz, truncated or corrupted zip, bad CRC or deflate
    stream, wrong array) raises ModelFileError naming the file, never a zipfile / zlib error.
    """
    from equitac_sdk.errors import ModelFileError

    try:
        with np.load(path, allow_pickle=False) as z:
            refs = np.asarray(z[REFERENCES_KEY], dtype=np.float32)
    except Exception as exc:  # noqa: BLE001 - corrupted data makes np.load raise what its parsers raise:
        # OSError, KeyError, ValueError, EOFError, zipfile.BadZipFile, zlib.error, tokenize.TokenError, ...
        raise ModelFileError(f"{path}: cannot read refinement references ({exc.__class__.__name__}: {exc}); "
                             f"expected an .npz with {REFERENCES_KEY!r} (n, S, S, 3) as save_references writes "
                             "it") from exc
    if (refs.ndim != 4 or refs.shape[-1] != 3 or refs.shape[0] < 1 or refs.shape[1] != refs.shape[2]
            or not np.all(np.isfinite(refs))):
        raise ModelFileError(f"{path}: refinement references have shape {refs.shape}; expected finite (n, S, S, 3)")
    return refs
