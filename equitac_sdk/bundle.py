"""Corrector bundles: everything `TactileCorrector` needs, in one folder.

A bundle folder holds `bundle.json` (the manifest), the normal reconstructor ONNX
and the yaw estimator ONNX. One call loads it: `TactileCorrector.from_bundle(path)`
or `load_bundle(path)`; without a path, the default bundle that ships with the
package. The format, its checks and the writer live in
`equitac_sdk.bundle_format` (which never imports the corrector); this module is
the public face that also builds the corrector, so the two never import each
other in a cycle. Trust rules: docs/bundle.md.
"""
from __future__ import annotations

from equitac_sdk.bundle_format import (BUNDLE_FORMAT_VERSION, DEFAULT_BUNDLE, MANIFEST_NAME, MAX_MANIFEST_BYTES,
                                       BundleManifest, FileRecord, bundle_file, bundle_guard, bundle_parts,
                                       check_file_name, check_trained_resolution, file_record, read_manifest,
                                       read_png_rgb, rehash_bundle, verify_bundle_files, write_bundle)
from equitac_sdk.correction.corrector import TactileCorrector

__all__ = [
    "BUNDLE_FORMAT_VERSION", "DEFAULT_BUNDLE", "MANIFEST_NAME", "MAX_MANIFEST_BYTES", "BundleManifest", "FileRecord",
    "bundle_file", "bundle_guard", "bundle_parts", "check_file_name", "check_trained_resolution", "file_record",
    "load_bundle", "read_manifest", "read_png_rgb", "rehash_bundle", "verify_bundle_files", "write_bundle",
]


def load_bundle(path=None, clock=None, precision: str | None = None, **corrector_overrides) -> TactileCorrector:
    """Build a TactileCorrector from a bundle folder (default: the shipped one).

    clock: monotonic seconds for stale-frame and rate checks (default time.monotonic).
    precision: 'fp32' or 'int8' estimator; None = the bundle's estimator_precision.
    corrector_overrides: CorrectorConfig fields to change, e.g. k_p=0.3.
    """
    return TactileCorrector.from_bundle(path, clock=clock, precision=precision, **corrector_overrides)
