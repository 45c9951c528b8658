"""Copies of the shipped bundle for tests that change its fp32 estimator.

The shipped bundle runs an int8 copy of its estimator, quantized from that exact file (its sha256 is in
the int8 model's metadata): a test that rewrites estimator.onnx would meet the int8 origin check first
(tests/test_quantize.py covers it). These tests are about the fp32 estimator's own checks, so their copy
drops the int8 model, as a bundle made with `make-bundle --no-int8` would be.
"""
from __future__ import annotations

import shutil
from pathlib import Path

from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest, rehash_bundle


def fp32_bundle_copy(folder) -> Path:
    """A copy of the shipped bundle at `folder` without its int8 estimator (fp32 runs)."""
    folder = Path(folder)
    shutil.copytree(DEFAULT_BUNDLE, folder)
    manifest = read_manifest(folder)[1]
    if manifest.estimator_int8_file is not None:
        (folder / manifest.estimator_int8_file).unlink()
    rehash_bundle(folder, manifest.model_copy(update={"estimator_int8_file": None, "estimator_precision": "fp32",
                                                      "quantization": None, "files": {}}))
    return folder
