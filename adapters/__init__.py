"""Adapters between equitac_sdk and third-party policies and sensors.

This folder is installed as `equitac_sdk.adapters` (see pyproject.toml), so the
SDK never puts a generic top-level `adapters` module into site-packages.

One folder per adapter, each a configuration file (pydantic) and a modeling file:

    action_layout/   which action dims are the TCP pose / joints / gripper; raw actions <-> chunks
    lerobot/         EquitacLeRobotPolicy: select_action / predict_action_chunk / reset kept
    generic/         EquitacCallablePolicy: any callable returning a chunk
    flow_matching/   the reference flow-matching base policy (torch; training / benchmarks only)
    opencv/          GelSight Mini and DIGIT through cv2.VideoCapture
    replay/          recorded frames (folder, video, .npz) served like a camera
    taxim_sim/       Taxim-simulated GelSight at a settable in-hand yaw
    runner/          TwoRateRunner: chunks at chunk rate, correct() at sensor rate

`factory.make_policy_adapter` / `factory.make_sensor` map names to classes;
`interface` holds the two protocols (BasePolicy, FrameSource) and
`sensor_base.TactileSensor` the contract every sensor keeps. Importing
any runtime adapter never imports torch.
"""
from equitac_sdk.adapters.factory import make_policy_adapter, make_sensor

__all__ = ["make_policy_adapter", "make_sensor"]
