"""Parameterised objects of the paper's tables, as analytic height maps.

Each object is a frozen pydantic model (units in the field names) whose
`height_mm(x_mm, y_mm)` is a pure function of its parameters and of points
in the OBJECT frame (x, y in mm, y up; z towards the camera, i.e. towards
the gel). The value h >= 0 is how far the object's surface stands above
its floor plane (h = 0 off the object). Pressed `press_depth_mm` into the
gel, the object's highest point sits that far into the gel; the pixels with
h > max(h) - press_depth_mm (less the gel dome's sag) are in contact.

Objects (docs/objects.md):
  brush         paintbrush handle with a centred ferrule band: elongated strip, pi-symmetric
  coin          disc with a rim and an asymmetric embossed glyph
  key           blade with bitting, a groove and a ring bow: clearly asymmetric
  screw_train   M3 x 0.5 screw lying sideways: threaded strip, head at one end
  screw_test_1..4  unseen screws with other thread patterns (Table II)

Placement: `sample_height_map(spec, grid, yaw_rad, offset_mm)` evaluates h at
R(-yaw)(p - offset) for every sensor pixel p, i.e. it turns and moves the
object GEOMETRY (an in-hand yaw, CCW about sensor +z), never the image.

Every object fits in a circle of MAX_OBJECT_RADIUS_MM about its origin, so it
stays inside the centred square crop of the 240x320 GelSight grid
(0.059 mm/px, half side 7.08 mm) at every yaw for offsets up to
7.08 - radius mm.

This module imports only numpy and pydantic (no taxim, no jax).
"""
from __future__ import annotations

import json
import math
from typing import ClassVar, Literal, Union, cast

import numpy as np
from pydantic import ConfigDict, Field, ValidationError, model_validator
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.errors import ConfigError, InputError, NonFiniteError
from equitac_sdk.sim.grid import SensorGrid
from equitac_sdk.sim.shapes import (
    elliptic_edge_height,
    raised_stroke_height,
    segment_distance_mm,
    smoothstep,
    trapezoid_wave,
)

#: Bound on every object's bounding radius (mm): the 240x320 GelSight crop has
#: a half side of 7.08 mm, which leaves room for a contact offset of ~0.8 mm.
MAX_OBJECT_RADIUS_MM = 6.3
#: The object's floor (h = 0) must stay this far out of the gel at the press
#: depth, so that only the object touches, never the plane around it.
MIN_FLOOR_CLEARANCE_MM = 0.2


