"""Episode replay for recurrent learners: whole episodes, sampled as time-major sequences.

A slot holds one episode of up to ``episode_length`` steps: per step the joint observation, the
joint action, every agent's reward, the next joint observation, the termination flag, and a
validity mask. The mask is 1 on the steps the episode had: a shorter episode (one that ended
early, or was cut short by :meth:`EpisodeReplayBuffer.flush`) is zero-padded, and the steps
after a termination are not valid either. Losses are averaged over the valid steps only.

The buffer is fed like :class:`~ugvbench.algos.core.replay.ReplayBuffer`: one environment step of
B transitions at a time (:meth:`EpisodeReplayBuffer.add`); it keeps the steps of the B running
episodes and stores them when ``episode_length`` steps are in, or when ``flush`` is called.
Whole episodes can also be stored at once (:meth:`EpisodeReplayBuffer.add_episodes`).

Sizes: ``capacity`` counts episodes; ``len(buffer)`` counts the valid transitions stored, as a
transition replay's does, so that the off-policy cadence (``learning_starts``) reads the same
for both. Paper Table 1's replay of 1e6 transitions is 1e6 / 25 = 40,000 episodes of 25 steps.
Arrays are allocated once with ``np.zeros`` (pages are committed only when written): 40,000
episodes take what a 1e6-transition :class:`ReplayBuffer` takes, plus the mask.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from ugvbench.algos.core.replay import Batch, per_agent_rewards

__all__ = ["EpisodeBatch", "EpisodeReplayBuffer"]


@dataclass
class EpisodeBatch:
    """A minibatch of N episodes of T steps, time first: obs (T, N, D), act (T, N, A, act_dim),
    rew (T, N, A) per agent (or (T, N), a team reward, in hand-built batches), next_obs
    (T, N, D), done (T, N), mask (T, N) (1.0 on valid steps)."""

    obs: torch.Tensor
    act: torch.Tensor
    rew: torch.Tensor
    next_obs: torch.Tensor
    done: torch.Tensor
    mask: torch.Tensor

    def flat(self) -> Batch:
        """The T * N steps as a transition :class:`Batch` (row t * N + n is step t of episode n)."""
        return Batch(
            obs=self.obs.flatten(0, 1),
            act=self.act.flatten(0, 1),
            rew=self.rew.flatten(0, 1),
            next_obs=self.next_obs.flatten(0, 1),
            done=self.done.flatten(),
        )


class EpisodeReplayBuffer:
    """Ring buffer of whole episodes (``capacity`` episodes of ``episode_length`` steps)."""

    #: the arrays a checkpoint keeps only the episodes in use of
    filled_arrays: ClassVar[tuple[str, ...]] = ("obs", "next_obs", "act", "rew", "done", "mask")

    def __init__(
        self, capacity: int, episode_length: int, obs_dim: int, n_agents: int, act_dim: int
    ) -> None:
        if capacity < 1:
            raise ValueError(f"buffer_size: must be at least 1 episode, got {capacity}")
        if episode_length < 1:
            raise ValueError(f"episode_length: must be at least 1, got {episode_length}")
        c, t = int(capacity), int(episode_length)
        self.capacity, self.episode_length = c, t
        self.obs = np.zeros((c, t, obs_dim), dtype=np.float32)
        self.next_obs = np.zeros((c, t, obs_dim), dtype=np.float32)
        self.act = np.zeros((c, t, n_agents, act_dim), dtype=np.float32)
        self.rew = np.zeros((c, t, n_agents), dtype=np.float32)
        self.n_agents = n_agents
        self.done = np.zeros((c, t), dtype=np.float32)
        self.mask = np.zeros((c, t), dtype=np.float32)
        self.episodes = 0  # episodes stored
        self.transitions = 0  # valid steps stored
        self._next = 0
        self._steps: list[tuple[np.ndarray, ...]] = []  # the running episodes' steps so far

    def __len__(self) -> int:
        """Valid transitions stored (the cadence's ``learning_starts`` counts these)."""
        return self.transitions

    def filled_rows(self) -> int:
        """Episodes of the arrays in use (all of them once the ring has wrapped)."""
        return self.episodes

    # --- storing -------------------------------------------------------------------------------
    def add(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        done: np.ndarray,
    ) -> None:
        """Record one step of B running episodes: obs (B, D), act (B, A, act_dim), rew (B,) for
        the team or (B, A) per agent, next_obs (B, D), done (B,); the episodes are stored after
        ``episode_length`` steps."""
        if self._steps and obs.shape[0] != self._steps[0][0].shape[0]:
            raise ValueError(
                f"EpisodeReplayBuffer: {obs.shape[0]} environments in the middle of an episode "
                f"of {self._steps[0][0].shape[0]}; call flush() between episodes"
            )
        self._steps.append((obs, act, per_agent_rewards(rew, self.n_agents), next_obs, done))
        if len(self._steps) == self.episode_length:
            self.flush()

    def flush(self) -> None:
        """Store the running episodes as they are (shorter ones are padded and masked)."""
        if not self._steps:
            return
        obs, act, rew, next_obs, done = (
            np.stack(x, axis=1) for x in zip(*self._steps, strict=True)
        )
        self._steps = []
        self.add_episodes(obs, act, rew, next_obs, done)

    def add_episodes(
        self,
        obs: np.ndarray,
        act: np.ndarray,
        rew: np.ndarray,
        next_obs: np.ndarray,
        done: np.ndarray,
    ) -> None:
        """Store B episodes of L <= episode_length steps: obs (B, L, D), act (B, L, A, act_dim),
        rew (B, L) or (B, L, A), next_obs (B, L, D), done (B, L). A step is valid if it is one
        of the L and no earlier step terminated (the terminating step itself is valid)."""
        if rew.shape[1] > self.episode_length:
            raise ValueError(
                f"EpisodeReplayBuffer: episodes of {rew.shape[1]} steps exceed episode_length "
                f"{self.episode_length}"
            )
        keep = slice(-self.capacity, None)  # more episodes than slots: the newest fill them
        rew = per_agent_rewards(rew, self.n_agents, team_dims=2)
        obs, act, rew, next_obs, done = obs[keep], act[keep], rew[keep], next_obs[keep], done[keep]
        b, length = done.shape
        ended_before = np.cumsum(done, axis=1) - done > 0  # a termination at an earlier step
        values = {
            "obs": obs,
            "act": act,
            "rew": rew,
            "next_obs": next_obs,
            "done": done,
            "mask": (~ended_before).astype(np.float32),
        }
        idx = (self._next + np.arange(b)) % self.capacity
        self.transitions -= int(self.mask[idx].sum())  # the episodes overwritten (0 if empty)
        for name, value in values.items():
            arr = getattr(self, name)
            arr[idx] = 0.0  # the slot may hold a longer, older episode
            arr[idx, :length] = value
        self.transitions += int(values["mask"].sum())
        self._next = int((self._next + b) % self.capacity)
        self.episodes = min(self.episodes + b, self.capacity)

    # --- sampling ------------------------------------------------------------------------------
    def sample(self, batch_size: int, rng: np.random.Generator) -> EpisodeBatch:
        """``batch_size`` episodes drawn uniformly (with replacement), time first."""
        if self.episodes == 0:
            raise ValueError("EpisodeReplayBuffer: cannot sample from an empty buffer")
        idx = rng.integers(0, self.episodes, size=batch_size)

        def seq(arr: np.ndarray) -> torch.Tensor:
            return torch.from_numpy(np.ascontiguousarray(arr[idx].swapaxes(0, 1)))

        return EpisodeBatch(
            obs=seq(self.obs),
            act=seq(self.act),
            rew=seq(self.rew),
            next_obs=seq(self.next_obs),
            done=seq(self.done),
            mask=seq(self.mask),
        )
