"""Wrap a LeRobot-style policy with EquiTac: same calls, corrected TCP yaw.

    python examples/lerobot_policy.py                      # reference flow-matching policy (torch)
    python examples/lerobot_policy.py --policy act         # real lerobot ACTPolicy (needs lerobot)
    python examples/lerobot_policy.py --policy diffusion   # real lerobot DiffusionPolicy (needs lerobot)

The policy's actions are UR / RTDE TCP poses [x, y, z, rx, ry, rz] + gripper
(ActionLayoutConfig.ur_rtde()). Tactile frames come from the Taxim-simulated
GelSight holding the demo object at an in-hand yaw of 20 deg (no hardware
needed). The script runs the usual LeRobot loop (`select_action` per control
step), prints what the corrector did (while the first large correction
settles, the base policy's queue is held and its last action re-served), then lifts the object off the gel
(the correction is held: the wrist does not snap back) and, after reset()
(a new grasp), checks that the wrapped policy's actions without contact are
bit for bit the base policy's.

lerobot is optional and never imported by equitac_sdk. Untrained policies
(built from default configs) are enough to show the contract: the correction
only depends on the tactile frame.
"""
from __future__ import annotations

import argparse
import copy
import math
import sys

import numpy as np
import torch

from equitac_sdk import TactileCorrector
from equitac_sdk.adapters.action_layout import ActionLayoutConfig
from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy, LeRobotAdapterConfig
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest
from equitac_sdk.geometry import se3
from equitac_sdk.sim import DEMO_OBJECT


def import_lerobot():
    """Import lerobot's ACT and Diffusion policies.

    On a CPU-only torch, the torchvision wheel from PyPI is a CUDA build whose
    C++ ops cannot load; its import then fails registering fake kernels for
    `torchvision::nms`. ACT and Diffusion never call those ops, so declaring
    the two op schemas lets torchvision import (see docs/integration_ur5_gelsight_mini.md).
    """
    try:
        import torchvision  # noqa: F401
    except RuntimeError as exc:
        if "torchvision::nms" not in str(exc):
            raise
        for name in [m for m in sys.modules if m.startswith("torchvision")]:
            del sys.modules[name]
        for op in ("nms", "qnms"):
            torch.library.define(f"torchvision::{op}", "(Tensor dets, Tensor scores, float iou_threshold) -> Tensor")
    from lerobot.configs.types import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.diffusion.configuration_diffusion import DiffusionConfig
    from lerobot.policies.diffusion.modeling_diffusion import DiffusionPolicy

    return FeatureType, PolicyFeature, ACTConfig, ACTPolicy, DiffusionConfig, DiffusionPolicy


