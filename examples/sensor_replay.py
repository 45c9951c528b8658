"""Replay recorded tactile frames like a live camera, and run the corrector on them.

    python examples/sensor_replay.py                    # the real GelSight presses that ship in taxim
    python examples/sensor_replay.py --path my_frames/  # a folder of PNGs, a video, or an .npz

The default recording is taxim's calib/gelsight/dataPack.npz (real ball
presses, stored BGR as OpenCV captured them); it is written to a folder of
PNGs and replayed from there at --rate-hz, with monotonic timestamps. Each
frame goes through TactileCorrector.correct(); the background frame is
reported as no contact, and the end of the recording (loop off) as a
SensorError. A ball is not the object the default bundle's estimator was
trained on (a key), so its unknown-object guard refuses the presses
(status unknown_object: no correction from an object it never saw).
"""
from __future__ import annotations

import argparse
import math
import tempfile
from collections import Counter
from pathlib import Path

import cv2
import numpy as np

from equitac_sdk import ActionChunk, TactileCorrector
from equitac_sdk.adapters.replay import ReplayTactileSensor, calibration_recording, write_frame_folder
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
from equitac_sdk.errors import SensorError


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--path", default=None)
    ap.add_argument("--rate-hz", type=float, default=60.0)
    ap.add_argument("--frames", type=int, default=12, help="presses to write (default recording only)")
    args = ap.parse_args(argv)
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    with tempfile.TemporaryDirectory() as tmp:
        path = args.path
        if path is None:
            rec = calibration_recording("gelsight")
            write_frame_folder(np.concatenate([rec.background_rgb[None], rec.frames_rgb[:args.frames]]), tmp)
            path = tmp
            print(f"replaying the background + {args.frames} real presses from {rec.path} (BGR -> RGB) via {Path(tmp)}")
        sensor = ReplayTactileSensor({"path": str(path), "rate_hz": args.rate_hz, "loop": False,
                                      "output_hw_px": tuple(manifest.frame_hw_px)})
        corrector = TactileCorrector.from_bundle()
        if args.path is None:  # the recording's own no-contact frame is this sensor's background
            corrector.reconstructor.set_background(
                cv2.resize(rec.background_rgb, tuple(manifest.frame_hw_px)[::-1], interpolation=cv2.INTER_AREA))
        chunk = ActionChunk.from_pos_axis_angle([[0.4, 0.0, 0.2, math.pi - 0.5, 0.0, 0.0]])
        statuses = Counter()
        stamps = []
        with sensor:
            try:
                while True:
                    frame = sensor.read(1.0)
                    stamps.append(frame.timestamp_s)
                    res = corrector.correct(chunk, frame)
                    statuses[res.status.value] += 1
                    est = "" if res.confidence is None else f", confidence {res.confidence:.2f}"
                    print(f"  frame {len(stamps) - 1:2d}: {frame.image.shape} RGB -> {res.status.value}"
                          f" (contact {0.0 if res.contact_fraction is None else res.contact_fraction:.1%}{est}),"
                          f" {res.timings_ms['total']:.1f} ms")
            except SensorError as exc:
                print(f"SensorError at the end of the recording: {exc}")
        rate = 1.0 / np.median(np.diff(stamps)) if len(stamps) > 1 else float("nan")
        print(f"{len(stamps)} frames at {rate:.1f} Hz; statuses: {dict(statuses)}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
