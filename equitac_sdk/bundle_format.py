"""The bundle format: everything `TactileCorrector` needs, in one folder (`equitac_sdk.bundle` is the public face).

A bundle folder holds `bundle.json` (the manifest below), the normal
reconstructor ONNX and the yaw estimator ONNX. One call loads it:
`TactileCorrector.from_bundle(path)`; without a path, the default bundle that
ships with the package (trained on Taxim frames of the demo object rendered
from the real GelSight calibration; regenerate with `equitac make-bundle`).

A bundle is data from outside: loading it trusts nothing. File names in the
manifest must be plain names of files inside the folder (no separators, no
'..', no absolute paths; a symlink must resolve inside the folder), and every
file's size and sha256 recorded at write time are checked before a model is
opened, so a truncated, bit-flipped or swapped model fails with a
ModelFileError naming the file instead of being run. Any malformed manifest
raises ModelMetadataError, and so does a bundle whose parts disagree about
the object (check_bundle_consistency): the estimator's training object and
canonical frames (its ONNX metadata) against the object signature's
`trained_on` and the manifest's `canonical_frames`.
"""
from __future__ import annotations

import hashlib
import json
import os
import shutil
import time
from pathlib import Path

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from equitac_sdk.correction.config import CorrectorConfig
from equitac_sdk.correction.protocols import YawEstimator
from equitac_sdk.errors import ModelFileError, ModelMetadataError
from equitac_sdk.estimation.precision import PRECISIONS, Precision, QuantizationRecord
from equitac_sdk.estimation.refinement import RefinementConfig
from equitac_sdk.guards.layout import LayoutGuardConfig
from equitac_sdk.guards.unknown_object import ObjectSignature
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.reconstruction.sensor import SensorModel

BUNDLE_FORMAT_VERSION = 2
MANIFEST_NAME = "bundle.json"
MAX_MANIFEST_BYTES = 1 << 20
DEFAULT_BUNDLE = Path(__file__).resolve().parent / "assets" / "default_bundle"
#: Bounds of the manifest's sizes: frame_hw_px sides in [MIN_SIDE_PX, MAX_FRAME_SIDE_PX] (the GelSight
#: Mini's native stream is 2464x3280), reconstruct_hw_px sides in [MIN_SIDE_PX, MAX_RECONSTRUCT_UPSCALE x the
#: frame's side]: every frame is resized to the reconstruction size, so an unbounded one is a memory bomb.
MIN_SIDE_PX = 16
MAX_FRAME_SIDE_PX = 4096
MAX_RECONSTRUCT_UPSCALE = 4


class FileRecord(BaseModel):
    """Size and sha256 of one bundle file, recorded at write time and checked at load."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    size_bytes: int = Field(ge=0)
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class CanonicalFrameRecord(BaseModel):
    """One canonical frame a bundle's signature (and refinement) was made from: file name and sha256 of its bytes.

    The estimator records the same for the frames it was given (ONNX metadata `canonical_frames`, written by
    `equitac train-estimator`); check_bundle_consistency compares the two.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(min_length=1, max_length=255)
    sha256: str = Field(pattern=r"^[0-9a-f]{64}$")


