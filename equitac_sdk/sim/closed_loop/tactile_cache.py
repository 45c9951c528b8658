"""Pre-rendered Taxim frames of a held object on a fine grid of hinge (in-hand yaw) angles.

Rendering one Taxim frame costs 0.15-0.7 s here, the env needs one every
1/30 s, so each held object is rendered once per grid angle (default 0.5 deg
over [-90, 90] deg, 361 frames, noise-free, the object's reference press
depth, the contact centred) and stored under the sim cache
(`equitac_sdk.sim.cache.default_cache_dir() / "closed_loop"`). At run time
`frame(theta, rng)` returns the frame of the nearest grid angle plus fresh
sensor noise (a bank of pre-drawn Gaussian fields, std DEFAULT_NOISE_STD
levels). The yaw quantisation is therefore at most half a grid step
(0.25 deg by default); `measure_quantisation` compares cached frames with
exact renders at off-grid angles (docs/closed_loop_envs.md has the figures).

Hinge angle and sensor yaw: the hinge turns the object about TCP z, which is
sensor z (yaw_sign = +1, docs/frames.md), with sensor x, y = TCP x, y. The
held objects hang along TCP +y at hinge 0, and the object specs lie along
their own x axis, so the rendered sensor yaw is theta + pi/2
(SENSOR_YAW_AT_HINGE_ZERO_RAD). Estimators must be trained on frames at
hinge 0 (`canonical_frames`), not on `equitac_sdk.sim.canonical_set`
(sensor yaw 0, a quarter turn away).

CLI: python -m equitac_sdk.sim.closed_loop.tactile_cache build [--objects ...]
     python -m equitac_sdk.sim.closed_loop.tactile_cache measure --object stem [--json F]
     python -m equitac_sdk.sim.closed_loop.tactile_cache canonical --object stem --out DIR [--n 5]
       (PNG frames at hinge 0 + background.png, the input of `equitac train-estimator --frames DIR`)
"""
from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from equitac_sdk.errors import InputError, NonFiniteError
from equitac_sdk.sim.cache import default_cache_dir
from equitac_sdk.sim.dataset import DEFAULT_NOISE_STD, default_renderer
from equitac_sdk.sim.renderer import MIN_FLOOR_CLEARANCE_MM
from equitac_sdk.sim.objects import CLOSED_LOOP_OBJECTS, ObjectSpec, get_object, sample_height_map

#: Sensor-frame yaw (rad) at which the object is rendered when the hinge is at 0.
SENSOR_YAW_AT_HINGE_ZERO_RAD = 0.5 * math.pi
#: Default grid: step and half range of the hinge angles, deg.
DEFAULT_STEP_DEG = 0.5
DEFAULT_HALF_RANGE_DEG = 90.0
#: Pre-drawn noise fields cycled at random (drawing 230k normals per frame costs ~3 ms).
NOISE_BANK_SIZE = 16
CACHE_FORMAT_VERSION = 1
#: The in-hand slip's grid (mm) for slid_frame() renders (the GelSight's pixel: 0.059 mm), and how many are kept.
SHIFT_STEP_MM = 0.05
SLID_MEMO = 64
#: a slid object that can be pressed less than this (mm) before its floor would touch is off the pad
MIN_SLID_PRESS_MM = 0.05


def yaw_grid_rad(step_deg: float = DEFAULT_STEP_DEG, half_range_deg: float = DEFAULT_HALF_RANGE_DEG) -> np.ndarray:
    """(n,) float64 hinge angles (rad): -half_range .. +half_range in steps of step_deg, both ends included."""
    step, half = float(step_deg), float(half_range_deg)
    if not (math.isfinite(step) and math.isfinite(half)) or step <= 0 or half <= 0:
        raise InputError(f"step_deg={step_deg}, half_range_deg={half_range_deg}; expected finite values > 0 deg")
    n = int(round(half / step))
    if abs(n * step - half) > 1e-9:
        raise InputError(f"half_range_deg={half} is not a multiple of step_deg={step}; expected an integer ratio")
    return np.radians(np.arange(-n, n + 1, dtype=np.float64) * step)


