"""Corrector bundles: everything `TactileCorrector` needs, in one folder.

A bundle folder holds `bundle.json` (the manifest below), the normal
reconstructor ONNX and the yaw estimator ONNX. One call loads it:
`TactileCorrector.from_bundle(path)`; without a path, the default bundle that
ships with the package (trained on Taxim frames of the demo object rendered
from the real GelSight calibration; regenerate with `equitac make-bundle`).
"""
from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from equitac_sdk.correction.config import CorrectorConfig
from equitac_sdk.errors import ConfigError, ModelFileError, ModelMetadataError
from equitac_sdk.guards.unknown_object import ObjectSignature
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.reconstruction.sensor import SensorModel

BUNDLE_FORMAT_VERSION = 1
MANIFEST_NAME = "bundle.json"
DEFAULT_BUNDLE = Path(__file__).resolve().parent / "assets" / "default_bundle"


class BundleManifest(BaseModel):
    """Contents of bundle.json."""

    model_config = ConfigDict(extra="forbid")

    format_version: int = Field(BUNDLE_FORMAT_VERSION, description="Layout version of this manifest.")
    name: str
    created: str = Field(default_factory=lambda: time.strftime("%Y-%m-%dT%H:%M:%S"))
    reconstructor_file: str = "reconstructor.onnx"
    estimator_file: str = "estimator.onnx"
    background_file: str | None = Field(
        None, description="No-contact frame (PNG, RGB) of the sensor the bundle was made for; None = the "
                          "reconstructor's calibration background. On a real sensor, capture your own at start-up "
                          "and call corrector.reconstructor.set_background(frame).")
    reconstruct_hw_px: tuple[int, int] | None = Field(
        None, description="Reconstruct normals at this (H, W) px instead of the frame size (speed).")
    frame_hw_px: tuple[int, int] = Field(..., description="(H, W) px of the raw tactile frames the bundle expects.")
    contact_mask: ContactMaskConfig | None = Field(
        None, description="Contact-mask settings for this bundle's sensor; None = those stored in the reconstructor.")
    corrector: CorrectorConfig = Field(default_factory=CorrectorConfig)
    training: dict = Field(default_factory=dict, description="Provenance: object, preset, seed, frames, command.")
    object_signature: ObjectSignature | None = Field(
        default=None, description="What the estimator was trained on (equitac_sdk.guards.unknown_object): frames "
                                  "unlike it are refused as unknown_object. None = no unknown-object guard.")
    sensor: SensorModel | None = Field(
        default=None, description="The sensor the bundle was made for; checked against the reconstructor's "
                                  "calibration (aspect, mm/px) at load time.")


def read_manifest(path) -> tuple[Path, BundleManifest]:
    folder = Path(path)
    manifest_path = folder / MANIFEST_NAME
    if not manifest_path.is_file():
        raise ModelFileError(f"{folder} is not a bundle: {MANIFEST_NAME} missing; expected a folder written by "
                             "`equitac make-bundle` or equitac_sdk.bundle.write_bundle")
    try:
        raw = json.loads(manifest_path.read_text())
    except json.JSONDecodeError as exc:
        raise ModelFileError(f"{manifest_path} is not valid JSON: {exc}") from exc
    if raw.get("format_version") != BUNDLE_FORMAT_VERSION:
        raise ModelMetadataError(f"{manifest_path} has format_version {raw.get('format_version')!r}; "
                                 f"this SDK reads {BUNDLE_FORMAT_VERSION}")
    try:
        return folder, BundleManifest.model_validate(raw)
    except ValidationError as exc:
        raise ModelMetadataError(f"{manifest_path} does not match the bundle manifest: {exc}") from exc


def load_bundle(path=None, clock=None, **corrector_overrides):
    """Build a TactileCorrector from a bundle folder (default: the shipped one).

    clock: monotonic seconds for stale-frame and rate checks (default time.monotonic).
    corrector_overrides: CorrectorConfig fields to change, e.g. k_p=0.3.
    """
    from equitac_sdk.correction.corrector import TactileCorrector
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.reconstruction import OnnxNormalReconstructor

    folder, manifest = read_manifest(DEFAULT_BUNDLE if path is None else path)
    try:
        config = CorrectorConfig.model_validate({**manifest.corrector.model_dump(), **corrector_overrides})
    except ValidationError as exc:
        raise ConfigError(f"invalid corrector override {corrector_overrides}: {exc}") from exc
    background = None
    if manifest.background_file is not None:
        background = read_png_rgb(folder / manifest.background_file)
    reconstructor = OnnxNormalReconstructor(folder / manifest.reconstructor_file, background=background,
                                            output_hw_px=manifest.reconstruct_hw_px,
                                            contact_config=manifest.contact_mask, sensor=manifest.sensor)
    expected = tuple(manifest.frame_hw_px)
    if tuple(reconstructor.input_hw_px) != expected and not _same_aspect(reconstructor.input_hw_px, expected):
        raise ModelMetadataError(f"bundle frames are {expected} px but its reconstructor was calibrated for "
                                 f"{tuple(reconstructor.input_hw_px)} px")
    estimator = OnnxYawEstimator(folder / manifest.estimator_file)
    extra = {} if clock is None else {"clock": clock}
    return TactileCorrector(reconstructor, estimator, config, provenance=manifest, guard=bundle_guard(manifest,
                                                                                                   reconstructor),
                            **extra)


def bundle_guard(manifest: BundleManifest, reconstructor):
    """The frame guards a bundle runs: background checks always, the unknown-object guard if it has a signature."""
    from equitac_sdk.guards import BackgroundCheckGuard, FrameGuards, UnknownObjectGuard, WholeFrameContactGuard

    guards = [WholeFrameContactGuard(), BackgroundCheckGuard(reconstructor)]
    if manifest.object_signature is not None:
        guards.append(UnknownObjectGuard(manifest.object_signature))
    return FrameGuards(guards)


def _same_aspect(a, b) -> bool:
    return a[0] * b[1] == a[1] * b[0]


def read_png_rgb(path) -> np.ndarray:
    """A PNG on disk (BGR, as OpenCV writes it) -> (H, W, 3) uint8 RGB."""
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ModelFileError(f"{path} could not be read as a PNG image; expected the bundle's background frame")
    return np.ascontiguousarray(bgr[..., ::-1])


def write_bundle(folder, manifest: BundleManifest, reconstructor_path, estimator_path, background=None) -> Path:
    """Write a bundle folder: copies both ONNX files next to bundle.json.

    background: optional (H, W, 3) uint8 RGB no-contact frame, stored as
    manifest.background_file (default name background.png).
    """
    import cv2

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if background is not None:
        if manifest.background_file is None:
            manifest = manifest.model_copy(update={"background_file": "background.png"})
        cv2.imwrite(str(folder / manifest.background_file), np.ascontiguousarray(background[..., ::-1]))
    shutil.copyfile(reconstructor_path, folder / manifest.reconstructor_file)
    shutil.copyfile(estimator_path, folder / manifest.estimator_file)
    (folder / MANIFEST_NAME).write_text(manifest.model_dump_json(indent=2) + "\n")
    return folder