class BundleManifest(BaseModel):
    """Contents of bundle.json."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    format_version: int = Field(default=BUNDLE_FORMAT_VERSION, description="Layout version of this manifest.")
    name: str
    created: str = Field(default_factory=lambda: time.strftime("%Y-%m-%dT%H:%M:%S"))
    reconstructor_file: str = "reconstructor.onnx"
    estimator_file: str = "estimator.onnx"
    estimator_int8_file: str | None = Field(
        default=None, description="The int8 copy of estimator_file (equitac_sdk.training.quantize_estimator), "
                                  "present only if it passed the accuracy gate recorded in `quantization`.")
    estimator_precision: Precision = Field(
        default="fp32", description="Which estimator runs when from_bundle() is not told: 'fp32' (estimator_file) "
                                    "or 'int8' (estimator_int8_file). from_bundle(precision=...) overrides it.")
    quantization: QuantizationRecord | None = Field(
        default=None, description="What quantizing the estimator measured against fp32 on frames it was not "
                                  "calibrated on, and whether it passed (kept even when it did not, to say why).")
    background_file: str | None = Field(
        default=None, description="No-contact frame (PNG, RGB) of the sensor the bundle was made for; None = the "
                          "reconstructor's calibration background. On a real sensor, capture your own at start-up "
                          "and call corrector.reconstructor.set_background(frame).")
    reconstruct_hw_px: tuple[int, int] | None = Field(
        default=None, description="(H, W) px normals are reconstructed at, whatever the size of the frame (the "
                                  "size the estimator was trained on); None = frame_hw_px.")
    frame_hw_px: tuple[int, int] = Field(description="(H, W) px of the raw tactile frames the bundle expects.")
    contact_mask: ContactMaskConfig | None = Field(
        default=None, description="Contact-mask settings for this bundle's sensor; None = those stored in the reconstructor.")
    corrector: CorrectorConfig = Field(default_factory=CorrectorConfig)
    training: dict = Field(default_factory=dict, description="Provenance: object, preset, seed, frames, command.")
    object_signature: ObjectSignature | None = Field(
        default=None, description="What the estimator was trained on (equitac_sdk.guards.unknown_object): frames "
                                  "unlike it are refused as unknown_object. None = no unknown-object guard.")
    sensor: SensorModel | None = Field(
        default=None, description="The sensor the bundle was made for; checked against the reconstructor's "
                                  "calibration (aspect, mm/px) at load time.")
    refinement_file: str | None = Field(
        default=None, description="Canonical normal maps (.npz, estimation.refinement.save_references) of the frames "
                                  "the estimator was trained on: what the optional registration refinement (when "
                                  "`refinement` is set) and the slip stage (SlipCorrector.from_bundle) match frames "
                                  "against; None = not stored.")
    grip_press_file: str | None = Field(
        default=None, description="Normal maps (.npz, as refinement_file) of the object at the canonical yaw pressed "
                                  "from the lightest to the firmest grip (`equitac bundle --grip-presses`): the "
                                  "layout guard's references beside the canonical maps; None = not stored.")
    layout_guard: LayoutGuardConfig | None = Field(
        default=None, description="The layout guard's settings (guards.layout: the frame turned back by its yaw "
                                  "estimate against the canonical maps in refinement_file and the grip presses); "
                                  "None = no layout guard. Needs refinement_file.")
    refinement: RefinementConfig | None = Field(
        default=None, description="Settings of the optional refinement of each yaw estimate "
                                  "(estimation.refinement); used only together with refinement_file.")
    canonical_frames: tuple[CanonicalFrameRecord, ...] | None = Field(
        default=None, description="The canonical frames object_signature was fitted on (name, sha256 of the file); "
                                  "checked at load against the frames the estimator was trained on (its ONNX "
                                  "metadata). None = not recorded (not checked).")
    files: dict[str, FileRecord] = Field(
        default_factory=dict, description="Size and sha256 of every file named above, checked at load.")

    @model_validator(mode="after")
    def _check_precision(self):
        if self.estimator_int8_file is not None and (self.quantization is None or not self.quantization.passed):
            raise ValueError("estimator_int8_file is set without a passed quantization record; expected an int8 "
                             "estimator only beside the record of the accuracy gate it passed")
        if self.estimator_precision == "int8" and self.estimator_int8_file is None:
            raise ValueError("estimator_precision is 'int8' but there is no estimator_int8_file; expected 'fp32', "
                             "or an int8 estimator that passed the accuracy gate")
        return self

    @model_validator(mode="after")
    def _check_layout_references(self):
        if self.layout_guard is not None and self.refinement_file is None:
            raise ValueError("layout_guard is set but the bundle stores no canonical normal maps (refinement_file "
                             "None); expected both, as `equitac bundle --canonical DIR` writes them")
        if self.grip_press_file is not None and self.refinement_file is None:
            raise ValueError("grip_press_file is set without refinement_file; expected the canonical normal maps "
                             "beside the grip presses")
        return self

    @model_validator(mode="after")
    def _check_sizes(self):
        for field, hw in (("frame_hw_px", self.frame_hw_px), ("reconstruct_hw_px", self.reconstruct_hw_px)):
            if hw is not None and any(v < MIN_SIDE_PX for v in hw):
                raise ValueError(f"{field} is {tuple(hw)}; expected sides of at least {MIN_SIDE_PX} px")
        if any(v > MAX_FRAME_SIDE_PX for v in self.frame_hw_px):
            raise ValueError(f"frame_hw_px is {tuple(self.frame_hw_px)}; expected sides of at most "
                             f"{MAX_FRAME_SIDE_PX} px")
        if self.reconstruct_hw_px is not None:
            limit = tuple(MAX_RECONSTRUCT_UPSCALE * int(v) for v in self.frame_hw_px)
            if self.reconstruct_hw_px[0] > limit[0] or self.reconstruct_hw_px[1] > limit[1]:
                raise ValueError(f"reconstruct_hw_px is {tuple(self.reconstruct_hw_px)}; expected at most "
                                 f"{MAX_RECONSTRUCT_UPSCALE} x frame_hw_px {tuple(self.frame_hw_px)} = {limit} px "
                                 "(every frame is resized to it before reconstruction)")
        return self

    def file_fields(self) -> dict[str, str]:
        """Field name -> file name of the bundle's own files (reconstructor, estimator, background if any)."""
        fields = {"reconstructor_file": self.reconstructor_file, "estimator_file": self.estimator_file}
        if self.estimator_int8_file is not None:
            fields["estimator_int8_file"] = self.estimator_int8_file
        if self.background_file is not None:
            fields["background_file"] = self.background_file
        if self.refinement_file is not None:
            fields["refinement_file"] = self.refinement_file
        if self.grip_press_file is not None:
            fields["grip_press_file"] = self.grip_press_file
        return fields

    def file_names(self) -> list[str]:
        return list(self.file_fields().values())

    @property
    def runtime_reconstruct_hw_px(self) -> tuple[int, int]:
        """(H, W) px the runtime reconstructs every frame at: reconstruct_hw_px, else frame_hw_px.

        A frame of another size (a 480x640 camera mode for a 240x320 bundle) is
        area-resized to it first: the work and the estimator's input do not
        depend on what the camera delivers.
        """
        hw = self.reconstruct_hw_px if self.reconstruct_hw_px is not None else self.frame_hw_px
        return (int(hw[0]), int(hw[1]))


