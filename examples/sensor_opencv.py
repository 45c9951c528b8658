"""Read a GelSight Mini or DIGIT through OpenCV (UVC) as timestamped RGB TactileFrames.

    python examples/sensor_opencv.py --device 0 --preset gelsight_mini   # a GelSight Mini on /dev/video0
    python examples/sensor_opencv.py --device /dev/video2 --preset digit  # a DIGIT
    python examples/sensor_opencv.py                                      # no camera here: see below

Without --device (as on a machine with no camera) the script writes the real
GelSight presses that ship in taxim (calib/gelsight/dataPack.npz) into a
lossless FFV1 video and opens that file with the same OpenCV adapter: the
frames go through cv2.VideoCapture, the crop / resize and BGR -> RGB exactly
as a live camera's would, and the end of the file is reported as a
disconnect (SensorError), never as a repeated old frame.
"""
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from equitac_sdk.adapters import make_sensor
from equitac_sdk.adapters.replay import calibration_recording
from equitac_sdk.errors import SensorError


def recorded_video(folder: Path, n_frames: int) -> Path:
    """An FFV1 video of the background plus real presses (BGR on disk, like a camera's)."""
    rec = calibration_recording("gelsight")
    path = folder / "gelsight_presses.avi"
    h, w = rec.background_rgb.shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 30, (w, h))
    rng = np.random.default_rng(0)
    for _ in range(5):  # a few background frames (with sensor noise) for capture_background()
        noisy = np.clip(rec.background_rgb.astype(int) + rng.integers(-2, 3, rec.background_rgb.shape), 0, 255)
        writer.write(cv2.cvtColor(noisy.astype(np.uint8), cv2.COLOR_RGB2BGR))
    for img in rec.frames_rgb[:n_frames]:
        writer.write(cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
    writer.release()
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default=None, help="camera index, /dev/videoN, or a video file")
    ap.add_argument("--preset", choices=["gelsight_mini", "digit", "opencv"], default="gelsight_mini")
    ap.add_argument("--frames", type=int, default=20)
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        device = args.device
        if device is None:
            device = str(recorded_video(Path(tmp), args.frames))
            print(f"no --device: replaying real GelSight presses through cv2.VideoCapture from {device}")
        elif device.isdigit():
            device = int(device)
        sensor = make_sensor(args.preset, device=device, stall_timeout_s=2.0)
        print(f"{sensor.name}: preset {args.preset}, crop {sensor.config.crop_border_fraction:.3f} of each border, "
              f"output {sensor.config.output_hw_px or 'as captured'}")
        with sensor:
            bg = sensor.capture_background(5)
            print(f"background: {bg.shape} {bg.dtype}, mean RGB {np.round(bg.reshape(-1, 3).mean(0), 1)}")
            stamps = []
            try:
                for k in range(args.frames):
                    f = sensor.read()
                    stamps.append(f.timestamp_s)
                    diff = np.abs(f.image.astype(int) - bg).mean()
                    if k < 5 or k == args.frames - 1:
                        print(f"  frame {k}: {f.image.shape} {f.image.dtype} RGB, t = {f.timestamp_s:.4f} s "
                              f"(monotonic), mean |frame - background| = {diff:.2f}")
                f = sensor.read()
                print(f"  frame {args.frames}: more than asked for")
            except SensorError as exc:
                print(f"SensorError (as expected at the end of a recording): {exc}")
            if len(stamps) > 1:
                print(f"{len(stamps)} frames at {1.0 / np.median(np.diff(stamps)):.1f} Hz, "
                      f"dropped by a slow consumer: {sensor.frames_dropped}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
