"""Tactile RGB frame -> NormalMap with the calibrated MLP, run by onnxruntime.

Per frame (numpy + OpenCV around one onnxruntime call; no torch):
1. check the frame ((H, W, 3) uint8 RGB, the calibration's aspect) and resize
   it to the output size (area averaging);
2. the colour difference frame - background (uint8 levels) and from it the
   contact mask (reconstruction.contact);
3. the features of the contact's pixels, in one of two layouts (metadata key
   `features`), with U, V (and the background) taken from per-size constants:
   * difference models (`equitac calibrate`), FEATURES_DIFFERENCE, 5 channels:
     [frame - background (uint8 levels, RGB), U, V];
   * absolute-colour models (gs_sdk imports), FEATURES_ABSOLUTE, 8 channels:
     [frame RGB, U, V, background RGB] in uint8 levels; the graph runs its MLP
     on the frame and on the background and subtracts the gradients itself,
     so the background is an input beside the frame, never baked in;
4. the ONNX graph maps each pixel to its unit normal in the sensor frame
   (x along +W, y UP, z towards the camera; see reconstruction.gradients).
   Outside the mask the normals are the flat (0, 0, 1) (unless the mask config
   says otherwise), and the graph is per pixel (1x1 convolutions), so it runs
   on the contact's pixels only, as a (1, C, N, 1) tensor: a typical press
   costs a few percent of a full frame. Graphs of a fixed size run whole.

The background defaults to the calibration background stored in the model and
is replaced by `set_background` with a frame captured on the user's sensor.
Thread-safe: per-size constants sit in a size-bounded LRU cache shared by all
threads, the full-frame feature buffer (fixed-size graphs) is per thread.
"""
from __future__ import annotations

import copy
import threading
from importlib import resources
from pathlib import Path
from typing import NamedTuple

import numpy as np

from equitac_sdk.errors import BackgroundMissingError, ConfigError, FrameShapeError, ModelFileError, ModelMetadataError
from equitac_sdk.lru import SizeBoundedLRU
from equitac_sdk.onnx_model import load_onnx_model
from equitac_sdk.reconstruction.background import decode_background_png
from equitac_sdk.reconstruction.colour_order import check_colour_order, strided_backgrounds
from equitac_sdk.reconstruction.contact import ContactMaskConfig, contact_mask, difference_magnitude
from equitac_sdk.reconstruction.sensor import check_sensor_matches_calibration
from equitac_sdk.reconstruction.resolution import (check_same_aspect, mm_per_px_at, normalised_pixel_coordinates,
                                                   resize_image)
from equitac_sdk.tactile import MIN_FRAME_PX, NormalMap, check_rgb_image

MODEL_KIND = "normal_reconstructor"
RECONSTRUCTOR_VERSION = 2
#: Versions this runtime reads: 1 (difference features only) and 2 (either layout).
READABLE_VERSIONS = (1, 2)
FEATURES_DIFFERENCE = "dR,dG,dB,U,V"  # colour difference in uint8 levels (RGB), pixel centre in (-1, 1)
FEATURES_ABSOLUTE = "R,G,B,U,V,bgR,bgG,bgB"  # frame and background colours in uint8 levels (RGB), U, V as above
FEATURES = FEATURES_DIFFERENCE  # what `equitac calibrate` writes
#: features layout -> channels of the graph input
FEATURE_CHANNELS = {FEATURES_DIFFERENCE: 5, FEATURES_ABSOLUTE: 8}
REQUIRED_KEYS = ("reconstructor_version", "input_hw_px", "mm_per_px", "features", "calibration_id", "contact_mask")
# The shipped GelSight calibration is the default bundle's reconstructor: one file, shipped once.
DEFAULT_MODEL_FILE = "reconstructor.onnx"
FLAT_NORMAL = np.array([0.0, 0.0, 1.0], dtype=np.float32)
MM_PER_PX_RANGE = (1e-3, 1.0)  # GelSight 0.03, Mini 0.063, DIGIT ~0.05 mm/px
CACHE_MAX_BYTES = 64 * 2**20    # per-size constants kept at most (LRU)
_NORMAL_RECORD = np.dtype((np.void, 3 * 4))  # one (nx, ny, nz) float32 normal


def scatter_normals(normals_hw3: np.ndarray, pixels: np.ndarray, inside) -> None:
    """Write the (N, 3) normals `inside` into the (h, w, 3) float32 map at flat pixel indices `pixels`, in place.

    Rows as 12-byte records: one scatter of N records instead of N x 3 floats (np.put: a third faster
    than the same fancy-index assignment).
    """
    np.put(normals_hw3.reshape(-1, 3).view(_NORMAL_RECORD).ravel(), pixels,
           np.ascontiguousarray(inside, dtype=np.float32).view(_NORMAL_RECORD).ravel())


