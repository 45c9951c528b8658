"""Normal-reconstructor calibration from ball presses of known radius (training side).

    from equitac_sdk.calibration import CalibrationConfig, calibrate, load_datapack
    result = calibrate(load_datapack(path), CalibrationConfig())
    result.save_onnx("model.onnx")

Importing this package does not import torch; training (calibration.mlp) and
export (calibration.export, needs onnx) import their dependencies when called.
Nothing in equitac_sdk.reconstruction imports this package.
"""
from equitac_sdk.calibration.circles import CircleDetectionConfig, CircleFit, detect_contact_circle
from equitac_sdk.calibration.config import CalibrationConfig
from equitac_sdk.calibration.pipeline import CalibrationResult, calibrate
from equitac_sdk.calibration.presses import PressSet, load_datapack, load_press_folder, taxim_datapack_path

__all__ = ["CalibrationConfig", "CalibrationResult", "calibrate", "PressSet", "load_datapack", "load_press_folder",
           "taxim_datapack_path", "CircleDetectionConfig", "CircleFit", "detect_contact_circle"]
