"""Wrapper around any callable base policy that returns an action chunk (array, tensor or ActionChunk)."""
from equitac_sdk.adapters.generic.configuration_generic import GenericAdapterConfig
from equitac_sdk.adapters.generic.modeling_generic import EquitacCallablePolicy

__all__ = ["GenericAdapterConfig", "EquitacCallablePolicy"]
