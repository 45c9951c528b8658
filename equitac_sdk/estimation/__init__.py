"""Normal map -> target in-hand yaw, run with onnxruntime (numpy, OpenCV, onnxruntime only)."""
from equitac_sdk.estimation.onnx_estimator import YAW_ESTIMATOR_KIND, OnnxYawEstimator, decode_estimate
from equitac_sdk.estimation.preprocess import normals_to_input, rgb_to_input, square_normals

__all__ = ["OnnxYawEstimator", "YAW_ESTIMATOR_KIND", "decode_estimate", "normals_to_input", "rgb_to_input",
           "square_normals"]