class ObjectSpec(EquitacConfig):
    """Base of every object: frozen parameters plus an analytic height map.

    press_depth_mm: the reference press (how far the highest point of the
    object goes into the gel); datasets use it unless told otherwise.
    Construction with bad values raises equitac_sdk.errors.ConfigError.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    kind: ClassVar[str] = "object"
    press_depth_mm: float = Field(default=0.6, gt=0.0)

    def __init__(self, **data):
        try:
            super().__init__(**data)
        except ValidationError as exc:
            raise ConfigError(f"invalid {type(self).__name__} parameters: {exc}") from exc

    # -- the geometry ---------------------------------------------------------
    def height_mm(self, x_mm, y_mm) -> np.ndarray:
        """Surface height h (mm, float64, >= 0) at object-frame points (x_mm, y_mm).

        x_mm, y_mm: broadcastable arrays (mm, object frame, y up). Pure: the
        inputs are not modified and equal inputs give equal outputs.
        """
        x = np.asarray(x_mm, dtype=np.float64)
        y = np.asarray(y_mm, dtype=np.float64)
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
            raise NonFiniteError("object-frame coordinates contain NaN/Inf; expected finite mm values")
        try:
            x, y = np.broadcast_arrays(x, y)
        except ValueError as exc:
            raise InputError(f"x_mm {x.shape} and y_mm {y.shape} do not broadcast; expected equal shapes") from exc
        return np.maximum(self._height_mm(x, y), 0.0)

    def _height_mm(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:  # pragma: no cover
        raise NotImplementedError

    @property
    def max_height_mm(self) -> float:
        """Largest h over the object (mm): where a press starts."""
        raise NotImplementedError  # pragma: no cover

    @property
    def bounding_radius_mm(self) -> float:
        """Radius (mm) of a circle about the object origin outside which h = 0."""
        raise NotImplementedError  # pragma: no cover

    @property
    def name(self) -> str:
        """The registry name if this exact spec is registered, else its kind."""
        for key, spec in OBJECTS.items():
            if spec == self:
                return key
        return self.kind

    def with_changes(self, **changes) -> "ObjectSpec":
        """A validated copy with some parameters changed (model_copy does not validate)."""
        return type(self)(**{**self.model_dump(), **changes})

    def to_json(self) -> str:
        """Canonical JSON of the parameters, including the kind (cache keys, metadata)."""
        return f'{{"kind": "{self.kind}", "params": {self.model_dump_json()}}}'

    # -- shared checks ----------------------------------------------------------
    @model_validator(mode="after")
    def _check_fit_and_press(self):
        if type(self) is ObjectSpec:
            raise ValueError("ObjectSpec is the abstract base; expected one of BrushSpec, CoinSpec, KeySpec, ScrewSpec")
        r = self.bounding_radius_mm
        if r > MAX_OBJECT_RADIUS_MM:
            raise ValueError(
                f"{type(self).__name__} has a bounding radius of {r:.2f} mm; expected <= "
                f"{MAX_OBJECT_RADIUS_MM} mm so that it stays in the sensor's centred square crop at every yaw")
        top = self.max_height_mm
        if self.press_depth_mm > top - MIN_FLOOR_CLEARANCE_MM:
            raise ValueError(
                f"press_depth_mm={self.press_depth_mm} would push the floor around the object into the gel; "
                f"expected <= max height {top:.2f} - {MIN_FLOOR_CLEARANCE_MM} mm")
        return self

    def check_press_depth(self, press_depth_mm: float) -> float:
        """Validate a press depth for this object; returns it as float (raises InputError)."""
        if isinstance(press_depth_mm, bool) or not isinstance(press_depth_mm, (int, float, np.integer, np.floating)):
            raise InputError(f"press_depth_mm is a {type(press_depth_mm).__name__}; expected a depth in mm (a number)")
        p = float(press_depth_mm)
        if not math.isfinite(p) or p <= 0.0:
            raise InputError(f"press_depth_mm is {press_depth_mm}; expected a finite depth > 0 mm")
        limit = self.max_height_mm - MIN_FLOOR_CLEARANCE_MM
        if p > limit:
            raise InputError(f"press_depth_mm={p} exceeds {limit:.2f} mm for {self.name}; the floor "
                             f"around the object would touch the gel")
        return p


# =============================================================================
class BrushSpec(ObjectSpec):
    """Paintbrush handle lying across the gel along the object x axis.

    A cylinder of `handle_diameter_mm` with a ferrule band of
    `ferrule_diameter_mm` centred on it (`ferrule_width_mm` long, each step
    bevelled over `ferrule_step_mm`); the visible strip is `length_mm` long
    and its ends round off over `end_round_mm`. Pressed sideways it gives an
    elongated contact strip, wider and deeper on the band. The shape is
    pi-symmetric (h(-x, -y) = h(x, y)), the paper's reason for the
    double-angle output.
    """

    kind: ClassVar[str] = "brush"
    handle_diameter_mm: float = Field(default=4.0, gt=0.0)
    ferrule_diameter_mm: float = Field(default=4.4, gt=0.0)
    ferrule_width_mm: float = Field(default=3.0, gt=0.0)
    ferrule_step_mm: float = Field(default=0.4, gt=0.0)
    length_mm: float = Field(default=12.0, gt=0.0)
    end_round_mm: float = Field(default=2.0, gt=0.0)
    press_depth_mm: float = Field(default=0.6, gt=0.0)

    @model_validator(mode="after")
    def _check_brush(self):
        if self.ferrule_diameter_mm < self.handle_diameter_mm:
            raise ValueError("ferrule_diameter_mm < handle_diameter_mm; expected the ferrule at least as thick")
        if self.end_round_mm > 0.5 * self.length_mm:
            raise ValueError("end_round_mm exceeds half of length_mm; expected ends shorter than the strip")
        if self.ferrule_width_mm + self.ferrule_step_mm > self.length_mm - 2 * self.end_round_mm:
            raise ValueError("the ferrule band does not fit between the rounded ends; expected "
                             "ferrule_width_mm + ferrule_step_mm <= length_mm - 2 end_round_mm")
        step = 0.5 * (self.ferrule_diameter_mm - self.handle_diameter_mm)
        if self.press_depth_mm <= step + 0.05:
            raise ValueError(f"press_depth_mm={self.press_depth_mm} would touch the ferrule only; expected "
                             f"> {step + 0.05:.2f} mm (ferrule step + 0.05) so the contact is a strip")
        return self

    def _radius_mm(self, x):
        a = np.abs(x)
        rh, rf = 0.5 * self.handle_diameter_mm, 0.5 * self.ferrule_diameter_mm
        band = smoothstep((0.5 * self.ferrule_width_mm + 0.5 * self.ferrule_step_mm - a) / self.ferrule_step_mm)
        r = rh + (rf - rh) * band
        e = self.end_round_mm
        a_end = (a - (0.5 * self.length_mm - e)) / e
        cap = np.sqrt(np.clip(1.0 - np.clip(a_end, 0.0, None) ** 2, 0.0, 1.0))
        return r * cap

    def _height_mm(self, x, y):
        r = self._radius_mm(x)
        return np.sqrt(np.clip(r * r - y * y, 0.0, None))

    @property
    def max_height_mm(self) -> float:
        return 0.5 * self.ferrule_diameter_mm

    @property
    def bounding_radius_mm(self) -> float:
        a = np.linspace(0.0, 0.5 * self.length_mm, 4001)
        return float(np.max(np.hypot(a, self._radius_mm(a)))) + 1e-6


# =============================================================================
#: An "F" and a dot (segments x0, y0, x1, y1 in mm; a zero-length segment is a
#: dot): no rotation or mirror maps it onto itself.
COIN_GLYPH_MM: tuple[tuple[float, float, float, float], ...] = (
    (-1.8, -2.6, -1.8, 2.6),
    (-1.8, 2.6, 1.6, 2.6),
    (-1.8, 0.2, 0.8, 0.2),
    (2.0, -2.2, 2.0, -2.2),
)


class CoinSpec(ObjectSpec):
    """Coin lying flat: a disc with a rounded edge, a raised rim and an embossed glyph.

    The disc (`diameter_mm`, `thickness_mm`, quarter-ellipse edge
    `edge_width_mm` wide) carries a rim ring (`rim_width_mm`,
    `rim_height_mm`) and a relief of strokes (`relief_strokes_mm`, each
    x0, y0, x1, y1 in mm, `relief_stroke_width_mm` wide, `relief_height_mm`
    high with flanks `relief_flank_mm` wide). The disc outline is rotation
    symmetric; the glyph breaks the symmetry, so only the relief tells the yaw.
    """

    kind: ClassVar[str] = "coin"
    diameter_mm: float = Field(default=11.0, gt=0.0)
    thickness_mm: float = Field(default=1.5, gt=0.0)
    edge_width_mm: float = Field(default=0.5, gt=0.0)
    rim_width_mm: float = Field(default=0.5, gt=0.0)
    rim_height_mm: float = Field(default=0.1, ge=0.0)
    relief_height_mm: float = Field(default=0.15, gt=0.0)
    relief_stroke_width_mm: float = Field(default=0.7, gt=0.0)
    relief_flank_mm: float = Field(default=0.2, gt=0.0)
    relief_strokes_mm: tuple[tuple[float, float, float, float], ...] = COIN_GLYPH_MM
    press_depth_mm: float = Field(default=0.6, gt=0.0)

    @model_validator(mode="after")
    def _check_coin(self):
        face_r = self._face_radius_mm
        if face_r <= 0:
            raise ValueError("edge_width_mm + rim_width_mm leave no face; expected them < diameter_mm / 2")
        if not self.relief_strokes_mm:
            raise ValueError("relief_strokes_mm is empty; expected at least one stroke (a plain disc has no yaw)")
        half = 0.5 * self.relief_stroke_width_mm
        if self.relief_flank_mm > half:
            raise ValueError("relief_flank_mm exceeds half the stroke width; expected <= relief_stroke_width_mm / 2")
        for seg in self.relief_strokes_mm:
            for px, py in ((seg[0], seg[1]), (seg[2], seg[3])):
                if math.hypot(px, py) + half > face_r:
                    raise ValueError(f"relief stroke {seg} leaves the face (radius {face_r:.2f} mm); "
                                     "expected every stroke inside the rim")
        return self

    @property
    def _face_radius_mm(self) -> float:
        return 0.5 * self.diameter_mm - self.edge_width_mm - self.rim_width_mm

    def _height_mm(self, x, y):
        R = 0.5 * self.diameter_mm
        r = np.hypot(x, y)
        plate = elliptic_edge_height(R - r, self.thickness_mm, self.edge_width_mm)
        r_rim = R - self.edge_width_mm - 0.5 * self.rim_width_mm
        rim = raised_stroke_height(np.abs(r - r_rim), 0.5 * self.rim_width_mm,
                                   0.5 * self.rim_width_mm, self.rim_height_mm)
        relief = np.zeros_like(r)
        for x0, y0, x1, y1 in self.relief_strokes_mm:
            d = segment_distance_mm(x, y, x0, y0, x1, y1)
            relief = np.maximum(relief, raised_stroke_height(
                d, 0.5 * self.relief_stroke_width_mm, self.relief_flank_mm, self.relief_height_mm))
        return plate + rim + relief

    @property
    def max_height_mm(self) -> float:
        return self.thickness_mm + max(self.rim_height_mm, self.relief_height_mm)

    @property
    def bounding_radius_mm(self) -> float:
        return 0.5 * self.diameter_mm


# =============================================================================
class KeySpec(ObjectSpec):
    """Key lying flat: ring bow on the -x side, blade with bitting towards +x.

    Plate `thickness_mm` thick with quarter-ellipse edges `edge_width_mm`
    wide. Bow: ring of `bow_diameter_mm` with a hole of `bow_hole_diameter_mm`
    centred at (bow_center_x_mm, 0). Blade: from `blade_start_x_mm` (inside
    the bow) to `blade_end_x_mm`, `blade_width_mm` wide, its upper tip corner
    chamfered at 45 deg over `tip_chamfer_mm`. Bitting: V cuts (included
    angle `bitting_cut_angle_rad`) of `bitting_depths_mm` into the lower edge
    at `bitting_start_x_mm + k * bitting_pitch_mm`. A groove
    (`groove_depth_mm`, `groove_width_mm`) runs along the blade at
    y = `groove_y_mm`. No rotation maps it onto itself.
    """

    kind: ClassVar[str] = "key"
    thickness_mm: float = Field(default=2.0, gt=0.0)
    edge_width_mm: float = Field(default=0.4, gt=0.0)
    bow_diameter_mm: float = Field(default=5.0, gt=0.0)
    bow_hole_diameter_mm: float = Field(default=1.6, ge=0.0)
    bow_center_x_mm: float = -3.5
    blade_start_x_mm: float = -1.5
    blade_end_x_mm: float = 5.6
    blade_width_mm: float = Field(default=2.6, gt=0.0)
    tip_chamfer_mm: float = Field(default=1.0, ge=0.0)
    bitting_depths_mm: tuple[float, ...] = (0.5, 0.9, 0.3, 0.8, 0.6)
    bitting_start_x_mm: float = 0.4
    bitting_pitch_mm: float = Field(default=1.0, gt=0.0)
    bitting_cut_angle_rad: float = Field(default=0.5 * math.pi, gt=0.0, lt=math.pi)
    groove_depth_mm: float = Field(default=0.3, ge=0.0)
    groove_width_mm: float = Field(default=0.5, gt=0.0)
    groove_y_mm: float = 0.45
    press_depth_mm: float = Field(default=0.8, gt=0.0)

    @model_validator(mode="after")
    def _check_key(self):
        hw = 0.5 * self.blade_width_mm
        bow_r = 0.5 * self.bow_diameter_mm
        if self.bow_hole_diameter_mm >= self.bow_diameter_mm - 2 * self.edge_width_mm:
            raise ValueError("bow_hole_diameter_mm leaves no ring; expected < bow_diameter_mm - 2 edge_width_mm")
        if not (self.bow_center_x_mm < self.blade_start_x_mm < self.bow_center_x_mm + bow_r):
            raise ValueError("blade_start_x_mm must lie inside the bow (between its centre and its +x edge)")
        if self.blade_end_x_mm <= self.bow_center_x_mm + bow_r + self.tip_chamfer_mm:
            raise ValueError("blade_end_x_mm leaves no blade outside the bow; expected a longer blade")
        if self.tip_chamfer_mm > self.blade_width_mm:
            raise ValueError("tip_chamfer_mm exceeds blade_width_mm; expected a chamfer within the blade")
        if any(d < 0 for d in self.bitting_depths_mm):
            raise ValueError("bitting_depths_mm has a negative depth; expected depths >= 0 mm")
        if self.bitting_depths_mm and max(self.bitting_depths_mm) > hw:
            raise ValueError(f"a bitting cut is deeper than half the blade ({hw} mm); expected shallower cuts")
        if self.bitting_depths_mm:
            last = self.bitting_start_x_mm + (len(self.bitting_depths_mm) - 1) * self.bitting_pitch_mm
            if self.bitting_start_x_mm < self.bow_center_x_mm + bow_r or last > self.blade_end_x_mm - self.tip_chamfer_mm:
                raise ValueError("the bitting cuts leave the free blade; expected them between the bow and the tip")
        deepest = max(self.bitting_depths_mm, default=0.0)
        g0 = self.groove_y_mm - 0.5 * self.groove_width_mm
        g1 = self.groove_y_mm + 0.5 * self.groove_width_mm
        if self.groove_depth_mm > 0 and (g1 > hw - self.edge_width_mm or g0 < -hw + deepest + self.edge_width_mm):
            raise ValueError("the groove runs into the blade edge or the bitting; expected it on the flat face")
        if self.groove_depth_mm >= self.thickness_mm - MIN_FLOOR_CLEARANCE_MM:
            raise ValueError("groove_depth_mm cuts through the key; expected it shallower than the thickness")
        return self

    def _blade_inside_depth(self, x, y):
        hw = 0.5 * self.blade_width_mm
        # upper edge with the 45 deg tip chamfer
        over = np.clip(x - (self.blade_end_x_mm - self.tip_chamfer_mm), 0.0, None)
        t_top = np.where(over > 0, (hw - over - y) / math.sqrt(2.0), hw - y)
        # lower edge with the V cuts
        cot = 1.0 / math.tan(0.5 * self.bitting_cut_angle_rad)
        cut = np.zeros_like(x)
        for k, depth in enumerate(self.bitting_depths_mm):
            xk = self.bitting_start_x_mm + k * self.bitting_pitch_mm
            cut = np.maximum(cut, depth - np.abs(x - xk) * cot)
        slope = np.where(cut > 0, cot, 0.0)
        t_low = (y - (-hw + cut)) / np.sqrt(1.0 + slope * slope)
        t_ends = np.minimum(x - self.blade_start_x_mm, self.blade_end_x_mm - x)
        return np.minimum(np.minimum(t_top, t_low), t_ends)

    def _height_mm(self, x, y):
        r = np.hypot(x - self.bow_center_x_mm, y)
        t_bow = np.minimum(0.5 * self.bow_diameter_mm - r, r - 0.5 * self.bow_hole_diameter_mm)
        t = np.maximum(t_bow, self._blade_inside_depth(x, y))
        plate = elliptic_edge_height(t, self.thickness_mm, self.edge_width_mm)
        if self.groove_depth_mm == 0:
            return plate
        g_x0 = self.bow_center_x_mm + 0.5 * self.bow_diameter_mm
        g_x1 = self.blade_end_x_mm - self.tip_chamfer_mm - self.groove_width_mm
        d = segment_distance_mm(x, y, g_x0, self.groove_y_mm, g_x1, self.groove_y_mm)
        groove = raised_stroke_height(d, 0.5 * self.groove_width_mm, 0.5 * self.groove_width_mm,
                                      self.groove_depth_mm)
        # only where the plate is at full thickness, so edges stay smooth
        return plate - groove * (plate / self.thickness_mm)

    @property
    def max_height_mm(self) -> float:
        return self.thickness_mm

    @property
    def bounding_radius_mm(self) -> float:
        hw = 0.5 * self.blade_width_mm
        return max(abs(self.bow_center_x_mm) + 0.5 * self.bow_diameter_mm,
                   math.hypot(self.blade_end_x_mm, hw), math.hypot(self.blade_start_x_mm, hw))


# =============================================================================
class ScrewSpec(ObjectSpec):
    """Screw lying sideways along the object x axis: head at -x, tip at +x.

    Thread: `major_diameter_mm`, `pitch_mm`, included flank angle
    `thread_angle_rad`; the sharp-V height H = pitch / (2 tan(angle / 2)) is
    truncated by `crest_truncation` H at the crest and `root_truncation` H
    at the root (ISO metric: 1/8 and 1/4), so the thread depth is
    (1 - crest - root) H. The crests are helical: on the visible top side
    they slant by the lead angle, the way given by `handedness`. Sections
    along x: head (`head_diameter_mm`, `head_length_mm`, outer end
    chamfered over `head_chamfer_mm`), `threaded_length_mm` of thread, and a
    cone tip (`tip_length_mm`, down to `tip_diameter_mm`).
    Height: the upper half of the solid of revolution, h = sqrt(r^2 - y^2).
    """

    kind: ClassVar[str] = "screw"
    major_diameter_mm: float = Field(default=3.0, gt=0.0)
    pitch_mm: float = Field(default=0.5, gt=0.0)
    thread_angle_rad: float = Field(default=math.radians(60.0), gt=0.0, lt=math.pi)
    crest_truncation: float = Field(default=0.125, ge=0.0, lt=1.0)
    root_truncation: float = Field(default=0.25, ge=0.0, lt=1.0)
    handedness: Literal["right", "left"] = "right"
    threaded_length_mm: float = Field(default=7.5, gt=0.0)
    tip_length_mm: float = Field(default=1.5, ge=0.0)
    tip_diameter_mm: float = Field(default=1.2, gt=0.0)
    head_diameter_mm: float = Field(default=3.3, gt=0.0)
    head_length_mm: float = Field(default=2.0, gt=0.0)
    head_chamfer_mm: float = Field(default=0.3, ge=0.0)
    press_depth_mm: float = Field(default=0.5, gt=0.0)

    @model_validator(mode="after")
    def _check_screw(self):
        if self.crest_truncation + self.root_truncation >= 0.9:
            raise ValueError("crest_truncation + root_truncation leave no flank; expected a sum < 0.9")
        if self.thread_depth_mm > 0.35 * self.major_diameter_mm:
            raise ValueError(f"thread depth {self.thread_depth_mm:.2f} mm exceeds 0.35 x major diameter; "
                             "expected a coarser angle or a finer pitch")
        if self.head_diameter_mm < self.major_diameter_mm:
            raise ValueError("head_diameter_mm < major_diameter_mm; expected a head at least as thick as the thread")
        if self.tip_diameter_mm > self.major_diameter_mm:
            raise ValueError("tip_diameter_mm > major_diameter_mm; expected a tapering tip")
        if self.head_chamfer_mm > min(self.head_length_mm, 0.5 * self.head_diameter_mm):
            raise ValueError("head_chamfer_mm exceeds the head; expected a smaller chamfer")
        step = 0.5 * (self.head_diameter_mm - self.major_diameter_mm)
        if self.press_depth_mm <= step + 0.05:
            raise ValueError(f"press_depth_mm={self.press_depth_mm} touches the head only; expected > "
                             f"{step + 0.05:.2f} mm (head step + 0.05) so the threads contact")
        return self

    @property
    def thread_depth_mm(self) -> float:
        sharp = self.pitch_mm / (2.0 * math.tan(0.5 * self.thread_angle_rad))
        return (1.0 - self.crest_truncation - self.root_truncation) * sharp

    @property
    def length_mm(self) -> float:
        return self.head_length_mm + self.threaded_length_mm + self.tip_length_mm

    def _radius_mm(self, x, y):
        L = self.length_mm
        x_head0 = -0.5 * L
        x_thread0 = x_head0 + self.head_length_mm
        x_tip0 = x_thread0 + self.threaded_length_mm
        r_major = 0.5 * self.major_diameter_mm
        depth = self.thread_depth_mm
        # helix phase on the visible side: the angle about the axis from the top
        theta = np.arcsin(np.clip(y / r_major, -1.0, 1.0))
        sign = 1.0 if self.handedness == "right" else -1.0
        phase = (x - x_thread0) / self.pitch_mm + sign * theta / (2.0 * math.pi)
        flank = 0.5 * (1.0 - self.crest_truncation - self.root_truncation)
        r_thread = (r_major - depth) + depth * trapezoid_wave(phase, self.crest_truncation, flank)
        # cone tip cuts the thread
        if self.tip_length_mm > 0:
            u = np.clip((x - x_tip0) / self.tip_length_mm, 0.0, 1.0)
            r_thread = np.minimum(r_thread, r_major + (0.5 * self.tip_diameter_mm - r_major) * u)
        # head, chamfered at its outer end, blended into the thread over 0.1 mm
        r_head = 0.5 * self.head_diameter_mm
        if self.head_chamfer_mm > 0:
            r_head = r_head - np.clip(self.head_chamfer_mm - (x - x_head0), 0.0, None)
        w = smoothstep((x_thread0 - x) / 0.1 + 0.5)
        r = r_thread + (r_head - r_thread) * w
        return np.where((x >= x_head0) & (x <= 0.5 * L), r, 0.0)

    def _height_mm(self, x, y):
        r = self._radius_mm(x, y)
        return np.sqrt(np.clip(r * r - y * y, 0.0, None))

    @property
    def max_height_mm(self) -> float:
        return 0.5 * self.head_diameter_mm

    @property
    def bounding_radius_mm(self) -> float:
        half = 0.5 * self.length_mm
        return math.hypot(half, 0.5 * self.head_diameter_mm)


AnyObjectSpec = Union[BrushSpec, CoinSpec, KeySpec, ScrewSpec]

# -- the paper's objects --------------------------------------------------------
#: Table II training screw: M3 x 0.5, ISO 60 deg, right-hand.
SCREW_TRAIN = ScrewSpec()
#: Unseen screws, each with another thread pattern (Table II, tests 1-4).
SCREW_TEST_1 = ScrewSpec(pitch_mm=0.35)  # fine pitch M3 x 0.35
SCREW_TEST_2 = ScrewSpec(major_diameter_mm=3.5, pitch_mm=0.8, crest_truncation=0.05, root_truncation=0.2,
                         head_diameter_mm=3.8, tip_diameter_mm=1.0)  # coarse, sharp crests
SCREW_TEST_3 = ScrewSpec(major_diameter_mm=2.5, pitch_mm=0.45, handedness="left",
                         head_diameter_mm=2.8, tip_diameter_mm=1.0)  # M2.5 left-hand
SCREW_TEST_4 = ScrewSpec(major_diameter_mm=4.0, pitch_mm=0.7, thread_angle_rad=math.radians(30.0),
                         crest_truncation=0.37, root_truncation=0.37, head_diameter_mm=4.2,
                         tip_diameter_mm=1.6)  # trapezoidal 30 deg, wide flat crests

#: Registry of named objects (frozen specs). Table I: brush, coin, key,
#: screw_train; Table II: screw_train and screw_test_1..4.
OBJECTS: dict[str, ObjectSpec] = {
    "brush": BrushSpec(),
    "coin": CoinSpec(),
    "key": KeySpec(),
    "screw_train": SCREW_TRAIN,
    "screw_test_1": SCREW_TEST_1,
    "screw_test_2": SCREW_TEST_2,
    "screw_test_3": SCREW_TEST_3,
    "screw_test_4": SCREW_TEST_4,
}
TABLE_I_OBJECTS: tuple[str, ...] = ("brush", "coin", "key", "screw_train")
TABLE_II_OBJECTS: tuple[str, ...] = ("screw_train", "screw_test_1", "screw_test_2", "screw_test_3", "screw_test_4")
#: The object the SDK's default bundle is trained on.
DEMO_OBJECT = "key"


def get_object(name_or_spec) -> ObjectSpec:
    """Resolve a registry name or pass a spec through; raises ConfigError otherwise."""
    if isinstance(name_or_spec, ObjectSpec):
        return name_or_spec
    if isinstance(name_or_spec, str):
        try:
            return OBJECTS[name_or_spec]
        except KeyError:
            raise ConfigError(f"unknown object {name_or_spec!r}; expected one of {sorted(OBJECTS)} "
                              "or an ObjectSpec") from None
    raise ConfigError(f"object is a {type(name_or_spec).__name__}; expected a name in {sorted(OBJECTS)} "
                      "or an ObjectSpec")


_KINDS: dict[str, type[ObjectSpec]] = {cls.kind: cls for cls in (BrushSpec, CoinSpec, KeySpec, ScrewSpec)}


def object_from_json(text: str) -> ObjectSpec:
    """Rebuild a spec from `ObjectSpec.to_json()` (e.g. a TactileSet's meta["spec"])."""
    try:
        data = json.loads(text)
        cls = _KINDS[data["kind"]]
        params = data["params"]
    except (TypeError, ValueError, KeyError) as exc:
        raise ConfigError(f"not an object spec JSON ({exc}); expected the output of ObjectSpec.to_json() "
                          f"with kind in {sorted(_KINDS)}") from exc
    return cls(**params)


def object_coords_mm(grid: SensorGrid, yaw_rad: float = 0.0, offset_mm=(0.0, 0.0)):
    """Object-frame coordinates (x, y) of every sensor pixel, each (H, W) float64 mm.

    The object is turned by yaw_rad (CCW about sensor +z) about its origin and
    its origin placed at offset_mm (sensor frame, mm) from the sensor centre,
    so a sensor point p shows the object point R(-yaw) (p - offset).
    """
    yaw = float(yaw_rad)
    if not math.isfinite(yaw):
        raise NonFiniteError(f"yaw_rad is {yaw_rad}; expected a finite angle in rad")
    off = np.asarray(offset_mm, dtype=np.float64)
    if off.shape != (2,):
        raise InputError(f"offset_mm has shape {off.shape}; expected (2,) = (x, y) in mm")
    if not np.all(np.isfinite(off)):
        raise NonFiniteError(f"offset_mm is {off}; expected finite mm")
    x, y = grid.coords_mm()
    dx, dy = x - off[0], y - off[1]
    c, s = math.cos(yaw), math.sin(yaw)
    return c * dx + s * dy, -s * dx + c * dy


def sample_height_map(spec: ObjectSpec, grid: SensorGrid, yaw_rad: float = 0.0,
                      offset_mm=(0.0, 0.0), *, allow_partial: bool = False) -> np.ndarray:
    """The object's height map on the sensor grid: (H, W) float64, mm, h >= 0.

    Geometry rotation, not image rotation: h is evaluated at R(-yaw)(p - offset)
    for each pixel centre p. Raises InputError if the placed object's bounding
    circle leaves the grid's centred square crop (then some yaw would carry
    the contact out of the crop), unless allow_partial: then the part of the
    object off the grid is simply not on the pad (a slip that carries the
    object past the pad's edge, `equitac bench slip`).
    """
    spec = get_object(spec)
    off = np.asarray(offset_mm, dtype=np.float64)
    xo, yo = object_coords_mm(grid, yaw_rad, off)
    reach = spec.bounding_radius_mm + float(np.hypot(*off))
    if reach > grid.crop_half_side_mm and not allow_partial:
        raise InputError(
            f"{spec.name} at offset {off.tolist()} mm reaches {reach:.2f} mm from the sensor centre; expected "
            f"<= {grid.crop_half_side_mm:.2f} mm (half the centred square crop) so every yaw stays in the crop")
    # h = 0 outside the bounding circle: evaluate the (costly) geometry inside it only
    inside = xo * xo + yo * yo <= spec.bounding_radius_mm ** 2
    h = np.zeros(grid.shape_hw_px, dtype=np.float64)
    h[inside] = spec.height_mm(xo[inside], yo[inside])
    return h


# =============================================================================
# Objects of the closed-loop tasks (docs/closed_loop_envs.md). Each is the part
# of the held object that touches the pad; the rest of the object (brush tip,
# stem below the grasp, cup body) lives in the MuJoCo scene.
class StemSpec(ObjectSpec):
    """Flower stem lying across the gel along the object x axis, with a node and a thorn.

    A cylinder of `stem_diameter_mm` whose ends round off over `end_round_mm`
    (visible strip `length_mm`), a node (swelling to `node_diameter_mm`,
    `node_width_mm` long) centred at `node_x_mm`, and a thorn: a bump of
    `thorn_height_mm` and radius `thorn_radius_mm` on the top of the stem at
    (`thorn_x_mm`, `thorn_y_mm`). The node off centre and the thorn off the
    axis make the contact asymmetric under a half turn.
    """

    kind: ClassVar[str] = "stem"
    stem_diameter_mm: float = Field(default=3.4, gt=0.0)
    length_mm: float = Field(default=11.5, gt=0.0)
    end_round_mm: float = Field(default=1.5, gt=0.0)
    node_x_mm: float = 2.2
    node_diameter_mm: float = Field(default=4.0, gt=0.0)
    node_width_mm: float = Field(default=1.4, gt=0.0)
    thorn_x_mm: float = -2.6
    thorn_y_mm: float = 0.6
    thorn_radius_mm: float = Field(default=0.7, gt=0.0)
    thorn_height_mm: float = Field(default=0.35, gt=0.0)
    press_depth_mm: float = Field(default=0.7, gt=0.0)

    @model_validator(mode="after")
    def _check_stem(self):
        if self.node_diameter_mm < self.stem_diameter_mm:
            raise ValueError("node_diameter_mm < stem_diameter_mm; expected a node at least as thick as the stem")
        if self.end_round_mm > 0.5 * self.length_mm:
            raise ValueError("end_round_mm exceeds half of length_mm; expected ends shorter than the strip")
        half_free = 0.5 * self.length_mm - self.end_round_mm
        for name, x in (("node_x_mm", self.node_x_mm), ("thorn_x_mm", self.thorn_x_mm)):
            if abs(x) > half_free:
                raise ValueError(f"{name}={x} lies on a rounded end; expected |x| <= {half_free:.2f} mm")
        if abs(self.thorn_y_mm) + self.thorn_radius_mm > 0.5 * self.stem_diameter_mm:
            raise ValueError("the thorn leaves the stem's top; expected |thorn_y_mm| + thorn_radius_mm <= radius")
        return self

    def _radius_mm(self, x):
        rs, rn = 0.5 * self.stem_diameter_mm, 0.5 * self.node_diameter_mm
        node = smoothstep((0.5 * self.node_width_mm - np.abs(x - self.node_x_mm)) / (0.5 * self.node_width_mm))
        r = rs + (rn - rs) * node
        e = self.end_round_mm
        a_end = (np.abs(x) - (0.5 * self.length_mm - e)) / e
        return r * np.sqrt(np.clip(1.0 - np.clip(a_end, 0.0, None) ** 2, 0.0, 1.0))

    def _height_mm(self, x, y):
        r = self._radius_mm(x)
        h = np.sqrt(np.clip(r * r - y * y, 0.0, None))
        d = np.hypot(x - self.thorn_x_mm, y - self.thorn_y_mm)
        thorn = self.thorn_height_mm * smoothstep(1.0 - d / self.thorn_radius_mm)
        return h + np.where(h > 0, thorn, 0.0)

    @property
    def max_height_mm(self) -> float:
        r_thorn = float(self._radius_mm(np.array(self.thorn_x_mm)))
        thorn_top = math.sqrt(max(r_thorn ** 2 - self.thorn_y_mm ** 2, 0.0)) + self.thorn_height_mm
        return max(0.5 * self.node_diameter_mm, thorn_top)

    @property
    def bounding_radius_mm(self) -> float:
        a = np.linspace(0.0, 0.5 * self.length_mm, 4001)
        rmax = np.maximum(self._radius_mm(a), self._radius_mm(-a))
        return float(np.max(np.hypot(a, rmax))) + 1e-6


class StrawSpec(ObjectSpec):
    """Drinking straw lying across the gel along x, with one of two surface textures.

    A tube of `diameter_mm` (visible strip `length_mm`, ends rounded over
    `end_round_mm`). texture "ribbed": ridges around the tube (the radius
    rises by `texture_depth_mm` with period `texture_pitch_mm` along x), like
    a bendable straw's bellows; "fluted": ridges along the tube (period
    `texture_pitch_mm` across y). Both are pi-symmetric; only touch tells
    them apart, since the scene camera sees two identical white straws.
    """

    kind: ClassVar[str] = "straw"
    texture: Literal["ribbed", "fluted"] = "ribbed"
    diameter_mm: float = Field(default=5.0, gt=0.0)
    length_mm: float = Field(default=11.0, gt=0.0)
    end_round_mm: float = Field(default=1.5, gt=0.0)
    texture_pitch_mm: float = Field(default=1.1, gt=0.0)
    texture_depth_mm: float = Field(default=0.15, gt=0.0)
    press_depth_mm: float = Field(default=0.7, gt=0.0)

    @model_validator(mode="after")
    def _check_straw(self):
        if self.end_round_mm > 0.5 * self.length_mm:
            raise ValueError("end_round_mm exceeds half of length_mm; expected ends shorter than the strip")
        if self.texture_depth_mm >= 0.25 * self.diameter_mm:
            raise ValueError("texture_depth_mm is a quarter of the diameter or more; expected a surface texture")
        return self

    def _radius_mm(self, x, y):
        r0 = 0.5 * self.diameter_mm
        along = x if self.texture == "ribbed" else y
        wave = 0.5 + 0.5 * np.cos(2.0 * np.pi * along / self.texture_pitch_mm)
        r = r0 + self.texture_depth_mm * (wave - 1.0)
        e = self.end_round_mm
        a_end = (np.abs(x) - (0.5 * self.length_mm - e)) / e
        return r * np.sqrt(np.clip(1.0 - np.clip(a_end, 0.0, None) ** 2, 0.0, 1.0))

    def _height_mm(self, x, y):
        r = self._radius_mm(x, y)
        return np.sqrt(np.clip(r * r - y * y, 0.0, None))

    @property
    def max_height_mm(self) -> float:
        return 0.5 * self.diameter_mm

    @property
    def bounding_radius_mm(self) -> float:
        return math.hypot(0.5 * self.length_mm, 0.5 * self.diameter_mm) + 1e-6


class TeacupHandleSpec(ObjectSpec):
    """Teacup handle lying flat: a stadium-shaped plate with a thumb rest and two grip ridges.

    Plate `thickness_mm` with quarter-ellipse edges `edge_width_mm` wide; the
    outline is a stadium from -`half_length_mm` to +`half_length_mm` along x,
    `width_mm` wide. A round thumb rest (raised ring, `thumb_radius_mm`) sits
    at `thumb_x_mm`; grip ridges across the handle at `ridge_x_mm`
    (`ridge_height_mm` high). No rotation maps it onto itself.
    """

    kind: ClassVar[str] = "teacup_handle"
    thickness_mm: float = Field(default=2.0, gt=0.0)
    edge_width_mm: float = Field(default=0.5, gt=0.0)
    half_length_mm: float = Field(default=5.0, gt=0.0)
    width_mm: float = Field(default=4.4, gt=0.0)
    thumb_x_mm: float = -2.8
    thumb_radius_mm: float = Field(default=1.1, gt=0.0)
    ridge_x_mm: tuple[float, ...] = (0.9, 2.6)
    ridge_height_mm: float = Field(default=0.2, gt=0.0)
    ridge_width_mm: float = Field(default=0.6, gt=0.0)
    press_depth_mm: float = Field(default=0.7, gt=0.0)

    @model_validator(mode="after")
    def _check_handle(self):
        hw = 0.5 * self.width_mm
        if self.half_length_mm <= hw:
            raise ValueError("half_length_mm <= width_mm / 2; expected an elongated handle")
        if abs(self.thumb_x_mm) + self.thumb_radius_mm > self.half_length_mm - self.edge_width_mm:
            raise ValueError("the thumb rest leaves the handle; expected it on the flat face")
        for xr in self.ridge_x_mm:
            if abs(xr) > self.half_length_mm - hw:
                raise ValueError(f"grip ridge at x={xr} mm lies on a rounded end; expected |x| <= "
                                 f"{self.half_length_mm - hw:.2f} mm")
        return self

    def _height_mm(self, x, y):
        hw = 0.5 * self.width_mm
        core = self.half_length_mm - hw
        d_axis = segment_distance_mm(x, y, -core, 0.0, core, 0.0)
        plate = elliptic_edge_height(hw - d_axis, self.thickness_mm, self.edge_width_mm)
        ring = raised_stroke_height(np.abs(np.hypot(x - self.thumb_x_mm, y) - self.thumb_radius_mm),
                                    0.5 * self.ridge_width_mm, 0.2, self.ridge_height_mm)
        relief = ring
        for xr in self.ridge_x_mm:
            d = segment_distance_mm(x, y, xr, -hw + self.edge_width_mm + 0.3, xr, hw - self.edge_width_mm - 0.3)
            relief = np.maximum(relief, raised_stroke_height(d, 0.5 * self.ridge_width_mm, 0.2, self.ridge_height_mm))
        return plate + np.where(plate >= self.thickness_mm - 1e-9, relief, 0.0)

    @property
    def max_height_mm(self) -> float:
        return self.thickness_mm + self.ridge_height_mm

    @property
    def bounding_radius_mm(self) -> float:
        return self.half_length_mm + 1e-6


OBJECTS.update({
    "stem": StemSpec(),
    "straw_ribbed": StrawSpec(texture="ribbed"),
    "straw_fluted": StrawSpec(texture="fluted"),
    "teacup_handle": TeacupHandleSpec(),
})
#: The held objects of the closed-loop tasks (Draw holds the brush).
CLOSED_LOOP_OBJECTS: tuple[str, ...] = ("brush", "stem", "straw_ribbed", "straw_fluted", "teacup_handle")
_KINDS.update({cls.kind: cls for cls in (StemSpec, StrawSpec, TeacupHandleSpec)})
