"""Simulated tactile sets of the paper's protocol: one canonical pose to train, random yaws to test.

Every frame is re-rendered by Taxim from the object geometry turned by the
frame's yaw (never an image rotation), so the LED illumination changes
with the yaw as on the real sensor.

  canonical_set(name)      yaw 0 and small contact offsets: the single
                           training orientation (the paper trains on one)
  random_yaw_set(name)     n yaws uniform in [-pi/2, pi/2): the 100 test orientations
  render_object_set(...)   any yaws and offsets

Sets are deterministic in their arguments (seeded offsets, yaws and
noise; frame i's noise uses the generator seeded with (seed, i)) and
cached on disk (equitac_sdk.sim.cache).
"""
from __future__ import annotations

import functools
import math
import sys

import numpy as np

from equitac_sdk.errors import InputError, ModelFileError, NonFiniteError
from equitac_sdk.geometry.so2 import wrap_to_half_pi
from equitac_sdk.sim.cache import cache_path, default_cache_dir, set_cache_key
from equitac_sdk.sim.objects import ObjectSpec, get_object, sample_height_map
from equitac_sdk.sim.tactile_set import SET_FORMAT_VERSION, TactileSet
from equitac_sdk.progress import progress_bar

#: Gaussian sensor noise added to simulated frames, in 0..255 intensity levels.
DEFAULT_NOISE_STD = 2.0
#: Contact-mask threshold (difference from background, RGB levels) for frames of this simulated
#: sensor. The shipped reconstructor's threshold (~23 levels) is set by the real GelSight's noise;
#: the simulated frames carry DEFAULT_NOISE_STD = 2 levels, and at 23 levels the mask keeps only
#: 8 % of a coin's broad, shallow contact (IoU 0.08; normal error 5.1 deg inside the true contact).
#: At 12 levels: coin IoU 0.94 (2.95 deg), screw 0.72 (4.5 deg, was 0.28 / 11.9), key 0.51 (3.65 deg,
#: was 0.64 / 4.0); measured on 10 frames each of random_yaw_set(seed=1), 2026-12-13.
SIM_CONTACT_THRESHOLD_RGB_LEVELS = 12.0
#: Default radius of the contact-position jitter, mm.
DEFAULT_MAX_OFFSET_MM = 0.3


@functools.lru_cache(maxsize=1)
def default_renderer():
    """The shared TaximRenderer() (GelSight, 240x320): compiled once per process."""
    from equitac_sdk.sim.renderer import TaximRenderer

    return TaximRenderer()


def _as_int_seed(seed) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed is {seed!r}; expected an int >= 0")
    return int(seed)


def _check_yaws(yaws_rad) -> np.ndarray:
    y = np.array(yaws_rad, dtype=np.float64)  # a copy: the caller's array is never kept or changed
    if y.ndim != 1 or y.size == 0:
        raise InputError(f"yaws_rad has shape {y.shape}; expected (n,) with n >= 1, in rad")
    if not np.all(np.isfinite(y)):
        raise NonFiniteError("yaws_rad contains NaN/Inf; expected finite angles in rad")
    return y


def _check_offsets(offsets_mm, n) -> np.ndarray:
    if offsets_mm is None:
        return np.zeros((n, 2))
    o = np.array(offsets_mm, dtype=np.float64)
    if o.shape != (n, 2):
        raise InputError(f"offsets_mm has shape {o.shape}; expected ({n}, 2) = one (x, y) in mm per yaw")
    if not np.all(np.isfinite(o)):
        raise NonFiniteError("offsets_mm contains NaN/Inf; expected finite mm")
    return o


def _disc_offsets(rng: np.random.Generator, n: int, max_offset_mm: float) -> np.ndarray:
    """n offsets uniform over the disc of radius max_offset_mm, (n, 2) mm."""
    m = float(max_offset_mm)
    if not math.isfinite(m) or m < 0:
        raise InputError(f"max_offset_mm is {max_offset_mm}; expected a finite radius >= 0 mm")
    r = m * np.sqrt(rng.uniform(0.0, 1.0, n))
    a = rng.uniform(0.0, 2.0 * np.pi, n)
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)


