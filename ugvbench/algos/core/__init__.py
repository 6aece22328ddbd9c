"""Shared algorithm core: stacked networks, replay, target updates, exploration (written once)."""

from ugvbench.algos.core.networks import SplitInput, StackedLinear, StackedMLP
from ugvbench.algos.core.replay import Batch, ReplayBuffer
from ugvbench.algos.core.training import (
    adam,
    agent_rewards,
    clip_grad_norm_per_net,
    gaussian_explore,
    masked_mean,
    set_lr,
    soft_update,
    twin_min,
)

__all__ = [
    "Batch",
    "ReplayBuffer",
    "SplitInput",
    "StackedLinear",
    "StackedMLP",
    "adam",
    "agent_rewards",
    "clip_grad_norm_per_net",
    "gaussian_explore",
    "masked_mean",
    "set_lr",
    "soft_update",
    "twin_min",
]
