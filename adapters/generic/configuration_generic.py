"""GenericAdapterConfig: what a callable base policy returns and where its actions are."""
from __future__ import annotations

from typing import Literal

from pydantic import ConfigDict, Field
from equitac_sdk.configuration import EquitacConfig

from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig


class GenericAdapterConfig(EquitacConfig):
    """Settings of EquitacCallablePolicy.

    layout: which action dims are the TCP pose (or joints) and the gripper
        (ignored when the callable returns ActionChunk objects).
    output_kind: "chunk": the callable returns (m, D) or (B, m, D);
        "step": one action (D,) or (B, D).
    output_key: if the callable returns a dict or a tuple, the key / index of
        the actions in it (the rest is returned untouched); None: the return
        value is the actions.
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    layout: ActionLayoutConfig = Field(default_factory=ActionLayoutConfig)
    output_kind: Literal["chunk", "step"] = "chunk"
    output_key: str | int | None = None
