"""Unknown-object guard: is this contact the object the estimator was trained on?

A yaw estimator trained on one object outputs a confident yaw for any contact
(the default bundle applied +14 deg to a real stick it never saw), so the
bundle records what its estimator was trained on, and correct() refuses
frames outside it (status `unknown_object`, correction held).

The signature: contact_features() of the canonical normal maps, each also
turned by `rotations` angles over a full turn (the estimator is used at
every in-hand yaw, and turning a contact larger than the pad changes how
much of it the pad sees), summarised per feature by mean mu and spread sigma.
A frame's score is max_k |f_k - mu_k| / s_k with s_k = sqrt(sigma_k^2 + floor_k^2):
the floors are how much one object's contact varies between presses (depth,
placement, illumination at other yaws) that a few canonical frames cannot show.
Score > threshold: unknown object. Floors and threshold were set with
`equitac bench unknown-object` (docs/gelsight_mini.md has the figures).

Grip presses (optional, signature version 2): the contact's shape moves with
the grip force (a lighter press has a smaller, flatter contact), so a signature
fitted at one force refuses the same object pressed 0.2-0.3 mm lighter or
deeper. Frames of the object at the canonical yaw pressed from the lightest to
the firmest grip the task uses (in that order) each become one prototype
(mean and spread over their turns); a frame then scores against the nearest
point of the path through consecutive prototypes (min over the path of the
max-feature score, spreads interpolated along it) or against the canonical
prototype, whichever is lower. Deeper presses cannot be predicted from a
lighter one (the object outside the contact is unseen) and a height-integration
model of the gel did not reproduce the features (docs/gelsight_mini.md), hence
presses rather than augmentation. The price, measured: similar contacts (two
cylinders of 3.4 and 4 mm) match each other at some force more often.
"""
from __future__ import annotations

import math

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from equitac_sdk.errors import ConfigError, InputError
from equitac_sdk.geometry.vector_field import rotate_scalar_image, rotate_vector_field
from equitac_sdk.guards.contact_features import FEATURE_NAMES, contact_features
from equitac_sdk.guards.verdict import GuardVerdict

SIGNATURE_VERSION = 2
#: versions this SDK reads: 1 (no grip presses) and 2.
READABLE_SIGNATURE_VERSIONS = (1, 2)
#: points per segment of the grip-press path at which a frame is scored (the ends included once)
PATH_STEPS = 8
#: floor_k of each feature (its unit): the press-to-press spread of one object.
FEATURE_FLOORS = {
    "log_area_mm2": 0.12, "log_length_mm": 0.08, "elongation": 0.04, "compactness": 0.12, "solidity": 0.04,
    "coherence": 0.05, "axis_relation": 0.25, "tilt_mean_deg": 1.0, "tilt_p90_deg": 1.0, "flat_fraction": 0.04,
}
DEFAULT_THRESHOLD = 4.0
DEFAULT_ROTATIONS = 12


