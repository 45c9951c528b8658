"""A simulated GelSight: Taxim renders an object held at a settable in-hand yaw (equitac_sdk.sim)."""
from equitac_sdk.adapters.taxim_sim.configuration_taxim_sim import TaximSimSensorConfig
from equitac_sdk.adapters.taxim_sim.modeling_taxim_sim import TaximSimTactileSensor

__all__ = ["TaximSimSensorConfig", "TaximSimTactileSensor"]
