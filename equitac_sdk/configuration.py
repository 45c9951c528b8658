"""Validation of configuration at the API boundary, one rule for every config model.

Every config model of the SDK derives from `EquitacConfig`: building one with
bad values raises ConfigError (an EquitacError, keeping pydantic's message),
never pydantic's own ValidationError, so callers catch one error family
(equitac_sdk.errors). Numbers must be finite (no NaN / Inf limits) and unknown
fields are refused, and a bool field takes only True or False. A public call
that takes a config accepts the model itself, a dict of its fields, or None
(the defaults), see `coerce_config`.
"""
from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from pydantic import BaseModel, ConfigDict, ValidationError, model_validator

from equitac_sdk.errors import ConfigError


@contextmanager
def _raising_config_error(cls: type) -> Iterator[None]:
    """Turn pydantic's ValidationError into ConfigError, one line per field error."""
    try:
        yield
    except ValidationError as exc:
        lines = [f"{'.'.join(str(p) for p in e['loc']) or cls.__name__}: {e['msg']} (got {e.get('input')!r:.80})"
                 for e in exc.errors(include_url=False)]
        raise ConfigError(f"invalid {cls.__name__}: " + "; ".join(lines)) from None


class EquitacConfig(BaseModel):
    """Base of the SDK's config models: finite numbers, no unknown fields, ConfigError on bad input."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    @model_validator(mode="before")
    @classmethod
    def _booleans_are_booleans(cls, data: Any) -> Any:
        """A bool field takes True or False only: "no", 0.0 or 1 are refused, not read as a truth value."""
        if isinstance(data, dict):
            for name, info in cls.model_fields.items():
                if info.annotation is bool and name in data and not isinstance(data[name], bool):
                    raise ValueError(f"{name} is {data[name]!r:.40}; expected true or false")
        return data

    def __init__(self, /, **data: Any) -> None:
        with _raising_config_error(type(self)):
            super().__init__(**data)

    @classmethod
    def model_validate(cls, obj: Any, *args: Any, **kwargs: Any):  # type: ignore[override]
        with _raising_config_error(cls):
            return super().model_validate(obj, *args, **kwargs)

    @classmethod
    def model_validate_json(cls, json_data: Any, *args: Any, **kwargs: Any):  # type: ignore[override]
        with _raising_config_error(cls):
            return super().model_validate_json(json_data, *args, **kwargs)

    def model_copy(self, *, update: dict | None = None, deep: bool = False):  # type: ignore[override]
        """A copy with `update` applied and validated (pydantic's own model_copy does not validate)."""
        if not update:
            return super().model_copy(deep=deep)
        return type(self).model_validate({**self.model_dump(), **update})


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
