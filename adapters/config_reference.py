"""docs/api.md's table of every adapter config field, generated from the pydantic models (so it cannot drift).

    python -m equitac_sdk.adapters.config_reference      # prints the section; tests/test_api_docs.py compares

Each model's fields in declaration order: name, type, default, and the field's
description (or the class docstring's line for it). Only configuration modules
are imported: no torch, no sensors opened.
"""
from __future__ import annotations

import importlib
import inspect
import re

#: (module, class) of every adapter config, in the order api.md presents them
ADAPTER_CONFIGS = (
    ("equitac_sdk.adapters.action_layout.configuration_action_layout", "ActionLayoutConfig"),
    ("equitac_sdk.adapters.lerobot.configuration_lerobot", "LeRobotAdapterConfig"),
    ("equitac_sdk.correction.settling", "SettleConfig"),
    ("equitac_sdk.adapters.generic.configuration_generic", "GenericAdapterConfig"),
    ("equitac_sdk.adapters.runner.configuration_runner", "RunnerConfig"),
    ("equitac_sdk.adapters.sensor_base", "SensorConfig"),
    ("equitac_sdk.adapters.opencv.configuration_opencv", "OpenCVSensorConfig"),
    ("equitac_sdk.adapters.replay.configuration_replay", "ReplaySensorConfig"),
    ("equitac_sdk.adapters.taxim_sim.configuration_taxim_sim", "TaximSimSensorConfig"),
    ("equitac_sdk.adapters.flow_matching.configuration_flow_matching", "FlowMatchingConfig"),
)
BEGIN = "<!-- generated: python -m equitac_sdk.adapters.config_reference (every adapter config field) -->"
END = "<!-- end of generated adapter config fields -->"


def _type_name(annotation) -> str:
    text = getattr(annotation, "__name__", None) if isinstance(annotation, type) else None
    text = text or str(annotation).replace("typing.", "")
    for prefix in ("equitac_sdk.adapters.action_layout.configuration_action_layout.",
                   "equitac_sdk.correction.settling."):
        text = text.replace(prefix, "")
    return text.replace("|", "\\|")


def _default(info) -> str:
    if info.default_factory is not None:
        value = info.default_factory()
        return f"`{type(value).__name__}()`" if hasattr(type(value), "model_fields") else f"`{value!r}`"
    if info.is_required():
        return "required"
    return f"`{info.default!r}`"


_HEAD = re.compile(r"(?:^|(?<=[;.]) )(\w+(?:\s*[,/]\s*\w+)*):\s")


def _doc_line(cls, name: str) -> str:
    """The class docstring's text about a field (`name: ...`, `a / name: ...`, `a, name: ...`), if any."""
    doc = inspect.getdoc(cls) or ""
    paragraph = re.sub(r"\s+", " ", doc)
    heads = list(_HEAD.finditer(paragraph))
    for i, m in enumerate(heads):
        names = [n.strip() for n in re.split(r"[,/]", m.group(1))]
        if name in names:
            end = heads[i + 1].start() if i + 1 < len(heads) else len(paragraph)
            return paragraph[m.end():end].strip().rstrip(";").strip()
    return ""


def config_table(cls) -> str:
    """Markdown table of one model's fields."""
    rows = [f"#### `{cls.__name__}`", "", "| field | type | default | meaning |", "|---|---|---|---|"]
    for name, info in cls.model_fields.items():
        meaning = (info.description or _doc_line(cls, name) or "").replace("|", "\\|")
        rows.append(f"| `{name}` | {_type_name(info.annotation)} | {_default(info)} | {meaning} |")
    return "\n".join(rows)


def reference_markdown() -> str:
    """The generated section of docs/api.md, markers included."""
    tables = []
    for module, name in ADAPTER_CONFIGS:
        tables.append(config_table(getattr(importlib.import_module(module), name)))
    return "\n".join([BEGIN, "", "\n\n".join(tables), "", END])


if __name__ == "__main__":
    print(reference_markdown())
