"""Optimisation pieces shared by every learner: soft target updates, per-agent gradient clipping,
learning-rate changes that keep optimiser state, and Gaussian exploration."""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import torch
from torch import nn

__all__ = [
    "adam",
    "agent_rewards",
    "clip_grad_norm_per_net",
    "gaussian_explore",
    "masked_mean",
    "set_lr",
    "soft_update",
    "twin_min",
]


def agent_rewards(rew: torch.Tensor, team_dims: int = 1) -> torch.Tensor:
    """Rewards for per-agent targets: per-agent rewards (..., A) with the agents moved first,
    (A, ...); a team reward (``team_dims`` axes: (N,), or (T, N) for episodes) as it is, which
    broadcasts over the agents' targets."""
    return rew if rew.dim() == team_dims else rew.movedim(-1, 0)


def masked_mean(x: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
    """Mean of ``x`` over its trailing ``mask.dim()`` axes, counting only ``mask > 0``: x
    (..., T, N) with a mask (T, N) of valid episode steps, or (A, N) with a mask (N,) of real
    samples; None: the mean over the last axis. Invalid entries are selected out (not
    multiplied by zero), so whatever they hold is ignored."""
    if mask is None:
        return x.mean(dim=-1)
    dims = tuple(range(-mask.dim(), 0))
    total = torch.where(mask > 0, x, torch.zeros((), dtype=x.dtype)).sum(dim=dims)
    return total / mask.sum().clamp(min=1.0)


def twin_min(q: torch.Tensor) -> torch.Tensor:
    """The min over each agent's twin critics: ``q`` (2A, ...) holds Q^1 of every agent, then
    Q^2; returns min(Q^1_i, Q^2_i), (A, ...)."""
    a = q.shape[0] // 2
    return torch.minimum(q[:a], q[a:])


@torch.no_grad()
def soft_update(target: nn.Module, source: nn.Module, tau: float) -> None:
    """Polyak averaging ``target <- (1 - tau) target + tau source``."""
    t = list(target.parameters())
    s = list(source.parameters())
    torch._foreach_lerp_(t, s, tau)


@torch.no_grad()
def clip_grad_norm_per_net(params: Iterable[nn.Parameter], max_norm: float) -> torch.Tensor:
    """Clip the gradient norm of each stacked network separately (leading axis = network).

    Equivalent to ``clip_grad_norm_`` on each agent's own parameters, as separate per-agent
    optimisers would do. Returns the per-network norms before clipping.
    """
    grads = [p.grad for p in params if p.grad is not None]
    if not grads:
        return torch.zeros(0)
    sq = torch.stack([g.pow(2).flatten(1).sum(1) for g in grads]).sum(0)  # (n,)
    norms = sq.sqrt()
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)
    for g in grads:
        g.mul_(scale.view(-1, *([1] * (g.dim() - 1))))
    return norms


def adam(params: Iterable[nn.Parameter], **kwargs: float) -> torch.optim.Adam:
    """``torch.optim.Adam`` with its fused kernel: one pass over all the parameters per step
    instead of a dozen small operations per tensor (about 3x faster for a stack of
    networks); the update is Adam's, to float rounding."""
    return torch.optim.Adam(params, fused=True, **kwargs)


def set_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
    """Change the learning rate in place; Adam's moment estimates are kept (SPEC 8)."""
    for group in optimizer.param_groups:
        group["lr"] = float(lr)


def gaussian_explore(
    action: np.ndarray, std: float, rng: np.random.Generator, low: float = -1.0, high: float = 1.0
) -> np.ndarray:
    """Add N(0, std^2) noise to deterministic actions and clip to the action box."""
    if std <= 0:
        return np.clip(action, low, high)
    return np.clip(action + rng.normal(0.0, std, size=action.shape), low, high)
