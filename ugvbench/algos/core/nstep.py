"""n-step transitions (D4PG, Barth-Maron et al. 2018) for B environments stepped in lockstep.

The buffer is fed one environment step of B transitions at a time, as
:meth:`ReplayBuffer.add` is, and keeps the last ``n`` steps of every environment. Once a window
holds ``n`` steps it stores, for the window's first step t,

    (o_t, a_t, R_t = sum_{k<n} gamma^k r_{t+k}, o_{t+n}, d, gamma^n)

and drops that step. At the end of an episode (every ``episode_length`` steps, or when
:meth:`NStepReplayBuffer.flush` is called) the k < n steps left are stored as shorter tails with
their own discount gamma^k, each bootstrapping from the episode's last next observation (time
limits are truncations, so the tails bootstrap). Rewards after a termination inside the window
are not summed, and ``d`` is 1 when any step of the window terminated; the target then ignores
the bootstrap, so which next observation is stored does not matter.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from ugvbench.algos.core.replay import Batch, ReplayBuffer, per_agent_rewards

__all__ = ["NStepBatch", "NStepReplayBuffer"]


@dataclass
class NStepBatch(Batch):
    """A minibatch of n-step transitions: ``rew`` is the discounted n-step return and
    ``discount`` (N,) the factor gamma^k of the bootstrap (k = n, or less for a tail)."""

    discount: torch.Tensor


class NStepReplayBuffer(ReplayBuffer):
    """A :class:`ReplayBuffer` of n-step transitions; ``add`` takes one step of B environments."""

    filled_arrays: ClassVar[tuple[str, ...]] = (*ReplayBuffer.filled_arrays, "discount")

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        n_agents: int,
        act_dim: int,
        n_step: int,
        gamma: float,
        episode_length: int,
    ) -> None:
        if n_step < 1:
            raise ValueError(f"n_step: must be at least 1, got {n_step}")
        if episode_length < 1:
            raise ValueError(f"episode_length: must be at least 1, got {episode_length}")
        super().__init__(capacity, obs_dim, n_agents, act_dim)
        self.n_step = int(n_step)
        self.gamma = float(gamma)
        self.episode_length = int(episode_length)
        self.discount = np.zeros(capacity, dtype=np.float32)
        # the steps not yet stored: (obs, act, rew, done) per step, oldest first
        self._window: deque[tuple[np.ndarray, ...]] = deque()
        self._last_next_obs: np.ndarray | None = None
        self._steps = 0  # steps of the current episode

    def add(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        done: np.ndarray,
    ) -> None:
        """Record one step of B environments: obs (B, D), act (B, A, act_dim), rew (B,) or
        (B, A), ...; store the n-step transition it completes, and the tails when the episode
        ends."""
        if self._window and obs.shape[0] != self._window[0][0].shape[0]:
            raise ValueError(
                f"NStepReplayBuffer: {obs.shape[0]} environments in the middle of an episode "
                f"of {self._window[0][0].shape[0]}; call flush() between episodes"
            )
        self._window.append((obs, act, per_agent_rewards(rew, self.n_agents), done))
        self._last_next_obs = next_obs
        self._steps += 1
        if len(self._window) == self.n_step:
            self._store_oldest()
        if self._steps >= self.episode_length:
            self.flush()

    def flush(self) -> None:
        """End the episode: store the remaining steps as tails discounted by gamma^k."""
        while self._window:
            self._store_oldest()
        self._steps = 0

    def _store_oldest(self) -> None:
        """Store the window's first step as a k-step transition (k = steps in the window)."""
        obs, act = self._window[0][0], self._window[0][1]
        rew = np.stack([w[2] for w in self._window]).astype(np.float64)  # (k, B, A)
        done = np.stack([w[3] for w in self._window]).astype(np.float64)
        alive = np.cumprod(1.0 - done, axis=0)  # no termination up to and including step j
        counted = np.concatenate([np.ones_like(alive[:1]), alive[:-1]])  # none before step j
        k = len(self._window)
        powers = self.gamma ** np.arange(k, dtype=np.float64)
        ret = ((powers[:, None] * counted)[..., None] * rew).sum(0)  # (B, A)
        idx = (self._next + np.arange(obs.shape[0])) % self.capacity
        assert self._last_next_obs is not None
        super().add(obs, act, ret, self._last_next_obs, 1.0 - alive[-1])
        self.discount[idx] = self.gamma**k
        self._window.popleft()

    def sample(self, batch_size: int, rng: np.random.Generator) -> NStepBatch:
        """A uniform minibatch (with replacement), with each transition's discount."""
        idx = rng.integers(0, self.size, size=batch_size)
        return NStepBatch(**self.rows(idx), discount=torch.from_numpy(self.discount[idx]))
