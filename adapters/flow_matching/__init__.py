"""The reference flow-matching base policy (the paper's pi_b), in torch.

configuration_flow_matching  FlowMatchingConfig (pydantic; no torch)
demonstrations               the draw-a-rectangle demonstration set (numpy; no torch)
modeling_flow_matching       FlowMatchingPolicy: velocity field, N-step Euler sampling,
                             LeRobot interface (select_action / predict_action_chunk / reset)
training                     train_flow_matching / train_on_arrays: the velocity-matching objective

This is a base policy for training and benchmarks, not a runtime adapter:
it needs torch (the `train` extra). Importing this package does not import
torch; FlowMatchingPolicy and train_flow_matching are loaded on first use.
"""
from equitac_sdk.adapters.flow_matching.configuration_flow_matching import FlowMatchingConfig
from equitac_sdk.adapters.flow_matching.demonstrations import DemonstrationSet, make_draw_demonstrations

_LAZY = {
    "FlowMatchingPolicy": "equitac_sdk.adapters.flow_matching.modeling_flow_matching",
    "train_flow_matching": "equitac_sdk.adapters.flow_matching.training",
    "train_on_arrays": "equitac_sdk.adapters.flow_matching.training",
    "evaluate_reproduction": "equitac_sdk.adapters.flow_matching.training",
}

__all__ = ["FlowMatchingConfig", "DemonstrationSet", "make_draw_demonstrations", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        from equitac_sdk.errors import MissingDependencyError

        try:
            return getattr(importlib.import_module(_LAZY[name]), name)
        except ModuleNotFoundError as exc:
            if exc.name == "torch":
                raise MissingDependencyError("the reference flow-matching policy needs torch: "
                                             "pip install 'equitac-sdk[train]'") from exc
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