def build_policy(name: str):
    """(policy, observation batch) for `name`; actions are 7-d (UR pose + gripper)."""
    torch.manual_seed(0)
    if name == "flow_matching":
        from equitac_sdk.adapters.flow_matching import FlowMatchingConfig, FlowMatchingPolicy, make_draw_demonstrations

        demos = make_draw_demonstrations(4)
        policy = FlowMatchingPolicy(FlowMatchingConfig(n_action_steps=4))
        policy.set_normalization(demos.training_arrays(policy.config.chunk_size))
        batch = {"observation.state": torch.tensor(demos.state(0, 10), dtype=torch.float32)[None],
                 "observation.image_features": torch.tensor(demos.image_features[:1], dtype=torch.float32)}
        return policy.eval(), batch
    FeatureType, PolicyFeature, ACTConfig, ACTPolicy, DiffusionConfig, DiffusionPolicy = import_lerobot()
    inputs = {"observation.state": PolicyFeature(type=FeatureType.STATE, shape=(7,)),
              "observation.environment_state": PolicyFeature(type=FeatureType.ENV, shape=(7,))}
    outputs = {"action": PolicyFeature(type=FeatureType.ACTION, shape=(7,))}
    if name == "act":
        policy = ACTPolicy(ACTConfig(input_features=inputs, output_features=outputs, device="cpu"))
    else:
        policy = DiffusionPolicy(DiffusionConfig(input_features=inputs, output_features=outputs, device="cpu",
                                                 num_inference_steps=4))  # default 100: minutes on a CPU
    state = torch.tensor([[0.4, 0.0, 0.2, np.pi - 0.5, 0.0, 0.0, 1.0]])
    return policy.eval(), {"observation.state": state, "observation.environment_state": state.clone()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--policy", choices=["flow_matching", "act", "diffusion"], default="flow_matching")
    ap.add_argument("--steps", type=int, default=12, help="control steps (select_action calls)")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)

    base, batch = build_policy(args.policy)
    twin = copy.deepcopy(base)  # the same policy, unwrapped, to compare against
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sensor = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw,
                                    "initial_yaw_rad": math.radians(20.0)})
    corrector = TactileCorrector.from_bundle()
    # the recommended setting: the state holds the TCP pose in the action's own layout, so the base
    # policy is shown the pose without the correction; settling (on by default) holds the base
    # policy's queue while the first large correction turns the wrist
    policy = EquitacLeRobotPolicy(base, corrector, LeRobotAdapterConfig(layout=ActionLayoutConfig.ur_rtde(),
                                                                        state_layout=ActionLayoutConfig.ur_rtde()),
                                  frame_source=sensor)
    print(f"policy: {type(base).__name__} (wrapped: {type(policy).__name__}); sensor: {sensor.name}, "
          f"object in hand at +20.0 deg")
    with sensor:
        # nothing on the gel: the reconstructor gets this sensor's own background
        corrector.reconstructor.set_background(sensor.capture_background_now())
        sensor.read_after_change()
        with torch.no_grad():
            for step in range(args.steps):
                torch.manual_seed(step)
                action = policy.select_action(batch)
                ref = policy.last_base_actions  # the base policy's action it served (repeated while settling)
                r = policy.last_reports[0]
                R_rel = (se3.axis_angle_to_matrix(ref[0, 3:6].double().numpy()).T
                         @ se3.axis_angle_to_matrix(action[0, 3:6].double().numpy()))
                d_rot = math.degrees(math.atan2(R_rel[1, 0], R_rel[0, 0]))  # turn about TCP z
                print(f"step {step:2d}: {tuple(action.shape)} {action.dtype} status={r.status:<14} "
                      f"alpha={math.degrees(corrector.alpha_rad):+6.2f} deg, TCP turned about z by {d_rot:+6.2f} deg, "
                      f"position/gripper identical: {torch.equal(action[:, :3], ref[:, :3]) and torch.equal(action[:, 6], ref[:, 6])}"
                      + ("; settling: the base policy's queue is held" if policy.settling else ""))
            # lift the object off the gel: the correction is held (the wrist does not snap back) ...
            alpha_held = corrector.alpha_rad
            sensor.set_contact(False)
            sensor.read_after_change()
            torch.manual_seed(100)
            a = policy.select_action(batch)
            ref = policy.last_base_actions
            R_rel = (se3.axis_angle_to_matrix(ref[0, 3:6].double().numpy()).T
                     @ se3.axis_angle_to_matrix(a[0, 3:6].double().numpy()))
            d_rot = math.degrees(math.atan2(R_rel[1, 0], R_rel[0, 0]))
            held = abs(d_rot - math.degrees(alpha_held)) < 0.05 and policy.last_reports[0].status == "no_contact"
            print(f"contact lost ({policy.last_reports[0].status}): correction held at {math.degrees(alpha_held):+.2f} "
                  f"deg, TCP still turned by {d_rot:+.2f} deg: {held}")
            # ... and a new grasp (reset) without contact gives the base policy's actions, bit for bit
            policy.reset()
            twin.reset()
            same = True
            for step in range(args.steps, args.steps + 2 * getattr(base.config, "n_action_steps", 4)):
                torch.manual_seed(step)
                a = policy.select_action(batch)
                torch.manual_seed(step)
                same &= torch.equal(a, twin.select_action(batch))
            print(f"after reset(), no contact ({policy.last_reports[0].status}): actions bit for bit the base "
                  f"policy's: {same}")
            policy.reset()
            twin.reset()
    return 0 if same and held else 1


if __name__ == "__main__":
    raise SystemExit(main())
