"""Adam, the update torch.optim.Adam makes with its defaults, without torch.optim.

Why: the first torch.optim optimizer of a process imports torch._dynamo (~2 s on
this CPU, more than a tenth of training a new object), which the estimator's
few-parameter training never uses. Same update as torch.optim.Adam
(betas 0.9 / 0.999, eps 1e-8, L2 weight decay added to the gradient, bias
correction); tests/test_adam.py checks it against torch.optim.Adam step by step.
"""
from __future__ import annotations

import math

import torch


class Adam:
    """Adam over a list of parameters; the learning rate is given to each step (a schedule sets it)."""

    def __init__(self, params, weight_decay: float = 0.0, betas: tuple[float, float] = (0.9, 0.999),
                 eps: float = 1e-8):
        self.params = [p for p in params if p.requires_grad]
        self.weight_decay = float(weight_decay)
        self.beta1, self.beta2 = (float(b) for b in betas)
        self.eps = float(eps)
        self.steps = 0
        self._m = [torch.zeros_like(p) for p in self.params]
        self._v = [torch.zeros_like(p) for p in self.params]

    def zero_grad(self) -> None:
        for p in self.params:
            p.grad = None

    @torch.no_grad()
    def step(self, lr: float) -> None:
        self.steps += 1
        bc1 = 1.0 - self.beta1 ** self.steps
        bc2_sqrt = math.sqrt(1.0 - self.beta2 ** self.steps)
        for p, m, v in zip(self.params, self._m, self._v):
            if p.grad is None:
                continue
            g = p.grad if self.weight_decay == 0 else p.grad.add(p, alpha=self.weight_decay)
            m.lerp_(g, 1.0 - self.beta1)
            v.mul_(self.beta2).addcmul_(g, g, value=1.0 - self.beta2)
            denom = (v.sqrt() / bc2_sqrt).add_(self.eps)
            p.addcdiv_(m, denom, value=-lr / bc1)