def render_object_set(name_or_spec, yaws_rad, offsets_mm=None, *, press_depth_mm=None,
                      noise_std: float = DEFAULT_NOISE_STD, seed: int = 0, renderer=None,
                      cache: bool = True, cache_dir=None, progress: bool = True,
                      allow_partial: bool = False) -> TactileSet:
    """Render one frame per yaw of an object, with ground truth; cached.

    name_or_spec: registry name (objects.OBJECTS) or an ObjectSpec.
    yaws_rad: (n,) in-hand yaws, rad, CCW about sensor +z.
    offsets_mm: (n, 2) contact offsets (x, y), mm, sensor frame; None = centred.
    press_depth_mm: None = the spec's reference press.
    noise_std: Gaussian noise std in 0..255 levels (0 = noise-free).
    seed: int >= 0; frame i's noise comes from default_rng((seed, i)).
    renderer: a TaximRenderer; None = default_renderer() (GelSight, 240x320).
    cache / cache_dir: reuse and store the set under cache_dir
        (None = default_cache_dir()); the key covers every input above.
    progress: print progress to stderr.
    allow_partial: accept offsets that carry part of the object off the centred square crop (that
        part is then off the pad); False: InputError. Frames that both accept are identical, so the
        cache key does not include it.
    Inputs are not modified. Returns a TactileSet of n frames.
    """
    spec: ObjectSpec = get_object(name_or_spec)
    yaws = _check_yaws(yaws_rad)
    n = yaws.size
    offsets = _check_offsets(offsets_mm, n)
    press = spec.check_press_depth(spec.press_depth_mm if press_depth_mm is None else press_depth_mm)
    ns = float(noise_std)
    if not math.isfinite(ns) or ns < 0:
        raise InputError(f"noise_std is {noise_std}; expected a finite std >= 0 (0..255 levels)")
    seed = _as_int_seed(seed)
    renderer = default_renderer() if renderer is None else renderer
    grid = renderer.render_grid
    reach = spec.bounding_radius_mm + np.hypot(offsets[:, 0], offsets[:, 1])
    if np.any(reach > grid.crop_half_side_mm) and not allow_partial:
        i = int(np.argmax(reach))
        raise InputError(f"offset {offsets[i].tolist()} mm carries {spec.name} {reach[i]:.2f} mm from the centre; "
                         f"expected <= {grid.crop_half_side_mm:.2f} mm (half the centred square crop)")

    config = renderer.config()
    key = set_cache_key(spec_json=spec.to_json(), yaws_rad=yaws, offsets_mm=offsets, press_depth_mm=press,
                        noise_std=ns, seed=seed, renderer_config=config)
    path = cache_path(default_cache_dir() if cache_dir is None else cache_dir, spec.name, n, key)
    if cache and path.exists():
        try:
            cached = TactileSet.load(path)
        except ModelFileError as exc:  # a damaged or outdated cache file is rendered again
            cached = None
            print(f"[equitac sim] ignoring cache file {path}: {exc}", file=sys.stderr, flush=True)
        if cached is not None and cached.meta.get("cache_key") == key:
            if progress:
                print(f"[equitac sim] {spec.name}: {n} frames from cache {path}", file=sys.stderr, flush=True)
            return cached

    h, w = renderer.out_hw_px
    frames = np.empty((n, h, w, 3), np.uint8)
    normals = np.empty((n, h, w, 3), np.float32)
    masks = np.empty((n, h, w), bool)
    bar = progress_bar(n, f"rendering {spec.name}", unit="frame", enabled=progress)
    for i in range(n):
        hm = sample_height_map(spec, grid, yaws[i], offsets[i], allow_partial=allow_partial)
        frame, gt = renderer.render_with_ground_truth(hm, press, noise_std=ns,
                                                      rng=np.random.default_rng([seed, i]))
        frames[i], normals[i], masks[i] = frame, gt.normals, gt.contact_mask
        bar.update(1)
    bar.close()
    meta = {"object": spec.name, "spec": spec.to_json(), "press_depth_mm": press, "noise_std": ns,
            "seed": seed, "renderer": config, "cache_key": key, "format_version": SET_FORMAT_VERSION}
    out = TactileSet(frames=frames, yaws_rad=yaws, offsets_mm=offsets, normals=normals, contact_masks=masks,
                     background=renderer.background(), mm_per_px=renderer.mm_per_px, meta=meta)
    if cache:
        out.save(path)
    return out