def nearest_index(theta_rad: float, yaw_min_rad: float, step_rad: float, n: int) -> int:
    """Index of the grid angle nearest to theta (clipped to the grid's ends)."""
    return int(min(max(round((float(theta_rad) - yaw_min_rad) / step_rad), 0), n - 1))


def _key(spec: ObjectSpec, yaws: np.ndarray, renderer_config: dict, grasp_offset_mm=(0.0, 0.0)) -> str:
    payload = {"format": CACHE_FORMAT_VERSION, "spec": spec.to_json(),
               "yaws": hashlib.sha256(np.ascontiguousarray(yaws, "<f8").tobytes()).hexdigest(),
               "sensor_yaw_at_hinge_zero": repr(SENSOR_YAW_AT_HINGE_ZERO_RAD),
               "press_depth_mm": repr(float(spec.press_depth_mm)), "renderer": renderer_config}
    if any(grasp_offset_mm):  # (a centred grasp keeps the keys, and the files, it always had)
        payload["grasp_offset_mm"] = [repr(float(v)) for v in grasp_offset_mm]
    return hashlib.sha256(json.dumps(payload, sort_keys=True).encode()).hexdigest()


def _grip_press_mm(spec: ObjectSpec, renderer, grasp: np.ndarray) -> float:
    """The press of an object held at the grasp point (mm): its own, deeper by the dome's drop there for a grasp
    off the pad centre (the grip's force held, as slid_frame presses a slid object); a centred grasp keeps its own."""
    return float(spec.press_depth_mm) + (renderer.dome_drop_mm(grasp) if grasp.any() else 0.0)


def _grasp_offset(grasp_offset_mm) -> np.ndarray:
    g = np.asarray(grasp_offset_mm, dtype=np.float64)
    if g.shape != (2,) or not np.all(np.isfinite(g)):
        raise InputError(f"grasp_offset_mm is {grasp_offset_mm!r}; expected (2,) finite mm (sensor x, y)")
    return g