def check_file_name(name, field: str) -> str:
    """A manifest file name must be a plain file name: no folders, no '..', not absolute."""
    if not isinstance(name, str) or not name or name in (".", "..") or "\x00" in name:
        raise ModelMetadataError(f"bundle {field} is {name!r}; expected a plain file name such as 'estimator.onnx'")
    if "/" in name or "\\" in name or os.sep in name or (os.altsep and os.altsep in name) or Path(name).is_absolute():
        raise ModelMetadataError(f"bundle {field} {name!r} names a path; expected a plain file name inside the "
                                 "bundle folder (no separators, no '..', no absolute path)")
    if len(name.encode("utf-8", "surrogatepass")) > 255:
        raise ModelMetadataError(f"bundle {field} is {len(name)} characters long; expected a file name of at most 255 bytes")
    return name


def bundle_file(folder: Path, name: str, field: str) -> Path:
    """folder / name, checked to be a regular file that (after symlinks) lies inside the folder."""
    check_file_name(name, field)
    try:
        root = folder.resolve(strict=True)
        path = (folder / name).resolve(strict=True)
    except (OSError, RuntimeError) as exc:
        raise ModelFileError(f"bundle {field} {name!r} is missing from {folder} ({exc.__class__.__name__}); "
                             "expected the file written with the bundle") from exc
    if path.parent != root:
        raise ModelFileError(f"bundle {field} {name!r} resolves to {path}, outside the bundle folder {root}; "
                             "expected a file inside the bundle")
    if not path.is_file():
        raise ModelFileError(f"bundle {field} {name!r} is not a regular file; expected the file written with the bundle")
    return path


def file_record(path: Path) -> FileRecord:
    """Size and sha256 of a file (read in 1 MiB blocks)."""
    digest = hashlib.sha256()
    size = 0
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
            size += len(block)
    return FileRecord(size_bytes=size, sha256=digest.hexdigest())


