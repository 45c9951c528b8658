"""The LeRobot wrapper against real lerobot ACT and Diffusion policies (only where lerobot is installed).

lerobot is optional and not in the project's environment (0.4.4, the newest
for Python 3.11, pins torch < 2.11); the drop-in contract itself is tested
without it in test_adapters_policies.py. See docs/integration_ur5_gelsight_mini.md
section 7 for the separate venv this ran in:
    .venv-lerobot/bin/python -m pytest tests/test_adapters_lerobot.py
"""
from __future__ import annotations

import copy
import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("lerobot", reason="lerobot is not installed (optional): the real ACT / Diffusion check is "
                                      "skipped; the drop-in contract is covered by test_adapters_policies.py")
torch = pytest.importorskip("torch")
pytest.importorskip("taxim", reason="contact frames are rendered with the sim extra (taxim + jax)")
torch.set_num_threads(1)

from equitac_sdk import TactileCorrector, TactileFrame  # noqa: E402
from equitac_sdk.adapters.action_layout import ActionLayoutConfig  # noqa: E402
from equitac_sdk.adapters.lerobot import EquitacLeRobotPolicy, LeRobotAdapterConfig  # noqa: E402
from equitac_sdk.adapters.taxim_sim import TaximSimTactileSensor  # noqa: E402
from equitac_sdk.bundle import DEFAULT_BUNDLE, read_manifest  # noqa: E402
from equitac_sdk.geometry import se3  # noqa: E402
from equitac_sdk.sim import DEMO_OBJECT  # noqa: E402

_spec = importlib.util.spec_from_file_location(
    "lerobot_policy_example", Path(__file__).resolve().parents[1] / "examples" / "lerobot_policy.py")
EXAMPLE = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(EXAMPLE)


@pytest.fixture(scope="module")
def frames():
    _, manifest = read_manifest(DEFAULT_BUNDLE)
    hw = tuple(manifest.frame_hw_px)
    sim = TaximSimTactileSensor({"object_name": DEMO_OBJECT, "out_hw_px": hw, "render_hw_px": hw, "yaw_grid_rad": 0.0})
    return sim.render_clean(yaw_rad=math.radians(20.0)), sim.render_clean(contact=False)


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_real_lerobot_policies_are_wrapped_drop_in(name, frames):
    contact, background = frames
    base, batch = EXAMPLE.build_policy(name)
    twin = copy.deepcopy(base)
    current = {"image": contact}
    corrector = TactileCorrector.from_bundle()
    corrector.reconstructor.set_background(background)  # the sensor's own background
    policy = EquitacLeRobotPolicy(base, corrector,
                                  LeRobotAdapterConfig(layout=ActionLayoutConfig.ur_rtde()),
                                  frame_source=lambda: TactileFrame(current["image"]))
    assert policy.config is base.config and type(base).__module__.startswith("lerobot.policies")
    policy.reset()
    twin.reset()
    n = base.config.n_action_steps
    with torch.no_grad():
        for step in range(n + 1):  # a whole chunk, then a queue refill
            torch.manual_seed(step)
            a = policy.select_action(dict(batch))
            torch.manual_seed(step)
            b = twin.select_action(dict(batch))
            r = policy.last_reports[0]
            assert a.shape == b.shape == (1, 7) and a.dtype == b.dtype and a.device == b.device
            assert r.applied, r.message
            assert torch.equal(a[:, :3], b[:, :3]) and torch.equal(a[:, 6], b[:, 6])
            R_a = se3.axis_angle_to_matrix(a[0, 3:6].double().numpy())
            R_b = se3.axis_angle_to_matrix(b[0, 3:6].double().numpy())
            np.testing.assert_allclose(R_a, R_b @ se3.rot_z(r.correction.alpha_rad), atol=2e-6)
        current["image"] = background
        for step in range(n + 1, n + 3):  # no contact: served from the queue, the base's bit for bit
            torch.manual_seed(step)
            a = policy.select_action(dict(batch))
            torch.manual_seed(step)
            assert torch.equal(a, twin.select_action(dict(batch)))
            assert policy.last_reports[0].status == "no_contact"
        torch.manual_seed(0)
        chunk = policy.predict_action_chunk(dict(batch))
        assert chunk.ndim == 3 and chunk.shape[0] == 1 and chunk.shape[2] == 7
