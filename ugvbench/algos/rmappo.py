"""RMAPPO: MAPPO with recurrent actors and critics (Yu et al. 2022; marlbenchmark/on-policy,
``--algorithm_name rmappo``). The losses and schedule are MAPPO's (:mod:`ugvbench.algos.mappo`);
what changes is the networks and how a rollout is cut into minibatches.

Each agent's actor is o_i -> ReLU layer -> GRU -> action mean, with state h^pi_{i,t}; each
critic is x -> ReLU layer -> GRU -> V_i, with h^V_{i,t} (``layers`` = 2 counts the GRU as the
second hidden layer, as R-MADDPG here; the reference's MLPBase has two ReLU layers before its
RNNLayer). The states start at zero with every batch of episodes (``begin_episodes``) and are
carried through its 25 steps; the rollout stores the states that entered each step.

Training data come as the reference's recurrent generator cuts them: each agent's steps are laid
out environment after environment (episode after episode), that sequence is cut into chunks of
``data_chunk_length`` L = 10 consecutive steps, and every chunk is replayed through the GRUs from
the states stored at its first step; where a chunk runs into the next episode, the state is reset
to zero at the episode's first step (the reference's masks). So before the first gradient step
the chunks reproduce the rollout's log-probs and values. Minibatches are sets of whole chunks.
If B T is not a multiple of L, the last chunk is padded and its padding masked out of every
mean (the reference drops those steps).

The networks are :class:`ugvbench.algos.core.recurrent.StackedGRUNet` (all agents stacked,
``torch.nn.GRU``'s equations) with the reference's orthogonal GRU initialisation.

Choices [C] against the reference: no LayerNorm after the GRU; GRU weights orthogonal and biases
zero as in the reference, the MLP layers PyTorch's default initialisation.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import ClassVar

import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core.recurrent import StackedGRUNet
from ugvbench.algos.core.rollout import Rollout
from ugvbench.algos.mappo import MAPPO, MAPPOConfig, Minibatch
from ugvbench.fields import config_dataclass
from ugvbench.fields import sourced as _f

__all__ = ["RMAPPO", "RMAPPOConfig"]


@config_dataclass
class RMAPPOConfig(MAPPOConfig):
    """MAPPO's hyperparameters plus the chunk length of recurrent training."""

    layers: int = _f(
        2,
        "[P Table 1]",
        "Hidden layers: a ReLU layer then the GRU, so at least 2 (as R-MADDPG; the on-policy "
        "reference puts two ReLU layers before its GRU).",
        ge=2,
        le=8,
    )
    data_chunk_length: int = _f(
        10, "[R marlbenchmark/on-policy]", "Steps per chunk of recurrent training.", ge=1, le=1_000
    )


