"""Normal map -> target in-hand yaw, run with onnxruntime."""
