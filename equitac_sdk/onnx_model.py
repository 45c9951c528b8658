"""Loading ONNX models with their SDK metadata, shared by every ONNX stage.

Every model the SDK exports carries string metadata (ONNX metadata_props):
`equitac_kind` (what stage it is), `equitac_format_version` (the metadata
layout), plus stage-specific keys (JSON-encoded values). Loading checks kind
and version before any inference, so a wrong or stale file fails loudly.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any
from pathlib import Path

import numpy as np

from equitac_sdk.errors import ModelFileError, ModelMetadataError

METADATA_FORMAT_VERSION = "1"


@dataclass(frozen=True)
class OnnxModel:
    """An onnxruntime session plus its decoded metadata (dict of JSON values)."""

    session: Any  # onnxruntime.InferenceSession (untyped)
    metadata: dict
    path: str
    input_name: str
    output_names: tuple

    def run(self, array: np.ndarray) -> list:
        return self.session.run(list(self.output_names), {self.input_name: array})


def encode_metadata(kind: str, values: dict) -> dict:
    """Metadata as ONNX wants it (str -> str), with kind and format version added."""
    meta = {k: json.dumps(v) for k, v in values.items()}
    meta["equitac_kind"] = kind
    meta["equitac_format_version"] = METADATA_FORMAT_VERSION
    return meta


def load_onnx_model(path, expected_kind: str, required_keys=(), intra_op_threads: int = 1) -> OnnxModel:
    """Open `path` with onnxruntime (CPU) and validate its SDK metadata.

    Raises ModelFileError for a missing or unreadable/corrupted file and
    ModelMetadataError for a model of another kind, another metadata version,
    or without the keys this stage needs.
    """
    import onnxruntime as ort

    p = Path(path)
    if not p.is_file():
        raise ModelFileError(f"ONNX model {p} does not exist; expected a file written by the equitac exporter")
    opts = ort.SessionOptions()
    opts.intra_op_num_threads = int(intra_op_threads)
    opts.inter_op_num_threads = 1
    opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
    try:
        session = ort.InferenceSession(str(p), sess_options=opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own untyped errors
        raise ModelFileError(f"ONNX model {p} could not be loaded ({exc.__class__.__name__}: {exc}); "
                             "expected a valid ONNX file") from exc
    raw = dict(session.get_modelmeta().custom_metadata_map)
    kind = raw.get("equitac_kind")
    if kind != expected_kind:
        raise ModelMetadataError(f"{p} is a model of kind {kind!r}; expected {expected_kind!r}")
    version = raw.get("equitac_format_version")
    if version != METADATA_FORMAT_VERSION:
        raise ModelMetadataError(
            f"{p} has metadata format version {version!r}; this SDK reads version {METADATA_FORMAT_VERSION!r}"
        )
    meta = {}
    for k, v in raw.items():
        if k in ("equitac_kind", "equitac_format_version"):
            continue
        try:
            meta[k] = json.loads(v)
        except json.JSONDecodeError as exc:
            raise ModelMetadataError(f"{p}: metadata key {k!r} is not valid JSON ({v!r})") from exc
    missing = [k for k in required_keys if k not in meta]
    if missing:
        raise ModelMetadataError(f"{p} lacks metadata keys {missing}; expected {list(required_keys)}")
    inputs = session.get_inputs()
    if len(inputs) != 1:
        raise ModelFileError(f"{p} has {len(inputs)} inputs; expected exactly one")
    return OnnxModel(session, meta, str(p), inputs[0].name, tuple(o.name for o in session.get_outputs()))