@dataclass(frozen=True, eq=False)
class TactileYawCache:
    """Noise-free frames of one object at hinge angles `yaws_rad`.

    frames: (n, H, W, 3) uint8 RGB (read-only); yaws_rad: (n,) float64, a
    uniform grid; background: (H, W, 3) uint8 no-contact frame;
    noise_std: std (0..255 levels) of the noise `frame()` adds; meta: JSON-able;
    renderer: the TaximRenderer the frames came from, for `frame(..., shift_mm=)` (the in-hand slip).
    meta["grasp_offset_mm"] (absent: (0, 0)): where the grasp holds the object on the pad (sensor x, y, mm): the
    frames show it there, turned about itself; shifts given to frame() / slid_frame() are slides from it.
    """

    frames: np.ndarray
    yaws_rad: np.ndarray
    background: np.ndarray
    noise_std: float
    meta: dict
    renderer: Any = None  # the TaximRenderer the frames came from: renders the slid object (frame(shift_mm=))
    _noise: np.ndarray = field(init=False, repr=False, compare=False)  # set in __post_init__
    _slid: OrderedDict = field(init=False, repr=False, compare=False)  # slid_frame()'s memo

    def __post_init__(self):
        self.frames.setflags(write=False)
        rng = np.random.default_rng(20261216)
        bank = rng.normal(0.0, self.noise_std, size=(NOISE_BANK_SIZE,) + self.frames.shape[1:])
        object.__setattr__(self, "_noise", np.rint(bank).astype(np.int16))
        object.__setattr__(self, "_slid", OrderedDict())

    @property
    def grasp_offset_mm(self) -> np.ndarray:
        """(2,) mm, sensor x, y: the grasp point the frames are rendered at (0, 0: centred)."""
        return np.asarray(self.meta.get("grasp_offset_mm", (0.0, 0.0)), dtype=np.float64)

    @property
    def step_rad(self) -> float:
        return float(self.yaws_rad[1] - self.yaws_rad[0])

    @property
    def max_quantisation_rad(self) -> float:
        """Largest yaw difference between a hinge angle inside the grid and its cached frame (half a step)."""
        return 0.5 * self.step_rad

    def in_range(self, theta_rad: float) -> bool:
        return bool(self.yaws_rad[0] - 1e-12 <= theta_rad <= self.yaws_rad[-1] + 1e-12)

    def clean_frame(self, theta_rad: float) -> np.ndarray:
        """The cached noise-free frame nearest to theta (read-only view, (H, W, 3) uint8)."""
        t = float(theta_rad)
        if not math.isfinite(t):
            raise NonFiniteError(f"theta_rad is {theta_rad}; expected a finite hinge angle in rad")
        return self.frames[nearest_index(t, float(self.yaws_rad[0]), self.step_rad, len(self.yaws_rad))]

    def frame(self, theta_rad: float, rng: np.random.Generator | None, shift_mm=(0.0, 0.0)) -> np.ndarray:
        """(H, W, 3) uint8 RGB new array: the frame nearest to theta plus a noise field picked by rng.

        shift_mm: the object's slip on the pad (sensor x, y, mm): slid_frame() renders it.
        rng None or noise_std 0: the clean frame (copied).
        """
        slid = abs(float(shift_mm[0])) >= 0.5 * SHIFT_STEP_MM or abs(float(shift_mm[1])) >= 0.5 * SHIFT_STEP_MM
        clean = self.slid_frame(theta_rad, shift_mm) if slid else self.clean_frame(theta_rad)
        if rng is None or self.noise_std == 0:
            return clean.copy()
        noise = self._noise[int(rng.integers(NOISE_BANK_SIZE))]
        out = clean.astype(np.int16)
        out += noise
        np.clip(out, 0, 255, out=out)
        return out.astype(np.uint8)


    def slid_frame(self, theta_rad: float, shift_mm) -> np.ndarray:
        """The noise-free frame of the object at hinge theta slid by shift_mm (sensor x, y, mm) on the pad.

        Rendered by Taxim at the nearest grid angle and the shift rounded to SHIFT_STEP_MM, not
        shifted in the image: the gel is domed, so a slid object presses it differently (measured:
        moving the cached frame's contact by 4 mm misses the exact render by 5-6 of its 6-8 levels of
        contact signal). The grip holds its force, so the slid object is pressed deeper past the
        apex plane by the dome's drop at its new place (TaximRenderer.dome_drop_mm: 0.16 mm at 4 mm
        off centre along x); at a fixed press a 4 mm slide loses three quarters of the contact. The last SLID_MEMO frames are kept: the object rests after a slip, so an
        episode renders a few frames while it slides and then reuses one. Part of the object may
        leave the pad (allow_partial). Read-only (H, W, 3) uint8.
        """
        if self.renderer is None:
            raise InputError("this cache has no renderer; expected a cache from load_or_build to render slid frames")
        t = float(theta_rad)
        d = np.asarray(shift_mm, dtype=np.float64)
        if not (math.isfinite(t) and np.all(np.isfinite(d)) and d.shape == (2,)):
            raise NonFiniteError(f"theta_rad {theta_rad!r}, shift_mm {shift_mm!r}; expected finite values, (2,) mm")
        i = nearest_index(t, float(self.yaws_rad[0]), self.step_rad, len(self.yaws_rad))
        q = tuple(int(v) for v in np.rint(d / SHIFT_STEP_MM))
        memo = self._slid
        key = (i, q)
        if key in memo:
            memo.move_to_end(key)
            return memo[key]
        spec = get_object(self.meta["object"])
        d_q = np.array(q, dtype=np.float64) * SHIFT_STEP_MM + self.grasp_offset_mm  # from the pad centre
        hm = sample_height_map(spec, self.renderer.render_grid, SENSOR_YAW_AT_HINGE_ZERO_RAD + float(self.yaws_rad[i]),
                               d_q, allow_partial=True)
        # the grip holds its force: the object slid down the dome is pressed as deep into the gel as at the centre
        press = float(self.meta["press_depth_mm"]) + self.renderer.dome_drop_mm(d_q)
        # near the pad's edge the dome falls up to 1.4 mm: no deeper than the object's relief allows (its floor
        # would touch the gel); there the object is simply leaving the pad
        room = float(hm.max() - hm.min()) - MIN_FLOOR_CLEARANCE_MM - 0.01
        if room < MIN_SLID_PRESS_MM:  # next to nothing of the object is left on the pad: no contact
            frame = np.array(self.background)
        else:
            frame = self.renderer.render(hm, min(press, room))
        frame.setflags(write=False)
        memo[key] = frame
        if len(memo) > SLID_MEMO:
            memo.popitem(last=False)
        return frame


