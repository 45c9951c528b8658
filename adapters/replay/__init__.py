"""Replay of recorded tactile frames (a folder of images, a video, or an .npz of arrays) at a set rate."""
from equitac_sdk.adapters.replay.configuration_replay import ReplaySensorConfig
from equitac_sdk.adapters.replay.modeling_replay import ReplayTactileSensor, write_frame_folder
from equitac_sdk.adapters.replay.recordings import Recording, calibration_recording, calibration_recording_path

__all__ = ["ReplaySensorConfig", "ReplayTactileSensor", "write_frame_folder", "Recording",
           "calibration_recording", "calibration_recording_path"]
