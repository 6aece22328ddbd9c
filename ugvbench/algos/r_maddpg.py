"""R-MADDPG (Wang, Everett, How 2020, "R-MADDPG for Partially Observable Environments and
Limited Communication"; reference code marlbenchmark/off-policy, ``rmaddpg``): MADDPG with
recurrent actors and recurrent centralised critics, trained on whole episodes.

Each agent i has a recurrent deterministic actor mu_i (tanh onto [-1, 1]^2) over its own
observations so far, and a recurrent centralised critic Q_i over the joint observations and
actions so far. The networks have marlbenchmark's shape: a ReLU layer, a GRU of ``hidden``
units, a linear output (without marlbenchmark's LayerNorms and input feature normalisation
[C]: no other method here normalises). Hidden states start at zero at every episode start;
the acting policy carries its hidden state from step to step (zeroed in ``begin_episodes``).

One gradient step, for every agent at once (agents stacked), on N whole episodes from the
episode replay, with m_t the validity mask (1 on the steps an episode had) and, as in
marlbenchmark, the critics' histories built from the replayed sequence:

    h_t      = GRU_i(h_{t-1}, [x_t, a_t]),  h_{-1} = 0       (critic history, replayed actions)
    Q_i,t    = Q_i(h_{t-1}; x_t, a_t) = out_i(h_t)
    a'_j,t+1 = mu'_j(o_j,0 .. o_j,t+1)                        (target actors over the episode)
    y_t      = r_t + gamma (1 - d_t) Q'_i(h'_t; x_{t+1}, a'_{1,t+1}, .., a'_{N,t+1})
    L_Q      = sum_t m_t (Q_i,t - y_t)^2 / sum_t m_t           (sums also over the N episodes)
    L_mu     = -sum_t m_t Q_i(h_{t-1}; x_t, a_1,t, .., mu_i(o_i,0..t), .., a_N,t) / sum_t m_t
               + actor_reg * sum_t m_t mean(pre-tanh output^2) / sum_t m_t

h'_t is the target critic's history on the replayed sequence; in L_mu the critic's history is
the replayed one too (no gradient reaches the actor through it), and agent i's action at step t
comes from its actor run over the episode, so L_mu and L_Q backpropagate through the whole
episode (BPTT over its 25 steps). Then Polyak updates of the targets with ``tau``.

Everything else is MADDPG's (:mod:`ugvbench.algos.maddpg`): openai/maddpg's gradient norm
clipping at 0.5 per network and the actor regulariser, the other agents' replayed actions in
L_mu, bootstrapped truncations, and the cadence: one gradient step per agent every
``update_every`` environment transitions, counted in transitions as for every method.

Counting in episodes: the replay holds ``buffer_size`` = 40,000 episodes (Table 1's 1e6
transitions / 25 steps); a minibatch is ``batch_size`` = 16 whole episodes (400 transitions;
see the config for why not 20 or 32); learning starts once the replay holds
``learning_starts`` = 12,800 transitions of complete episodes (Table 1's 512 x 25 = 512
episodes), so gradient steps fall due exactly as MADDPG's do; steps that fall due while no
episode is complete yet are skipped like those before learning starts.

The recurrent networks are :class:`ugvbench.algos.core.recurrent.StackedGRUNet` with
``torch.nn.GRU``'s uniform initialisation (marlbenchmark/off-policy's), all agents stacked.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import agent_rewards, gaussian_explore, masked_mean
from ugvbench.algos.core.episode_replay import EpisodeBatch, EpisodeReplayBuffer
from ugvbench.algos.core.recurrent import StackedGRUNet
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.fields import INT_MAX, REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

#: The reference code of R-MADDPG.
_OFF = "[R marlbenchmark/off-policy]"

__all__ = ["RMADDPG", "RMADDPGConfig"]


@config_dataclass
class RMADDPGConfig(MADDPGConfig):
    """R-MADDPG hyperparameters: MADDPG's (paper Table 1 [P], openai/maddpg) with the replay
    and minibatch counted in whole episodes. [R marlbenchmark/off-policy]: its rmaddpg."""

    # Table 1's 512 transitions would be ~20 episodes, marlbenchmark's rmaddpg uses 32; 20
    # projected the paper-scale run (ugvbench bench train) to 627 s for R-MADDPG and 680 s for
    # RMATD3, over the budget of 4 x MADDPG's 160 s; 16 projects to 534 s and 570 s
    batch_size: int = _f(
        16,
        "[C]",
        "Minibatch in episodes: 400 transitions per gradient step (marlbenchmark: 32; the "
        "paper-scale run's time budget, docs/algorithms.md).",
        ge=1,
        le=65_536,
    )
    buffer_size: int = _f(
        40_000,
        "[P Table 1]",
        "Replay capacity in episodes: 1e6 transitions / 25 steps.",
        ge=1,
        le=10**7,
    )
    learning_starts: int = _f(
        512 * 25,
        "[P Table 1, R openai/maddpg]",
        "Transitions (= 512 whole episodes) before the first gradient step, the same start as "
        "every method; counted in transitions of complete episodes in the replay; at least one "
        "stored episode.",
        ge=1,
        le=INT_MAX,
    )
    hidden: int = _f(
        64,
        f"[P Table 1, {_OFF[1:]}",
        "Units per hidden layer (marlbenchmark's GRU hidden_size 64).",
        ge=1,
        le=1_024,
    )
    layers: int = _f(
        2,
        f"[P Table 1, {_OFF[1:]}",
        "Hidden layers: a ReLU layer then the GRU, so at least 2.",
        ge=2,
        le=8,
    )
    noise_std: float = _f(
        0.1,
        f"[C, {_OFF[1:]}",
        "Std of the Gaussian exploration (also marlbenchmark's act_noise_std).",
        ge=0,
        le=REAL_MAX,
    )


class RMADDPG(MADDPG):
    """R-MADDPG for continuous actions; see the module docstring for the losses.

    ``policy`` takes observation sequences (T, N, D); ``act`` steps the acting hidden state
    ``self.hidden`` (A, B, hidden), which ``begin_episodes`` zeroes (and ``act`` zeroes too when
    none is held for B environments).
    """

    name: ClassVar[str] = "r-maddpg"
    config: RMADDPGConfig

    def __init__(self, spec: EnvSpec, config: RMADDPGConfig, seed: int) -> None:
        super().__init__(spec, config, seed)
        self.hidden: torch.Tensor | None = None  # the acting policy's (A, B, hidden)

    @classmethod
    def replay_fill(cls, config: Any, before: int, step: int, num_envs: int, max_steps: int) -> int:
        """Whole episodes are stored when they end: the batch's at its last step (up to the
        replay's ``buffer_size`` episodes)."""
        stored = before + (num_envs * max_steps if step == max_steps else 0)
        return min(stored, config.buffer_size * max_steps)

    def make_networks(self) -> tuple[StackedGRUNet, StackedGRUNet]:
        """Recurrent actors and critics (torch.nn.GRU's initialisation, as the reference)."""
        c, s = self.config, self.spec
        actor = StackedGRUNet(
            s.n_agents, s.max_obs_dim, self.actor_out, c.hidden, c.layers, s.obs_dims
        )
        critic = StackedGRUNet(
            self.n_critics, self.critic_in_dim, self.critic_out, c.hidden, c.layers
        )
        return actor, critic

    def make_buffer(self) -> EpisodeReplayBuffer:
        """Whole episodes: ``buffer_size`` of them, of the environment's ``max_steps``."""
        s = self.spec
        return EpisodeReplayBuffer(
            self.config.buffer_size, s.max_steps, s.joint_obs_dim, s.n_agents, s.act_dim
        )

    # --- acting ----------------------------------------------------------------------------
    def begin_episodes(self, num_envs: int, explore: bool) -> None:
        """Zero the acting hidden states; store an unfinished episode as it is (masked)."""
        self.buffer.flush()
        self.hidden = torch.zeros(self.spec.n_agents, num_envs, self.config.hidden)

    def policy(
        self, obs_seq: torch.Tensor, target: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Deterministic actions (A, T, N, act_dim) over joint observation sequences (T, N, D)
        from zero hidden states, and their pre-tanh values."""
        net = self.actor_target if target else self.actor
        t, n = obs_seq.shape[:2]
        x = self.actor_inputs(obs_seq.flatten(0, 1)).view(self.spec.n_agents, t, n, -1)
        pre, _ = net(x)
        return torch.tanh(pre), pre

    @torch.no_grad()
    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """One step of mu from the carried hidden states, plus Gaussian noise when exploring."""
        x = self.actor_inputs(torch.from_numpy(self.joint(obs)))  # (A, B, max_obs)
        if self.hidden is None or self.hidden.shape[1] != x.shape[1]:
            self.hidden = torch.zeros(self.spec.n_agents, x.shape[1], self.config.hidden)
        pre, self.hidden = self.actor.step(x, self.hidden)
        a = torch.tanh(pre).transpose(0, 1).numpy().astype(np.float64)  # (B, A, act_dim)
        return gaussian_explore(a, self.config.noise_std, self.rng) if explore else a

    # --- learning (MADDPG's observe, update, critic_step and actor_step drive these) ---------
    def critic_history(
        self, net: StackedGRUNet, batch: EpisodeBatch, nets: slice | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Without gradients: the hidden states h_t (k, T, N, H) of critics ``net`` after the
        replayed steps 0..t, and the hidden projections W_h h + b_h of h_{-1} = 0 .. h_{T-1}
        (k, T + 1, N, 3H) (:meth:`StackedGRUNet.history`)."""
        return net.history(self.critic_input(batch.obs, batch.act.flatten(2)), nets=nets)

    def q_values(self, batch: EpisodeBatch) -> torch.Tensor:
        """Q_i,t on the replayed sequences, (n_critics, T, N)."""
        return self.critic(self.critic_input(batch.obs, batch.act.flatten(2)))[0].squeeze(-1)

    def target_actions(self, batch: EpisodeBatch) -> torch.Tensor:
        """a'_{t+1} (A, T, N, act_dim): the target actors run over o_0 .. o_T."""
        obs = torch.cat([batch.obs[:1], batch.next_obs])
        next_act, _ = self.policy(obs, target=True)
        return next_act[:, 1:]

    def target_q(self, batch: EpisodeBatch, next_act: torch.Tensor) -> torch.Tensor:
        """Q'_i(h'_t; x_{t+1}, a'_{t+1}), (n_critics, T, N): one step of the target critics from
        their replayed histories, for all t at once."""
        t, n = batch.mask.shape
        h, gh = self.critic_history(self.critic_target, batch)
        x = self.critic_input(
            batch.next_obs.flatten(0, 1), self.joint_actions(next_act.flatten(1, 2))
        )
        q, _ = self.critic_target.step(x, h.flatten(1, 2), gh=gh[:, 1:].flatten(1, 2))
        return q.view(-1, t, n)

    def td_target(self, batch: EpisodeBatch) -> torch.Tensor:
        """y_t = r_t + gamma (1 - d_t) Q'_i(h'_t; x_{t+1}, mu'(o_{..t+1})), shaped (A, T, N)."""
        with torch.no_grad():
            q_next = self.target_q(batch, self.target_actions(batch))
            r = agent_rewards(batch.rew, team_dims=2)  # (A, T, N) or (T, N)
            return r + self.config.gamma * (1.0 - batch.done) * q_next

    def critic_loss(self, batch: EpisodeBatch, y: torch.Tensor) -> torch.Tensor:
        """Per-agent squared TD error averaged over the valid steps, (A,)."""
        return masked_mean((self.q_values(batch) - y).pow(2), batch.mask)

    def actor_loss(self, batch: EpisodeBatch) -> torch.Tensor:
        """Per-agent -Q_i over the valid steps, agent i's actions from its actor run over the
        episode, the others' from the replay; the critic's history is the replayed one."""
        a, (t, n) = self.spec.n_agents, batch.mask.shape
        mu, pre = self.policy(batch.obs)  # (A, T, N, act_dim)
        h, gh = self.critic_history(self.critic, batch, nets=slice(0, a))
        h_prev = F.pad(h, (0, 0, 0, 0, 1, 0))[:, :-1]  # h_{t-1}, h_{-1} = 0
        critic_in = self.with_own_actions(batch.flat(), mu.flatten(1, 2))  # (A, T * N, in)
        q = self.q_after_history(critic_in, h_prev.flatten(1, 2), gh[:, :-1].flatten(1, 2))
        reg = masked_mean(pre.pow(2).mean(dim=-1), batch.mask)
        return -masked_mean(q.view(a, t, n), batch.mask) + self.config.actor_reg * reg

    def q_after_history(
        self, critic_in: torch.Tensor, h_prev: torch.Tensor, gh: torch.Tensor
    ) -> torch.Tensor:
        """Q_i for agent i's actor loss, (A, T * N): one step of agent i's (first) critic from
        the history ``h_prev``, whose hidden projection is ``gh``."""
        q, _ = self.critic.step(critic_in, h_prev, nets=slice(0, self.spec.n_agents), gh=gh)
        return q.squeeze(-1)
