"""Export a trained estimator to ONNX with the SDK's metadata.

escnn modules -> plain torch (`model.export()`: R2Conv -> Conv2d with the expanded
filters, InnerBatchNorm -> BatchNorm, PointwiseMaxPool2D -> MaxPool2d), then the
TorchScript-based torch.onnx exporter (dynamo=False: the dynamo exporter of torch
2.13 needs onnxscript, which this offline environment does not have and the
graph does not need). Batch axis dynamic, input (B, 3, S, S) float32, output
(B, 2) float32 raw double-angle vector.

Metadata (onnx_model.encode_metadata, kind "yaw_estimator"): preset, group_order,
input_px, input_kind, channels, variant, augment, widths, kernel_px,
head_kernel_px, training_object, sdk_version, created (UTC ISO 8601), output;
and, when given, trained_on_hw_px and what `equitac train-estimator` / `make-bundle`
add: canonical_frames ([{"name", "sha256"}] of the frames given, which a bundle's
canonical frames must match), holdout_frames (names kept out of training) and
check (what the self-check measured, its error and limit).
"""
from __future__ import annotations

import datetime as _dt
import io
import warnings
from pathlib import Path
from typing import Any, cast

import torch

from equitac_sdk import __version__ as SDK_VERSION
from equitac_sdk.errors import ConfigError
from equitac_sdk.estimation.onnx_estimator import YAW_ESTIMATOR_KIND
from equitac_sdk.estimation.preprocess import NORMAL_CHANNELS, RGB_CHANNELS
from equitac_sdk.onnx_model import encode_metadata
from equitac_sdk.training.estimator_config import EstimatorTrainConfig

INPUT_NAME = "input"
OUTPUT_NAME = "double_angle"
OPSET = 17


#: Keys the exporter itself writes; `extra` metadata may not replace them.
RESERVED_KEYS = ("preset", "group_order", "input_px", "input_kind", "channels", "variant", "augment", "widths",
                 "kernel_px", "head_kernel_px", "training_object", "sdk_version", "created", "output",
                 "trained_on_hw_px")


def estimator_metadata(config: EstimatorTrainConfig, training_object: str | None = None,
                       trained_on_hw_px: tuple[int, int] | None = None, extra: dict | None = None) -> dict:
    """The JSON-able metadata values of a model trained with `config`.

    trained_on_hw_px: (H, W) px of the normal maps (or frames) it was trained
    on; a bundle must reconstruct at exactly that size (bundle.load_bundle checks).
    extra: more JSON-able keys (canonical_frames, holdout_frames, check); not the reserved ones.
    """
    arch = config.arch
    clash = sorted(set(extra or {}) & set(RESERVED_KEYS))
    if clash:
        raise ConfigError(f"extra metadata keys {clash} are the exporter's own; expected other names")
    extra = {**(extra or {}), **({} if trained_on_hw_px is None else
                                 {"trained_on_hw_px": [int(v) for v in trained_on_hw_px]})}
    return {**extra,
        "preset": config.preset if config.architecture is None else "custom",
        "group_order": arch.group_order,
        "input_px": arch.input_px,
        "input_kind": config.input_kind,
        "channels": list(NORMAL_CHANNELS if config.input_kind == "normals" else RGB_CHANNELS),
        "variant": config.variant,
        "augment": config.augment,
        "widths": list(arch.widths),
        "kernel_px": list(arch.kernel_px),
        "head_kernel_px": arch.head_kernel_px,
        "training_object": training_object if training_object is not None else config.training_object,
        "sdk_version": SDK_VERSION,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "output": "double_angle (cos -2 alpha_t, sin -2 alpha_t), raw; norm = confidence",
    }


def export_estimator_onnx(model: torch.nn.Module, path, config: EstimatorTrainConfig,
                          training_object: str | None = None, trained_on_hw_px: tuple[int, int] | None = None,
                          extra_metadata: dict | None = None) -> Path:
    """Write `model` (EquivariantYawNet or PlainYawNet) as ONNX to `path`; returns the path.

    trained_on_hw_px: (H, W) of the training normal maps, stored in the metadata (see estimator_metadata).
    extra_metadata: more keys for the metadata (estimator_metadata's `extra`).
    The model is switched to eval mode (batch norm frozen). Parent folders are created.
    """
    import onnx

    arch = config.arch
    if getattr(model, "arch", None) != arch:
        raise ConfigError(f"model architecture {getattr(model, 'arch', None)} does not match the config's {arch}; "
                          "expected the config the model was trained with")
    model.eval()
    plain = cast(Any, model).export()  # the escnn network's export to plain torch modules
    dummy = torch.zeros(1, 3, arch.input_px, arch.input_px, dtype=torch.float32)
    buf = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        torch.onnx.export(plain, (dummy,), cast(Any, buf), dynamo=False, input_names=[INPUT_NAME], output_names=[OUTPUT_NAME],
                          dynamic_axes={INPUT_NAME: {0: "batch"}, OUTPUT_NAME: {0: "batch"}}, opset_version=OPSET)
    proto = onnx.load_from_string(buf.getvalue())
    for key, value in encode_metadata(YAW_ESTIMATOR_KIND, estimator_metadata(config, training_object, trained_on_hw_px,
                                                                        extra_metadata)).items():
        entry = proto.metadata_props.add()
        entry.key, entry.value = key, value
    onnx.checker.check_model(proto)
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    onnx.save(proto, str(out))
    return out
