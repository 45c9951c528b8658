"""One factory: adapter names -> classes, for policies and for sensors.

    make_policy_adapter("lerobot", policy, corrector, config, frame_source=sensor)
    make_policy_adapter("callable", fn, corrector, config, frame_source=sensor)
    make_sensor("gelsight_mini", device=0)      # OpenCV, GelSight Mini preset
    make_sensor("digit", device="/dev/video2")  # OpenCV, DIGIT preset
    make_sensor("opencv", device=0, output_hw_px=(240, 320))
    make_sensor("replay", path="frames/", rate_hz=60)
    make_sensor("taxim_sim", object_name="key", rate_hz=60)

Modules are imported on demand, so asking for a sensor does not load policy
code (and nothing here imports torch; the reference flow-matching policy is
a base policy, built with equitac_sdk.adapters.flow_matching, not an adapter).
"""
from __future__ import annotations

import importlib

from equitac_sdk.errors import ConfigError

#: name -> (module, class) of the policy wrappers
POLICY_ADAPTERS = {
    "lerobot": ("equitac_sdk.adapters.lerobot.modeling_lerobot", "EquitacLeRobotPolicy"),
    "callable": ("equitac_sdk.adapters.generic.modeling_generic", "EquitacCallablePolicy"),
}

#: name -> (module, class, config module, config class, preset classmethod or None)
SENSORS = {
    "opencv": ("equitac_sdk.adapters.opencv.modeling_opencv", "OpenCVTactileSensor",
               "equitac_sdk.adapters.opencv.configuration_opencv", "OpenCVSensorConfig", None),
    "gelsight_mini": ("equitac_sdk.adapters.opencv.modeling_opencv", "OpenCVTactileSensor",
                      "equitac_sdk.adapters.opencv.configuration_opencv", "OpenCVSensorConfig", "gelsight_mini"),
    "digit": ("equitac_sdk.adapters.opencv.modeling_opencv", "OpenCVTactileSensor",
              "equitac_sdk.adapters.opencv.configuration_opencv", "OpenCVSensorConfig", "digit"),
    "replay": ("equitac_sdk.adapters.replay.modeling_replay", "ReplayTactileSensor",
               "equitac_sdk.adapters.replay.configuration_replay", "ReplaySensorConfig", None),
    "taxim_sim": ("equitac_sdk.adapters.taxim_sim.modeling_taxim_sim", "TaximSimTactileSensor",
                  "equitac_sdk.adapters.taxim_sim.configuration_taxim_sim", "TaximSimSensorConfig", None),
}


def _load(module: str, name: str):
    return getattr(importlib.import_module(module), name)


def make_policy_adapter(name: str, policy, corrector, config=None, **kwargs):
    """Wrap a base policy: name in POLICY_ADAPTERS; kwargs go to the wrapper (frame_source, kinematics, ...)."""
    if name not in POLICY_ADAPTERS:
        raise ConfigError(f"unknown policy adapter {name!r}; expected one of {sorted(POLICY_ADAPTERS)}")
    return _load(*POLICY_ADAPTERS[name])(policy, corrector, config, **kwargs)


def make_sensor(name: str, config=None, **fields):
    """Build (not start) a sensor adapter: name in SENSORS; config object/dict or config fields as kwargs.

    Presets ("gelsight_mini", "digit") take their defaults from the config's
    classmethod of that name; `fields` override them.
    """
    if name not in SENSORS:
        raise ConfigError(f"unknown sensor {name!r}; expected one of {sorted(SENSORS)}")
    module, cls_name, cfg_module, cfg_name, preset = SENSORS[name]
    cfg_cls = _load(cfg_module, cfg_name)
    if config is not None and fields:
        raise ConfigError("give either a config or config fields as keyword arguments, not both")
    if config is None:
        try:
            config = getattr(cfg_cls, preset)(**fields) if preset else cfg_cls(**fields)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"invalid {cfg_name} for sensor {name!r}: {exc}") from exc
    return _load(module, cls_name)(config)