def verify_bundle_files(folder: Path, manifest: BundleManifest) -> dict[str, Path]:
    """Check every file of the manifest against its record; return field name -> path."""
    paths = {}
    for field, name in manifest.file_fields().items():
        path = bundle_file(folder, name, field)
        record = manifest.files.get(name)
        if record is None:
            raise ModelMetadataError(f"bundle manifest has no size/sha256 record for {name!r}; expected one per file "
                                     "(write bundles with equitac_sdk.bundle.write_bundle)")
        actual = file_record(path)
        if actual.size_bytes != record.size_bytes or actual.sha256 != record.sha256:
            raise ModelFileError(
                f"bundle file {name!r} does not match its manifest record (size {actual.size_bytes} vs "
                f"{record.size_bytes} bytes, sha256 {actual.sha256[:12]}... vs {record.sha256[:12]}...): it was "
                "changed, truncated or replaced after the bundle was written; expected the original file")
        paths[field] = path
    return paths


def _bundle_folder(path) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise ModelFileError(f"bundle path is a {type(path).__name__}; expected a folder path (str or Path)")
    return Path(path)


def read_manifest(path) -> tuple[Path, BundleManifest]:
    """(folder, validated manifest) of a bundle folder; file names checked, file contents not yet."""
    folder = _bundle_folder(path)
    manifest_path = folder / MANIFEST_NAME
    try:
        if not manifest_path.is_file():
            raise ModelFileError(f"{folder} is not a bundle: {MANIFEST_NAME} missing; expected a folder written by "
                                 "`equitac make-bundle` or equitac_sdk.bundle.write_bundle")
        if manifest_path.stat().st_size > MAX_MANIFEST_BYTES:
            raise ModelMetadataError(f"{manifest_path} is {manifest_path.stat().st_size} bytes; expected a manifest "
                                     f"of at most {MAX_MANIFEST_BYTES} bytes")
        raw = json.loads(manifest_path.read_bytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError, RecursionError) as exc:
        raise ModelMetadataError(f"{manifest_path} is not valid UTF-8 JSON ({exc.__class__.__name__}: {exc}); "
                                 "expected the bundle manifest") from None
    except OSError as exc:
        raise ModelFileError(f"bundle {folder} cannot be read ({exc.__class__.__name__}: {exc}); expected a bundle "
                             "folder") from exc
    if not isinstance(raw, dict):
        raise ModelMetadataError(f"{manifest_path} holds a JSON {type(raw).__name__}; expected an object with the "
                                 "bundle manifest fields")
    if raw.get("format_version") != BUNDLE_FORMAT_VERSION:
        hint = (" (a version-1 bundle has no file hashes: re-create it, or run "
                "equitac_sdk.bundle.rehash_bundle(folder) if you trust its files)") if raw.get("format_version") == 1 else ""
        raise ModelMetadataError(f"{manifest_path} has format_version {raw.get('format_version')!r:.40}; "
                                 f"this SDK reads {BUNDLE_FORMAT_VERSION}{hint}")
    try:
        manifest = BundleManifest.model_validate(raw)
    except (ValidationError, RecursionError, ValueError, TypeError) as exc:
        raise ModelMetadataError(f"{manifest_path} does not match the bundle manifest: {exc}") from None
    for field, name in manifest.file_fields().items():
        check_file_name(name, field)
    for name in manifest.files:
        check_file_name(name, "files")
    return folder, manifest


