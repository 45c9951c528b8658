"""`equitac doctor`: what is installed, and whether the bundle (and a sensor) work here.

Prints the SDK and Python versions, the runtime packages, which extras are
installed, then loads the bundle and runs one of its stored frames through
correct() (reconstruct -> estimate -> correct), timing it. With --camera it
also opens the tactile camera (OpenCV), reads one frame and checks that its
size matches the bundle's. Sizes are printed H x W px (e.g. 240x320, the
order of frame_hw_px and of every other command). Exit status 0 when every
check run passed, else 1.
"""
from __future__ import annotations

import argparse
import platform
import sys
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import Any

RUNTIME_DISTRIBUTIONS = ("numpy", "opencv-python-headless", "pydantic", "pin", "onnxruntime")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("doctor", help="versions, installed extras, bundle and sensor checks")
    p.add_argument("--bundle", default=None, help="bundle folder to check (default: the shipped one)")
    p.add_argument("--camera", default=None,
                   help="tactile camera to check: a device index (0), a /dev/video path or a video file; "
                        "read as a GelSight Mini (OpenCVSensorConfig.gelsight_mini)")
    p.set_defaults(func=run)


def _dist_version(name: str) -> str:
    try:
        return version(name)
    except PackageNotFoundError:
        return "not installed"


def check_bundle(folder: str | None) -> tuple[bool, str, Any]:
    """(ok, one line, corrector or None): load the bundle, correct one stored frame, time it."""
    import numpy as np

    from equitac_sdk.bundle import DEFAULT_BUNDLE, load_bundle
    from equitac_sdk.chunk import ActionChunk
    from equitac_sdk.errors import EquitacError
    from equitac_sdk.tactile import TactileFrame

    path = Path(folder) if folder else DEFAULT_BUNDLE
    try:
        corrector = load_bundle(path)
    except EquitacError as exc:
        return False, f"bundle {path}: cannot load: {exc}", None
    frames_file = path / "demo_frames.npz"
    if not frames_file.is_file():
        return True, f"bundle {path}: loads (no demo_frames.npz to run a frame through)", corrector
    frame = np.load(frames_file)["frames"][0]
    chunk = ActionChunk.from_matrices(np.repeat(np.eye(4)[None], 4, axis=0))
    t0 = time.perf_counter()
    result = corrector.correct(chunk, TactileFrame(frame, time.monotonic()))
    ms = (time.perf_counter() - t0) * 1e3
    corrector.reset()
    ok = result.alpha_t_rad is not None
    est = f"alpha_t {np.degrees(result.alpha_t_rad):+.1f} deg" if result.alpha_t_rad is not None else "no estimate"
    return ok, (f"bundle {path.name}: loads; one stored frame {frame.shape[0]}x{frame.shape[1]} px (H x W) through "
                f"correct(): status {result.status.value}, {est}, {ms:.0f} ms (first call)"), corrector


def estimator_line(manifest) -> str:
    """Which estimator the bundle runs and, if it was quantized, the accuracy figures its int8 model was kept on."""
    line = f"estimator: {manifest.estimator_precision} ({manifest.estimator_file}"
    line += f", int8 {manifest.estimator_int8_file})" if manifest.estimator_int8_file else ", no int8 copy)"
    q = manifest.quantization
    return line + ("" if q is None else f"; {q.summary()}")


def check_camera(device: str, frame_hw_px: tuple[int, int] | None) -> tuple[bool, str]:
    """(ok, one line): open the camera as a GelSight Mini, read one frame, compare its size to the bundle's."""
    from equitac_sdk.adapters.opencv import OpenCVSensorConfig, OpenCVTactileSensor
    from equitac_sdk.errors import EquitacError

    dev: int | str = int(device) if device.isdigit() else device
    try:
        with OpenCVTactileSensor(OpenCVSensorConfig.gelsight_mini(dev)) as sensor:
            frame = sensor.read(timeout_s=5.0)
    except EquitacError as exc:
        return False, f"camera {device!r}: {exc}"
    hw = tuple(frame.image.shape[:2])
    if frame_hw_px is not None and hw != tuple(frame_hw_px):
        return False, (f"camera {device!r}: frame {hw[0]}x{hw[1]} px (H x W) but the bundle expects "
                       f"{frame_hw_px[0]}x{frame_hw_px[1]} px")
    return True, f"camera {device!r}: one frame {hw[0]}x{hw[1]} px (H x W) read"


def run(args: argparse.Namespace) -> int:
    from equitac_sdk import __version__
    from equitac_sdk.cli.extras import EXTRAS, extra_status

    print(f"equitac-sdk {__version__} | Python {platform.python_version()} ({sys.executable}) | "
          f"{platform.system()} {platform.machine()}")
    print("runtime: " + ", ".join(f"{d} {_dist_version(d)}" for d in RUNTIME_DISTRIBUTIONS))
    for extra, modules in extra_status().items():
        have = [m for m, ok in modules.items() if ok]
        state = "installed" if len(have) == len(modules) else ("partly installed" if have else "not installed")
        detail = ", ".join(f"{m} {'yes' if ok else 'no'}" for m, ok in modules.items())
        hint = "" if state == "installed" else f"; {EXTRAS[extra][1]}"
        print(f"extra {extra}: {state} ({detail}){hint}")
    checks_ok = True
    ok, line, corrector = check_bundle(args.bundle)
    checks_ok &= ok
    print(("ok   " if ok else "FAIL ") + line)
    if corrector is not None:
        print(estimator_line(corrector.provenance))
    if args.camera is not None:
        hw = None if corrector is None else tuple(corrector.provenance.frame_hw_px)
        ok, line = check_camera(args.camera, hw)
        checks_ok &= ok
        print(("ok   " if ok else "FAIL ") + line)
    else:
        print("sensor: not checked (pass --camera 0, a /dev/video path or a recording to read one frame)")
    return 0 if checks_ok else 1
