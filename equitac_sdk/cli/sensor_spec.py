"""`--sensor NAME[:ARG]` on the command line -> a sensor adapter (equitac_sdk.adapters.factory).

    opencv:0             UVC camera 0, frames as delivered
    gelsight_mini:0      UVC camera 0 with the GelSight Mini preset (crop, 240x320)
    digit:/dev/video2    DIGIT preset
    replay:FOLDER        recorded frames (a folder of PNGs, a video, an .npz) served like a camera

The replay sensor stands in for the camera in tests and in docs/gelsight_mini.md.
"""
from __future__ import annotations

from equitac_sdk.errors import ConfigError

CAMERA_SENSORS = ("opencv", "gelsight_mini", "digit")


def parse_sensor_spec(spec: str) -> tuple[str, dict]:
    """"name:arg" -> (factory name, config fields); ConfigError for an unknown name or a missing argument."""
    name, _, arg = str(spec).partition(":")
    if name in CAMERA_SENSORS:
        device = arg or "0"
        return name, {"device": int(device) if device.isdigit() else device}
    if name == "replay":
        if not arg:
            raise ConfigError("--sensor replay needs a path: replay:FOLDER (or a video / .npz file)")
        return "replay", {"path": arg}
    raise ConfigError(f"--sensor {spec!r}: expected one of {[*CAMERA_SENSORS, 'replay']} followed by ':device' "
                      "or ':path', e.g. gelsight_mini:0 or replay:frames/")


def open_sensor(spec: str, rate_hz: float | None = None):
    """Build the sensor of a spec (not started). rate_hz applies to replay (frames per second served)."""
    from equitac_sdk.adapters.factory import make_sensor

    name, fields = parse_sensor_spec(spec)
    if name == "replay" and rate_hz is not None:
        fields["rate_hz"] = float(rate_hz)
    return make_sensor(name, **fields)
