"""`equitac capture`: a no-contact background, or canonical frames, from a tactile sensor to PNG.

    equitac capture --sensor gelsight_mini:0 --background --out frames/background.png
    equitac capture --sensor gelsight_mini:0 --frames frames/ --count 5            # Enter before each frame
    equitac capture --sensor gelsight_mini:0 --frames frames/ --count 5 --interval-s 2

The background is the per-pixel median of --average frames (nothing touching
the gel; a median, not a mean, so a glitch in a few frames does not blur it),
and the command says so; frames are single frames taken on a key press (Enter)
or every --interval-s seconds, with a progress line each. PNGs are written as OpenCV
writes them (BGR on disk), the layout `equitac train-estimator --frames` reads
(its background.png beside the frames). `--sensor replay:DIR` replays recorded
frames instead of a camera.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path


def register(subparsers):
    p = subparsers.add_parser("capture", help="capture a background or canonical frames from a sensor (PNG)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--sensor", required=True, help="gelsight_mini:0, digit:/dev/video2, opencv:0, replay:DIR")
    mode = p.add_mutually_exclusive_group(required=True)
    mode.add_argument("--background", action="store_true", help="capture the no-contact background")
    mode.add_argument("--frames", metavar="DIR", help="capture canonical frames into DIR")
    p.add_argument("--out", default=None, help="background PNG path (default: background.png)")
    p.add_argument("--count", type=int, default=5, help="frames to capture with --frames")
    p.add_argument("--average", type=int, default=10, metavar="N",
                   help="frames to combine into the background: their per-pixel median (not the mean)")
    p.add_argument("--interval-s", type=float, default=None,
                   help="take a frame every this many seconds (default: wait for Enter before each)")
    p.add_argument("--prefix", default="frame", help="file name prefix of captured frames")
    p.add_argument("--rate-hz", type=float, default=None, help="replay sensor: frames per second served")
    p.add_argument("--warmup", type=int, default=3, help="frames to discard first (camera exposure settling)")
    p.set_defaults(func=run)


def _write_png(path: Path, rgb) -> Path:
    from equitac_sdk.calibration.figures import save_rgb_png

    return save_rgb_png(path, rgb)


def run(args) -> int:
    from equitac_sdk.cli.sensor_spec import open_sensor
    from equitac_sdk.errors import ConfigError, EquitacError

    try:
        if args.count < 1 or args.average < 1:
            raise ConfigError(f"--count {args.count} / --average {args.average}: expected >= 1")
        if args.interval_s is not None and args.interval_s < 0:
            raise ConfigError(f"--interval-s {args.interval_s}: expected >= 0 s")
        sensor = open_sensor(args.sensor, args.rate_hz)
        with sensor:
            for _ in range(args.warmup):
                sensor.read()
            if args.background:
                out = Path(args.out or "background.png")
                if out.is_dir() or out.suffix.lower() != ".png":
                    if out.suffix:
                        raise ConfigError(f"--out {out} is not a .png file; expected e.g. frames/background.png")
                    out = out / "background.png"  # a folder: the background goes inside it
                print(f"capturing the background from {sensor.name}: {args.average} frames (--average), combined "
                      "as their per-pixel median (not the mean); do not touch the gel", flush=True)
                bg = sensor.capture_background(args.average)
                print(f"wrote {_write_png(out, bg)} ({bg.shape[0]}x{bg.shape[1]} px, per-pixel median of "
                      f"{args.average} frames)")
                return 0
            folder = Path(args.frames)
            folder.mkdir(parents=True, exist_ok=True)
            for i in range(args.count):
                if args.interval_s is None:
                    print(f"[{i + 1}/{args.count}] press the object on the gel, then Enter ...", end="", flush=True)
                    if sys.stdin.readline() == "":
                        raise ConfigError("stdin closed before all frames were taken; use --interval-s for "
                                          "timed capture")
                elif i > 0:
                    time.sleep(args.interval_s)
                frame = sensor.read()
                path = _write_png(folder / f"{args.prefix}_{i:03d}.png", frame.image)
                print(f"[{i + 1}/{args.count}] wrote {path}", flush=True)
    except EquitacError as exc:
        print(f"equitac capture: {exc}", file=sys.stderr)
        return 1
    return 0
