"""The LeRobot wrapper against real lerobot ACT and Diffusion policies (only where lerobot is installed).

lerobot is optional and not in the project's environment (lerobot >= 0.5 needs
Python >= 3.12; the development venv is 3.11); the drop-in contract itself is
tested without it in test_adapters_policies.py. `make test-lerobot` builds
.venv-lerobot (Python 3.12, lerobot 0.6.1, tools/setup_lerobot_venv.sh) and
runs this file there; docs/integration_ur5_gelsight_mini.md has its output.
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


# Settling off and the state shown as measured in these checks: they compare the wrapper with its base call by
# call on the same inputs, and by design settling holds the base and the presented state removes the reached
# correction (both on by default since issue 19; tests/test_base_policy_view.py covers them).
@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_real_lerobot_policies_are_wrapped_drop_in(name, frames):
    contact, background = frames
    base, batch = EXAMPLE.build_policy(name)
    twin = copy.deepcopy(base)
    current = {"image": background}  # nothing on the gel yet
    corrector = TactileCorrector.from_bundle()
    corrector.reconstructor.set_background(background)  # the sensor's own background
    policy = EquitacLeRobotPolicy(base, corrector,
                                  LeRobotAdapterConfig(layout=ActionLayoutConfig.ur_rtde(), settle={"enabled": False},
                                                       proprioception="as_measured"),
                                  frame_source=lambda: TactileFrame(current["image"]))
    assert policy.config is base.config and type(base).__module__.startswith("lerobot.policies")
    policy.reset()
    twin.reset()
    n = base.config.n_action_steps
    with torch.no_grad():
        for step in range(2):  # no contact and no correction so far: the base's actions bit for bit
            torch.manual_seed(step)
            a = policy.select_action(dict(batch))
            torch.manual_seed(step)
            assert torch.equal(a, twin.select_action(dict(batch)))
            assert policy.last_reports[0].status == "no_contact"
        current["image"] = contact
        for step in range(2, n + 3):  # a whole chunk, then a queue refill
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
        assert abs(corrector.alpha_rad) > 1e-3
        current["image"] = background
        for step in range(n + 3, n + 5):  # lifted off: the correction applied so far is kept (refusal contract)
            torch.manual_seed(step)
            a = policy.select_action(dict(batch))
            torch.manual_seed(step)
            b = twin.select_action(dict(batch))
            r = policy.last_reports[0]
            assert r.status == "no_contact" and not r.applied
            assert torch.equal(a[:, :3], b[:, :3]) and torch.equal(a[:, 6], b[:, 6])
            assert abs(_rotation_turn_rad(a[0], b[0]) - r.correction.alpha_rad) < 2e-6
            assert abs(r.correction.alpha_rad) > 1e-3
        torch.manual_seed(0)
        chunk = policy.predict_action_chunk(dict(batch))
        assert chunk.ndim == 3 and chunk.shape[0] == 1 and chunk.shape[2] == 7


def _rotation_turn_rad(a, b) -> float:
    """Angle about TCP z that turns the base action b's rotation into a's (both (6+,) RTDE poses)."""
    R_rel = se3.axis_angle_to_matrix(b[3:6].double().numpy()).T @ se3.axis_angle_to_matrix(a[3:6].double().numpy())
    return math.atan2(R_rel[1, 0], R_rel[0, 0])


def _wrapped(name, frames_by_element, background, postprocessor=None, postprocessor_for=None, **overrides):
    base, batch = EXAMPLE.build_policy(name)
    twin = copy.deepcopy(base)
    correctors = []
    for _ in frames_by_element:
        c = TactileCorrector.from_bundle(**overrides)
        c.reconstructor.set_background(background)
        correctors.append(c)
    # each robot's sensor shows frames_by_element[i] at call time (the test may swap it)
    sources = [(lambda i=i: TactileFrame(frames_by_element[i])) for i in range(len(frames_by_element))]
    policy = EquitacLeRobotPolicy(base, correctors if len(correctors) > 1 else correctors[0],
                                  LeRobotAdapterConfig(layout=ActionLayoutConfig.ur_rtde(), settle={"enabled": False},
                                                       proprioception="as_measured"),
                                  frame_source=sources if len(sources) > 1 else sources[0],
                                  postprocessor=postprocessor_for(base) if postprocessor_for else postprocessor)
    return policy, twin, batch, correctors


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_reset_drops_the_correction_and_the_base_queue(name, frames):
    contact, background = frames
    images = [contact]
    policy, twin, batch, (corrector,) = _wrapped(name, images, background)
    policy.reset()
    with torch.no_grad():
        for step in range(3):
            torch.manual_seed(step)
            policy.select_action(dict(batch))
        assert policy.last_reports[0].applied and abs(corrector.alpha_rad) > 1e-3
        policy.reset()  # new grasp: no correction, the base policy's queues emptied
        twin.reset()
        assert corrector.alpha_rad == 0.0 and policy.last_reports == []
        images[0] = background  # released: nothing on the gel
        for step in range(3):
            torch.manual_seed(100 + step)
            a = policy.select_action(dict(batch))
            torch.manual_seed(100 + step)
            assert torch.equal(a, twin.select_action(dict(batch)))  # fresh queue, alpha 0: bit for bit
            assert policy.last_reports[0].status == "no_contact"


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_lerobot_postprocessor_runs_before_the_correction(name, frames):
    from lerobot.policies.factory import make_pre_post_processors

    contact, background = frames
    def stat(mean, std):  # ACT normalises by mean / std, Diffusion by min / max
        return {"mean": mean, "std": std, "min": mean - 2 * std, "max": mean + 2 * std}

    stats = {"observation.state": stat(torch.zeros(7), torch.ones(7)),
             "observation.environment_state": stat(torch.zeros(7), torch.ones(7)),
             "action": stat(torch.tensor([0.4, 0.0, 0.2, math.pi - 0.5, 0.0, 0.0, 0.5]),
                            torch.tensor([0.05, 0.05, 0.05, 0.02, 0.02, 0.02, 0.5]))}
    made = {}

    def postprocessor_for(base):
        made["pre"], made["post"] = make_pre_post_processors(base.config, dataset_stats=stats)
        return made["post"]

    policy, twin, batch, (corrector,) = _wrapped(name, [contact], background, postprocessor_for=postprocessor_for)
    pre, post = made["pre"], made["post"]
    policy.reset()
    twin.reset()
    with torch.no_grad():
        for step in range(3):
            torch.manual_seed(step)
            a = policy.select_action(pre(dict(batch)))
            torch.manual_seed(step)
            b = post(twin.select_action(pre(dict(batch))))  # physical units: what the robot would get
            r = policy.last_reports[0]
            assert r.applied, r.message
            assert a.shape == b.shape == (1, 7)
            assert torch.equal(a[:, :3], b[:, :3]) and torch.equal(a[:, 6], b[:, 6])
            assert abs(_rotation_turn_rad(a[0], b[0]) - r.correction.alpha_rad) < 2e-6


@pytest.mark.parametrize("name", ["act", "diffusion"])
def test_batch_of_two_robots_each_with_its_own_sensor(name, frames):
    contact, background = frames
    # both frames are read at once and corrected one after the other: not a staleness test
    policy, twin, batch, correctors = _wrapped(name, [contact, background], background, max_frame_age_s=2.0)
    batch2 = {k: torch.cat([v, v + 0.01]) for k, v in batch.items()}
    policy.reset()
    twin.reset()
    with torch.no_grad():
        for step in range(3):
            torch.manual_seed(step)
            a = policy.select_action(dict(batch2))
            torch.manual_seed(step)
            b = twin.select_action(dict(batch2))
            r0, r1 = policy.last_reports
            assert a.shape == b.shape == (2, 7)
            assert r0.applied and r1.status == "no_contact", (r0.message, r1.message)
            assert torch.equal(a[1], b[1])  # robot 2: nothing on its gel, its base action bit for bit
            assert torch.equal(a[0, :3], b[0, :3]) and torch.equal(a[0, 6], b[0, 6])
            assert abs(_rotation_turn_rad(a[0], b[0]) - correctors[0].alpha_rad) < 2e-6
    assert correctors[1].alpha_rad == 0.0