def default_reconstructor_path() -> Path:
    """Path of the shipped GelSight calibration (equitac_sdk/assets/default_bundle/reconstructor.onnx)."""
    return Path(str(resources.files("equitac_sdk") / "assets" / "default_bundle" / DEFAULT_MODEL_FILE))


def _validate_metadata(meta: dict, path: str) -> None:
    version = meta["reconstructor_version"]
    if version not in READABLE_VERSIONS:
        raise ModelMetadataError(f"{path} is reconstructor version {version!r}; this SDK runs versions "
                                 f"{READABLE_VERSIONS} (re-export it with `equitac calibrate` or `equitac import-gs-sdk`)")
    allowed = (FEATURES_DIFFERENCE,) if version == 1 else tuple(FEATURE_CHANNELS)
    if meta["features"] not in allowed:
        raise ModelMetadataError(f"{path} (version {version}) takes features {meta['features']!r}; expected one of "
                                 f"{list(allowed)}")
    hw = meta["input_hw_px"]
    if not (isinstance(hw, list) and len(hw) == 2 and all(isinstance(v, int) and v > 0 for v in hw)):
        raise ModelMetadataError(f"{path}: input_hw_px is {hw!r}; expected [H, W] positive integers")
    mm = meta["mm_per_px"]
    lo, hi = MM_PER_PX_RANGE
    if isinstance(mm, bool) or not (isinstance(mm, (int, float)) and lo <= mm <= hi):
        raise ModelMetadataError(f"{path}: mm_per_px is {mm!r}; expected a tactile sensor's pitch in "
                                 f"[{lo:g}, {hi:g}] mm/px")


class _SizeConstants(NamedTuple):
    """What every frame of one output size shares: (U, V) (2, h, w), the background
    (h, w, 3) float32 uint8 levels, the flat normal map (h, w, 3), and the colour-order check's
    strided background grids (as is, R and B swapped). A tuple, so the size-bounded cache counts its arrays."""

    uv: np.ndarray
    bg_hwc: np.ndarray
    flat: np.ndarray
    bg_grid: np.ndarray
    bg_grid_swapped: np.ndarray