def cache_file(spec: ObjectSpec, yaws: np.ndarray, renderer, cache_dir=None, grasp_offset_mm=(0.0, 0.0)) -> Path:
    key = _key(spec, yaws, renderer.config(), tuple(grasp_offset_mm))
    d = Path(cache_dir) if cache_dir is not None else default_cache_dir() / "closed_loop"
    return d / f"{spec.name}-yaw{len(yaws)}-{key[:20]}.npz"


def load_or_build(object_name, step_deg: float = DEFAULT_STEP_DEG, half_range_deg: float = DEFAULT_HALF_RANGE_DEG,
                  *, noise_std: float = DEFAULT_NOISE_STD, renderer=None, cache_dir=None,
                  progress: bool = True, grasp_offset_mm=(0.0, 0.0)) -> TactileYawCache:
    """The cache of one object on the given grid: loaded from disk, or rendered (with progress) and saved.

    renderer: a TaximRenderer; None = default_renderer() (GelSight, rendered at
    480x640, 240x320 out: the same sensor the estimator's frames come from).
    grasp_offset_mm: an off-centre grasp (sensor x, y, mm): the object rendered there, turned about that point,
    pressed deeper by the dome's drop there (the grip's force held, as slid_frame does); a file of its own.
    """
    spec = get_object(object_name)
    yaws = yaw_grid_rad(step_deg, half_range_deg)
    renderer = default_renderer() if renderer is None else renderer
    grasp = _grasp_offset(grasp_offset_mm)
    path = cache_file(spec, yaws, renderer, cache_dir, grasp)
    key = path.stem.rsplit("-", 1)[-1]
    memo = _LOADED.get((str(path), float(noise_std)))
    if memo is not None:
        return memo
    cache = _load_or_render(spec, yaws, renderer, path, key, step_deg, half_range_deg, noise_std, progress, grasp)
    _LOADED[(str(path), float(noise_std))] = cache
    return cache


#: caches loaded in this process (path, noise) -> TactileYawCache: envs share them, frames are read-only
_LOADED: dict = {}


