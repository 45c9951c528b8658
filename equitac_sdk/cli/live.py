"""`equitac live`: watch a bundle at work on a sensor: frame, normal map, contact mask, estimated yaw, status.

    equitac live --sensor gelsight_mini:0 --bundle my_bundle                 # OpenCV window (q quits)
    equitac live --sensor replay:frames/ --bundle my_bundle --headless --out live.mp4 --max-frames 100

Every frame goes through TactileCorrector.correct() as in the robot loop, and
prints one line (every --print-every frames): status, alpha_t (the target yaw
estimated from the frame) and alpha (the correction held), in deg.
--capture-background takes the background from the sensor first (nothing
touching the gel); otherwise the bundle's background is used (or --background).
Headless mode writes a video (.mp4 / .avi) or, for a folder, a PNG sequence.
--rerun logs every frame to rerun (the [viz] extra; docs/visualise.md): the
viewer, or --save F.rrd; with --headless and no --out nothing else is drawn.
"""
from __future__ import annotations

import sys
from typing import TYPE_CHECKING, cast

if TYPE_CHECKING:
    from equitac_sdk.reconstruction import OnnxNormalReconstructor


def register(subparsers):
    p = subparsers.add_parser("live", help="live view of a bundle on a sensor (window, video or PNG sequence)",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--sensor", required=True, help="gelsight_mini:0, digit:/dev/video2, opencv:0, replay:DIR")
    p.add_argument("--bundle", default=None, help="bundle folder (default: the shipped one)")
    p.add_argument("--headless", action="store_true", help="no window: write --out instead")
    p.add_argument("--out", default=None, help="video (.mp4/.avi) or folder for a PNG sequence")
    p.add_argument("--max-frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("--seconds", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--fps", type=float, default=25.0, help="frame rate of the written video")
    p.add_argument("--rate-hz", type=float, default=None, help="replay sensor: frames per second served")
    p.add_argument("--print-every", type=int, default=1, metavar="N",
                   help="print one line (status, alpha_t and alpha in deg) for frame 0 and every N-th frame "
                        "after it (default 1: every frame; 0: none)")
    p.add_argument("--rerun", action="store_true",
                   help="also log every frame, normal map, contact, axis, alpha_t / alpha, status and timings to "
                        "rerun (the [viz] extra): the viewer, or --save F.rrd (docs/visualise.md)")
    p.add_argument("--save", default=None, metavar="F.rrd", help="with --rerun: write a recording instead of "
                                                                 "starting the viewer")
    bg = p.add_mutually_exclusive_group()
    bg.add_argument("--capture-background", type=int, default=None, metavar="N",
                    help="first capture the background as the median of N frames from the sensor")
    bg.add_argument("--background", default=None, help="no-contact PNG of this sensor to use")
    p.set_defaults(func=run)


def run(args) -> int:
    from equitac_sdk.bundle import load_bundle, read_png_rgb
    from equitac_sdk.cli.sensor_spec import open_sensor
    from equitac_sdk.errors import ConfigError, EquitacError
    from equitac_sdk.live.session import NullSink, WindowSink, run_live, sink_for

    try:
        if args.save and not args.rerun:
            raise ConfigError("--save writes a rerun recording; expected --rerun too")
        if args.headless and not args.out and not args.rerun:
            raise ConfigError("--headless needs --out (a .mp4 / .avi video or a folder for PNGs) or --rerun")
        if args.print_every < 0:
            raise ConfigError(f"--print-every {args.print_every}: expected >= 0 frames (0: no per-frame lines)")
        corrector = load_bundle(args.bundle)
        reconstructor = cast("OnnxNormalReconstructor", corrector.reconstructor)  # what a bundle always builds
        if args.background:
            reconstructor.set_background(read_png_rgb(args.background))
        sensor = open_sensor(args.sensor, args.rate_hz)
        logger = None
        if args.rerun:
            from equitac_sdk.viz.rerun_logger import RerunLogger

            logger = RerunLogger(args.save, spawn=args.save is None, application_id="equitac_live")
        sink = (sink_for(args.out, args.fps) if args.out else NullSink() if args.headless else WindowSink())
        with sensor:
            if args.capture_background:
                print(f"capturing the background ({args.capture_background} frames): do not touch the gel", flush=True)
                reconstructor.set_background(sensor.capture_background(args.capture_background))
            check = getattr(corrector.reconstructor, "background_check", None)
            if check is not None:
                print(check.message)
            name = corrector.provenance.name if corrector.provenance is not None else "bundle"
            target = args.out or ("rerun only" if args.headless else "window")
            print(f"live: {name} on {sensor.name} -> {target}" + (" + rerun" if logger and args.out else ""),
                  flush=True)
            try:
                summary = run_live(sensor, corrector, sink, max_frames=args.max_frames, duration_s=args.seconds,
                                   progress=lambda line: print(line, flush=True), print_every=args.print_every,
                                   logger=logger)
            finally:
                if logger is not None:
                    logger.close()
        print(f"live: {summary.line()}")
        if args.out:
            print(f"wrote {args.out}")
        if logger is not None:
            where = f"wrote {args.save}" if args.save else "sent to the rerun viewer"
            print(f"rerun: {logger.logged} items logged, {logger.dropped} dropped; {where}")
    except EquitacError as exc:
        print(f"equitac live: {exc}", file=sys.stderr)
        return 1
    return 0
