"""Which action dimensions are the TCP pose (or joints) and the gripper, and how
a base policy's raw actions are corrected without changing their type or shape.

configuration_action_layout  ActionLayoutConfig (pydantic)
arrays                       numpy / torch arrays in, the same kind out (torch duck-typed)
modeling_action_layout       ActionLayout: raw actions -> ActionChunk -> correct -> raw actions
"""
from equitac_sdk.adapters.action_layout.configuration_action_layout import ActionLayoutConfig
from equitac_sdk.adapters.action_layout.modeling_action_layout import ActionCorrectionReport, ActionLayout

__all__ = ["ActionLayoutConfig", "ActionLayout", "ActionCorrectionReport"]
