"""Import a gs_sdk calibration (nnmodel.pth) as an absolute-colour ONNX reconstructor.

gs_sdk's MLP sees raw colours, not colour differences (see
calibration.gs_sdk_reference for its conventions), so it is exported with
the FEATURES_ABSOLUTE contract: the graph takes [R, G, B, U, V, bgR, bgG, bgB]
(uint8 levels, U, V pixel centres in (-1, 1)), runs the MLP on the frame and on
the background side by side (grouped 1x1 convolutions), and returns unit
normals in the sensor frame:

    features (1, 8, H, W) -> Gather (frame: R,G,B,U,V | background: bgR,bgG,bgB,U,V)
      -> grouped Conv1x1 + Relu x3 -> grouped Conv1x1 (2 angles per branch)
      -> Tan -> Conv1x1 (G_frame - G_background as (G_x, -G_y, 1)) -> / ReduceL2
      -> Transpose -> normals (1, H, W, 3)

gs_sdk's input scaling ((B, G, R) / 255, x = u / W, y = v / H) is folded into
the first layer's weights. Training-side module: torch reads the state_dict
(only here, at import time), onnx builds the graph.
"""
from __future__ import annotations

import hashlib
import time
from pathlib import Path

import numpy as np

from equitac_sdk.calibration.export import INPUT_NAME, _onnx, unit_normals_model
from equitac_sdk.calibration.gs_sdk_reference import GS_SDK_LAYERS
from equitac_sdk.errors import CalibrationError, MissingDependencyError, ModelFileError
from equitac_sdk.onnx_model import encode_metadata
from equitac_sdk.reconstruction.background import background_statistics, encode_background_png
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.reconstruction.onnx_reconstructor import FEATURES_ABSOLUTE, MODEL_KIND, RECONSTRUCTOR_VERSION

#: Contact threshold (blurred RGB distance to the background, uint8 levels) of an import:
#: gs_sdk's own colour-distance threshold for its standard contact mode.
GS_SDK_CONTACT_THRESHOLD_RGB_LEVELS = 15.0


