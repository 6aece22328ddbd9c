"""RMATD3: R-MADDPG (:mod:`ugvbench.algos.r_maddpg`; Wang, Everett, How 2020) with MATD3's
three changes (:mod:`ugvbench.algos.matd3`; Ackermann et al. 2019, from TD3, Fujimoto et al.
2018): twin recurrent centralised critics, target policy smoothing, delayed actor and target
updates. marlbenchmark/off-policy's r_matd3 is the same combination on its R-MADDPG trainer:
twin recurrent critics whose histories (and the targets') are built from the replayed sequence,
the min of the twins in the target, and an actor update only every few critic steps.

Each agent i has twin recurrent critics Q_i^1, Q_i^2 (with targets) and one recurrent actor.
On N whole episodes, with m_t the validity mask and the critics' histories h_t built from the
replayed sequence (h_{-1} = 0), for every agent at once:

    a'_j,t+1 = clip(mu'_j(o_j,0 .. o_j,t+1) + clip(eps, -c, c), -1, 1),  eps ~ N(0, sigma^2)
    y_t      = r_t + gamma (1 - d_t) min_k Q'^k_i(h'^k_t; x_{t+1}, a'_{t+1})
    L_Q      = sum_k sum_t m_t (Q^k_i(h^k_{t-1}; x_t, a_t) - y_t)^2 / sum_t m_t
    L_mu     = -sum_t m_t Q^1_i(h^1_{t-1}; x_t, a_1,t, .., mu_i(o_i,0..t), .., a_N,t) / sum_t m_t
               + actor_reg * sum_t m_t mean(pre-tanh output^2) / sum_t m_t

L_Q is minimised on every gradient step; L_mu and the Polyak updates of all targets only on
every ``policy_delay``-th step (:class:`ugvbench.algos.td3.TD3Updates`, as MATD3).

The stacked critic holds 2A recurrent networks: 0..A-1 are Q^1 of each agent, A..2A-1 are Q^2.
"""

from __future__ import annotations

from typing import ClassVar

import torch

from ugvbench.algos.core import agent_rewards, masked_mean, twin_min
from ugvbench.algos.core.episode_replay import EpisodeBatch
from ugvbench.algos.matd3 import MATD3Config
from ugvbench.algos.r_maddpg import RMADDPG, RMADDPGConfig
from ugvbench.algos.td3 import TD3Updates
from ugvbench.fields import config_dataclass

__all__ = ["RMATD3", "RMATD3Config"]


@config_dataclass
class RMATD3Config(RMADDPGConfig, MATD3Config):
    """RMATD3 hyperparameters: R-MADDPG's (episodes; paper Table 1) and MATD3's TD3 settings
    (policy_noise 0.2, noise_clip 0.5, policy_delay 2; JohannesAck/MATD3implementation, which
    are TD3's), both validated."""


class RMATD3(TD3Updates, RMADDPG):
    """RMATD3 for continuous actions; see the module docstring for the losses.

    Update records as MATD3's: ``critic_loss`` is, per agent, the mean of its two critics'
    losses; ``actor_loss`` is NaN on the steps that do not update the actors.
    """

    name: ClassVar[str] = "rmatd3"
    config: RMATD3Config

    def td_target(self, batch: EpisodeBatch) -> torch.Tensor:
        """y_t = r_t + gamma (1 - d_t) min_k Q'^k_i(h'^k_t; x_{t+1}, smoothed a'_{t+1}),
        shaped (A, T, N)."""
        with torch.no_grad():
            q_next = self.target_q(batch, self.smooth(self.target_actions(batch)))  # (2A, T, N)
            r = agent_rewards(batch.rew, team_dims=2)  # (A, T, N) or (T, N)
            return r + self.config.gamma * (1.0 - batch.done) * twin_min(q_next)

    def critic_loss(self, batch: EpisodeBatch, y: torch.Tensor) -> torch.Tensor:
        """Masked mean squared TD error of each critic against the shared target, (A, 2):
        [i, k] is agent i's critic Q^(k+1)."""
        t, n = batch.mask.shape
        q = self.q_values(batch).view(2, self.spec.n_agents, t, n)
        return masked_mean((q - y).pow(2), batch.mask).T
