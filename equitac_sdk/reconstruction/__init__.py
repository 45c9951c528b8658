"""Tactile RGB -> surface normal map, run with onnxruntime (no torch).

OnnxNormalReconstructor runs a calibration exported by `equitac calibrate`;
default_reconstructor_path() is the shipped GelSight calibration. Normals are
in the sensor frame: x along +W, y UP, z out of the gel towards the camera.
"""
from equitac_sdk.reconstruction.contact import ContactMaskConfig
from equitac_sdk.reconstruction.onnx_reconstructor import OnnxNormalReconstructor, default_reconstructor_path
from equitac_sdk.reconstruction.sensor import CropPx, SensorModel

__all__ = ["OnnxNormalReconstructor", "default_reconstructor_path", "ContactMaskConfig", "SensorModel", "CropPx"]