def bundle_parts(path=None, clock=None, precision: str | None = None, **corrector_overrides) -> dict:
    """The keyword arguments of a `TactileCorrector` built from a bundle folder (default: the shipped one).

    Returns reconstructor, estimator, config, provenance (the manifest), guard and,
    when given, clock. Kept apart from the corrector so that the corrector can
    load a bundle without this module importing the corrector (no import cycle).
    clock: monotonic seconds for stale-frame and rate checks (default time.monotonic).
    precision: 'fp32' or 'int8' estimator; None = the bundle's estimator_precision.
    corrector_overrides: CorrectorConfig fields to change, e.g. k_p=0.3.
    """
    from equitac_sdk.estimation import OnnxYawEstimator
    from equitac_sdk.reconstruction import OnnxNormalReconstructor

    folder, manifest = read_manifest(DEFAULT_BUNDLE if path is None else path)
    config = CorrectorConfig.model_validate({**manifest.corrector.model_dump(), **corrector_overrides})
    paths = verify_bundle_files(folder, manifest)
    background = None
    if manifest.background_file is not None:
        background = read_png_rgb(paths["background_file"])
    reconstructor = OnnxNormalReconstructor(paths["reconstructor_file"], background=background,
                                            output_hw_px=manifest.runtime_reconstruct_hw_px,
                                            contact_config=manifest.contact_mask, sensor=manifest.sensor)
    expected = tuple(manifest.frame_hw_px)
    if tuple(reconstructor.input_hw_px) != expected and not _same_aspect(reconstructor.input_hw_px, expected):
        raise ModelMetadataError(f"bundle frames are {expected} px but its reconstructor was calibrated for "
                                 f"{tuple(reconstructor.input_hw_px)} px")
    network = OnnxYawEstimator(paths[estimator_field(manifest, precision)])
    check_trained_resolution(network, manifest, paths["estimator_file"])
    check_bundle_consistency(network.metadata, manifest, paths["estimator_file"],
                             contact_threshold_rgb_levels=reconstructor.contact_config.threshold_rgb_levels)
    if network.precision == "int8":
        check_int8_origin(network.metadata, manifest, paths["estimator_int8_file"])
    estimator: YawEstimator = network
    if manifest.refinement is not None and manifest.refinement_file is not None:
        from equitac_sdk.estimation.refinement import RefinedYawEstimator, load_references

        estimator = RefinedYawEstimator.on_references(network, load_references(paths["refinement_file"]),
                                                      manifest.refinement)
    parts: dict = {"reconstructor": reconstructor, "estimator": estimator, "config": config, "provenance": manifest,
             "guard": bundle_guard(manifest, reconstructor, paths)}
    if clock is not None:
        parts["clock"] = clock
    return parts


def estimator_field(manifest: BundleManifest, precision: str | None) -> str:
    """The manifest field of the estimator file to run: precision None = the bundle's estimator_precision.

    ConfigError for a precision that is not 'fp32' / 'int8', or 'int8' from a bundle without an int8
    estimator (its quantization record, if any, says why it was not kept).
    """
    from equitac_sdk.errors import ConfigError

    chosen = manifest.estimator_precision if precision is None else precision
    if chosen not in PRECISIONS:
        raise ConfigError(f"precision is {chosen!r}; expected one of {list(PRECISIONS)} (or None: the bundle's own)")
    if chosen == "fp32":
        return "estimator_file"
    if manifest.estimator_int8_file is None:
        why = (f" (quantization refused it: {'; '.join(manifest.quantization.reasons)})"
               if manifest.quantization is not None and not manifest.quantization.passed else "")
        raise ConfigError(f"bundle {manifest.name!r} has no int8 estimator{why}; expected precision 'fp32', or a "
                          "bundle made with an int8 estimator (equitac make-bundle / equitac bundle --int8)")
    return "estimator_int8_file"


def check_int8_origin(int8_metadata: dict, manifest: BundleManifest, path) -> None:
    """ModelMetadataError unless the int8 estimator was quantized from this bundle's fp32 estimator file.

    Its ONNX metadata records the sha256 of the fp32 file it came from; the manifest records the
    fp32 file's. An int8 model of another estimator would run another object's (or training's) yaw.
    """
    source = int8_metadata.get("quantized_from_sha256")
    record = manifest.files.get(manifest.estimator_file)
    if record is None or source != record.sha256:
        raise ModelMetadataError(
            f"{Path(str(path)).name} was quantized from an estimator with sha256 {str(source)[:12]}... but the bundle's "
            f"{manifest.estimator_file} is {record.sha256[:12] if record else None}...; expected the int8 copy of "
            "this bundle's own estimator (quantize it again)")


