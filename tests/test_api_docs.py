"""docs/api.md lists every field of every adapter config (issue 19), from the models themselves."""
from __future__ import annotations

import importlib
import re
from pathlib import Path

from equitac_sdk.adapters.config_reference import ADAPTER_CONFIGS, BEGIN, END, reference_markdown

ROOT = Path(__file__).resolve().parents[1]


def test_the_api_page_holds_the_generated_field_tables():
    page = (ROOT / "docs" / "api.md").read_text()
    start, end = page.index(BEGIN), page.index(END) + len(END)
    assert page[start:end] == reference_markdown(), \
        "regenerate the section: python -m equitac_sdk.adapters.config_reference"


def test_every_config_class_of_the_adapters_is_in_the_reference():
    listed = {name for _, name in ADAPTER_CONFIGS}
    found = set()
    for path in (ROOT / "adapters").rglob("*.py"):
        found |= set(re.findall(r"^class (\w+Config)\((?:EquitacConfig|SensorConfig)\)", path.read_text(), re.M))
    assert found <= listed, f"add {sorted(found - listed)} to adapters/config_reference.py ADAPTER_CONFIGS"


def test_every_field_has_a_meaning():
    for module, name in ADAPTER_CONFIGS:
        cls = getattr(importlib.import_module(module), name)
        table = reference_markdown()
        for field in cls.model_fields:
            row = [line for line in table.splitlines() if line.startswith(f"| `{field}` |")]
            assert row and not row[0].rstrip().endswith("|  |"), f"{name}.{field} has no description"
