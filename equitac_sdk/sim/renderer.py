"""Tactile RGB frames and ground-truth normals from height maps, with Taxim.

`TaximRenderer` wraps taxim's JAX backend driven by a real GelSight
calibration shipped inside taxim (`taxim/calib/gelsight`: 480x640 px,
0.0295 mm/px, polynomial gradient -> colour tables fitted to real ball
presses, the real background frame and the gel's dome). Because the colour
of a pixel depends on the surface gradient direction AND on the pixel
position (LED illumination), turning the object geometry changes the
colours in a way no image rotation reproduces: the effect EquiTac's normal
maps remove.

Pipeline of one frame (all arrays in the sensor frame: x along +W, y up):
  1. height map h (mm, >= 0) sampled on `render_grid` (objects.sample_height_map)
  2. Taxim presses it `press_depth_mm` into the gel (its highest point goes
     that far past the dome's apex), deforms the gel, looks up the colours
  3. downsampled to `out_hw_px` with cv2.INTER_AREA (a pixel of a
     lower-resolution camera integrates the light over its area)
  4. optional Gaussian sensor noise (std in 0..255 intensity levels), rounding to uint8.

Colour order: taxim's output is RGB. Checked against the real presses in
dataPack.npz: rendering a 2 mm ball at each recorded touch centre, the
render's channel k correlates with dataPack channel 2 - k (r = 0.86..0.98)
and anti-correlates with channel k for red/blue, i.e. the recordings are
stored BGR (as taxim documents, cv2 capture) and the render is RGB.
Render resolution: by default Taxim renders at the calibration's full
480x640 and the frame is area-downsampled; see `render_hw_px`.

taxim and jax are imported lazily (first render), so importing this module
is cheap and works without them until a frame is asked for.
"""
from __future__ import annotations

import importlib
import json
import math
from pathlib import Path

import numpy as np
import cv2

from equitac_sdk.errors import ConfigError, FrameShapeError, InputError, MissingDependencyError, NonFiniteError
from equitac_sdk.sim.grid import SensorGrid
from equitac_sdk.sim.objects import MIN_FLOOR_CLEARANCE_MM, ObjectSpec, get_object, sample_height_map
from equitac_sdk.tactile import NormalMap

#: calibration name -> attribute of the taxim package holding its folder
CALIBRATIONS = {"gelsight": "CALIB_GELSIGHT", "gelsight_mini": "CALIB_GELSIGHT_MINI"}
_TAXIM_VERSION_TESTED = "1.4.1"


def _import_taxim():
    try:
        return importlib.import_module("taxim")
    except ImportError as exc:
        raise MissingDependencyError(
            "simulated frames need taxim and jax; install the extra: pip install 'equitac-sdk[sim]' "
            "(taxim==1.4.1, jax==0.7.1)") from exc


def _version(dist: str) -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version(dist)
    except PackageNotFoundError:
        return "missing"


def taxim_version() -> str:
    """Installed taxim version ('missing' when not installed); part of every cache key."""
    return _version("taxim")


def _check_hw(value, name):
    try:
        h, w = (int(v) for v in value)
    except (TypeError, ValueError):
        raise ConfigError(f"{name} is {value!r}; expected (H, W) in px") from None
    if h < 8 or w < 8 or (h, w) != tuple(value):
        raise ConfigError(f"{name} is {value!r}; expected two integers >= 8 px")
    return h, w