class ObjectSignature(BaseModel):
    """What a bundle's estimator was trained on, as contact-feature statistics (stored in bundle.json)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    version: int = Field(default=SIGNATURE_VERSION, description="Layout version of the signature.")
    feature_names: tuple[str, ...] = Field(default=FEATURE_NAMES, description="contact_features() order.")
    mean: tuple[float, ...] = Field(description="mu_k per feature, in the feature's unit.")
    spread: tuple[float, ...] = Field(description="sigma_k per feature over the rotated canonical maps.")
    floor: tuple[float, ...] = Field(description="floor_k per feature (press-to-press spread).")
    threshold: float = Field(default=DEFAULT_THRESHOLD, gt=0.0, description="Score above which a frame is refused.")
    canonical_maps: int = Field(default=0, ge=0, description="Canonical normal maps the signature was fitted on.")
    rotations: int = Field(default=DEFAULT_ROTATIONS, ge=1, description="Turns per map over 360 deg.")
    trained_on: str = Field(default="unnamed", description="Object name, for messages.")
    grip_means: tuple[tuple[float, ...], ...] = Field(
        default=(), description="Per grip press, lightest first: mu_k over its turns (version 2; empty: none).")
    grip_spreads: tuple[tuple[float, ...], ...] = Field(
        default=(), description="Per grip press: sigma_k over its turns, in grip_means' order.")

    @model_validator(mode="after")
    def _check(self):
        n = len(self.feature_names)
        if tuple(self.feature_names) != FEATURE_NAMES:
            raise ValueError(f"signature features {self.feature_names} differ from this SDK's {FEATURE_NAMES}; "
                             "re-make the bundle's signature with this SDK")
        if self.version not in READABLE_SIGNATURE_VERSIONS:
            raise ValueError(f"signature version {self.version}; this SDK reads {READABLE_SIGNATURE_VERSIONS}")
        if not (len(self.mean) == len(self.spread) == len(self.floor) == n):
            raise ValueError(f"mean / spread / floor need {n} values each")
        if len(self.grip_means) != len(self.grip_spreads):
            raise ValueError(f"{len(self.grip_means)} grip_means but {len(self.grip_spreads)} grip_spreads; "
                             "expected one of each per grip press")
        if self.grip_means and self.version < 2:
            raise ValueError("grip presses need signature version 2")
        if any(len(row) != n for row in (*self.grip_means, *self.grip_spreads)):
            raise ValueError(f"every grip press needs {n} means and {n} spreads")
        values = (*self.mean, *self.spread, *self.floor, *(v for row in (*self.grip_means, *self.grip_spreads)
                                                             for v in row))
        if not all(math.isfinite(v) for v in values):
            raise ValueError("signature values must be finite")
        return self

    def scores(self, features) -> np.ndarray:
        """(n_features,) |f - mu| / sqrt(sigma^2 + floor^2) of a contact_features() vector, canonical press."""
        f = np.asarray(features, dtype=np.float64)
        scale = np.sqrt(np.square(self.spread) + np.square(self.floor))
        return np.abs(f - np.asarray(self.mean)) / scale

    def feature_scores(self, features) -> np.ndarray:
        """(n_features,) per-feature scores at the prototype (canonical or on the grip path) nearest the frame.

        Nearest = lowest max-feature score; without grip presses, scores().
        """
        z = self.scores(features)
        if not self.grip_means:
            return z
        mu, sigma = grip_path(np.asarray(self.grip_means), np.asarray(self.grip_spreads))
        zp = np.abs(np.asarray(features, dtype=np.float64) - mu) / np.sqrt(np.square(sigma) + np.square(self.floor))
        k = int(np.argmin(zp.max(axis=1)))
        return zp[k] if zp[k].max() < z.max() else z

    def score(self, normal_map) -> tuple[float, str]:
        """(max score, name of the feature that gives it) of one NormalMap with contact."""
        z = self.feature_scores(contact_features(normal_map.normals, normal_map.contact_mask,
                                                 normal_map.mm_per_px))
        k = int(np.argmax(z))
        return float(z[k]), self.feature_names[k]


def grip_path(means: np.ndarray, spreads: np.ndarray, steps: int = PATH_STEPS) -> tuple[np.ndarray, np.ndarray]:
    """(mu, sigma), each (m, n_features): points on the polyline through consecutive presses' prototypes.

    Linear between neighbours (a press between two captured forces lies between their features, to first
    order); one press gives itself. means, spreads: (presses, n_features).
    """
    means, spreads = np.atleast_2d(means), np.atleast_2d(spreads)
    if len(means) == 1:
        return means.copy(), spreads.copy()
    t = np.arange(steps, dtype=np.float64)[:, None] / steps
    mu = [(1 - t) * a + t * b for a, b in zip(means[:-1], means[1:])] + [means[-1:]]
    sg = [(1 - t) * a + t * b for a, b in zip(spreads[:-1], spreads[1:])] + [spreads[-1:]]
    return np.concatenate(mu), np.concatenate(sg)


def rotated_maps(normals, mask, angles_rad):
    """[(normals, mask)] of one normal map turned by each angle (vectors and grid; flat outside the pad)."""
    out = []
    for a in angles_rad:
        n = rotate_vector_field(normals, float(a))
        m = rotate_scalar_image(np.asarray(mask, np.float32), float(a)) > 0.5
        out.append((n, m))
    return out


def _turned_features(nm, angles, what: str, i: int) -> np.ndarray:
    """(turns with contact, n_features) contact features of one NormalMap turned by each angle."""
    if not nm.contact_mask.any():
        raise InputError(f"{what} normal map {i} has no contact; expected a press of the object")
    rows = [contact_features(n, m, nm.mm_per_px) for n, m in rotated_maps(nm.normals, nm.contact_mask, angles)
            if m.any()]
    return np.stack(rows)


def fit_signature(normal_maps, *, rotations: int = DEFAULT_ROTATIONS, threshold: float = DEFAULT_THRESHOLD,
                  floors=None, trained_on: str = "unnamed", grip_maps=None) -> ObjectSignature:
    """Fit an ObjectSignature to canonical NormalMaps (each with contact), turned `rotations` times.

    grip_maps: NormalMaps of the object at the canonical yaw pressed from the lightest to the firmest grip,
    in that order (module docstring); None or empty: the signature covers the canonical press only.
    """
    maps = list(normal_maps)
    grips = list(grip_maps or ())
    if not maps:
        raise InputError("fit_signature needs at least one canonical normal map")
    if rotations < 1:
        raise ConfigError(f"rotations is {rotations}; expected >= 1")
    floors = dict(FEATURE_FLOORS if floors is None else floors)
    if set(floors) != set(FEATURE_NAMES):
        raise ConfigError(f"floors name {sorted(floors)}; expected exactly {list(FEATURE_NAMES)}")
    angles = 2.0 * np.pi * np.arange(rotations) / rotations
    f = np.concatenate([_turned_features(nm, angles, "canonical", i) for i, nm in enumerate(maps)])
    presses = [_turned_features(nm, angles, "grip-press", i) for i, nm in enumerate(grips)]
    return ObjectSignature(mean=tuple(float(v) for v in f.mean(0)), spread=tuple(float(v) for v in f.std(0)),
                           floor=tuple(float(floors[k]) for k in FEATURE_NAMES), threshold=float(threshold),
                           canonical_maps=len(maps), rotations=int(rotations), trained_on=trained_on,
                           grip_means=tuple(tuple(float(v) for v in p.mean(0)) for p in presses),
                           grip_spreads=tuple(tuple(float(v) for v in p.std(0)) for p in presses))


class UnknownObjectGuard:
    """Refuses frames whose contact does not match the signature (status `unknown_object`)."""

    status = "unknown_object"

    def __init__(self, signature: ObjectSignature):
        if not isinstance(signature, ObjectSignature):
            raise ConfigError(f"signature is a {type(signature).__name__}; expected an ObjectSignature")
        self.signature = signature

    def check(self, normal_map) -> GuardVerdict | None:
        if not normal_map.contact_mask.any():
            return None  # the no-contact check owns empty frames
        score, feature = self.signature.score(normal_map)
        if score <= self.signature.threshold:
            return None
        return GuardVerdict(self.status, f"contact does not look like {self.signature.trained_on!r}, the object "
                                         f"the estimator was trained on (signature score {score:.1f} > "
                                         f"{self.signature.threshold:.1f}, most off: {feature})", score)


class FrameGuards:
    """Several guards in order; check() returns the first refusal (or None)."""

    def __init__(self, guards):
        self.guards = tuple(guards)
        for g in self.guards:
            if not callable(getattr(g, "check", None)):
                raise ConfigError(f"guard {type(g).__name__} has no check(normal_map) method")

    def check(self, normal_map) -> GuardVerdict | None:
        for g in self.guards:
            verdict = g.check(normal_map)
            if verdict is not None:
                return verdict
        return None

    def check_estimate(self, normal_map, estimate) -> GuardVerdict | None:
        """The second pass, once the yaw is known: the first refusal of the guards that have check_estimate."""
        for g in self.guards:
            check = getattr(g, "check_estimate", None)
            verdict = None if check is None else check(normal_map, estimate)
            if verdict is not None:
                return verdict
        return None
