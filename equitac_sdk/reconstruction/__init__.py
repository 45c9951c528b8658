"""Tactile RGB -> surface normal map, run with onnxruntime."""
