"""OpenCV / UVC tactile cameras: GelSight Mini and DIGIT (and any UVC GelSight-style sensor)."""
from equitac_sdk.adapters.opencv.configuration_opencv import OpenCVSensorConfig
from equitac_sdk.adapters.opencv.modeling_opencv import OpenCVTactileSensor, process_bgr_frame

__all__ = ["OpenCVSensorConfig", "OpenCVTactileSensor", "process_bgr_frame"]
