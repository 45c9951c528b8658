"""Export the trained gradient MLP as an ONNX graph of 1x1 convolutions.

The graph is built from the MLP's weights with onnx.helper (no tracing): every
Linear becomes a 1x1 Conv over an NCHW frame, so onnxruntime runs the MLP on
all pixels as a few GEMMs with fused ReLUs. The last layer is rewritten to give
(-gx, gy, 1) directly, and a ReduceL2 + Div turns it into unit normals in the
SDK's sensor frame (y up); nothing else happens per pixel at runtime.

    features (1, 5, H, W) float32  [dR, dG, dB in uint8 levels, U, V]
      -> Conv1x1 + Relu (x hidden layers) -> Conv1x1 (3 ch: -gx, gy, 1)
      -> / ReduceL2 over channels -> Transpose -> normals (1, H, W, 3) float32

Training-only module (needs the `onnx` package).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from equitac_sdk.errors import MissingDependencyError
from equitac_sdk.onnx_model import encode_metadata

ONNX_OPSET = 17
INPUT_NAME = "features"
OUTPUT_NAME = "normals"


def _onnx():
    try:
        import onnx
    except ImportError as exc:  # pragma: no cover
        raise MissingDependencyError("ONNX export needs onnx: pip install 'equitac-sdk[train]'") from exc
    return onnx


def normal_head(weight: np.ndarray, bias: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Last layer (2, k) -> (3, k) giving (-gx, gy, 1): the image->sensor frame flip folded into weights."""
    w = np.zeros((3, weight.shape[1]), dtype=np.float64)
    b = np.array([-bias[0], bias[1], 1.0], dtype=np.float64)
    w[0], w[1] = -weight[0], weight[1]
    return w, b


def build_reconstructor_graph(layers, metadata: dict | None = None):
    """onnx.ModelProto for the MLP given as [(weight (out, in), bias (out,))], last layer 2 outputs."""
    _onnx()
    from onnx import helper, numpy_helper

    *hidden, last = layers
    convs = list(hidden) + [normal_head(*last)]
    nodes, inits = [], []
    prev = INPUT_NAME
    for k, (w, b) in enumerate(convs):
        w = np.asarray(w, np.float32)
        inits += [numpy_helper.from_array(w.reshape(w.shape[0], w.shape[1], 1, 1), f"w{k}"),
                  numpy_helper.from_array(np.asarray(b, np.float32), f"b{k}")]
        nodes.append(helper.make_node("Conv", [prev, f"w{k}", f"b{k}"], [f"conv{k}"], kernel_shape=[1, 1]))
        prev = f"conv{k}"
        if k < len(convs) - 1:
            nodes.append(helper.make_node("Relu", [prev], [f"relu{k}"]))
            prev = f"relu{k}"
    n_inputs = int(np.asarray(layers[0][0]).shape[1])  # 5 (difference) or 8 (absolute) feature channels
    return unit_normals_model(nodes, inits, prev, n_inputs, "equitac_normal_reconstructor", "equitac_sdk.calibration",
                              metadata)


def unit_normals_model(nodes: list, inits: list, unnormalised: str, input_channels: int, graph_name: str,
                       producer: str, metadata: dict | None = None):
    """The checked onnx.ModelProto of a reconstructor graph whose `unnormalised` output is (1, 3, h, w).

    Appends the tail every reconstructor graph shares: normalise to unit
    length, (1, 3, h, w) -> (1, h, w, 3) normals; input (1, input_channels,
    height, width) float32; metadata as ONNX metadata_props.
    """
    onnx = _onnx()
    from onnx import TensorProto, helper

    nodes = nodes + [
        helper.make_node("ReduceL2", [unnormalised], ["norm"], axes=[1], keepdims=1),
        helper.make_node("Div", [unnormalised, "norm"], ["normals_nchw"]),
        helper.make_node("Transpose", ["normals_nchw"], [OUTPUT_NAME], perm=[0, 2, 3, 1]),
    ]
    graph = helper.make_graph(
        nodes, graph_name,
        [helper.make_tensor_value_info(INPUT_NAME, TensorProto.FLOAT, [1, input_channels, "height", "width"])],
        [helper.make_tensor_value_info(OUTPUT_NAME, TensorProto.FLOAT, [1, "height", "width", 3])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", ONNX_OPSET)], producer_name=producer)
    model.ir_version = 8  # readable by onnxruntime >= 1.14
    for k, v in (metadata or {}).items():
        entry = model.metadata_props.add()
        entry.key, entry.value = k, v
    onnx.checker.check_model(model)
    return model


def write_reconstructor_onnx(path, layers, kind: str, metadata_values: dict) -> Path:
    """Write the graph with SDK metadata (encode_metadata(kind, values)) to path; returns the path."""
    model = build_reconstructor_graph(layers, encode_metadata(kind, metadata_values))
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(model.SerializeToString())
    return p