def read_gs_sdk_state_dict(path) -> dict:
    """nnmodel.pth -> {"fc1.weight": (32, 5) float64, ...}; ModelFileError unless it is a BGRXYMLPNet state_dict.

    Loaded with torch.load(weights_only=True): tensors only, no pickled code runs.
    """
    try:
        import torch
    except ImportError as exc:  # pragma: no cover
        raise MissingDependencyError("importing a gs_sdk .pth needs torch: pip install 'equitac-sdk[train]'") from exc
    p = Path(path)
    if not p.is_file():
        raise ModelFileError(f"gs_sdk model {p} does not exist; expected gs_sdk's nnmodel.pth")
    try:
        raw = torch.load(str(p), map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several untyped errors for a bad file
        raise ModelFileError(f"{p} is not a torch state_dict ({type(exc).__name__}: {exc}); expected gs_sdk's "
                             "nnmodel.pth") from exc
    if not isinstance(raw, dict):
        raise ModelFileError(f"{p} holds a {type(raw).__name__}; expected a state_dict of BGRXYMLPNet")
    state = {k: v.detach().double().numpy().copy() for k, v in raw.items() if hasattr(v, "detach")}
    check_gs_sdk_state(state, str(p))
    return state


def check_gs_sdk_state(state: dict, name: str = "state_dict") -> None:
    """ModelFileError unless state has fc1 (h, 5) ... fc4 (2, h) with matching biases."""
    expected_in = 5
    for k, layer in enumerate(GS_SDK_LAYERS):
        w, b = state.get(f"{layer}.weight"), state.get(f"{layer}.bias")
        if w is None or b is None:
            raise ModelFileError(f"{name} lacks {layer}.weight / {layer}.bias; expected gs_sdk's BGRXYMLPNet "
                                 f"({', '.join(GS_SDK_LAYERS)})")
        if w.ndim != 2 or w.shape[1] != expected_in or b.shape != (w.shape[0],):
            raise ModelFileError(f"{name}: {layer} is {w.shape} / {b.shape}; expected ({'h'}, {expected_in}) weights")
        expected_in = w.shape[0]
    if expected_in != 2:
        raise ModelFileError(f"{name}: fc4 has {expected_in} outputs; expected 2 gradient angles")
    if not all(np.all(np.isfinite(v)) for v in state.values()):
        raise ModelFileError(f"{name} holds NaN/Inf weights; expected a trained calibration")


def fold_gs_sdk_input(weight: np.ndarray, bias: np.ndarray, input_hw_px) -> tuple[np.ndarray, np.ndarray]:
    """First layer on gs_sdk inputs -> the same layer on SDK inputs [R, G, B, U, V] (uint8 levels, (-1, 1)).

    gs_sdk input = M @ sdk + c with B/255, G/255, R/255 from the colours and
    x = u / W = (U + 1) / 2 - 0.5 / W (U is the pixel *centre*, u its index),
    y likewise; W, H are the calibration's size, so at a coarser output the
    area-averaged pixel keeps the mean x of the pixels it covers.
    Returns (weight (h, 5), bias (h,)) float64.
    """
    h, w = (int(v) for v in input_hw_px)
    m = np.zeros((5, 5))
    m[0, 2] = m[1, 1] = m[2, 0] = 1.0 / 255.0  # (B, G, R) / 255 from (R, G, B)
    m[3, 3] = m[4, 4] = 0.5
    c = np.array([0.0, 0.0, 0.0, 0.5 - 0.5 / w, 0.5 - 0.5 / h])
    wt = np.asarray(weight, np.float64)
    return wt @ m, np.asarray(bias, np.float64) + wt @ c


def build_absolute_reconstructor_graph(state: dict, input_hw_px, metadata: dict | None = None):
    """onnx.ModelProto of the FEATURES_ABSOLUTE graph (module docstring) for a gs_sdk state_dict."""
    _onnx()
    from onnx import helper, numpy_helper

    layers = [(state[f"{n}.weight"], state[f"{n}.bias"]) for n in GS_SDK_LAYERS]
    layers[0] = fold_gs_sdk_input(*layers[0], input_hw_px)
    inits = [numpy_helper.from_array(np.array([0, 1, 2, 3, 4, 5, 6, 7, 3, 4], np.int64), "branch_channels")]
    nodes = [helper.make_node("Gather", [INPUT_NAME, "branch_channels"], ["branches"], axis=1)]
    prev = "branches"
    for k, (w, b) in enumerate(layers):
        w2 = np.concatenate([w, w]).astype(np.float32)  # group 0: frame, group 1: background
        inits += [numpy_helper.from_array(w2.reshape(w2.shape[0], w2.shape[1], 1, 1), f"w{k}"),
                  numpy_helper.from_array(np.concatenate([b, b]).astype(np.float32), f"b{k}")]
        nodes.append(helper.make_node("Conv", [prev, f"w{k}", f"b{k}"], [f"conv{k}"], kernel_shape=[1, 1], group=2))
        prev = f"conv{k}"
        if k < len(layers) - 1:
            nodes.append(helper.make_node("Relu", [prev], [f"relu{k}"]))
            prev = f"relu{k}"
    # angles (frame ax, ay, background ax, ay) -> tan -> (G_x, -G_y, 1), G = G_frame - G_background
    head = np.array([[1, 0, -1, 0], [0, -1, 0, 1], [0, 0, 0, 0]], np.float32).reshape(3, 4, 1, 1)
    inits += [numpy_helper.from_array(head, "w_head"), numpy_helper.from_array(np.array([0, 0, 1], np.float32),
                                                                               "b_head")]
    nodes += [
        helper.make_node("Tan", [prev], ["slopes"]),
        helper.make_node("Conv", ["slopes", "w_head", "b_head"], ["unnormalised"], kernel_shape=[1, 1]),
    ]
    return unit_normals_model(nodes, inits, "unnormalised", 8, "equitac_gs_sdk_reconstructor",
                              "equitac_sdk.calibration.gs_sdk", metadata)


def import_gs_sdk(pth_path, background_rgb: np.ndarray, mm_per_px: float, out_path, *,
                  contact: ContactMaskConfig | None = None, sensor=None, store_background: bool = True) -> Path:
    """Write an ONNX reconstructor for gs_sdk's nnmodel.pth; returns the path.

    background_rgb: (H, W, 3) uint8 RGB no-contact frame of the sensor the model
    was calibrated on; it fixes input_hw_px (the calibration size) and is stored
    in the model (and its statistics, for the background guard).
    mm_per_px: pixel pitch at that size (gs_sdk's "ppmm" key is mm per px: 0.0634 for a Mini).
    sensor: optional SensorModel stored in the metadata.
    """
    from equitac_sdk.tactile import check_rgb_image

    bg = check_rgb_image(background_rgb, name="background")
    if not 0 < float(mm_per_px) < 10:
        raise CalibrationError(f"mm_per_px is {mm_per_px}; expected a pitch in (0, 10) mm/px (Mini: 0.0634)")
    state = read_gs_sdk_state_dict(pth_path)
    digest = hashlib.sha256(Path(pth_path).read_bytes()).hexdigest()
    contact = contact or ContactMaskConfig(threshold_rgb_levels=GS_SDK_CONTACT_THRESHOLD_RGB_LEVELS)
    hw = [int(bg.shape[0]), int(bg.shape[1])]
    values = {
        "reconstructor_version": RECONSTRUCTOR_VERSION,
        "features": FEATURES_ABSOLUTE,
        "input_hw_px": hw,
        "mm_per_px": float(mm_per_px),
        "colour_order": "RGB",
        "calibration_id": "gs_sdk-" + digest[:12],
        "contact_mask": contact.model_dump(),
        "background_stats": background_statistics(bg),
        "calibration": {
            "source": "gs_sdk",
            "file": Path(pth_path).name,
            "sha256": digest,
            "imported": time.strftime("%Y-%m-%d"),
            "gradient_convention": "gs_sdk G = tan(out(frame)) - tan(out(bg)), a press is a dent; SDK normal "
                                   "(G_x, -G_y, 1)/|.| (sensor frame, y up, press = cap)",
            "input_folding": "(B, G, R)/255, x = u/W, y = v/H folded into fc1",
        },
    }
    if sensor is not None:
        values["sensor"] = sensor.model_dump(mode="json")
    if store_background:
        values["background_png"] = encode_background_png(bg)
        values["background_hw_px"] = hw
    model = build_absolute_reconstructor_graph(state, hw, encode_metadata(MODEL_KIND, values))
    p = Path(out_path)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_bytes(model.SerializeToString())
    return p