def canonical_set(name, n_frames: int = 5, max_offset_mm: float = DEFAULT_MAX_OFFSET_MM, seed: int = 0,
                  **kwargs) -> TactileSet:
    """Training frames at the single canonical orientation (yaw 0), with contact jitter.

    Frame 0 is centred; the others have offsets uniform in a disc of
    max_offset_mm (drawn from default_rng((seed, 7))). kwargs go to
    render_object_set (press_depth_mm, noise_std, renderer, cache, ...).
    """
    if isinstance(n_frames, bool) or not isinstance(n_frames, (int, np.integer)) or n_frames < 1:
        raise InputError(f"n_frames is {n_frames!r}; expected an int >= 1")
    seed = _as_int_seed(seed)
    offsets = _disc_offsets(np.random.default_rng([seed, 7]), int(n_frames), max_offset_mm)
    offsets[0] = 0.0
    return render_object_set(name, np.zeros(int(n_frames)), offsets, seed=seed, **kwargs)


def grip_press_set(name, depths_mm, seed: int = 0, **kwargs) -> TactileSet:
    """Frames at the canonical yaw (0) and centred, one per press depth (mm), in the order given.

    What a user captures as grip presses (guards.unknown_object): the object pressed from the lightest to the
    firmest grip the task uses. Depths the object cannot be pressed to (its floor would touch the gel) raise
    InputError, as render_object_set does. kwargs go to render_object_set (noise_std, renderer, cache, ...).
    """
    depths = [float(d) for d in depths_mm]
    if not depths:
        raise InputError("grip_press_set needs at least one press depth (mm)")
    sets = [render_object_set(name, np.zeros(1), np.zeros((1, 2)), press_depth_mm=d, seed=seed, **kwargs)
            for d in depths]
    first = sets[0]
    meta = {**first.meta, "press_depths_mm": depths}
    return TactileSet(frames=np.concatenate([t.frames for t in sets]), yaws_rad=np.zeros(len(depths)),
                      offsets_mm=np.zeros((len(depths), 2)), normals=np.concatenate([t.normals for t in sets]),
                      contact_masks=np.concatenate([t.contact_masks for t in sets]), background=first.background,
                      mm_per_px=first.mm_per_px, meta=meta)


def random_yaw_set(name, n: int = 100, seed: int = 1, max_offset_mm: float = DEFAULT_MAX_OFFSET_MM,
                   **kwargs) -> TactileSet:
    """Test frames at n yaws uniform in [-pi/2, pi/2), each re-rendered, with contact jitter.

    Yaws and offsets come from default_rng((seed, 11)), so every method is
    evaluated on the same orientations for a given seed (the paper keeps its
    100 test orientations fixed across variants). kwargs go to render_object_set.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise InputError(f"n is {n!r}; expected an int >= 1")
    seed = _as_int_seed(seed)
    rng = np.random.default_rng([seed, 11])
    # uniform() may round onto its upper bound; the wrap keeps [-pi/2, pi/2) half-open
    yaws = wrap_to_half_pi(rng.uniform(-0.5 * np.pi, 0.5 * np.pi, int(n)))
    offsets = _disc_offsets(rng, int(n), max_offset_mm)
    return render_object_set(name, yaws, offsets, seed=seed, **kwargs)
