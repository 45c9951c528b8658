"""`equitac import-gs-sdk`: a gs_sdk calibration (nnmodel.pth) -> ONNX normal reconstructor.

    equitac import-gs-sdk nnmodel.pth --background bg.png --mm-per-px 0.0634 --out R.onnx \\
        [--frames a.png b.png ...] [--figure import.png]

Torch is imported only by this command (to read the .pth). The exported
graph is checked against an independent numpy evaluation of the same
state_dict (calibration.gs_sdk_reference) on the background and every
--frames image (fails above --max-error-deg); for each frame the contact
fraction, tilt and axes are printed, and --figure writes frame / normals / mask.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np

DEFAULT_MAX_ERROR_DEG = 0.1


def register(subparsers):
    p = subparsers.add_parser("import-gs-sdk", help="import a gs_sdk calibration (nnmodel.pth) as an ONNX reconstructor",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("model", metavar="nnmodel.pth", help="gs_sdk's calibrated BGRXYMLPNet state_dict")
    p.add_argument("--background", required=True, help="no-contact frame of that sensor (PNG, as cv2 writes it)")
    p.add_argument("--mm-per-px", type=float, required=True,
                   help="pitch of the frames, mm/px (gs_sdk's `ppmm`; GelSight Mini 0.0634)")
    p.add_argument("--out", required=True, metavar="R.onnx", help="output ONNX reconstructor")
    p.add_argument("--frames", nargs="*", default=(), metavar="PNG", help="frames to check and report on")
    p.add_argument("--figure", default=None, metavar="PNG", help="write frame / normal map / mask of --frames here")
    p.add_argument("--contact-threshold", type=float, default=None,
                   help="contact-mask threshold, RGB levels (default: gs_sdk's 15)")
    p.add_argument("--sensor-preset", default=None, help="store a sensor preset (gelsight_mini, digit, ...) and "
                                                         "check it against the calibration")
    p.add_argument("--max-error-deg", type=float, default=DEFAULT_MAX_ERROR_DEG,
                   help="largest allowed difference to the independent numpy evaluation, deg")
    p.add_argument("--no-background", action="store_true", help="do not store the background in the model")
    p.set_defaults(func=run)


def read_png_bgr(path) -> np.ndarray:
    """A PNG/JPEG on disk -> (H, W, 3) uint8 BGR; InputError if unreadable."""
    import cv2

    from equitac_sdk.errors import InputError

    img = cv2.imread(str(path), cv2.IMREAD_COLOR)
    if img is None:
        raise InputError(f"{path} could not be read as an image; expected a PNG frame")
    return img


def frame_report(normal_map) -> dict:
    """Contact fraction, mean tilt (deg) and axes (deg, sensor frame) of one reconstructed frame."""
    from equitac_sdk.geometry.contact_axes import mask_axis, normal_axis

    m = normal_map.contact_mask
    tilt = np.degrees(np.arccos(np.clip(normal_map.normals[..., 2][m], -1, 1))) if m.any() else np.array([np.nan])
    n_axis, coherence = normal_axis(normal_map.normals, m)
    m_axis, elongation = mask_axis(m)
    # a stick tilts the gel across itself: its axis is the normals' axis + 90 deg
    stick = math.degrees(math.remainder(n_axis + math.pi / 2, math.pi)) if math.isfinite(n_axis) else float("nan")
    return {"contact_fraction": normal_map.contact_fraction, "tilt_mean_deg": float(np.mean(tilt)),
            "normal_axis_deg": math.degrees(n_axis), "normal_coherence": coherence, "object_axis_deg": stick,
            "mask_axis_deg": math.degrees(m_axis), "mask_elongation": elongation}


def run(args) -> int:
    from equitac_sdk.calibration.gs_sdk import import_gs_sdk, read_gs_sdk_state_dict
    from equitac_sdk.calibration.gs_sdk_reference import gs_sdk_sensor_normals
    from equitac_sdk.errors import EquitacError
    from equitac_sdk.reconstruction import ContactMaskConfig, OnnxNormalReconstructor
    from equitac_sdk.reconstruction.gradients import angular_error_deg
    from equitac_sdk.reconstruction.sensor import SENSOR_PRESETS

    try:
        bg_bgr = read_png_bgr(args.background)
        sensor = None
        if args.sensor_preset:
            if args.sensor_preset not in SENSOR_PRESETS:
                from equitac_sdk.errors import ConfigError

                raise ConfigError(f"unknown sensor preset {args.sensor_preset!r}; expected one of {sorted(SENSOR_PRESETS)}")
            sensor = SENSOR_PRESETS[args.sensor_preset]()
        contact = None if args.contact_threshold is None else ContactMaskConfig(threshold_rgb_levels=args.contact_threshold)
        out = import_gs_sdk(args.model, np.ascontiguousarray(bg_bgr[..., ::-1]), args.mm_per_px, args.out,
                            contact=contact, sensor=sensor, store_background=not args.no_background)
        rec = OnnxNormalReconstructor(out, background=np.ascontiguousarray(bg_bgr[..., ::-1]), sensor=sensor)
        print(f"wrote {out} (calibration id {rec.calibration_id}, {rec.input_hw_px[0]}x{rec.input_hw_px[1]} px, "
              f"{rec.mm_per_px} mm/px, features {rec.features}, contact threshold "
              f"{rec.contact_config.threshold_rgb_levels} levels)")
        state = read_gs_sdk_state_dict(args.model)
        full = OnnxNormalReconstructor(out, background=np.ascontiguousarray(bg_bgr[..., ::-1]),
                                       contact_config=rec.contact_config.model_copy(update={"flatten_outside": False}))
        worst = 0.0
        panels = []
        for path in [args.background, *args.frames]:
            bgr = read_png_bgr(path)
            rgb = np.ascontiguousarray(bgr[..., ::-1])
            err = angular_error_deg(full.reconstruct(rgb).normals, gs_sdk_sensor_normals(state, bgr, bg_bgr))
            worst = max(worst, float(err.max()))
            if path == args.background:
                print(f"  background: max |ONNX - numpy gs_sdk| {err.max():.2e} deg")
                continue
            nm = rec.reconstruct(rgb)
            r = frame_report(nm)
            print(f"  {Path(path).name}: max |ONNX - numpy gs_sdk| {err.max():.2e} deg (mean {err.mean():.1e}); "
                  f"contact {r['contact_fraction']:.1%}, tilt {r['tilt_mean_deg']:.1f} deg; normal axis "
                  f"{r['normal_axis_deg']:+.1f} deg (coherence {r['normal_coherence']:.2f}) -> object axis "
                  f"{r['object_axis_deg']:+.1f} deg; mask axis {r['mask_axis_deg']:+.1f} deg "
                  f"(elongation {r['mask_elongation']:.2f})")
            if args.figure:
                from equitac_sdk.live.panel import GREEN, YELLOW, tactile_panel

                axes = [(math.radians(r["normal_axis_deg"]), YELLOW, f"normal axis {r['normal_axis_deg']:+.1f}"),
                        (math.radians(r["object_axis_deg"]), GREEN, f"object axis {r['object_axis_deg']:+.1f}")]
                panels.append(tactile_panel(rgb, nm, axes=axes, lines=[Path(path).name]))
        print(f"agreement with the independent numpy evaluation: max {worst:.2e} deg "
              f"(limit {args.max_error_deg} deg)")
        if args.figure and panels:
            from equitac_sdk.calibration.figures import save_rgb_png

            print(f"wrote {save_rgb_png(args.figure, np.concatenate(panels, axis=0))}")
        if not worst <= args.max_error_deg:
            print(f"equitac import-gs-sdk: the exported graph differs from gs_sdk's own evaluation by {worst:.3g} deg "
                  f"> {args.max_error_deg} deg", file=sys.stderr)
            return 1
    except EquitacError as exc:
        print(f"equitac import-gs-sdk: {exc}", file=sys.stderr)
        return 1
    return 0