def _load_or_render(spec, yaws, renderer, path, key, step_deg, half_range_deg, noise_std, progress,
                    grasp=np.zeros(2)):
    if path.exists():
        try:
            with np.load(path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if meta.get("key", "")[:20] == key:
                    if progress:
                        print(f"[equitac closed-loop] {spec.name}: {len(yaws)} tactile frames from {path}",
                              file=sys.stderr, flush=True)
                    return TactileYawCache(z["frames"], z["yaws_rad"], z["background"], float(noise_std), meta,
                                           renderer)
        except (OSError, ValueError, KeyError) as exc:
            print(f"[equitac closed-loop] ignoring damaged cache {path}: {exc}", file=sys.stderr, flush=True)
    h, w = renderer.out_hw_px
    frames = np.empty((len(yaws), h, w, 3), np.uint8)
    press = spec.press_depth_mm
    off_centre = bool(grasp.any())
    render_press = _grip_press_mm(spec, renderer, grasp)
    t0 = time.perf_counter()
    every = max(1, len(yaws) // 10)
    for i, theta in enumerate(yaws):
        hm = sample_height_map(spec, renderer.render_grid, SENSOR_YAW_AT_HINGE_ZERO_RAD + theta, grasp,
                               allow_partial=off_centre)
        frames[i] = renderer.render(hm, render_press)
        if progress and ((i + 1) % every == 0 or i + 1 == len(yaws)):
            dt = time.perf_counter() - t0
            print(f"[equitac closed-loop] rendering {spec.name}: {i + 1}/{len(yaws)} frames, {dt:.0f} s, "
                  f"~{dt / (i + 1) * (len(yaws) - i - 1):.0f} s left", file=sys.stderr, flush=True)
    meta = {"object": spec.name, "spec": spec.to_json(), "press_depth_mm": press, "step_deg": float(step_deg),
            "half_range_deg": float(half_range_deg), "renderer": renderer.config(),
            "sensor_yaw_at_hinge_zero_rad": SENSOR_YAW_AT_HINGE_ZERO_RAD,
            "key": _key(spec, yaws, renderer.config(), tuple(grasp)), "format": CACHE_FORMAT_VERSION}
    if off_centre:
        meta["grasp_offset_mm"] = [float(v) for v in grasp]
    background = renderer.background()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp.npz")
    np.savez_compressed(tmp, frames=frames, yaws_rad=yaws, background=background, meta=json.dumps(meta))
    tmp.replace(path)
    return TactileYawCache(frames, yaws, background, float(noise_std), meta, renderer)


def canonical_frames(object_name, n: int = 5, *, max_offset_mm: float = 0.3, seed: int = 0,
                     noise_std: float = DEFAULT_NOISE_STD, renderer=None, grasp_offset_mm=(0.0, 0.0)) -> np.ndarray:
    """(n, H, W, 3) uint8: frames of the object at hinge 0 (the demonstrations' grasp), for estimator training.

    Frame 0 is at the grasp point (grasp_offset_mm, sensor x, y: the task's off-centre grasp; 0 for a centred
    one); the others have contact offsets uniform in a disc of max_offset_mm about it; each has its own noise
    (default_rng((seed, i))). Rendered exactly (not from the grid), with the renderer the cache uses; an
    off-centre grasp is pressed deeper by the dome's drop there, as the env's frames are (slid_frame).
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n is {n!r}; expected an int >= 1")
    spec = get_object(object_name)
    renderer = default_renderer() if renderer is None else renderer
    rng = np.random.default_rng([seed, 7])
    r = max_offset_mm * np.sqrt(rng.uniform(0, 1, n))
    a = rng.uniform(0, 2 * np.pi, n)
    offsets = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
    offsets[0] = 0.0
    grasp = _grasp_offset(grasp_offset_mm)
    offsets += grasp
    press = _grip_press_mm(spec, renderer, grasp)
    out = np.empty((n,) + renderer.out_hw_px + (3,), np.uint8)
    for i in range(n):
        hm = sample_height_map(spec, renderer.render_grid, SENSOR_YAW_AT_HINGE_ZERO_RAD, offsets[i],
                               allow_partial=bool(grasp.any()))
        out[i] = renderer.render(hm, press, noise_std=noise_std, rng=np.random.default_rng([seed, i]))
    return out


def save_frames_png(frames: np.ndarray, background: np.ndarray, out_dir) -> list[Path]:
    """(n, H, W, 3) uint8 RGB frames -> <out_dir>/canonical_<i>.png, plus background.png (BGR on disk, as cv2
    writes and `equitac train-estimator` reads). Returns the paths, background last."""
    import cv2

    from equitac_sdk.training.canonical_frames import BACKGROUND_FILE

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f"canonical_{i}.png" for i in range(len(frames))] + [out / BACKGROUND_FILE]
    for path, img in zip(paths, list(frames) + [background]):
        if not cv2.imwrite(str(path), np.ascontiguousarray(img[..., ::-1])):
            raise InputError(f"could not write {path}; expected a writable folder")
    return paths


def write_canonical_pngs(object_name, out_dir, n: int = 5, seed: int = 0, renderer=None) -> list[Path]:
    """canonical_frames of an object saved for `equitac train-estimator --frames out_dir`."""
    renderer = default_renderer() if renderer is None else renderer
    return save_frames_png(canonical_frames(object_name, n, seed=seed, renderer=renderer), renderer.background(),
                           out_dir)


def measure_quantisation(cache: TactileYawCache, n: int = 12, seed: int = 0, renderer=None) -> dict:
    """How far a cached frame is from the exact render at off-grid hinge angles.

    For n angles uniform inside the grid, renders the exact noise-free frame
    and compares it with the cached nearest one: mean / max absolute
    difference (0..255 levels) and, for scale, the same figures between two
    neighbouring grid frames and the sensor noise std. Returns a JSON-able dict.
    """
    spec = get_object(cache.meta["object"])
    renderer = default_renderer() if renderer is None else renderer
    rng = np.random.default_rng(seed)
    thetas = rng.uniform(cache.yaws_rad[0], cache.yaws_rad[-1], n)
    diffs, maxes, yaw_err = [], [], []
    for t in thetas:
        hm = sample_height_map(spec, renderer.render_grid, SENSOR_YAW_AT_HINGE_ZERO_RAD + t)
        exact = renderer.render(hm, spec.press_depth_mm).astype(np.int16)
        cached = cache.clean_frame(t).astype(np.int16)
        d = np.abs(exact - cached)
        diffs.append(float(d.mean()))
        maxes.append(int(d.max()))
        i = nearest_index(t, float(cache.yaws_rad[0]), cache.step_rad, len(cache.yaws_rad))
        yaw_err.append(abs(float(t - cache.yaws_rad[i])))
    mid = len(cache.yaws_rad) // 2
    neighbour = np.abs(cache.frames[mid].astype(np.int16) - cache.frames[mid + 1].astype(np.int16))
    return {"object": spec.name, "step_deg": cache.meta["step_deg"], "n_angles": int(n),
            "yaw_error_deg_mean": math.degrees(float(np.mean(yaw_err))),
            "yaw_error_deg_max": math.degrees(float(np.max(yaw_err))),
            "yaw_error_deg_bound": math.degrees(cache.max_quantisation_rad),
            "pixel_abs_diff_mean_levels": float(np.mean(diffs)), "pixel_abs_diff_max_levels": int(max(maxes)),
            "neighbour_grid_frames_abs_diff_mean_levels": float(neighbour.mean()),
            "sensor_noise_std_levels": float(cache.noise_std)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m equitac_sdk.sim.closed_loop.tactile_cache",
                                description="Build the closed-loop tactile caches or measure their quantisation error.")
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="render (or load) the caches of the held objects")
    b.add_argument("--objects", nargs="+", default=list(CLOSED_LOOP_OBJECTS))
    b.add_argument("--step-deg", type=float, default=DEFAULT_STEP_DEG)
    b.add_argument("--half-range-deg", type=float, default=DEFAULT_HALF_RANGE_DEG)
    m = sub.add_parser("measure", help="cached vs exact frames at off-grid angles")
    m.add_argument("--object", default="stem")
    m.add_argument("--step-deg", type=float, default=DEFAULT_STEP_DEG)
    m.add_argument("--half-range-deg", type=float, default=DEFAULT_HALF_RANGE_DEG)
    m.add_argument("--n", type=int, default=12)
    m.add_argument("--json", default=None)
    c = sub.add_parser("canonical", help="write canonical frames (hinge 0) as PNG for equitac train-estimator")
    c.add_argument("--object", default="stem")
    c.add_argument("--out", required=True)
    c.add_argument("--n", type=int, default=5)
    c.add_argument("--seed", type=int, default=0)
    a = p.parse_args(argv)
    if a.cmd == "canonical":
        for path in write_canonical_pngs(a.object, a.out, n=a.n, seed=a.seed):
            print(path)
        return 0
    if a.cmd == "build":
        for name in a.objects:
            built = load_or_build(name, a.step_deg, a.half_range_deg)
            print(f"{name}: {len(built.yaws_rad)} frames, step {a.step_deg} deg, +-{a.half_range_deg} deg")
        return 0
    cache = load_or_build(a.object, a.step_deg, a.half_range_deg)
    res = measure_quantisation(cache, n=a.n)
    print(json.dumps(res, indent=2))
    if a.json:
        Path(a.json).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
