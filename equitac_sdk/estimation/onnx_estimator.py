"""OnnxYawEstimator: the runtime yaw estimator (onnxruntime, no torch, no escnn).

Loads an ONNX file written by equitac_sdk.training.export_estimator, checks its
metadata against the graph, preprocesses a NormalMap exactly as training did
(estimation.preprocess) and decodes the double-angle output:

    alpha_t = wrap_to_half_pi(-atan2(v_y, v_x) / 2)   in [-pi/2, pi/2), sensor frame
    confidence = min(|v|, 1)

Why the norm is a confidence: training regresses unit vectors, so geometry like
the training object gives |v| ~ 1; under the C8 equivariance a field with no
orientation (a flat gel, any field invariant under a 90 deg turn) gives v = 0
exactly (v = R(180 deg) v = -v), and ambiguous or unseen geometry averages to a
shorter vector. The norm can exceed 1 slightly, hence the clip.
"""
from __future__ import annotations

import numpy as np

from equitac_sdk.correction.protocols import YawEstimate
from equitac_sdk.errors import (ConfigError, FrameDtypeError, FrameShapeError, ModelMetadataError,
                                NonFiniteError)
from equitac_sdk.estimation.preprocess import normal_map_to_input, rgb_to_input
from equitac_sdk.geometry.so2 import decode_double_angle
from equitac_sdk.onnx_model import load_onnx_model
from equitac_sdk.tactile import NormalMap

YAW_ESTIMATOR_KIND = "yaw_estimator"
REQUIRED_METADATA = ("preset", "group_order", "input_px", "input_kind", "variant", "sdk_version")
INPUT_KINDS = ("normals", "rgb")


def decode_estimate(vector) -> YawEstimate:
    """(2,) raw double-angle vector -> YawEstimate (alpha_t in rad, confidence = min(norm, 1))."""
    v = np.asarray(vector, dtype=np.float64).reshape(2)
    return YawEstimate(double_angle=v, alpha_t_rad=float(decode_double_angle(v)),
                       confidence=min(float(np.linalg.norm(v)), 1.0))


class OnnxYawEstimator:
    """Normal map -> target in-hand yaw with an exported C8 estimator.

    model_path: .onnx written by `equitac train-estimator`.
    intra_op_threads: onnxruntime threads (1: predictable latency beside the control loop).
    Raises ModelFileError / ModelMetadataError for a missing, corrupted or mismatched model.
    """

    def __init__(self, model_path, intra_op_threads: int = 1):
        self._model = load_onnx_model(model_path, YAW_ESTIMATOR_KIND, REQUIRED_METADATA, intra_op_threads)
        meta = self._model.metadata
        path = self._model.path
        input_px = meta["input_px"]
        if not isinstance(input_px, int) or input_px <= 0:
            raise ModelMetadataError(f"{path}: input_px is {input_px!r}; expected a positive int")
        if meta["input_kind"] not in INPUT_KINDS:
            raise ModelMetadataError(f"{path}: input_kind is {meta['input_kind']!r}; expected one of {INPUT_KINDS}")
        shape = list(self._model.session.get_inputs()[0].shape)
        if len(shape) != 4 or shape[1:] != [3, input_px, input_px]:
            raise ModelMetadataError(f"{path}: graph input shape {shape} does not match metadata input_px {input_px}; "
                                     f"expected [batch, 3, {input_px}, {input_px}]")
        out_shape = list(self._model.session.get_outputs()[0].shape)
        if len(self._model.output_names) != 1 or len(out_shape) != 2 or out_shape[1] != 2:
            raise ModelMetadataError(f"{path}: outputs {self._model.output_names} {out_shape}; "
                                     "expected one (batch, 2) double-angle output")
        self._input_px = input_px

    @property
    def metadata(self) -> dict:
        """Decoded metadata (a copy)."""
        return dict(self._model.metadata)

    @property
    def input_px(self) -> int:
        """Side S of the square network input, px."""
        return self._input_px

    @property
    def precision(self) -> str:
        """'int8' for a quantized copy (training.quantize_estimator), else 'fp32'."""
        return str(self._model.metadata.get("precision", "fp32"))

    @property
    def input_kind(self) -> str:
        """'normals' (the estimator) or 'rgb' (the ablation model)."""
        return self._model.metadata["input_kind"]

    def estimate_array(self, x: np.ndarray) -> np.ndarray:
        """Run the network on preprocessed inputs.

        x: (B, 3, S, S) float32, S = input_px, channels as estimation.preprocess writes them.
        Returns (B, 2) float32 raw double-angle vectors.
        """
        if not isinstance(x, np.ndarray):
            raise FrameDtypeError(f"input is a {type(x).__name__}; expected a numpy.ndarray (B, 3, S, S) float32")
        s = self._input_px
        if x.ndim != 4 or x.shape[1:] != (3, s, s) or x.shape[0] < 1:
            raise FrameShapeError(f"input has shape {x.shape}; expected (B, 3, {s}, {s}) with B >= 1")
        if x.dtype != np.float32:
            raise FrameDtypeError(f"input has dtype {x.dtype}; expected float32")
        if not np.all(np.isfinite(x)):
            raise NonFiniteError("input contains NaN or Inf; expected finite values")
        return self._model.run(np.ascontiguousarray(x))[0]

    def estimate(self, normal_map: NormalMap) -> YawEstimate:
        """NormalMap (any H, W; sensor frame, y up) -> YawEstimate. The YawEstimator protocol."""
        if self.input_kind != "normals":
            raise ConfigError(f"{self._model.path} takes {self.input_kind!r} input; expected a normals model "
                              "for estimate() (use estimate_rgb for the rgb ablation)")
        if not isinstance(normal_map, NormalMap):
            raise FrameDtypeError(f"estimate() got a {type(normal_map).__name__}; expected an equitac_sdk NormalMap")
        x = normal_map_to_input(normal_map, self._input_px)[None]
        return decode_estimate(self.estimate_array(x)[0])

    def estimate_batch(self, normal_maps) -> list[YawEstimate]:
        """Several NormalMaps (one per robot or sensor, any sizes) -> their YawEstimates, in one session call.

        The many-robots path: one onnxruntime run over a (B, 3, S, S) batch.
        For the small fast preset on a CPU it is no cheaper per frame than B
        single calls (`equitac bench batch` measures it; docs/performance.md).
        Each estimate equals estimate(map) of that map alone.
        """
        maps = list(normal_maps)
        if not maps:
            raise FrameShapeError("estimate_batch got no normal maps; expected at least one NormalMap")
        if self.input_kind != "normals":
            raise ConfigError(f"{self._model.path} takes {self.input_kind!r} input; expected a normals model "
                              "for estimate_batch()")
        for i, m in enumerate(maps):
            if not isinstance(m, NormalMap):
                raise FrameDtypeError(f"estimate_batch item {i} is a {type(m).__name__}; expected a NormalMap")
        x = np.empty((len(maps), 3, self._input_px, self._input_px), dtype=np.float32)
        for i, m in enumerate(maps):
            x[i] = normal_map_to_input(m, self._input_px)
        return [decode_estimate(v) for v in self.estimate_array(x)]

    def estimate_rgb(self, image: np.ndarray) -> YawEstimate:
        """(H, W, 3) uint8 RGB tactile frame -> YawEstimate, for models with input_kind 'rgb' (ablation)."""
        if self.input_kind != "rgb":
            raise ConfigError(f"{self._model.path} takes {self.input_kind!r} input; expected an rgb model "
                              "for estimate_rgb() (use estimate for normal maps)")
        return decode_estimate(self.estimate_array(rgb_to_input(image, self._input_px)[None])[0])