class OnnxNormalReconstructor:
    """NormalReconstructor running an exported calibration with onnxruntime.

    model_path: ONNX file written by `equitac calibrate` (kind normal_reconstructor).
    background: (H, W, 3) uint8 RGB no-contact frame of the calibration's aspect;
    None uses the background stored in the model.
    output_hw_px: (h, w) of the returned NormalMap (same aspect); frames are
    resized to it, e.g. a 240x320 frame reconstructed at 120x160 for speed.
    None: the size of each frame.
    intra_op_threads: onnxruntime threads (1 for predictable latency).
    contact_config: overrides the contact-mask settings stored in the model.
    check_colour_order: refuse frames that look BGR against the background
    (ColourOrderError, see reconstruction.colour_order).
    cache_max_bytes: bound of the per-size constants cache (LRU), bytes.
    sensor: optional SensorModel of the camera in use: its frame aspect and pitch
    are checked against the calibration's at load time (ConfigError if they
    differ, SensorMismatchWarning for a pitch within 1-5 %).
    """

    def __init__(self, model_path, *, background=None, output_hw_px=None, intra_op_threads: int = 1,
                 contact_config: ContactMaskConfig | None = None, check_colour_order: bool = True,
                 cache_max_bytes: int = CACHE_MAX_BYTES, sensor=None):
        if not isinstance(check_colour_order, bool):
            raise ConfigError(f"check_colour_order is a {type(check_colour_order).__name__}; expected True or False")
        if isinstance(intra_op_threads, bool) or not isinstance(intra_op_threads, int) or not 1 <= intra_op_threads <= 256:
            raise ConfigError(f"intra_op_threads = {intra_op_threads!r}; expected an int in [1, 256]")
        self._check_colour = check_colour_order
        self._model = load_onnx_model(model_path, MODEL_KIND, REQUIRED_KEYS, intra_op_threads=intra_op_threads)
        meta = self._model.metadata
        _validate_metadata(meta, self._model.path)
        self._input_hw = (int(meta["input_hw_px"][0]), int(meta["input_hw_px"][1]))
        self._mm_per_px = float(meta["mm_per_px"])
        self._features = meta["features"]
        self._check_graph()
        if sensor is not None:
            check_sensor_matches_calibration(sensor, self._input_hw, self._mm_per_px)
        try:
            self._contact = contact_config or ContactMaskConfig(**meta["contact_mask"])
        except (TypeError, ValueError) as exc:
            raise ModelMetadataError(f"{self._model.path}: contact_mask metadata is invalid ({exc})") from exc
        self._output_hw = None if output_hw_px is None else check_same_aspect(output_hw_px, self._input_hw,
                                                                               "output_hw_px")
        self._background = None
        if isinstance(cache_max_bytes, bool) or not isinstance(cache_max_bytes, int) or cache_max_bytes < 1:
            raise ConfigError(f"cache_max_bytes = {cache_max_bytes!r}; expected a positive int (bytes)")
        self._cache = SizeBoundedLRU(cache_max_bytes)
        self._scratch = threading.local()
        self._background_source = None
        self._background_check = None
        if background is not None:
            self.set_background(background)
        elif "background_png" in meta:
            bg = decode_background_png(meta["background_png"], meta.get("background_hw_px"))
            try:
                check_same_aspect(bg.shape[:2], self._input_hw, "stored background")
            except FrameShapeError as exc:
                raise ModelMetadataError(f"{self._model.path}: {exc}") from exc
            self._background = bg
            self._background_source = "calibration"

    def _check_graph(self):
        inp = self._model.session.get_inputs()[0]
        shape = list(inp.shape)
        n = FEATURE_CHANNELS[self._features]
        if len(shape) != 4 or shape[1] != n or inp.type != "tensor(float)":
            raise ModelFileError(f"{self._model.path} takes input {inp.name} {shape} {inp.type}; expected a float "
                                 f"tensor (1, {n}, H, W) of [{self._features}] features")
        self._fixed_hw = tuple(shape[2:]) if all(isinstance(v, int) for v in shape[2:]) else None
        if self._fixed_hw is not None:
            try:
                check_same_aspect(self._fixed_hw, self._input_hw, "graph input")
            except FrameShapeError as exc:
                raise ModelFileError(f"{self._model.path}: {exc}") from exc
        outs = self._model.session.get_outputs()
        if len(outs) != 1 or len(outs[0].shape) != 4 or outs[0].shape[3] != 3:
            raise ModelFileError(f"{self._model.path} outputs {[o.shape for o in outs]}; expected one (1, H, W, 3)")

    # -- properties -------------------------------------------------------------------------
    @property
    def metadata(self) -> dict:
        """The model's decoded metadata (a deep copy; the stored background PNG omitted)."""
        return copy.deepcopy({k: v for k, v in self._model.metadata.items() if k != "background_png"})

    @property
    def input_hw_px(self) -> tuple[int, int]:
        """(H, W) of the calibration frames; frames must have this aspect."""
        return self._input_hw

    @property
    def output_hw_px(self):
        """(h, w) of the output normal maps, or None (each frame's own size)."""
        return self._output_hw

    @property
    def mm_per_px(self) -> float:
        """Pitch (mm/px) at input_hw_px; a NormalMap reports the pitch of its own size."""
        return self._mm_per_px

    @property
    def calibration_id(self) -> str:
        return str(self._model.metadata["calibration_id"])

    @property
    def features(self) -> str:
        """Feature layout of the graph: FEATURES_DIFFERENCE or FEATURES_ABSOLUTE."""
        return self._features

    @property
    def calibration_background_stats(self):
        """Per-channel mean / std (uint8 levels, RGB) of the calibration's no-contact frame, or None.

        Stored at calibration (reconstruction.background.background_statistics); the
        background guard compares a live no-contact frame with it.
        """
        stats = self._model.metadata.get("background_stats")
        return copy.deepcopy(stats) if isinstance(stats, dict) else None

    @property
    def background_source(self):
        """"calibration" (the model's stored frame), "set" (set_background / constructor), or None."""
        return self._background_source

    @property
    def contact_config(self) -> ContactMaskConfig:
        return self._contact

    @property
    def cache_nbytes(self) -> int:
        """Bytes held by the per-size constants cache (bounded by cache_max_bytes)."""
        return self._cache.nbytes

    @property
    def has_background(self) -> bool:
        return self._background is not None

    @property
    def background(self):
        """A copy of the background in use ((H, W, 3) uint8 RGB), or None."""
        return None if self._background is None else self._background.copy()

    # -- background -------------------------------------------------------------------------
    def set_background(self, image, *, check: bool = True) -> None:
        """Use `image` ((H, W, 3) uint8 RGB, no contact, calibration aspect) as background (copied).

        check: compare it with the calibration background's stored statistics
        (equitac_sdk.guards.background); the result is `background_check`, and a
        mismatch (another sensor or other lighting) warns BackgroundMismatchWarning.
        """
        img = check_rgb_image(image, name="background")
        check_same_aspect(img.shape[:2], self._input_hw, "background")
        self._background = np.array(img, copy=True)
        self._background_source = "set"
        self._cache.clear()
        self._background_check = None
        if check and self.calibration_background_stats is not None:
            from equitac_sdk.guards.background import check_reconstructor_background

            self._background_check = check_reconstructor_background(self)

    @property
    def background_check(self):
        """BackgroundComparison of the last set_background against the calibration, or None (not compared)."""
        return self._background_check

    def _constants(self, hw):
        """Per-size constants, shared by all threads and read-only (a _SizeConstants)."""
        background = self._background
        if background is None:
            raise BackgroundMissingError(
                "no background frame: the model stores none and none was set; expected "
                "set_background(frame) with a no-contact (H, W, 3) uint8 RGB frame")

        def build():
            uv = np.stack(normalised_pixel_coordinates(hw))
            bg_hwc = np.ascontiguousarray(resize_image(background, hw), dtype=np.float32)
            flat = np.empty((hw[0], hw[1], 3), dtype=np.float32)
            flat[:] = FLAT_NORMAL
            for a in (uv, bg_hwc, flat):
                a.setflags(write=False)
            return _SizeConstants(uv, bg_hwc, flat, *strided_backgrounds(bg_hwc))

        return self._cache.get_or_create((hw, id(background)), build)

    def _full_features(self, consts, small, diff_hwc):
        """This thread's (1, C, h, w) feature buffer filled for every pixel (graphs of a fixed size,
        or contact configs that keep the MLP's normals outside the mask)."""
        scratch = getattr(self._scratch, "feats", None)
        if scratch is None or scratch[0] is not consts.uv:
            feats = np.empty((1, FEATURE_CHANNELS[self._features], *consts.uv.shape[1:]), dtype=np.float32)
            feats[0, 3:5] = consts.uv
            if self._features == FEATURES_ABSOLUTE:
                feats[0, 5:8] = consts.bg_hwc.transpose(2, 0, 1)
            self._scratch.feats = scratch = (consts.uv, feats)
        feats = scratch[1]
        feats[0, :3] = (small if self._features == FEATURES_ABSOLUTE else diff_hwc).transpose(2, 0, 1)
        return feats

    def _pixel_features(self, consts, small, diff_hwc, pixels):
        """(1, C, N, 1) features of the N pixels (flat indices) the MLP must see, in the graph's layout.

        np.take, not fancy indexing: the same gather at a quarter of the cost.
        """
        n = FEATURE_CHANNELS[self._features]
        feats = np.empty((n, pixels.size), dtype=np.float32)
        colour = small if self._features == FEATURES_ABSOLUTE else diff_hwc
        feats[:3] = np.take(colour.reshape(-1, 3), pixels, axis=0).T
        feats[3:5] = np.take(consts.uv.reshape(2, -1), pixels, axis=1)
        if self._features == FEATURES_ABSOLUTE:
            feats[5:8] = np.take(consts.bg_hwc.reshape(-1, 3), pixels, axis=0).T
        return feats.reshape(1, n, pixels.size, 1)

    # -- inference --------------------------------------------------------------------------
    def reconstruct(self, image) -> NormalMap:
        """(H, W, 3) uint8 RGB frame -> NormalMap at output_hw_px (or the frame's size).

        Raises FrameDtypeError / FrameShapeError for a wrong dtype, channel count
        or aspect, BackgroundMissingError without a background. The input is not modified.
        """
        img = check_rgb_image(image, min_px=MIN_FRAME_PX)
        check_same_aspect(img.shape[:2], self._input_hw, "tactile frame")
        hw = self._output_hw or (int(img.shape[0]), int(img.shape[1]))
        if self._fixed_hw is not None and hw != self._fixed_hw:
            raise FrameShapeError(f"this model's graph runs only at {self._fixed_hw} px; asked for {hw} px")
        consts = self._constants(hw)
        small = resize_image(img, hw)
        if self._check_colour:
            check_colour_order(small, consts.bg_hwc, strided=(consts.bg_grid, consts.bg_grid_swapped))
        diff = np.subtract(small, consts.bg_hwc, dtype=np.float32)  # (h, w, 3), uint8 levels
        mm = mm_per_px_at(hw, self._input_hw, self._mm_per_px)
        mask = contact_mask(difference_magnitude(diff), self._contact, mm)
        if not self._contact.flatten_outside:
            return NormalMap(self._model.run(self._full_features(consts, small, diff))[0][0], mask, mm)
        # Outside the mask the answer is the flat normal whatever the MLP says, and the MLP
        # is per pixel (no context lost), so it runs on the contact's pixels only: a typical
        # press is a few percent of the pad, about half of its bounding box.
        normals = consts.flat.copy()
        pixels = np.flatnonzero(mask)
        if pixels.size:
            if self._fixed_hw is None:
                inside = self._model.run(self._pixel_features(consts, small, diff, pixels))[0].reshape(-1, 3)
            else:
                inside = self._model.run(self._full_features(consts, small, diff))[0].reshape(-1, 3)[pixels]
            scatter_normals(normals, pixels, inside)
        return NormalMap.flat_outside(normals, mask, mm)  # flat outside by construction (above)
