"""Wrapper around LeRobot-style policies (ACT, Diffusion, pi0 / SmolVLA flow matching); lerobot optional."""
from equitac_sdk.adapters.lerobot.configuration_lerobot import LeRobotAdapterConfig
from equitac_sdk.adapters.lerobot.modeling_lerobot import EquitacLeRobotPolicy, ProprioceptionWarning

__all__ = ["LeRobotAdapterConfig", "EquitacLeRobotPolicy", "ProprioceptionWarning"]
