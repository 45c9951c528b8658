"""Validation of configuration at the API boundary, one rule for every config model.

A public call that takes a config accepts the pydantic model itself, a dict of
its fields, or None (the defaults); anything invalid becomes a ConfigError that
names the model, so callers catch one error family (equitac_sdk.errors).
"""
from __future__ import annotations

from pydantic import BaseModel, ValidationError

from equitac_sdk.errors import ConfigError


def coerce_config(config, cls: type[BaseModel], *, name: str = "config", allow_none: bool = True):
    """`config` as an instance of `cls`: itself, validated from a dict, or cls() for None."""
    if config is None and allow_none:
        return cls()
    if isinstance(config, cls):
        return config
    if isinstance(config, dict):
        try:
            return cls.model_validate(config)
        except ValidationError as exc:
            raise ConfigError(f"invalid {cls.__name__}: {exc.errors(include_url=False)}") from exc
    raise ConfigError(f"{name} is a {type(config).__name__}; expected a {cls.__name__} or a dict of its fields")
