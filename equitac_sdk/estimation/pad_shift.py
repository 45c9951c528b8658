"""The object's in-plane translation on the pad relative to its canonical grasp, from one frame.

Why: EquiTac corrects the in-hand yaw only; an object that slips along the pad
moves the tool tip by the slip and nothing sees it. This stage registers the
frame's normal field against the canonical normal maps (the frames a bundle is
trained on) after turning it back by the yaw estimate, so the answer is the
object's pose relative to the canonical grasp: absolute, from one frame, no
drift (unlike frame-to-frame tracking such as NormalFlow).

Model (sensor frame: x along +W, y up, z out of the gel; docs/frames.md). The
object at in-hand yaw theta (about the pad centre) and translation d (mm) shows
the field f(p) = R(theta) c(R(-theta)(p - d)), c = the canonical field. Turned
back about the pad centre, D(q) = R(-theta) f(R(theta) q) = c(q - R(-theta) d):
a pure translation s = R(-theta) d of the canonical field (the slip in the
object's own axes), found by cross-correlating (nx, ny_up) of D with c; then
d = R(theta) s.

Steps for one frame:

1. centred square at input_px = S (estimation.preprocess.square_normal_map), the contact's mean in-plane
   normal removed (estimation.refinement.remove_mean_tilt),
2. turned back by theta = -(alpha_t - reference_yaw_rad) (and compared below with the reference turned
   by pi: the double angle does not tell the halves apart; the better match is kept, which also tells
   the halves apart for the reported yaw), cropped to the square's inscribed disc m (radius
   Rf = (S - 1) / 2 grid px: everything inside it is pad, and a disc is its own turn, so m is fixed)
   and zero-padded to the centre of a P x P grid, P from cv2.getOptimalDFTSize with
   P >= Rf + Rw + max |s_x| + 1 (and >= 2 max |s_x| + 6) over the searched shifts s (Rw the window's
   radius): the circular correlations below equal the linear ones at every searched shift and its
   3 x 3 neighbourhood (no wrap-around). P = S = 96 at the default config, 120 at max_shift_mm 6.5 or 7,
3. the misfit with the canonical field r inside a round window w (outer radius window_radius_mm,
   cosine edge taper_mm) that moves **with the reference**, counted on the disc only:
   E(s) = sum_q m(q) w(q - s) |R f(q) - r(q - s)|^2 = A(s) - 2 B(s) + C(s), A = corr(|f|^2, w),
   B = corr(R f, w r) (both channels), C(s) = corr(m, w |r|^2): the reference's energy that the disc
   sees; A and B by DFT per frame, C (and the window's coverage N(s) = corr(m, w)) once, from the
   reference alone. The score is that misfit per unit of the reference energy it was measured on:
   score(s) = P - E(s) P / C(s) = (2 B(s) - A(s)) P / C(s), P = sum w |r|^2 (= C(s) while the window
   lies on the disc, where the score is P - E, the plain misfit). A contact cut by the window biases
   nothing (E(d) = 0 at the true shift d), the crop's edge never shows up as a feature (a straw across
   the pad looks the same after sliding along itself), and a slip that carries part of the reference's
   window off the pad is matched on what is still on it instead of being pulled back (the part off
   the disc is neither a misfit nor a match). Normalising by the window's area instead
   (P - E W / N, W = sum w) was tried: it rewards shifts whose visible part of the window holds little
   of the reference (a blank matches a blank), and a coin's embossing then lost 80 % of its directions,
4. maximum of the score over the shifts within max_shift_mm whose coverage N(s) is at least
   min_coverage W, sub-pixel peak from a quadratic fit to its 3 x 3 neighbourhood.

Observability, per direction (the contact's principal axes, from the mask's
second moments, geometry.contact_axes). Along a direction u the registration
is trusted when both hold:

* the score's peak is sharp: width_u = sqrt(P / -d2S/du2) <= max_width_mm
  (P the score of a perfect match, the second derivative from the 3 x 3 fit). A line contact that
  slides along itself looks the same after the slip: S is flat along it,
  width_u is infinite;
* it is unique: no second maximum of S along u (beyond the main lobe, within
  2 max_shift_mm and where the score is defined: coverage >= min_coverage, no wrap-around) reaches
  max_ambiguity * S0, S0 the peak (a thread or rib pitch repeats the field every pitch: the slip is
  known only modulo the pitch).

An unobservable direction's component is reported as 0 and flagged; it is never
guessed. The sub-pixel fit then runs along the observable directions only.

The same sums at the best shift give a normalised correlation B / sqrt(A C) of the turned-back frame with
the reference (similarity, and with `alternates`, each registered on its own): what the layout guard
(guards.layout) reads, since it tolerates a deeper or lighter press that the misfit does not.

The yaw too (register_yaw, PadShiftConfig.yaw_window_deg > 0): the same search against the reference
turned by each offset of a small window about the estimate makes an (x, y, yaw) registration; the offset
of the best match (sub-pixel score values, a parabola through the matches) corrects the network's yaw.
It assumes the canonical field turns rigidly on the pad, which a domed gel allows about its centre only
(docs/slip.md, "An off-centre grasp").

Frames: the shift in mm in the sensor frame (x, y up) and in m in the TCP frame:
d_tcp = R_z(sensor_yaw_in_tcp_rad) @ diag(1, yaw_sign) @ d_sensor * 1e-3 (z = 0).
yaw_sign = +1: sensor z is TCP z and sensor x, y are TCP x, y (the shipped
mount, docs/frames.md); -1: the sensor is the TCP frame turned a half turn about
TCP x (x kept, y and z reversed). The sensor centre's offset from the TCP origin
(TcpConfig) does not enter a translation. Runtime only: numpy and OpenCV.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import cv2
import numpy as np
from pydantic import ConfigDict, Field, model_validator

from equitac_sdk.configuration import EquitacConfig, coerce_config
from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.errors import ConfigError, FrameShapeError, InputError, NonFiniteError
from equitac_sdk.estimation.preprocess import area_blocks, center_square
from equitac_sdk.estimation.refinement import SUPERSAMPLE, quadratic_peak, remove_mean_tilt
from equitac_sdk.geometry.contact_axes import axis_of_moments, mask_moments
from equitac_sdk.geometry.so2 import encode_double_angle, rot2, wrap_to_half_pi_float, wrap_to_pi_float
from equitac_sdk.tactile import NormalMap


class PadShiftConfig(EquitacConfig):
    """Settings of PadShiftEstimator (units in the names).

    input_px: side S of the square grid the frame's centred square is resampled to, px.
    max_shift_mm: largest slip searched (radius of the disc of shifts), mm. Shifts whose window coverage is
        under min_coverage are not searched whatever it says: with the default window and min_coverage
        the search reaches 6.76 mm on the simulated GelSight (its disc: 7.08 mm radius); larger values
        cost a larger DFT grid (module docstring, step 2: P = 96 at the default 3.2 mm, 120 at 6.5 mm).
    window_radius_mm: outer radius of the reference's round window (0 beyond it, the taper_mm edge inside
        it), mm; at most the frame disc's radius, and more than taper_mm + 4 grid px. Independent of
        max_shift_mm; the default is about the window that the default max_shift_mm left inside the square
        before the two were decoupled (3.61 mm on the simulated GelSight, 24.5 grid px; 3.6 mm is 24.4).
    taper_mm: width of the cosine edge of the reference's round window, mm.
    min_coverage: a shift is searched only where the share of the window that lies on the frame's disc,
        N(s) / W (window weights), is at least this (0..1).
    remove_mean_tilt: subtract the contact's mean in-plane normal (a sensor-fixed reconstruction offset).
    max_width_mm: a direction whose score peak is wider than this is unobservable, mm.
    max_ambiguity: a direction with a second score maximum of at least this share of the peak is
        unobservable (0..1).
    reference_yaw_rad: estimator output alpha_t that means "as in the canonical frames" (CorrectorConfig's).
    yaw_sign: CorrectorConfig.yaw_sign: +1 sensor z == TCP z (sensor x, y = TCP x, y), -1 opposite.
    sensor_yaw_in_tcp_rad: turn of the sensor's x axis about TCP z from TCP x, rad (0 on the shipped mount).
    near_half_only: register against the canonical reference only, not also its half turn: the in-hand yaw
        is taken within +-90 deg of the canonical grasp, the range the yaw correction itself corrects (alpha
        in [-pi/2, pi/2]). A corrector takes it; the half-turn choice on a slid stem picked the wrong half on
        4 of 40 frames at 2-6 mm slides (4.4-5.3 mm off), which no match threshold flags.
    yaw_window_deg: half-width of register_yaw's search about the yaw estimate, deg; 0 (the default): no
        search, and no turned references are built. yaw_step_deg: its spacing, deg (the peak is the vertex of
        a parabola through the 5 matches about the best one).
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    input_px: int = Field(default=96, ge=32, le=512)
    max_shift_mm: float = Field(default=3.2, gt=0.0, le=20.0)
    window_radius_mm: float = Field(default=3.6, gt=0.0, le=20.0)
    taper_mm: float = Field(default=1.0, gt=0.0, le=10.0)
    min_coverage: float = Field(default=0.5, gt=0.0, le=1.0)
    remove_mean_tilt: bool = True
    max_width_mm: float = Field(default=0.6, gt=0.0, le=10.0)
    max_ambiguity: float = Field(default=0.6, gt=0.0, le=1.0)
    reference_yaw_rad: float = Field(default=0.0, ge=-math.pi / 2, lt=math.pi / 2)
    yaw_sign: Literal[1, -1] = 1
    sensor_yaw_in_tcp_rad: float = Field(default=0.0, ge=-math.pi, le=math.pi)
    near_half_only: bool = False
    yaw_window_deg: float = Field(default=0.0, ge=0.0, le=20.0)
    yaw_step_deg: float = Field(default=1.5, gt=0.0, le=5.0)

    @model_validator(mode="after")
    def _check_yaw_search(self):
        if self.yaw_window_deg > 0 and self.yaw_step_deg > self.yaw_window_deg:
            raise ConfigError(f"yaw_step_deg {self.yaw_step_deg} exceeds yaw_window_deg {self.yaw_window_deg}; "
                              "expected at least one offset on each side of the yaw estimate")
        return self


def _frozen(a) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


def _frozen_bool(a) -> np.ndarray:
    out = np.array(a, dtype=bool)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class _ReferenceTables:
    """What the registration precomputes for one reference field (PadShiftEstimator._reference_tables)."""

    field: np.ndarray       # (P, P, 2) float32 the reference on the P grid, not windowed
    spectra: tuple          # per half (the reference, its half turn): (CCS DFT of w r_x, of w r_y)
    energy: float           # P = sum w |r|^2, the score of a perfect match
    gains: list             # per half, (P, P) float32 P / C(s) on the scored shifts, 0 elsewhere
    offsets: list           # per half, (P, P) float32 0 on the scored shifts, a floor below any score elsewhere
    inv_root_seen: list     # per half, (P, P) float32 1 / sqrt(C(s)) on the scored shifts, 0 elsewhere (similarity)


@dataclass(frozen=True)
class YawRegistration:
    """The yaw estimate moved to the best match of the (x, y, yaw) registration (PadShiftEstimator.register_yaw).

    alpha_t_rad: the registered alpha_t, [-pi/2, pi/2) (the input's where refined is False).
    offset_rad: what was added to the in-hand yaw theta = -(alpha_t - reference_yaw_rad) (0 where not refined).
    refined: False where the best match lay on the edge of the second search too (module: register_yaw) or the
        matches had no maximum: the input alpha_t is kept.
    offsets_rad, matches: (m,) the offsets searched and the best match (1 - E / C) at each, read-only.
    """

    alpha_t_rad: float
    offset_rad: float
    refined: bool
    offsets_rad: np.ndarray
    matches: np.ndarray


@dataclass(frozen=True)
class PadShift:
    """The object's translation on the pad relative to the canonical grasp (one frame).

    shift_sensor_mm: (2,) float64, sensor frame (x along +W, y up), mm; only observable directions.
    shift_tcp_m: (3,) float64, TCP frame, m (z = 0; PadShiftConfig's mapping).
    axes_rad: (2,) the contact's principal axes in the sensor frame, rad, major then minor, [-pi/2, pi/2).
    observable: (2,) bool, per axis: True where the shift along it was measured.
    shift_along_axes_mm: (2,) float64, the shift's component along each axis, mm (0 where unobservable).
    width_mm: (2,) float64, the correlation peak's width along each axis, mm (inf: flat).
    ambiguity: (2,) float64, the highest second maximum along each axis as a share of the peak (0..1).
    in_hand_yaw_rad: the in-hand yaw (theta = -alpha_t or that + pi) whose half matched better, [-pi, pi).
    match: 1 - E / C at the peak: the misfit E of the turned-back frame with the canonical field inside the
        reference's window on the pad, relative to the canonical field's energy C there (C = P, all of the
        window's, while the window lies on the frame's disc; 1: a perfect match; clipped to -1..1).
    """

    shift_sensor_mm: np.ndarray
    shift_tcp_m: np.ndarray
    axes_rad: np.ndarray
    observable: np.ndarray
    shift_along_axes_mm: np.ndarray
    width_mm: np.ndarray
    ambiguity: np.ndarray
    in_hand_yaw_rad: float
    match: float

    @property
    def any_observable(self) -> bool:
        return bool(np.any(self.observable))


def sensor_to_tcp_m(shift_sensor_mm, yaw_sign: int = 1, sensor_yaw_in_tcp_rad: float = 0.0) -> np.ndarray:
    """(..., 2) sensor-frame shifts, mm -> (..., 3) TCP-frame shifts, m (z = 0).

    d_tcp = R_z(sensor_yaw_in_tcp_rad) @ diag(1, yaw_sign) @ d_sensor / 1000 (module docstring). New array.
    """
    d = np.asarray(shift_sensor_mm, dtype=np.float64)
    if d.shape[-1:] != (2,):
        raise FrameShapeError(f"shift has shape {d.shape}; expected (..., 2) (x, y) in mm")
    if yaw_sign not in (1, -1):
        raise ConfigError(f"yaw_sign is {yaw_sign!r}; expected +1 or -1")
    flipped = np.stack([d[..., 0], yaw_sign * d[..., 1]], -1)
    xy = flipped @ rot2(float(sensor_yaw_in_tcp_rad)).T * 1e-3
    return np.concatenate([xy, np.zeros(xy.shape[:-1] + (1,))], -1)


def round_window(side_px: int, outer_radius_px: float, taper_px: float) -> np.ndarray:
    """(S, S) float32 window about the grid centre: 1 inside outer - taper, cosine to 0 at outer, 0 beyond."""
    c = (side_px - 1) / 2.0
    idx = np.arange(side_px, dtype=np.float64) - c
    r = np.hypot(idx[None, :], idx[:, None])
    inner = outer_radius_px - taper_px
    t = np.clip((r - inner) / max(taper_px, 1e-9), 0.0, 1.0)
    return (0.5 * (1.0 + np.cos(np.pi * t))).astype(np.float32)


def quadratic_fit_3x3(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(3, 3) samples around a maximum (rows down, cols right) -> (gradient (2,), Hessian (2, 2)) in (x, y up).

    Central differences of the 3 x 3 block: the least-squares quadratic through it.
    """
    gx, gy, hxx, hxy, hyy = _quadratic_terms(z)
    return np.array([gx, gy]), np.array([[hxx, hxy], [hxy, hyy]])


def _quadratic_terms(z: np.ndarray) -> tuple[float, float, float, float, float]:
    """quadratic_fit_3x3's (gx, gy, hxx, hxy, hyy) as Python floats (the per-offset path: no small arrays)."""
    (z00, z01, z02), (z10, z11, z12), (z20, z21, z22) = np.asarray(z, dtype=np.float64).tolist()
    return (0.5 * (z12 - z10), -0.5 * (z21 - z01),  # y up: rows grow downwards
            z12 - 2.0 * z11 + z10, -0.25 * (z22 - z20 - z02 + z00), z01 - 2.0 * z11 + z21)


def _vertex_step(block: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """(gradient, Hessian, step to the vertex clipped to +-1 px, or None where the 3 x 3 quadratic of a score
    block (quadratic_fit_3x3) has no maximum)."""
    gx, gy, hxx, hxy, hyy = _quadratic_terms(block)
    g, h = np.array([gx, gy]), np.array([[hxx, hxy], [hxy, hyy]])
    step = _vertex_offset(gx, gy, hxx, hxy, hyy)
    return g, h, None if step is None else np.array(step)


def _vertex_offset(gx: float, gy: float, hxx: float, hxy: float, hyy: float) -> tuple[float, float] | None:
    """-h^-1 g clipped to +-1 px per axis, or None where h is not negative definite (no maximum)."""
    det = hxx * hyy - hxy * hxy
    if not (hxx < 0 and hyy < 0 and det > 0):  # both eigenvalues of the symmetric 2 x 2 below 0
        return None
    return (min(max((hxy * gy - hyy * gx) / det, -1.0), 1.0), min(max((hxy * gx - hxx * gy) / det, -1.0), 1.0))


def _bilinear_wrapped(surface: np.ndarray, x: np.ndarray, y_up: np.ndarray) -> np.ndarray:
    """(n,) float64 samples of a (P, P) circular correlation (index (-y, x) mod P) at shifts (x, y up) px."""
    S = surface.shape[0]
    cols = np.mod(x, S).astype(np.float32).reshape(1, -1)
    rows = np.mod(-y_up, S).astype(np.float32).reshape(1, -1)
    return cv2.remap(surface, cols, rows, cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)[0].astype(np.float64)


def second_peak_ratios(profiles: np.ndarray, peak: float) -> np.ndarray:
    """(m,) highest maximum of each 1-D profile beyond its main lobe, as a share of the peak (0 if none; all 1
    if peak <= 0).

    profiles: (m, 2k + 1) samples at -k..k px from the peak (index k). The main lobe ends where a profile
    first stops falling on each side. One pass over every profile's two sides at once.
    """
    profiles = np.atleast_2d(np.asarray(profiles, dtype=np.float64))
    m, k = profiles.shape[0], (profiles.shape[1] - 1) // 2
    if peak <= 0:
        return np.ones(m)
    sides = np.concatenate([profiles[:, k:], profiles[:, k::-1]])  # (2m, k + 1), outwards from the peak
    rising = np.diff(sides, axis=1) >= 0
    first = np.argmax(rising, axis=1)  # sample first + 1 is the first that does not fall (where any)
    beyond = (np.arange(k + 1)[None, :] >= first[:, None] + 1) & rising.any(axis=1)[:, None]
    best = np.where(beyond, sides, -np.inf).max(axis=1).reshape(2, m).max(axis=0)
    return np.where(np.isfinite(best), np.clip(best / peak, 0.0, 1.0), 0.0)


def second_peak_ratio(profile: np.ndarray, peak: float) -> float:
    """second_peak_ratios of one (2k + 1,) profile."""
    return float(second_peak_ratios(np.asarray(profile)[None], peak)[0])


def _area_square(normals: np.ndarray, side_px: int) -> np.ndarray:
    """(H, W, 3) normals -> (S, S, 3) float32: their centred square area-resized to S (preprocess's steps 1-2).

    Not renormalised (step 3): only (nx, ny_up) enter the registration, frames and references alike, and
    one resize of the whole square is faster here than square_normal_map's box path on a large contact.
    """
    sq = center_square(np.asarray(normals, dtype=np.float32))
    if sq.shape[0] == side_px:
        return np.array(sq)
    return cv2.resize(sq, (side_px, side_px), interpolation=cv2.INTER_AREA)


def _frame_square(normal_map: NormalMap, side_px: int) -> np.ndarray:
    """_area_square of a NormalMap's normals; of the contact's block-aligned box only where the map is flat
    outside its contact (preprocess.area_blocks: the same values, the in-plane channels 0 elsewhere, which is
    all the registration reads; a press's box is a fraction of the square)."""
    normals = normal_map.normals
    side = min(normals.shape[:2])
    blocks = area_blocks(side, side_px) if normal_map.flat_outside_contact else None
    if blocks is None:
        return _area_square(normals, side_px)
    p, q = blocks
    x, y, bw, bh = cv2.boundingRect(np.ascontiguousarray(center_square(normal_map.contact_mask)).view(np.uint8))
    out = np.zeros((side_px, side_px, 3), dtype=np.float32)
    if bw == 0 or bh == 0:
        out[..., 2] = 1.0
        return out
    x0, y0 = (x // p) * p, (y // p) * p
    x1, y1 = -(-(x + bw) // p) * p, -(-(y + bh) // p) * p
    block = np.ascontiguousarray(center_square(normals)[y0:y1, x0:x1], dtype=np.float32)
    oy, ox = y0 // p * q, x0 // p * q
    out[oy:oy + (y1 - y0) // p * q, ox:ox + (x1 - x0) // p * q] = cv2.resize(
        block, ((x1 - x0) // p * q, (y1 - y0) // p * q), interpolation=cv2.INTER_AREA)
    return out


def _dft_size(at_least: float, parity_of: int) -> int:
    """The smallest fast DFT length (cv2.getOptimalDFTSize) >= at_least with the parity of parity_of.

    The same parity keeps the S grid's centre (S - 1) / 2 on the P grid's (P - 1) / 2 after padding by
    (P - S) / 2 on each side, so the half turn is still an exact flip of the padded grid.
    """
    n = cv2.getOptimalDFTSize(max(int(math.ceil(at_least)), 1))
    while (n - parity_of) % 2:
        n = cv2.getOptimalDFTSize(n + 1)
    return int(n)


def disc_mask(side_px: int, radius_px: float) -> np.ndarray:
    """(P, P) float32 0 / 1: the pixels whose centre lies within radius_px of the grid centre (P - 1) / 2."""
    c = (side_px - 1) / 2.0
    idx = np.arange(side_px, dtype=np.float64) - c
    return (np.hypot(idx[None, :], idx[:, None]) <= radius_px + 1e-9).astype(np.float32)


def _shift_grid(side_px: int) -> tuple[np.ndarray, np.ndarray]:
    """(P, P) float64 shifts (x, y up) px that the entries of a (P, P) circular correlation stand for."""
    k = np.arange(side_px)
    sx = np.where(k > side_px // 2, k - side_px, k).astype(np.float64)  # index -> shift (mod P)
    col_shift, row_shift = np.meshgrid(sx, sx)
    return col_shift, -row_shift  # rows grow downwards: y up


def _correlate(a: np.ndarray, b_spectrum: np.ndarray) -> np.ndarray:
    """(P, P) float64 circular correlation sum_q a(q) b(q - s) of a real image with a real image's spectrum."""
    spec = cv2.dft(np.ascontiguousarray(a, dtype=np.float64), flags=cv2.DFT_COMPLEX_OUTPUT)
    return cv2.idft(cv2.mulSpectrums(spec, b_spectrum, 0, conjB=True), flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT)


class PadShiftEstimator:
    """Translation of the object on the pad relative to canonical normal maps (module docstring).

    references: (n, H, W, 3) float unit normals of canonical frames (in-hand yaw 0, the grasp the
        demonstrations held), sensor frame (y up). The first is the anchor: the others are registered
        onto it and averaged, so a shift of 0 means "where the first canonical frame held the object".
    mm_per_px: pixel pitch of the references (and of the frames estimate() accepts), mm.
    config: PadShiftConfig (or a dict of its fields, or None for the defaults).
    frame_hw_px: (H, W) of the frames' normal maps where the references are their centred squares (as a
        bundle stores its canonical maps); None: the references' own size.
    Inputs are never modified.

    Grids: the frame's centred square is resampled to S x S (S = input_px, grid_mm_per_px mm a grid px),
    its inscribed disc (radius disc_radius_px, grid px) is registered on a zero-padded P x P grid
    (grid_px = P, module docstring step 2); a score surface's index (-y, x) mod P is the shift (x, y up)
    px; max_shift_px = max_shift_mm in grid px. reference_field: (P, P, 2) float32 (nx, ny_up), read-only,
    the averaged anchor on the P grid that frames are registered against (before the window).
    reference_centroid_mm: (2,) float64, read-only, its energy-weighted centroid (sensor x, y up, mm from the
    pad centre): where the canonical grasp holds the contact (an off-centre grasp: SlipCorrectionConfig's
    max_registration_offset_mm).
    """

    def __init__(self, references: np.ndarray, mm_per_px: float, config: PadShiftConfig | dict | None = None,
                 frame_hw_px: tuple[int, int] | None = None, alternates: np.ndarray | None = None):
        self.config = coerce_config(config, PadShiftConfig)
        refs = np.asarray(references)
        if refs.ndim != 4 or refs.shape[-1] != 3 or refs.shape[0] < 1:
            raise FrameShapeError(f"references have shape {refs.shape}; expected (n, H, W, 3) with n >= 1")
        hw = (int(refs.shape[1]), int(refs.shape[2]))
        if frame_hw_px is not None:  # references stored as the frames' centred squares (a bundle's canonical maps)
            h, w = (int(v) for v in frame_hw_px)
            if hw not in ((h, w), (min(h, w), min(h, w))):
                raise FrameShapeError(f"references are {hw} px; expected the frames' {(h, w)} px or their centred "
                                      f"square {(min(h, w), min(h, w))}")
            hw = (h, w)
        if not np.issubdtype(refs.dtype, np.floating) or not np.all(np.isfinite(refs)):
            raise NonFiniteError("references must be finite float unit normals")
        mpp = float(mm_per_px)
        if not math.isfinite(mpp) or mpp <= 0:
            raise InputError(f"mm_per_px is {mm_per_px!r}; expected a finite pitch > 0 mm")
        self.mm_per_px = mpp
        self.reference_hw_px = hw
        cfg = self.config
        S = cfg.input_px
        self.grid_mm_per_px = mpp * min(self.reference_hw_px) / S
        self.max_shift_px = cfg.max_shift_mm / self.grid_mm_per_px
        self.disc_radius_px = (S - 1) / 2.0
        self._window_px = window_px = cfg.window_radius_mm / self.grid_mm_per_px
        taper = cfg.taper_mm / self.grid_mm_per_px
        if window_px > self.disc_radius_px:
            raise ConfigError(f"window_radius_mm {cfg.window_radius_mm} is larger than the frame's disc "
                              f"({self.disc_radius_px * self.grid_mm_per_px:.2f} mm radius); expected a smaller one")
        if window_px - taper < 4.0:
            raise ConfigError(f"window_radius_mm {cfg.window_radius_mm} - taper_mm {cfg.taper_mm} leave no window "
                              f"({self.grid_mm_per_px:.3f} mm a grid px); expected a larger window_radius_mm or a "
                              "smaller taper_mm")
        # the searched shifts' extent, per axis, from the coverage on a grid where no shift with any coverage wraps
        probe = _dft_size(2.0 * (self.disc_radius_px + window_px) + 4.0, S)
        coverage, _ = self._coverage(probe, window_px, taper)
        cols, rows = _shift_grid(probe)
        searched = (coverage >= cfg.min_coverage - 1e-6) & (np.hypot(cols, rows) <= self.max_shift_px)
        extent = float(np.max(np.maximum(np.abs(cols), np.abs(rows))[searched]))
        # P: the 3 x 3 fit around any searched shift free of wrap-around (|s_x|, |s_y| <= P - Rf - Rw), and
        # the shifts next to +-P / 2 never scored (a profile clipped there has left the scored shifts, _result)
        self.grid_px = P = _dft_size(max(S, self.disc_radius_px + window_px + extent + 1.0, 2.0 * extent + 6.0), S)
        self._pad = (P - S) // 2
        self._disc = disc = disc_mask(P, self.disc_radius_px)
        inner = disc[self._pad:self._pad + S, self._pad:self._pad + S]  # the disc lies inside the S square
        self._disc2 = np.ascontiguousarray(np.stack([inner, inner], -1))  # (S, S, 2), both channels at once
        self._window = round_window(P, window_px, taper)
        self._window_spectrum = cv2.dft(self._window)  # CCS, as the frame's spectra (_scores)
        self._window_sum = float(self._window.astype(np.float64).sum())
        coverage, exact = self._coverage(P, window_px, taper)
        cols, rows = _shift_grid(P)
        edge = min(exact, P / 2.0 - 2.0)
        in_box = (np.abs(cols) <= edge) & (np.abs(rows) <= edge)
        covered = coverage >= cfg.min_coverage - 1e-6
        valid = covered & in_box & (np.hypot(cols, rows) <= self.max_shift_px)
        self._valid_idx = np.flatnonzero(valid.ravel())
        # added to a surface before its argmax: the searched shifts only, one pass (a gather was twice the cost)
        self._outside_searched = np.where(valid, 0.0, -np.inf).astype(np.float32)
        # scored: the covered shifts and a 1 px rim (the 3 x 3 fit's), without wrap-around; elsewhere the score
        # is a constant below any score (_set_reference), so a profile (_result) stops where the score does
        rim = covered.copy()
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                rim |= np.roll(covered, (dr, dc), (0, 1))
        self._scored = rim & in_box
        fields = [self._field(_area_square(r, S)) for r in refs]
        anchor = fields[0]
        self._set_reference(anchor)
        aligned, shifts = [anchor], [np.zeros(2)]
        for f in fields[1:]:  # register each onto the anchor, move it there (integer + sub-pixel), average
            s = self._register(self._on_disc(f, 0.0))
            m = np.array([[1.0, 0.0, -s[0]], [0.0, 1.0, s[1]]])  # x right, y up: rows move by -y
            aligned.append(cv2.warpAffine(f, m, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
            shifts.append(s)
        self._set_reference(np.mean(aligned, axis=0).astype(np.float32))
        self.reference_centroid_mm = _frozen(self._field_centroid_mm(self.reference_field))
        self._last_field: tuple[NormalMap, np.ndarray] | None = None  # _frame_field's memo
        self._yaw_offsets: np.ndarray = np.zeros(0)
        self._yaw_tables: list[_ReferenceTables] = []
        if cfg.yaw_window_deg > 0:
            self._set_yaw_references(refs, shifts)
        self._alternate_tables: list[_ReferenceTables] = []
        if alternates is not None:
            alt = np.asarray(alternates)
            if alt.ndim != 4 or alt.shape[1:] != refs.shape[1:]:
                raise FrameShapeError(f"alternates have shape {alt.shape}; expected (m, *{refs.shape[1:]}), the "
                                      "references' frame shape")
            if not np.issubdtype(alt.dtype, np.floating) or not np.all(np.isfinite(alt)):
                raise NonFiniteError("alternates must be finite float unit normals")
            self._alternate_tables = [self._reference_tables(self._field(_area_square(a, S))) for a in alt]

    def _field_centroid_mm(self, field_xy: np.ndarray) -> np.ndarray:
        """(2,) the energy-weighted centroid of a (P, P, 2) field, sensor x, y up, mm from the pad centre."""
        w = np.einsum("ijk,ijk->ij", field_xy.astype(np.float64), field_xy.astype(np.float64))
        total = float(w.sum())
        if total <= 0:
            return np.zeros(2)
        c = (field_xy.shape[0] - 1) / 2.0
        idx = np.arange(field_xy.shape[0], dtype=np.float64)
        return np.array([float(w.sum(axis=0) @ idx) / total - c, c - float(w.sum(axis=1) @ idx) / total]) \
            * self.grid_mm_per_px

    # -- preparation -------------------------------------------------------------------------------------------
    def _coverage(self, side_px: int, window_px: float, taper_px: float) -> tuple[np.ndarray, float]:
        """On a P x P grid: ((P, P) float64 the window's coverage N(s) / W = corr(m, w) / sum w, the largest
        |s_x|, |s_y| px for which the circular correlations of the disc's fields do not wrap: P - Rf - Rw)."""
        disc = disc_mask(side_px, self.disc_radius_px)
        w = round_window(side_px, window_px, taper_px).astype(np.float64)
        n = _correlate(disc, cv2.dft(w, flags=cv2.DFT_COMPLEX_OUTPUT))
        return n / w.sum(), side_px - self.disc_radius_px - window_px

    def _field(self, square: np.ndarray) -> np.ndarray:
        """(S, S, 3) unit normals -> (S, S, 2) float32 in-plane field (mean tilt removed if configured).

        The mean tilt as estimation.refinement.remove_mean_tilt removes it, on the two in-plane channels
        only (nz does not enter the correlation): a sixth of its cost on every frame.
        """
        x, y = cv2.split(np.asarray(square, dtype=np.float32))[:2]  # contiguous channels (a strided copy: 5 x)
        if self.config.remove_mean_tilt:
            m = (x * x + y * y) > 1e-6
            count = np.count_nonzero(m)
            if count:  # ndarray.sum, not a BLAS dot: it stays on the caller's core (refinement.py's note)
                mf = m.astype(np.float32)
                x = x - np.float32(float((x * mf).sum()) / count) * mf
                y = y - np.float32(float((y * mf).sum()) / count) * mf
        return cv2.merge([x, y])

    def _on_disc(self, xy: np.ndarray, in_hand_yaw_rad: float) -> np.ndarray:
        """(S, S, 2) field -> (P, P, 2) float32: its grid turned back by -in_hand_yaw_rad about the centre,
        cropped to the disc m and zero-padded to the P grid (centred); the vectors themselves are not turned."""
        S, p = self.config.input_px, self._pad
        c = (S - 1) / 2.0
        m = cv2.getRotationMatrix2D((c, c), math.degrees(-float(in_hand_yaw_rad)), 1.0)
        out = cv2.warpAffine(xy, m, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                             borderValue=(0.0, 0.0, 0.0, 0.0))
        np.multiply(out, self._disc2, out=out)
        return cv2.copyMakeBorder(out, p, p, p, p, cv2.BORDER_CONSTANT, value=(0.0, 0.0, 0.0, 0.0)) if p else out

    def _set_reference(self, ref_xy: np.ndarray) -> None:
        """Precompute the main reference's tables (_reference_tables); reference_field is its P grid field."""
        t = self._main_tables = self._reference_tables(ref_xy)
        self.reference_field = t.field  # (P, P, 2) float32, the averaged anchor on the P grid (not windowed)
        self._ref_spectra, self._ref_energy, self._gains, self._offsets = t.spectra, t.energy, t.gains, t.offsets

    def _reference_tables(self, ref_xy: np.ndarray) -> "_ReferenceTables":
        """For the (S, S, 2) reference and it turned a half turn: the windowed field's spectra, its energy P
        in the window, and per shift the gain P / C(s) (module docstring step 3)."""
        w = self._window
        p = self._pad
        ref = np.ascontiguousarray(np.pad(np.asarray(ref_xy, dtype=np.float32), ((p, p), (p, p), (0, 0))))
        half_turned = np.ascontiguousarray(-ref[::-1, ::-1])  # R(pi) . ref about the grid centre, exactly
        ref.setflags(write=False)
        # real DFTs (OpenCV's packed CCS layout) of the windowed field's channels, nx and ny_up
        spectra = tuple(tuple(cv2.dft(np.ascontiguousarray(r[..., j] * w)) for j in (0, 1))
                        for r in (ref, half_turned))
        # doubled once here (exact in floating point) for the 2 B of every frame's score (_surfaces)
        spectra = tuple(tuple(2.0 * sp for sp in half) for half in spectra)
        w64 = w.astype(np.float64)
        ref_energy = float(np.einsum("ij,ijk,ijk->", w64, ref, ref))
        # score = P - E P / C = (2 Re(e^{i turn} B) - A) P / C(s), per half: a gain per shift. Outside the scored
        # shifts gain 0 and an offset below any score: E <= 2 (A + C) with A <= 4 W (|f| <= 2 once the mean
        # tilt is off), so every scored shift scores at least -P - 8 W P / C_min
        energy = float(max(ref_energy, 1e-30))
        gains, offsets, inv_root_seen = [], [], []
        for r in (ref, half_turned):
            wr2 = w64 * np.einsum("ijk,ijk->ij", r.astype(np.float64), r.astype(np.float64))
            c = np.maximum(_correlate(self._disc, cv2.dft(wr2, flags=cv2.DFT_COMPLEX_OUTPUT)), 1e-3 * energy)
            floor = -2.0 * (energy + 8.0 * self._window_sum * energy / float(c[self._scored].min()) + 1.0)
            gains.append(np.where(self._scored, energy / c, 0.0).astype(np.float32))
            offsets.append(np.where(self._scored, 0.0, floor).astype(np.float32))
            inv_root_seen.append(np.where(self._scored, 1.0 / np.sqrt(c), 0.0).astype(np.float32))
        return _ReferenceTables(ref, spectra, ref_energy, gains, offsets, inv_root_seen)

    def _set_yaw_references(self, refs: np.ndarray, shifts_px: list[np.ndarray]) -> None:
        """The reference turned by every offset of the yaw search (register_yaw): each canonical map's field
        turned at SUPERSAMPLE x S and area-resized to S (every offset, 0 included, resampled alike: a copy at
        0 and blurred turns elsewhere would pull the peak to 0), moved by its turned alignment shift, averaged."""
        cfg, S = self.config, self.config.input_px
        k = int(math.floor(cfg.yaw_window_deg / cfg.yaw_step_deg + 1e-9))
        self._yaw_offsets = np.radians(np.arange(-k, k + 1) * cfg.yaw_step_deg)
        big = SUPERSAMPLE * S
        fields = [self._field(_area_square(r, big)) for r in refs]
        c = (big - 1) / 2.0
        tables = []
        for delta in self._yaw_offsets:
            m = cv2.getRotationMatrix2D((c, c), math.degrees(float(delta)), 1.0)  # the grid turned by +delta (y up)
            cs, sn = math.cos(delta), math.sin(delta)
            turned = []
            for f, s in zip(fields, shifts_px):
                g = cv2.warpAffine(f, m, (big, big), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                                   borderValue=(0.0, 0.0, 0.0, 0.0))
                g = cv2.resize(g, (S, S), interpolation=cv2.INTER_AREA)
                g = np.stack([cs * g[..., 0] - sn * g[..., 1], sn * g[..., 0] + cs * g[..., 1]], -1)
                sx, sy = cs * s[0] - sn * s[1], sn * s[0] + cs * s[1]  # the alignment shift, turned with the field
                move = np.array([[1.0, 0.0, -sx], [0.0, 1.0, sy]])
                turned.append(cv2.warpAffine(g, move, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT))
            tables.append(self._reference_tables(np.mean(turned, axis=0).astype(np.float32)))
        self._yaw_tables = tables

    def _scores(self, f_xy: np.ndarray, turn_rad: float, halves: int = 2) -> tuple[list[np.ndarray], np.ndarray]:
        """Score surfaces of every circular shift s against the reference and its half turn, and |f|^2.

        f_xy: (P, P, 2) field on the disc (_on_disc) whose vectors still need turning by turn_rad.
        score(s) = P - E(s) P / C(s) = (2 B(s) - A(s)) P / C(s), E(s) = sum_q m(q) w(q - s) |R(turn) f(q) -
        r(q - s)|^2: the misfit on the disc inside the reference's window moved with the reference, per unit
        of the reference's energy the disc sees there, C(s) = corr(m, w |r|^2) (module docstring step 3);
        B(s) = sum_q (R f)(q) . (w r)(q - s) over both channels, A(s) = sum_q |f(q)|^2 w(q - s): real OpenCV
        DFTs, one forward for each turned channel and for |f|^2, one back per half for 2 B - A summed in the
        spectrum, times the precomputed gain P / C(s) (0, plus a floor below any score, where unscored).
        Returns ([(P, P) float32 per half], (P, P) float32 |f|^2); index (-y, x) mod P is s (x, y up).
        """
        spectra, energy = self._frame_spectra(f_xy, turn_rad)
        return self._surfaces(spectra, self._ref_spectra, self._gains, self._offsets, halves), energy

    def _frame_spectra(self, f_xy: np.ndarray, turn_rad: float):
        """((DFT of R(turn) f's x, of its y, of |f|^2 correlated with the window), (P, P) float32 |f|^2)."""
        x, y = cv2.split(np.asarray(f_xy, dtype=np.float32))  # contiguous channels for the arithmetic below
        energy = x * x + y * y  # float32 (einsum is 4x slower on this small a field)
        c, s = np.float32(math.cos(turn_rad)), np.float32(math.sin(turn_rad))
        turned_x, turned_y = cv2.dft(c * x - s * y), cv2.dft(s * x + c * y)
        a_spectrum = cv2.mulSpectrums(cv2.dft(energy), self._window_spectrum, 0, conjB=True)
        return (turned_x, turned_y, a_spectrum), energy

    @staticmethod
    def _surfaces(frame_spectra, ref_spectra, gains, offsets, halves: int) -> list[np.ndarray]:
        """[(P, P) float32 score surface per half] of a frame's spectra against one reference's tables (its
        spectra doubled: 2 B). offsets None: the floor outside the scored shifts is left out (0 there), for a
        caller that reads the peak and its 3 x 3 block only (both on scored shifts)."""
        turned_x, turned_y, a_spectrum = frame_spectra
        out = []
        for j, ((ref_x, ref_y), gain) in enumerate(zip(ref_spectra[:halves], gains)):
            spectrum: np.ndarray = cv2.mulSpectrums(turned_x, ref_x, 0, conjB=True)
            spectrum += cv2.mulSpectrums(turned_y, ref_y, 0, conjB=True)
            spectrum -= a_spectrum
            score: np.ndarray = cv2.idft(spectrum, flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT)  # 2 Re(e^{i turn} B) - A
            score *= gain
            if offsets is not None:
                score += offsets[j]
            out.append(score)
        return out

    def _peak(self, surface: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
        """(peak value, integer shift (x, y up) px, (3, 3) float64 block around it) over the searched shifts."""
        P = self.grid_px
        flat = int(np.argmax(surface + self._outside_searched))
        r, col = divmod(flat, P)
        if 0 < r < P - 1 and 0 < col < P - 1:
            block = surface[r - 1:r + 2, col - 1:col + 2].astype(np.float64)
        else:  # the neighbourhood wraps (a shift of 0 sits at index 0)
            block = surface[np.ix_((r + np.arange(-1, 2)) % P, (col + np.arange(-1, 2)) % P)].astype(np.float64)
        shift = np.array([float(col if col <= P // 2 else col - P), float(-(r if r <= P // 2 else r - P))])
        return float(surface[r, col]), shift, block

    def _subpixel_peak_value(self, surface: np.ndarray) -> float:
        """The score's maximum over the searched shifts, the 3 x 3 quadratic's vertex value where it has one:
        the integer peak alone would jump with the slip's sub-pixel part from one yaw offset to the next."""
        value, _, block = self._peak(surface)
        gx, gy, hxx, hxy, hyy = _quadratic_terms(block)
        step = _vertex_offset(gx, gy, hxx, hxy, hyy)
        if step is None:
            return value
        dx, dy = step
        return value + gx * dx + gy * dy + 0.5 * (hxx * dx * dx + 2.0 * hxy * dx * dy + hyy * dy * dy)

    def _register(self, f_xy: np.ndarray) -> np.ndarray:
        """(P, P, 2) field on the disc -> its shift (x, y up) px from the reference, every direction (sub-pixel)."""
        (surface,), _ = self._scores(f_xy, 0.0, halves=1)
        _, shift, block = self._peak(surface)
        step = _vertex_step(block)[2]
        return shift if step is None else shift + step

    def _frame_field(self, normal_map: NormalMap) -> np.ndarray:
        """(S, S, 2) read-only in-plane field of a frame's centred square (_field), kept for the last NormalMap
        object: register_yaw and then estimate() on the same map (what SlipCorrector runs per applied frame)
        prepare it once. Keyed on the object, as the corrector's frame memo is (a map's arrays are not
        expected to change once made)."""
        last = self._last_field
        if last is not None and last[0] is normal_map:
            return last[1]
        field = self._field(_frame_square(normal_map, self.config.input_px))
        field.setflags(write=False)
        self._last_field = (normal_map, field)  # one assignment: a reader on another thread sees a pair
        return field

    # -- estimation --------------------------------------------------------------------------------------------
    def turned_back(self, normal_map: NormalMap, in_hand_yaw_rad: float) -> np.ndarray:
        """(S, S, 2) float32 in-plane field of the frame turned back by -in_hand_yaw_rad about the pad centre
        (grid and vectors: geometry.vector_field's action); estimate() registers its inscribed disc. New array."""
        S = self.config.input_px
        xy = self._field(_area_square(normal_map.normals, S))
        c = (S - 1) / 2.0
        m = cv2.getRotationMatrix2D((c, c), math.degrees(-float(in_hand_yaw_rad)), 1.0)
        xy = cv2.warpAffine(xy, m, (S, S), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                            borderValue=(0.0, 0.0, 0.0, 0.0))
        cs, sn = np.float32(math.cos(in_hand_yaw_rad)), np.float32(math.sin(in_hand_yaw_rad))
        x, y = xy[..., 0], xy[..., 1]
        return np.stack([cs * x + sn * y, cs * y - sn * x], -1)

    def register_yaw(self, normal_map: NormalMap, alpha_t_rad: float) -> YawRegistration:
        """The yaw estimate refined by registering (x, y, yaw) jointly against the canonical grasp.

        Why: the network reads a slid or partly-off-the-pad contact a few degrees off (it was trained on the
        canonical grasp); the registration compares the frame with the canonical field itself, on what is
        on the pad, at every shift. The frame is turned back once by the estimate; each offset delta of the
        search scores it against the reference turned by delta (precomputed) at every shift, in the
        spectrum (one inverse DFT an offset and half). A best match on the window's edge is searched once
        more about that edge (a reach of twice yaw_window_deg); beyond that the estimate is kept (refined
        False). Needs yaw_window_deg > 0 (ConfigError otherwise);
        checks and errors as estimate(). The normal map is not modified.
        """
        if not self._yaw_tables:
            raise ConfigError("register_yaw needs PadShiftConfig.yaw_window_deg > 0; expected a search window")
        theta = self._theta(normal_map, alpha_t_rad)
        a = float(alpha_t_rad)
        square = self._frame_field(normal_map)
        offsets = self._yaw_offsets
        centre = 0.0
        matches = self._yaw_matches(square, theta)
        d = quadratic_peak(offsets, matches)
        if d is None:  # the best match on the window's edge: once more, about that edge
            centre = float(offsets[int(np.argmax(matches))])
            matches = self._yaw_matches(square, theta + centre)
            d = quadratic_peak(offsets, matches)
        found, m = _frozen(offsets + centre), _frozen(matches)
        if d is None or not math.isfinite(d):
            return YawRegistration(a, 0.0, False, found, m)
        # the frame turned back by theta matches the reference turned by d: the in-hand yaw is theta + d
        d += centre
        return YawRegistration(wrap_to_half_pi_float(a - d), float(d), True, found, m)

    def refine(self, normal_map: NormalMap, estimate: YawEstimate) -> YawEstimate:
        """The estimate with alpha_t registered with the shift (register_yaw), confidence kept: the refiner
        interface of estimation.refinement.RefinedYawEstimator. A non-finite alpha_t is returned as it is (the
        corrector refuses it)."""
        if not math.isfinite(float(estimate.alpha_t_rad)):
            return estimate
        alpha_t = float(self.register_yaw(normal_map, float(estimate.alpha_t_rad)).alpha_t_rad)
        return YawEstimate(double_angle=encode_double_angle(alpha_t) * max(float(estimate.confidence), 0.0),
                           alpha_t_rad=alpha_t, confidence=estimate.confidence)

    def similarity(self, normal_map: NormalMap, alpha_t_rad: float, stop_at: float | None = None) -> float:
        """How alike the frame turned back by its yaw and the canonical field are, whatever the press depth.

        The normalised correlation B(s) / sqrt((A(s) + 1e-3 P) C(s)) (module docstring step 3's sums: the frame's
        and the reference's energy in the window, on the disc) at the best searched shift, both halves (the
        reference's only with near_half_only), against the reference and each of `alternates` (presses at
        other grip forces, registered each on its own): -1..1, 1 for the reference itself. Why not the score's
        match: the misfit grows with the press (a deeper press has steeper normals over a wider contact: a
        key pressed 0.4 mm deeper matched -1), the correlation of the layout much less (docs/gelsight_mini.md).
        stop_at: return as soon as a reference reaches it (a guard's threshold: an accepted frame costs one
        reference). Checks and errors as estimate(); the normal map is not modified.
        """
        theta = self._theta(normal_map, alpha_t_rad)
        field = self._on_disc(self._frame_field(normal_map), theta)
        (turned_x, turned_y, a_spectrum), _ = self._frame_spectra(field, -theta)
        a = cv2.idft(a_spectrum, flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT)
        np.maximum(a, 0.0, out=a)
        a += np.float32(1e-3 * max(self._ref_energy, 1e-30))
        inv_root_a = 1.0 / np.sqrt(a)
        halves = 1 if self.config.near_half_only else 2
        best = -1.0
        for t in (self._main_tables, *self._alternate_tables):
            for (ref_x, ref_y), inv_root_c in zip(t.spectra[:halves], t.inv_root_seen):
                spectrum: np.ndarray = cv2.mulSpectrums(turned_x, ref_x, 0, conjB=True)
                spectrum += cv2.mulSpectrums(turned_y, ref_y, 0, conjB=True)
                corr: np.ndarray = cv2.idft(spectrum, flags=cv2.DFT_SCALE | cv2.DFT_REAL_OUTPUT)  # 2 B: doubled spectra
                corr *= inv_root_c
                corr *= inv_root_a
                corr += self._outside_searched  # -inf where not searched
                best = max(best, 0.5 * float(corr.max()))
            if stop_at is not None and best >= stop_at:
                break
        return min(max(best, -1.0), 1.0)

    def _yaw_matches(self, square_xy: np.ndarray, theta: float) -> np.ndarray:
        """(m,) the best match (1 - E / C, sub-pixel) of the (S, S, 2) field turned back by theta against the
        reference turned by each offset of the yaw search, over the searched shifts."""
        field = self._on_disc(square_xy, theta)
        spectra, _ = self._frame_spectra(field, -theta)
        halves = 1 if self.config.near_half_only else 2
        matches = np.empty(len(self._yaw_tables))
        for i, t in enumerate(self._yaw_tables):
            surfaces = self._surfaces(spectra, t.spectra, t.gains, None, halves)
            matches[i] = max(self._subpixel_peak_value(sf) for sf in surfaces) / max(t.energy, 1e-30)
        return matches

    def _theta(self, normal_map: NormalMap, alpha_t_rad: float) -> float:
        """The checked inputs' in-hand yaw theta = -(alpha_t - reference_yaw_rad), [-pi/2, pi/2) (estimate's checks)."""
        if not isinstance(normal_map, NormalMap):
            raise InputError(f"normal_map is a {type(normal_map).__name__}; expected a NormalMap")
        try:
            a = float(alpha_t_rad)
        except (TypeError, ValueError) as exc:
            raise InputError(f"alpha_t_rad is {alpha_t_rad!r}; expected an angle in rad") from exc
        if not math.isfinite(a):
            raise NonFiniteError(f"alpha_t_rad is {alpha_t_rad!r}; expected a finite angle in rad")
        if tuple(normal_map.normals.shape[:2]) != self.reference_hw_px or not math.isclose(
                float(normal_map.mm_per_px), self.mm_per_px, rel_tol=1e-6):
            raise FrameShapeError(f"normal map is {normal_map.normals.shape[:2]} px at {normal_map.mm_per_px} mm/px; "
                                  f"expected {self.reference_hw_px} px at {self.mm_per_px} mm/px (the references')")
        return wrap_to_half_pi_float(-(a - self.config.reference_yaw_rad))

    def estimate(self, normal_map: NormalMap, alpha_t_rad: float) -> PadShift:
        """PadShift of one frame, given the yaw estimator's alpha_t for it (rad, sensor frame, [-pi/2, pi/2)).

        Raises InputError (not a NormalMap), NonFiniteError (alpha_t not finite), FrameShapeError (a map
        of another size or pitch than the references'). The normal map is not modified.
        """
        theta = self._theta(normal_map, alpha_t_rad)
        field = self._on_disc(self._frame_field(normal_map), theta)
        surfaces, energy = self._scores(field, -theta, halves=1 if self.config.near_half_only else 2)
        # the half turn: D_theta matching R(pi) c(-q) shifted by s means yaw theta + pi and, again, d = R(theta) s
        peaks = [self._peak(sf) for sf in surfaces]
        half = int(len(peaks) == 2 and peaks[1][0] > peaks[0][0])
        value, integer, block = peaks[half]
        return self._result(value, integer, block, theta, half, energy, surfaces[half])

    def _result(self, peak: float, integer: np.ndarray, block: np.ndarray, theta: float, half: int,
                energy: np.ndarray, surface: np.ndarray) -> PadShift:
        """PadShift from the better half's score: integer peak (theta's object frame, px) and its 3 x 3 block.

        The 2 x 2 algebra in Python floats: on arrays this small numpy's per-call cost was most of the stage's.
        """
        cfg = self.config
        gx, gy, hxx, hxy, hyy = _quadratic_terms(block)
        # the contact's principal axes, read off the turned-back field (the contact the registration sees):
        # in theta's object frame; the sensor frame's are those turned by theta (axes are mod pi)
        S, p = cfg.input_px, self._pad  # the contact lies on the disc, inside the S square of the P grid
        n, sxx, syy, sxy = mask_moments(energy[p:p + S, p:p + S] > 1e-8)
        major, _ = axis_of_moments(n, sxx, syy, sxy)
        major = 0.0 if not math.isfinite(major) else major
        axes_obj = (major, major + math.pi / 2)
        u = [(math.cos(a), math.sin(a)) for a in axes_obj]  # unit directions of the axes
        hu = [[ux * (hxx * vx + hxy * vy) + uy * (hxy * vx + hyy * vy) for vx, vy in u] for ux, uy in u]
        gu = [ux * gx + uy * gy for ux, uy in u]
        p_energy = max(self._ref_energy, 1e-30)  # P: the score of a perfect match
        width_px = [math.sqrt(p_energy / -hu[j][j]) if -hu[j][j] > 1e-9 * p_energy else math.inf for j in (0, 1)]
        k = int(math.ceil(2.0 * self.max_shift_px))
        t = np.arange(-k, k + 1, dtype=np.float64)
        # unwrapped shifts: past P / 2 - 1 a sample is one where the score is not defined (its floor, _set_reference)
        lim = self.grid_px / 2.0 - 1.0
        ua = np.array(u)
        px = np.minimum(np.maximum(integer[0] + np.outer(ua[:, 0], t).ravel(), -lim), lim)
        py = np.minimum(np.maximum(integer[1] + np.outer(ua[:, 1], t).ravel(), -lim), lim)
        ambiguity = second_peak_ratios(_bilinear_wrapped(surface, px, py).reshape(2, -1), peak)
        observable = [w * self.grid_mm_per_px <= cfg.max_width_mm and float(a) < cfg.max_ambiguity and peak > 0
                      for w, a in zip(width_px, ambiguity)]
        # sub-pixel step along the observable axes only (the quadratic in the axes' basis)
        step = [0.0, 0.0]
        det = hu[0][0] * hu[1][1] - hu[0][1] ** 2
        if all(observable) and hu[0][0] < 0 and det > 0:  # -hu^-1 gu, the 2 x 2 inverse written out
            step = [-(hu[1][1] * gu[0] - hu[0][1] * gu[1]) / det, -(hu[0][0] * gu[1] - hu[0][1] * gu[0]) / det]
        else:
            step = [-gu[j] / hu[j][j] if observable[j] and hu[j][j] < 0 else 0.0 for j in (0, 1)]
        ix, iy = float(integer[0]), float(integer[1])
        along_obj = [(ux * ix + uy * iy + min(max(st, -1.0), 1.0)) * self.grid_mm_per_px if ok else 0.0
                     for (ux, uy), st, ok in zip(u, step, observable)]
        sx = u[0][0] * along_obj[0] + u[1][0] * along_obj[1]  # the object frame, mm; then turned by theta
        sy = u[0][1] * along_obj[0] + u[1][1] * along_obj[1]
        c, s = math.cos(theta), math.sin(theta)
        dx, dy = c * sx - s * sy, s * sx + c * sy  # the sensor frame, mm
        axes = [wrap_to_half_pi_float(a + theta) for a in axes_obj]
        # the components along the sensor-frame axes (the wrap may reverse an axis: the sign follows it)
        along_mm = [math.cos(a) * dx + math.sin(a) * dy if ok else 0.0 for a, ok in zip(axes, observable)]
        ct, st = math.cos(cfg.sensor_yaw_in_tcp_rad), math.sin(cfg.sensor_yaw_in_tcp_rad)
        fy = cfg.yaw_sign * dy  # sensor_to_tcp_m, written out
        return PadShift(shift_sensor_mm=_frozen((dx, dy)),
                        shift_tcp_m=_frozen(((ct * dx - st * fy) * 1e-3, (st * dx + ct * fy) * 1e-3, 0.0)),
                        axes_rad=_frozen(axes), observable=_frozen_bool(observable),
                        shift_along_axes_mm=_frozen(along_mm),
                        width_mm=_frozen([w * self.grid_mm_per_px for w in width_px]),
                        ambiguity=_frozen(ambiguity), in_hand_yaw_rad=wrap_to_pi_float(theta + half * math.pi),
                        match=min(max(peak / p_energy, -1.0), 1.0))