class RMAPPO(MAPPO):
    """Recurrent MAPPO; see the module docstring."""

    name: ClassVar[str] = "rmappo"
    config: RMAPPOConfig

    def __init__(self, spec: EnvSpec, config: RMAPPOConfig, seed: int) -> None:
        super().__init__(spec, config, seed)
        self.h_actor: torch.Tensor | None = None  # (A, B, H), entering the next step
        self.h_critic: torch.Tensor | None = None

    def build_networks(self) -> None:
        """Recurrent actors (action means) and critics (values), one per agent."""
        c, s = self.config, self.spec
        a = s.n_agents
        self.actor = StackedGRUNet(
            a, s.max_obs_dim, self.actor_out, c.hidden, c.layers, s.obs_dims, gru_init="orthogonal"
        )
        self.critic = StackedGRUNet(
            a, s.joint_obs_dim, 1, c.hidden, c.layers, gru_init="orthogonal"
        )
        with torch.no_grad():  # the reference's small initial action means
            self.actor.head.weight.mul_(c.output_gain)
            self.actor.head.bias.zero_()

    def begin_episodes(self, num_envs: int, explore: bool) -> None:
        """New episodes: the recurrent states start at zero."""
        shape = (self.spec.n_agents, num_envs, self.config.hidden)
        self.h_actor, self.h_critic = torch.zeros(shape), torch.zeros(shape)

    def _state(self, h: torch.Tensor | None, batch: int) -> torch.Tensor:
        if h is None:
            raise RuntimeError(f"{self.name}: call begin_episodes() before act()")
        if h.shape[1] != batch:
            raise ValueError(
                f"{self.name}: {batch} environments, but the episodes begun have {h.shape[1]}"
            )
        return h

    # --- one step, carrying the states ------------------------------------------------------
    def step_hidden(self) -> dict[str, torch.Tensor]:
        """The states entering the current step, stored with it for chunked training."""
        if self.h_actor is None or self.h_critic is None:
            raise RuntimeError(f"{self.name}: call begin_episodes() before act()")
        return {"actor": self.h_actor, "critic": self.h_critic}

    def step_mean(self, joint_obs: torch.Tensor) -> torch.Tensor:
        """Action means (A, B, act_dim); advances the actors' states."""
        h = self._state(self.h_actor, joint_obs.shape[0])
        mean, self.h_actor = self.actor(self.actor_inputs(joint_obs).unsqueeze(1), h)
        return mean[:, 0]

    def step_value(self, joint_obs: torch.Tensor) -> torch.Tensor:
        """Normalised values (A, B); advances the critics' states."""
        h = self._state(self.h_critic, joint_obs.shape[0])
        value, self.h_critic = self.critic(joint_obs.unsqueeze(0), h)
        return value[:, 0, :, 0]

    def bootstrap_value(self, rollout: Rollout) -> torch.Tensor:
        """V_i of the last next observation from the critics' states after the last step."""
        h = self._state(self.h_critic, rollout.next_obs.shape[0])
        return self.critic(rollout.next_obs.unsqueeze(0), h)[0][:, 0, :, 0]

    # --- chunks -----------------------------------------------------------------------------
    def minibatches(
        self, data: Rollout, adv: torch.Tensor, ret: torch.Tensor
    ) -> Iterator[Minibatch]:
        """The reference's recurrent generator: chunks of L consecutive steps of the rollout laid
        out environment by environment, with the states stored at each chunk's first step;
        shuffled and split ``num_mini_batch`` ways. Fields are time first within a chunk."""
        steps, b = data.steps, data.obs.shape[1]
        length, total = self.config.data_chunk_length, steps * b
        k = -(-total // length)  # chunks
        pos = torch.arange(k * length).view(k, length)  # position in the (env, time) layout
        valid = (pos < total).float().T  # (L, K)
        pos = pos.clamp(max=total - 1)  # padding repeats the last step; masked out
        start = (pos % steps == 0).float().T  # an episode's first step: reset the state

        def cut(x: torch.Tensor) -> torch.Tensor:  # (T, A, B, ...) -> (A, L, K, ...)
            x = x.movedim(0, 2).flatten(1, 2)[:, pos]  # (A, K, L, ...)
            return x.transpose(1, 2)

        obs = data.obs.transpose(0, 1).reshape(total, -1)[pos].transpose(0, 1)  # (L, K, D)
        act, logp, value = cut(data.act), cut(data.logp), cut(data.value)
        adv, ret = cut(adv.transpose(0, 1)), cut(ret.transpose(0, 1))
        first = pos[:, 0]
        h0 = {key: h.movedim(0, 2).flatten(1, 2)[:, first] for key, h in data.hidden.items()}
        perm = torch.from_numpy(self.rng.permutation(k))
        for idx in perm.tensor_split(self.config.num_mini_batch):
            yield Minibatch(
                obs=obs[:, idx].reshape(-1, obs.shape[-1]),
                act=act[:, :, idx].flatten(1, 2),
                logp=logp[:, :, idx].flatten(1, 2),
                value=value[:, :, idx].flatten(1, 2),
                ret=ret[:, :, idx].flatten(1, 2),
                adv=adv[:, :, idx].flatten(1, 2),
                mask=valid[:, idx].reshape(-1),
                hidden={key: h[:, idx] for key, h in h0.items()},
                episode_start=start[:, idx].reshape(-1),
            )

    def evaluate(self, mb: Minibatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Action means (A, N, act_dim) and values (A, N), replaying each chunk from its
        stored initial states (N = L n for n chunks, time first)."""
        assert mb.hidden is not None and mb.episode_start is not None
        n = mb.hidden["actor"].shape[1]
        steps = mb.obs.shape[0] // n
        reset = mb.episode_start.view(steps, n)
        x = self.actor_inputs(mb.obs).view(self.spec.n_agents, steps, n, -1)
        mean, _ = self.actor(x, mb.hidden["actor"], reset)
        value, _ = self.critic(mb.obs.view(steps, n, -1), mb.hidden["critic"], reset)
        return mean.flatten(1, 2), value.flatten(1, 3)
