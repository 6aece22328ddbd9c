"""Transition replay with preallocated arrays (capacity 1e6 by default, paper Table 1).

A transition stores the joint observation (all agents' observations concatenated, the input of
a centralised critic), the joint action, every agent's reward (a team reward is stored once per
agent: :func:`per_agent_rewards`), the next joint observation and the termination flag.
Per-agent actor inputs are gathered from the joint observation when sampled. Arrays are
allocated once with ``np.zeros``, whose pages the system only commits when written, so a large
capacity costs memory only as the buffer fills.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

__all__ = ["Batch", "ReplayBuffer", "per_agent_rewards"]


def per_agent_rewards(rew: np.ndarray, n_agents: int, team_dims: int = 1) -> np.ndarray:
    """Rewards as (..., A), one per agent: a team reward (``team_dims`` axes, e.g. (B,)) is
    every agent's; per-agent rewards (one more axis, of A entries) are returned as they are."""
    rew = np.asarray(rew)
    if rew.ndim == team_dims:
        return np.broadcast_to(rew[..., None], (*rew.shape, n_agents))
    if rew.ndim == team_dims + 1 and rew.shape[-1] == n_agents:
        return rew
    raise ValueError(
        f"rewards of shape {rew.shape}: expected a team reward of {team_dims} axes or one more "
        f"axis of {n_agents} agents"
    )


@dataclass
class Batch:
    """A sampled minibatch as tensors: obs (N, D), act (N, A, act_dim), rew (N, A) per agent
    (or (N,), a team reward, in hand-built batches), next_obs, done (N,)."""

    obs: torch.Tensor
    act: torch.Tensor
    rew: torch.Tensor
    next_obs: torch.Tensor
    done: torch.Tensor


class ReplayBuffer:
    """Ring buffer of joint transitions."""

    #: the arrays a checkpoint keeps only the rows in use of (:mod:`ugvbench.algos.core.state`)
    filled_arrays: ClassVar[tuple[str, ...]] = ("obs", "next_obs", "act", "rew", "done")

    def __init__(self, capacity: int, obs_dim: int, n_agents: int, act_dim: int) -> None:
        if capacity < 1:
            raise ValueError(f"buffer_size: must be at least 1, got {capacity}")
        self.capacity = int(capacity)
        self.obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), dtype=np.float32)
        self.act = np.zeros((capacity, n_agents, act_dim), dtype=np.float32)
        self.rew = np.zeros((capacity, n_agents), dtype=np.float32)
        self.done = np.zeros(capacity, dtype=np.float32)
        self.n_agents = n_agents
        self.size = 0
        self._next = 0

    def __len__(self) -> int:
        return self.size

    def filled_rows(self) -> int:
        """Rows of the arrays in use (all of them once the ring has wrapped)."""
        return self.size

    def add(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        done: np.ndarray,
    ) -> None:
        """Store a batch of B transitions: obs (B, D), act (B, A, act_dim), rew (B,) for the
        team or (B, A) per agent, next_obs (B, D), done (B,)."""
        n = obs.shape[0]
        idx = (self._next + np.arange(n)) % self.capacity
        self.obs[idx] = obs
        self.act[idx] = act
        self.rew[idx] = per_agent_rewards(rew, self.n_agents)
        self.next_obs[idx] = next_obs
        self.done[idx] = done
        self._next = int((self._next + n) % self.capacity)
        self.size = min(self.size + n, self.capacity)

    def sample(self, batch_size: int, rng: np.random.Generator) -> Batch:
        """A uniform minibatch (with replacement, as openai/maddpg)."""
        return Batch(**self.rows(rng.integers(0, self.size, size=batch_size)))

    def rows(self, idx: np.ndarray) -> dict[str, torch.Tensor]:
        """The stored transitions at ``idx`` as tensors, by field name."""
        return {
            "obs": torch.from_numpy(self.obs[idx]),
            "act": torch.from_numpy(self.act[idx]),
            "rew": torch.from_numpy(self.rew[idx]),
            "next_obs": torch.from_numpy(self.next_obs[idx]),
            "done": torch.from_numpy(self.done[idx]),
        }
