"""MATD3 (Ackermann et al. 2019, "Reducing Overestimation Bias in Multi-Agent Domains Using
Double Centralized Critics"; reference code JohannesAck/MATD3implementation): MADDPG with
TD3's three changes (Fujimoto et al. 2018) applied to every agent's centralised critic.

Each agent i has twin centralised critics Q_i^1, Q_i^2 (with targets) and one actor mu_i. On a
minibatch, for every agent at once (agents stacked):

    a'_j = clip(mu'_j(o'_j) + clip(eps_j, -c, c), -1, 1),   eps_j ~ N(0, sigma^2)  (smoothing)
    y    = r + gamma (1 - d) min_k Q'^k_i(x', a'_1, ..., a'_N)             (min of the twins)
    L_Q  = sum_k mean (Q^k_i(x, a) - y)^2                               (both critics, per step)
    L_mu = -mean Q^1_i(x, a_1, .., mu_i(o_i), .., a_N) + actor_reg * mean(pre-tanh output^2)

L_Q is minimised on every gradient step; L_mu, and the Polyak updates of all targets (actors
and both critics), only on every ``policy_delay``-th step (delayed updates). Everything else is
MADDPG's (:mod:`ugvbench.algos.maddpg`): the cadence, the per-network gradient clipping at 0.5
(the reference code clips each critic and actor at 0.5 too), the actor regulariser, the other
agents' replayed actions in L_mu, bootstrapped truncations.

The stacked critic holds 2A networks: 0..A-1 are Q^1 of each agent, A..2A-1 are Q^2.
"""

from __future__ import annotations

from typing import ClassVar

import torch

from ugvbench.algos.core import Batch, SplitInput, agent_rewards, twin_min
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.algos.td3 import TD3Updates
from ugvbench.fields import INT_MAX, REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

#: The source of the TD3 settings: the reference code.
_TD3 = "[R JohannesAck/MATD3implementation]"

__all__ = ["MATD3", "MATD3Config"]


@config_dataclass
class MATD3Config(MADDPGConfig):
    """MATD3 hyperparameters: MADDPG's (paper Table 1 [P]) plus TD3's. [R]: the reference code
    JohannesAck/MATD3implementation (train.py), whose values are TD3's (Fujimoto 2018); there
    the smoothing is behind a flag (``--use-critic-noise``), here it is always on, and the
    smoothed action is clipped to the box as in TD3."""

    policy_noise: float = _f(
        0.2,
        _TD3,
        "Std of the target policy smoothing (--critic-action-noise-stddev; TD3 policy_noise).",
        ge=0,
        le=REAL_MAX,
    )
    noise_clip: float = _f(
        0.5,
        _TD3,
        "Clip of the smoothing noise (--action-noise-clip; TD3 noise_clip).",
        ge=0,
        le=REAL_MAX,
    )
    policy_delay: int = _f(
        2,
        _TD3,
        "Critic steps per actor and target update (--policy-update-rate; TD3 policy_freq).",
        ge=1,
        le=INT_MAX,
    )


class MATD3(TD3Updates, MADDPG):
    """MATD3 for continuous actions; see the module docstring for the losses.

    Update records: ``critic_loss`` is, per agent, the mean of its two critics' squared TD
    errors; ``actor_loss`` is NaN on the gradient steps that do not update the actors (all but
    every ``policy_delay``-th step) and the actor loss of that step otherwise.
    """

    name: ClassVar[str] = "matd3"
    config: MATD3Config

    def td_target(self, batch: Batch) -> torch.Tensor:
        """y = r + gamma (1 - d) min(Q'^1_i, Q'^2_i)(x', smoothed mu'(o')), shaped (A, N)."""
        with torch.no_grad():
            next_act, _ = self.policy(batch.next_obs, target=True)
            next_act = self.smooth(next_act)
            critic_in = self.critic_input(batch.next_obs, self.joint_actions(next_act))
            q_next = self.critic_target(critic_in).squeeze(-1)  # (2A, N)
            r = agent_rewards(batch.rew)
            return r + self.config.gamma * (1.0 - batch.done) * twin_min(q_next)

    def critic_loss(self, batch: Batch, y: torch.Tensor) -> torch.Tensor:
        """Mean squared TD error of each critic against the shared target, (A, 2): [i, k] is
        agent i's critic Q^(k+1)."""
        joint_act = batch.act.reshape(batch.act.shape[0], -1)
        q = self.critic(self.critic_input(batch.obs, joint_act)).squeeze(-1)  # (2A, N)
        q = q.view(2, self.spec.n_agents, -1)
        return (q - y).pow(2).mean(dim=-1).T

    def q_for_actor(self, critic_in: torch.Tensor | SplitInput) -> torch.Tensor:
        """Q^1_i for agent i's actor loss, (A, N): only the first twin of each agent is run."""
        return self.critic(critic_in, nets=slice(0, self.spec.n_agents)).squeeze(-1)