def check_trained_resolution(estimator, manifest: BundleManifest, path) -> None:
    """ModelMetadataError unless the bundle reconstructs at the size the (normal-map) estimator was trained on.

    Normals reconstructed at another size are another input (finer or coarser
    rim, another area average into the network's crop): the estimator would
    run, silently less accurate. Estimators exported before the size was
    recorded (no trained_on_hw_px) are not checked.
    """
    trained = estimator.metadata.get("trained_on_hw_px")
    if trained is None or estimator.input_kind != "normals":
        return
    runtime = tuple(manifest.runtime_reconstruct_hw_px)
    if tuple(int(v) for v in trained) != runtime:
        raise ModelMetadataError(
            f"{path}: the estimator was trained on normal maps of {tuple(trained)} px but the bundle reconstructs at "
            f"{runtime} px; expected the same size (set reconstruct_hw_px to {tuple(trained)}, or retrain)")


def _estimator_frame_records(metadata: dict, path) -> list[CanonicalFrameRecord] | None:
    raw = metadata.get("canonical_frames")
    if raw is None:
        return None
    try:
        return [CanonicalFrameRecord.model_validate(r) for r in raw]
    except (ValidationError, TypeError, ValueError) as exc:
        raise ModelMetadataError(f"{path}: metadata canonical_frames is not a list of {{name, sha256}} records "
                                 f"({exc.__class__.__name__}); expected what equitac train-estimator writes") from None


def check_bundle_consistency(estimator_metadata: dict, manifest: BundleManifest, path,
                             contact_threshold_rgb_levels: float | None = None) -> None:
    """ModelMetadataError unless the bundle's parts describe one object.

    Compared where recorded: the estimator's training object (ONNX metadata `training_object`) with the
    object signature's `trained_on`; the frames the estimator was given (metadata `canonical_frames`,
    sha256 of each file) with the manifest's `canonical_frames`; and the number of those with the
    signature's `canonical_maps`. A signature of one object in front of an estimator of another would
    pass that object's frames and apply the other's yaw. path: the estimator file, for the message.
    contact_threshold_rgb_levels: the bundle's contact threshold in effect (when known), compared with
    the one the estimator's frames were masked with (metadata `contact_threshold_rgb_levels`).
    """
    trained_threshold = estimator_metadata.get("contact_threshold_rgb_levels")
    if (contact_threshold_rgb_levels is not None and trained_threshold is not None
            and abs(float(trained_threshold) - float(contact_threshold_rgb_levels)) > 1e-6):
        raise ModelMetadataError(
            f"bundle parts disagree about the contact mask: the estimator {Path(str(path)).name} was trained on "
            f"frames masked at {float(trained_threshold):g} RGB levels (its ONNX metadata "
            f"contact_threshold_rgb_levels) but the bundle masks at {float(contact_threshold_rgb_levels):g} "
            "(contact_mask, else the reconstructor's own); expected the same threshold")
    sig = manifest.object_signature
    trained = estimator_metadata.get("training_object")
    if sig is not None and trained is not None and str(trained) != sig.trained_on:
        raise ModelMetadataError(
            f"bundle parts disagree about the object: the estimator {Path(str(path)).name} was trained on "
            f"{str(trained)!r} (its ONNX metadata training_object) but the bundle's object signature is of "
            f"{sig.trained_on!r} (object_signature.trained_on); the signature would pass {sig.trained_on!r} frames "
            f"to an estimator of {str(trained)!r}. Expected one object: bundle the estimator with the canonical "
            "frames it was trained on")
    records = manifest.canonical_frames
    if records is None:
        return
    if sig is not None and sig.canonical_maps and sig.canonical_maps != len(records):
        raise ModelMetadataError(
            f"bundle parts disagree about the canonical frames: the object signature was fitted on "
            f"{sig.canonical_maps} maps (object_signature.canonical_maps) but the manifest lists {len(records)} "
            "canonical_frames; expected the same frames")
    trained_frames = _estimator_frame_records(estimator_metadata, path)
    if trained_frames is None:
        return
    ours, theirs = {r.sha256: r.name for r in records}, {r.sha256: r.name for r in trained_frames}
    extra = sorted(ours[h] for h in set(ours) - set(theirs))
    missing = sorted(theirs[h] for h in set(theirs) - set(ours))
    if extra or missing:
        raise ModelMetadataError(
            f"bundle parts disagree about the canonical frames: the signature's frames (manifest canonical_frames) "
            f"are not the frames the estimator {Path(str(path)).name} was trained on (its ONNX metadata "
            f"canonical_frames, by sha256): not trained on: {extra or 'none'}; trained on but not in the "
            f"signature: {missing or 'none'}. Expected the folder given to train-estimator --frames")


