"""training.adam.Adam makes torch.optim.Adam's updates (defaults, with and without weight decay)."""
import pytest
import torch

from equitac_sdk.training.adam import Adam


@pytest.mark.parametrize("weight_decay", [0.0, 1e-3])
def test_adam_matches_torch_optim_adam(weight_decay):
    torch.manual_seed(0)
    ours = [torch.randn(4, 3, requires_grad=True), torch.randn(5, requires_grad=True)]
    theirs = [p.detach().clone().requires_grad_(True) for p in ours]
    opt_ours = Adam(ours, weight_decay=weight_decay)
    opt_theirs = torch.optim.Adam(theirs, lr=1e-2, weight_decay=weight_decay)
    for step in range(25):
        lr = 1e-2 * (0.5 + 0.5 * torch.cos(torch.tensor(step / 25.0 * 3.14159)).item())
        for g in opt_theirs.param_groups:
            g["lr"] = lr
        for params in (ours, theirs):
            loss = (params[0].sin() ** 2).sum() + (params[1] ** 3).sum()
            loss.backward()
        opt_ours.step(lr)
        opt_theirs.step()
        opt_ours.zero_grad()
        opt_theirs.zero_grad()
        for a, b in zip(ours, theirs):
            torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)


def test_parameters_without_gradient_are_left_alone():
    p = torch.ones(3, requires_grad=True)
    q = torch.ones(3, requires_grad=True)
    opt = Adam([p, q])
    (p * 2).sum().backward()
    opt.step(0.1)
    assert torch.equal(q, torch.ones(3))
    assert not torch.equal(p, torch.ones(3))
