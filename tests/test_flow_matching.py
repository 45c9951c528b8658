"""The reference flow-matching base policy: the paper's objective and sampler, and it learns the demos."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="the reference flow-matching policy needs torch (train extra)")
torch.set_num_threads(1)

from equitac_sdk.adapters.flow_matching import (FlowMatchingConfig, FlowMatchingPolicy,  # noqa: E402
                                                evaluate_reproduction, make_draw_demonstrations,
                                                train_flow_matching)
from equitac_sdk.adapters.flow_matching.modeling_flow_matching import sinusoidal_embedding  # noqa: E402
from equitac_sdk.adapters.flow_matching.training import observation_batch  # noqa: E402
from equitac_sdk.adapters.interface import BasePolicy  # noqa: E402
from equitac_sdk.errors import ConfigError, InputError  # noqa: E402

DEMOS = make_draw_demonstrations(12, seed=0)
CFG = FlowMatchingConfig(training_steps=2500)


@pytest.fixture(scope="module")
def trained():
    return train_flow_matching(DEMOS, CFG)


def _batch(episodes, t=0, config=CFG, demos=DEMOS):
    states = np.stack([demos.state(e, t) for e in episodes])
    return observation_batch(demos, np.asarray(episodes), states, config)


def test_training_lowers_the_velocity_matching_loss_quickly(trained):
    policy, report = trained
    assert report.final_loss < 0.25 * report.first_loss
    assert report.wall_s < 60.0


def test_sampled_chunks_reproduce_the_demonstrations_far_better_than_the_mean_chunk(trained):
    policy, _ = trained
    # baseline: always emitting the demonstrations' mean chunk (what a policy that ignores c could do)
    actions = DEMOS.training_arrays(CFG.chunk_size)["action"]
    mean_err_mm = np.linalg.norm(actions[..., :3] - actions[..., :3].mean(0), axis=-1).mean() * 1e3
    sampled = evaluate_reproduction(policy, DEMOS, noise_scale=1.0)   # the paper's x0 ~ N(0, sigma^2 I)
    assert sampled.chunk_position_mm_mean < 0.15 * mean_err_mm, (sampled.format(), mean_err_mm)
    assert sampled.rollout_position_mm_mean < 0.3 * mean_err_mm, (sampled.format(), mean_err_mm)
    mode = evaluate_reproduction(policy, DEMOS, noise_scale=0.0)      # integrated from the mean of x0
    assert mode.chunk_position_mm_mean < 0.05 * mean_err_mm, (mode.format(), mean_err_mm)
    assert mode.rollout_final_position_mm_max < 0.05 * mean_err_mm, (mode.format(), mean_err_mm)
    untrained = evaluate_reproduction(FlowMatchingPolicy(CFG), DEMOS)
    assert sampled.chunk_position_mm_mean < 0.1 * untrained.chunk_position_mm_mean


def test_sampling_is_n_euler_steps_of_the_learned_velocity_field(trained):
    policy, _ = trained
    batch = _batch([0, 3])
    x0 = torch.randn(2, CFG.chunk_size, CFG.action_dim, generator=torch.Generator().manual_seed(5))
    got = policy.predict_action_chunk(batch, noise=x0)
    with torch.no_grad():
        cond = policy.encode_condition(batch)
        x = x0.clone()
        n = CFG.n_euler_steps
        for i in range(n):
            x = x + policy.velocity_field(x, torch.full((2,), i / n), cond) / n
        x = x * policy.action_std + policy.action_mean
        state = batch["observation.state"]
        x[..., :CFG.relative_dims] += state[:, None, :CFG.relative_dims]
    torch.testing.assert_close(got, x)


def test_the_loss_is_the_papers_velocity_matching_objective(trained):
    policy, _ = trained
    arrays = {k: torch.as_tensor(v[:16], dtype=torch.float32)
              for k, v in DEMOS.training_arrays(CFG.chunk_size).items()}
    loss, _ = policy(arrays, generator=torch.Generator().manual_seed(3))
    gen = torch.Generator().manual_seed(3)
    with torch.no_grad():
        x1 = policy._normalize(policy._to_relative(arrays["action"], arrays["observation.state"]), "action")
        x0 = torch.randn(x1.shape, generator=gen) * CFG.noise_std
        t = torch.rand((16,), generator=gen)
        xt = (1 - t[:, None, None]) * x0 + t[:, None, None] * x1
        want = ((policy.velocity_field(xt, t, policy.encode_condition(arrays)) - (x1 - x0)) ** 2).mean()
    torch.testing.assert_close(loss.detach(), want)


def test_lerobot_interface_serves_n_action_steps_from_a_queue(trained):
    policy, _ = trained
    assert isinstance(policy, BasePolicy)
    batch = _batch([1])
    noise = torch.zeros(1, CFG.chunk_size, CFG.action_dim)
    chunk = policy.predict_action_chunk(batch, noise=noise)
    policy.reset()
    served = [policy.select_action(batch, noise=noise) for _ in range(CFG.n_action_steps)]
    for k, a in enumerate(served):
        assert a.shape == (1, CFG.action_dim) and a.dtype == torch.float32
        torch.testing.assert_close(a, chunk[:, k])
    other = _batch([1], t=40)
    nxt = policy.select_action(other, noise=noise)  # queue empty: a new chunk for the new observation
    torch.testing.assert_close(nxt, policy.predict_action_chunk(other, noise=noise)[:, 0])
    policy.reset()
    torch.testing.assert_close(policy.select_action(batch, noise=noise), chunk[:, 0])
    policy.reset()


def test_optional_tactile_conditioning_is_an_input_of_the_policy():
    cfg = FlowMatchingConfig(tactile_feature_dim=2, training_steps=1)
    policy = FlowMatchingPolicy(cfg)
    batch = _batch([0], config=cfg)
    noise = torch.zeros(1, cfg.chunk_size, cfg.action_dim)
    a = policy.predict_action_chunk(batch, noise=noise)
    turned = dict(batch, **{"observation.tactile_features": torch.tensor([[-1.0, 0.0]])})
    assert not torch.allclose(a, policy.predict_action_chunk(turned, noise=noise))
    no_tactile = {k: v for k, v in batch.items() if k != "observation.tactile_features"}
    with pytest.raises(InputError, match="observation.tactile_features"):
        policy.predict_action_chunk(no_tactile)
    with pytest.raises(InputError, match=r"expected \(B, 8\)"):
        policy.predict_action_chunk(dict(batch, **{"observation.state": torch.zeros(1, 5)}))


def test_min_std_floors_the_normalisation_of_dims_that_barely_move():
    """A TCP quaternion held at one orientation (std ~1e-4) must not turn a 1e-3 deviation into a 10-sigma input."""
    rng = np.random.default_rng(0)
    n = 64
    state = np.c_[rng.normal(0, 0.02, (n, 1)), 0.5 + rng.normal(0, 1e-4, (n, 1)), np.ones((n, 1))]
    arrays = {"observation.state": state, "action": rng.normal(0, 0.01, (n, 2, 3)) + state[:, None, :]}
    stds = {}
    for floor in (1e-6, 0.01):
        cfg = FlowMatchingConfig(state_dim=3, action_dim=3, chunk_size=2, n_action_steps=1, relative_dims=3,
                                 image_feature_dim=0, min_std=floor)
        policy = FlowMatchingPolicy(cfg)
        policy.set_normalization(arrays)
        stds[floor] = policy.state_std.numpy().astype(float)
    assert stds[1e-6][1] < 2e-4 and stds[0.01][1] == pytest.approx(0.01)   # the barely moving dim is floored
    assert stds[0.01][0] == pytest.approx(stds[1e-6][0])                    # a dim that moves keeps its std
    assert stds[1e-6][2] == stds[0.01][2] == 1.0                            # a constant dim still gets std 1
    per_dim = FlowMatchingConfig(state_dim=3, action_dim=3, chunk_size=2, n_action_steps=1, relative_dims=3,
                                 image_feature_dim=0, min_std=0.01, state_min_std=(0.0, 1.0, 0.0))
    policy = FlowMatchingPolicy(per_dim)
    policy.set_normalization(arrays)
    np.testing.assert_allclose(policy.state_std.numpy(), [stds[1e-6][0], 1.0, 1.0], rtol=1e-6)  # per state dim
    assert float(policy.action_std.min()) >= 0.01 - 1e-9                  # the action keeps min_std
    with pytest.raises(ConfigError, match="state_min_std has 2 entries"):
        FlowMatchingConfig(state_dim=3, action_dim=3, chunk_size=2, n_action_steps=1, relative_dims=3,
                           image_feature_dim=0, state_min_std=(0.1, 0.1))


def test_time_embedding_separates_flow_times():
    e = sinusoidal_embedding(torch.linspace(0, 1, 11), 32)
    d = torch.cdist(e, e)
    assert e.shape == (11, 32) and float(d[~torch.eye(11, dtype=bool)].min()) > 0.1


def test_importing_the_package_and_the_runtime_adapters_does_not_import_torch():
    code = ("import sys\n"
            "import equitac_sdk.adapters, equitac_sdk.adapters.flow_matching as fm\n"
            "import equitac_sdk.adapters.lerobot, equitac_sdk.adapters.generic, equitac_sdk.adapters.runner\n"
            "import equitac_sdk.adapters.opencv, equitac_sdk.adapters.replay, equitac_sdk.adapters.taxim_sim\n"
            "fm.FlowMatchingConfig(); fm.make_draw_demonstrations(2)\n"
            "bad = [m for m in ('torch', 'jax', 'taxim', 'lerobot') if m in sys.modules]\n"
            "assert not bad, bad\nprint('clean')\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd="/")
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "clean"