def bundle_guard(manifest: BundleManifest, reconstructor, paths: dict | None = None):
    """The frame guards a bundle runs: background checks always, the unknown-object guard if it has a signature,
    the layout guard if it has one (paths: verify_bundle_files' field -> checked file, for its normal maps)."""
    from equitac_sdk.guards import (BackgroundCheckGuard, FrameGuards, LayoutGuard, UnknownObjectGuard,
                                    WholeFrameContactGuard)

    guards = [WholeFrameContactGuard(), BackgroundCheckGuard(reconstructor)]
    if manifest.object_signature is not None:
        guards.append(UnknownObjectGuard(manifest.object_signature))
    if manifest.layout_guard is not None and paths is not None:
        from equitac_sdk.estimation.refinement import load_references

        grips = load_references(paths["grip_press_file"]) if manifest.grip_press_file is not None else None
        hw = manifest.runtime_reconstruct_hw_px
        trained_on = (manifest.object_signature.trained_on if manifest.object_signature is not None
                      else str(manifest.training.get("object", "unnamed")))
        cfg = manifest.layout_guard.model_copy(update={"reference_yaw_rad": manifest.corrector.reference_yaw_rad})
        refs = load_references(paths["refinement_file"])
        if manifest.canonical_frames is not None and len(refs) != len(manifest.canonical_frames):
            raise ModelMetadataError(
                f"bundle parts disagree about the canonical frames: {manifest.refinement_file} holds {len(refs)} "
                f"normal maps but the manifest lists {len(manifest.canonical_frames)} canonical_frames; expected "
                "the maps of those frames (the layout guard's references)")
        guards.append(LayoutGuard(refs, maps_mm_per_px(reconstructor, hw), cfg, grip_presses=grips, frame_hw_px=hw,
                                  trained_on=trained_on))
    return FrameGuards(guards)


def maps_mm_per_px(reconstructor, hw_px) -> float:
    """The pitch (mm/px) of the normal maps a reconstructor returns at (H, W) hw_px."""
    from equitac_sdk.reconstruction.resolution import mm_per_px_at

    return mm_per_px_at(hw_px, reconstructor.input_hw_px, reconstructor.mm_per_px)


def _same_aspect(a, b) -> bool:
    return a[0] * b[1] == a[1] * b[0]


def read_png_rgb(path) -> np.ndarray:
    """A PNG on disk (BGR, as OpenCV writes it) -> (H, W, 3) uint8 RGB."""
    import cv2

    bgr = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if bgr is None:
        raise ModelFileError(f"{path} could not be read as a PNG image; expected the bundle's background frame")
    return np.ascontiguousarray(bgr[..., ::-1])