class TaximRenderer:
    """Renders (H, W, 3) uint8 RGB tactile frames and ground-truth normals.

    calib: "gelsight" (default) or "gelsight_mini": calibration folder inside taxim.
    out_hw_px: (H, W) of the returned frames; must have the calibration's
        aspect ratio (the pitch is calibration pitch x calib width / W;
        0.059 mm/px at 240x320 for "gelsight").
    with_shadow: Taxim's shadow model (about 10x slower).
    render_hw_px: resolution Taxim works at; default the calibration's (480x640).
        Taxim scales its kernels with the image size, so lower values work
        and are faster, at the cost of aliasing fine threads (see
        docs/objects.md for the measured difference).

    Construction is cheap (reads the calibration's params.json); the Taxim
    simulator is built and compiled on the first frame (~1.5 s) and reused.
    """

    def __init__(self, calib: str = "gelsight", out_hw_px=(240, 320), with_shadow: bool = False,
                 render_hw_px=None):
        if calib not in CALIBRATIONS:
            raise ConfigError(f"calib is {calib!r}; expected one of {sorted(CALIBRATIONS)}")
        taxim = _import_taxim()
        self.calib = calib
        self.calib_folder = Path(getattr(taxim, CALIBRATIONS[calib]))
        with (self.calib_folder / "params.json").open() as f:
            sensor = json.load(f)["sensor"]
        self.calib_grid = SensorGrid(shape_hw_px=(int(sensor["h"]), int(sensor["w"])),
                                     mm_per_px=float(sensor["pixmm"]))
        out_hw = _check_hw(out_hw_px, "out_hw_px")
        render_hw = self.calib_grid.shape_hw_px if render_hw_px is None else _check_hw(render_hw_px, "render_hw_px")
        ch, cw = self.calib_grid.shape_hw_px
        for name, (h, w) in (("out_hw_px", out_hw), ("render_hw_px", render_hw)):
            if h * cw != w * ch:
                raise ConfigError(f"{name}={(h, w)} has another aspect ratio than the calibration's {(ch, cw)}; "
                                  f"expected H/W = {ch}/{cw} (square pixels)")
        if render_hw[0] < out_hw[0]:
            raise ConfigError(f"render_hw_px={render_hw} is smaller than out_hw_px={out_hw}; expected "
                              "rendering at the output resolution or above")
        self.with_shadow = bool(with_shadow)
        self.out_grid = self.calib_grid.resized(out_hw)
        self.render_grid = self.calib_grid.resized(render_hw)
        self._sim = None
        self._frame = None
        self._gel_map = None

    # -- description -------------------------------------------------------------
    @property
    def out_hw_px(self) -> tuple[int, int]:
        return self.out_grid.shape_hw_px

    @property
    def mm_per_px(self) -> float:
        """Pixel pitch of the returned frames and normal maps, mm."""
        return self.out_grid.mm_per_px

    def config(self) -> dict:
        """Everything that changes the pixels (cache keys, dataset metadata)."""
        return {"calib": self.calib, "out_hw_px": list(self.out_hw_px),
                "render_hw_px": list(self.render_grid.shape_hw_px), "with_shadow": self.with_shadow,
                "taxim": taxim_version(), "jax": _version("jax")}

    def __repr__(self):
        return (f"TaximRenderer(calib={self.calib!r}, out_hw_px={self.out_hw_px}, "
                f"with_shadow={self.with_shadow}, render_hw_px={self.render_grid.shape_hw_px})")

    # -- lazily built simulator ------------------------------------------------------
    def _simulator(self):
        if self._sim is None:
            _import_taxim()
            try:
                from taxim import Taxim

                self._sim = Taxim(calib_folder=self.calib_folder, backend="jax")
            except ImportError as exc:
                raise MissingDependencyError("taxim's JAX backend needs jax; pip install 'equitac-sdk[sim]'") from exc
        return self._sim

    def _frame_fn(self):
        """Jitted pressed-height-map -> (RGB image in [0, 1], deformed gel surface).

        One XLA program runs Taxim's own renderer and its gel-pad deformation
        on the same input; XLA merges the shared deformation, so the ground
        truth costs almost nothing on top of the frame and matches the very
        geometry the colours come from. Uses taxim 1.4.1's private
        `__render` and `__compute_gel_pad_deformation` (the extra pins that
        version); other versions raise MissingDependencyError.
        """
        if self._frame is None:
            sim = self._simulator()
            try:
                render = sim._TaximJax__render
                deform = sim._TaximJax__compute_gel_pad_deformation
                gel_map = sim._TaximJax__get_gel_map
            except AttributeError as exc:
                raise MissingDependencyError(
                    f"taxim {taxim_version()} lacks the internals this SDK reuses; expected taxim=="
                    f"{_TAXIM_VERSION_TESTED}") from exc
            import jax

            shadow = self.with_shadow
            self._frame = jax.jit(lambda hm: (render(hm, shadow=shadow), deform(hm)[0]))
            self._gel_map = np.asarray(gel_map(self.render_grid.shape_hw_px), dtype=np.float64)
        return self._frame

    def _run(self, height_map_mm, press_depth_mm):
        """(image in [0, 1] at render res, deformed surface, pressed map), all numpy."""
        pressed = self.pressed_height_map_mm(height_map_mm, press_depth_mm)
        img, deformed = self._frame_fn()(pressed.astype(np.float32))
        return np.asarray(img), np.asarray(deformed, dtype=np.float64), pressed

    # -- checks ---------------------------------------------------------------------------
    def _check_height_map(self, height_map_mm) -> np.ndarray:
        if not isinstance(height_map_mm, np.ndarray):
            raise InputError(f"height_map_mm is a {type(height_map_mm).__name__}; expected a numpy array")
        hw = self.render_grid.shape_hw_px
        if height_map_mm.shape != hw:
            raise FrameShapeError(f"height_map_mm has shape {height_map_mm.shape}; expected {hw} "
                                  "(the renderer's render_grid; use sample_height_map(spec, renderer.render_grid))")
        if not np.issubdtype(height_map_mm.dtype, np.floating):
            raise InputError(f"height_map_mm has dtype {height_map_mm.dtype}; expected float (mm)")
        if not np.all(np.isfinite(height_map_mm)):
            raise NonFiniteError("height_map_mm contains NaN/Inf; expected finite heights in mm")
        if height_map_mm.min() < 0:
            raise InputError(f"height_map_mm has negative values (min {height_map_mm.min():.3g}); "
                             "expected h >= 0 mm above the object's floor")
        return height_map_mm

    @staticmethod
    def _check_press(height_map_mm, press_depth_mm) -> float:
        p = float(press_depth_mm)
        if not math.isfinite(p) or p <= 0:
            raise InputError(f"press_depth_mm is {press_depth_mm}; expected a finite depth > 0 mm")
        relief = float(height_map_mm.max() - height_map_mm.min())
        if relief == 0:
            raise InputError("height_map_mm is flat; expected an object (use background() for no contact)")
        if p > relief - MIN_FLOOR_CLEARANCE_MM:
            raise InputError(f"press_depth_mm={p} exceeds the map's relief {relief:.2f} mm - "
                             f"{MIN_FLOOR_CLEARANCE_MM} mm; the floor around the object would touch the gel")
        return p

    # -- frames -------------------------------------------------------------------------------
    def _to_uint8(self, img01: np.ndarray, noise_std: float, rng) -> np.ndarray:
        img: np.ndarray = np.asarray(img01, dtype=np.float32)
        if img.shape[:2] != self.out_hw_px:
            img = cv2.resize(img, (self.out_hw_px[1], self.out_hw_px[0]), interpolation=cv2.INTER_AREA)
        img = img * np.float32(255.0)
        ns = float(noise_std)
        if not math.isfinite(ns) or ns < 0:
            raise InputError(f"noise_std is {noise_std}; expected a finite std >= 0 (0..255 intensity levels)")
        if ns > 0:
            if rng is None:
                raise InputError("noise_std > 0 needs rng (a numpy Generator or an int seed) so frames are reproducible")
            gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(int(rng))
            img = img + gen.normal(0.0, ns, size=img.shape).astype(np.float32)
        return np.clip(np.rint(img), 0, 255).astype(np.uint8)

    def render(self, height_map_mm: np.ndarray, press_depth_mm: float, *, noise_std: float = 0.0,
               rng=None) -> np.ndarray:
        """One tactile frame: (H, W, 3) uint8 RGB at out_hw_px.

        height_map_mm: (Hr, Wr) float, mm >= 0, on `render_grid` (sensor frame).
        press_depth_mm: how far the highest point goes into the gel (mm).
        noise_std: Gaussian sensor noise, 0..255 levels; needs rng (Generator or int seed).
        The input is not modified.
        """
        img, _, _ = self._run(height_map_mm, press_depth_mm)
        return self._to_uint8(img, noise_std, rng)

    def background(self) -> np.ndarray:
        """The no-contact frame of this simulated sensor: (H, W, 3) uint8 RGB, noise-free.

        Taxim's processed real background plus the shading of the gel's own dome.
        """
        far = np.full(self.render_grid.shape_hw_px, 10.0, dtype=np.float32)  # 10 mm away from the gel
        img, _ = self._frame_fn()(far)
        return self._to_uint8(np.asarray(img), 0.0, None)

    def dome_drop_mm(self, offset_mm) -> float:
        """How far the undeformed gel lies below its dome's apex at offset_mm (sensor x, y, mm from the pad
        centre; nearest render pixel, clipped to the pad), mm >= 0. A grip that holds its force presses an
        object slid to offset_mm this much deeper past the apex plane (closed-loop slip, tactile_cache)."""
        self._frame_fn()
        assert self._gel_map is not None
        x, y = (float(v) for v in offset_mm)
        if not (math.isfinite(x) and math.isfinite(y)):
            raise NonFiniteError(f"offset_mm is {offset_mm!r}; expected finite mm")
        h, w = self._gel_map.shape
        mm = self.render_grid.mm_per_px
        col = int(np.clip(round(0.5 * (w - 1) + x / mm), 0, w - 1))
        row = int(np.clip(round(0.5 * (h - 1) - y / mm), 0, h - 1))
        return float(max(0.0, float(self._gel_map.max()) - float(self._gel_map[row, col])))

    def pressed_height_map_mm(self, height_map_mm, press_depth_mm) -> np.ndarray:
        """Taxim's placement of the object: (Hr, Wr) float64 mm from the dome apex plane,
        positive away from the camera; < gel map where the object enters the gel."""
        hm = self._check_height_map(height_map_mm)
        p = self._check_press(hm, press_depth_mm)
        return (hm.max() - hm) - p

    def ground_truth_normals(self, height_map_mm: np.ndarray, press_depth_mm: float) -> NormalMap:
        """Unit surface normals of the pressed gel, at out_hw_px, sensor frame (y up).

        Inside the contact (pixels where the placed object enters the
        undeformed gel dome) the normal is that of Taxim's own deformed gel
        surface (the same pressed geometry the colours are computed from):
        with z_s the surface height towards the camera (mm),
        n = (-dz_s/dx, -dz_s/dy, 1) / norm, x along +W, y up. Outside the
        contact n = (0, 0, 1) exactly. Downsampling: normals are
        area-averaged and renormalised, a pixel is in contact when at least
        half of its area is.
        Returns a NormalMap: normals (H, W, 3) float32, contact_mask (H, W) bool.
        """
        _, deformed, pressed = self._run(height_map_mm, press_depth_mm)
        return self._normals_from_deformation(deformed, pressed)

    def render_with_ground_truth(self, height_map_mm: np.ndarray, press_depth_mm: float, *,
                                 noise_std: float = 0.0, rng=None) -> tuple[np.ndarray, NormalMap]:
        """`render` and `ground_truth_normals` from one Taxim pass (the cost of one frame)."""
        img, deformed, pressed = self._run(height_map_mm, press_depth_mm)
        return self._to_uint8(img, noise_std, rng), self._normals_from_deformation(deformed, pressed)

    def _normals_from_deformation(self, deformed: np.ndarray, pressed: np.ndarray) -> NormalMap:
        contact = pressed < self._gel_map
        z_s = -deformed
        mm = self.render_grid.mm_per_px
        dz_drow, dz_dcol = np.gradient(z_s, mm)
        dzdx, dzdy = dz_dcol, -dz_drow  # y up = along -rows
        n = np.stack([-dzdx, -dzdy, np.ones_like(z_s)], axis=-1)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        if n.shape[:2] != self.out_hw_px:
            size = (self.out_hw_px[1], self.out_hw_px[0])
            n = cv2.resize(n.astype(np.float32), size, interpolation=cv2.INTER_AREA).astype(np.float64)
            n /= np.linalg.norm(n, axis=-1, keepdims=True)
            contact = cv2.resize(contact.astype(np.float32), size, interpolation=cv2.INTER_AREA) >= 0.5
        n[~contact] = (0.0, 0.0, 1.0)
        return NormalMap(normals=n.astype(np.float32), contact_mask=contact, mm_per_px=self.mm_per_px)

    # -- objects ----------------------------------------------------------------------------------
    def render_object(self, spec, yaw_rad: float = 0.0, offset_mm=(0.0, 0.0), *, press_depth_mm=None,
                      noise_std: float = 0.0, rng=None) -> tuple[np.ndarray, NormalMap]:
        """Frame and ground truth of an object at an in-hand yaw and offset.

        spec: registry name or ObjectSpec; yaw_rad CCW about sensor +z;
        offset_mm (2,) sensor frame; press_depth_mm defaults to the spec's.
        Returns ((H, W, 3) uint8 RGB, NormalMap at out_hw_px).
        """
        spec = get_object(spec)
        p = spec.check_press_depth(spec.press_depth_mm if press_depth_mm is None else press_depth_mm)
        hm = sample_height_map(spec, self.render_grid, yaw_rad, offset_mm)
        return self.render_with_ground_truth(hm, p, noise_std=noise_std, rng=rng)