def write_bundle(folder, manifest: BundleManifest, reconstructor_path, estimator_path, background=None,
                 refinement_references=None, estimator_int8_path=None, refine: bool = True,
                 grip_press_references=None) -> Path:
    """Write a bundle folder: copies both ONNX files next to bundle.json and records their sha256.

    background: optional (H, W, 3) uint8 RGB no-contact frame, stored as
    manifest.background_file (default name background.png).
    refinement_references: optional (n, H, W, 3) canonical normal maps for the registration
    refinement (estimation.refinement), stored as manifest.refinement_file (default
    refinement.npz); manifest.refinement defaults to RefinementConfig() then. Off otherwise.
    refine=False stores those maps (canonical_normals.npz) with the refinement off: the slip stage's
    references (correction.slip.SlipCorrector.from_bundle) and the layout guard's (manifest.layout_guard).
    grip_press_references: optional (m, H, W, 3) normal maps of the grip presses, lightest first, stored as
    manifest.grip_press_file (default grip_presses.npz; needs refinement_references).
    estimator_int8_path: the int8 copy of the estimator that passed manifest.quantization's gate,
    stored as manifest.estimator_int8_file (default name estimator.int8.onnx).
    The estimator's metadata is checked against the manifest first (check_bundle_consistency:
    ModelMetadataError, nothing written).
    """
    import cv2

    from equitac_sdk.estimation import OnnxYawEstimator

    check_bundle_consistency(OnnxYawEstimator(estimator_path).metadata, manifest, estimator_path)
    folder = Path(folder)
    if refinement_references is not None:
        from equitac_sdk.estimation.refinement import save_references

        update = {"refinement_file": manifest.refinement_file or ("refinement.npz" if refine else "canonical_normals.npz"),
                  "refinement": (manifest.refinement or RefinementConfig()) if refine else None}
        manifest = manifest.model_copy(update=update)
        check_file_name(manifest.refinement_file, "refinement_file")
        folder.mkdir(parents=True, exist_ok=True)
        save_references(folder / manifest.refinement_file, refinement_references)
    if grip_press_references is not None and len(grip_press_references):
        from equitac_sdk.estimation.refinement import save_references

        if refinement_references is None:
            raise ModelMetadataError("grip_press_references given without refinement_references; expected the "
                                     "canonical normal maps beside the grip presses")
        manifest = manifest.model_copy(update={"grip_press_file": manifest.grip_press_file or "grip_presses.npz"})
        check_file_name(manifest.grip_press_file, "grip_press_file")
        save_references(folder / manifest.grip_press_file, grip_press_references)
    for name in manifest.file_names():
        check_file_name(name, "file")
    folder.mkdir(parents=True, exist_ok=True)
    if background is not None:
        if manifest.background_file is None:
            manifest = manifest.model_copy(update={"background_file": "background.png"})
        cv2.imwrite(str(folder / manifest.background_file), np.ascontiguousarray(background[..., ::-1]))
    copies = [(reconstructor_path, manifest.reconstructor_file), (estimator_path, manifest.estimator_file)]
    if estimator_int8_path is None and manifest.estimator_int8_file is not None:
        raise ModelMetadataError(f"the manifest names an int8 estimator {manifest.estimator_int8_file!r} but no "
                                 "estimator_int8_path was given; expected the int8 file, or a manifest with "
                                 "estimator_int8_file None and estimator_precision 'fp32'")
    if estimator_int8_path is not None:
        if manifest.quantization is None or not manifest.quantization.passed:
            raise ModelMetadataError(f"{estimator_int8_path} given without a passed quantization record in the "
                                     "manifest; expected an int8 estimator only beside the accuracy gate it passed")
        if manifest.estimator_int8_file is None:
            manifest = manifest.model_copy(update={"estimator_int8_file": "estimator.int8.onnx"})
        int8_meta = OnnxYawEstimator(estimator_int8_path).metadata
        check_bundle_consistency(int8_meta, manifest, estimator_int8_path)
        check_int8_origin(int8_meta, manifest.model_copy(
            update={"files": {manifest.estimator_file: file_record(Path(estimator_path))}}), estimator_int8_path)
        copies.append((estimator_int8_path, str(manifest.estimator_int8_file)))
    for source, name in copies:
        if Path(source).resolve() != (folder / name).resolve():
            shutil.copyfile(source, folder / name)
    return rehash_bundle(folder, manifest)


def rehash_bundle(folder, manifest: BundleManifest | None = None) -> Path:
    """Record the current size and sha256 of every bundle file in bundle.json (format version 2).

    For bundles you made or trust: it declares the files as they are now the
    bundle's files. manifest: the manifest to write (default: read bundle.json,
    accepting format version 1).
    """
    folder = Path(folder)
    if manifest is None:
        raw = json.loads((folder / MANIFEST_NAME).read_text())
        raw["format_version"] = BUNDLE_FORMAT_VERSION
        manifest = BundleManifest.model_validate(raw)
    records = {name: file_record(bundle_file(folder, name, "file")) for name in manifest.file_names()}
    manifest = manifest.model_copy(update={"format_version": BUNDLE_FORMAT_VERSION, "files": records})
    (folder / MANIFEST_NAME).write_text(manifest.model_dump_json(indent=2) + "\n")
    return folder
