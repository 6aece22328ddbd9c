"""MASAC: multi-agent soft actor-critic (Haarnoja et al. 2018, "Soft Actor-Critic Algorithms and
Applications", SAC with automatic entropy tuning; reference code haarnoja/sac, rail-berkeley/
softlearning) in the CTDE form of MARL benchmarks (e.g. BenchMARL's MASAC): each agent's
stochastic actor sees its own observation, each agent has twin centralised critics over all
observations and actions.

Agent i's policy is a tanh-squashed diagonal Gaussian: the actor outputs (mu_i, log sigma_i)
with log sigma clamped to [-20, 2], u ~ N(mu_i, sigma_i^2), a_i = tanh(u), and

    log pi_i(a_i | o_i) = sum_k [ log N(u_k; mu_k, sigma_k^2) - 2 (log 2 - u_k - softplus(-2 u_k)) ]

(the last term is log(1 - tanh(u_k)^2), the change of variables, in its numerically stable
form). On a minibatch, for every agent at once (agents stacked), with alpha_i = exp(log_alpha_i):

    a'_j ~ pi_j(. | o'_j) for every agent j                 (current policies, no target actor)
    y    = r + gamma (1 - d) (min_k Q'^k_i(x', a') - alpha_i log pi_i(a'_i | o'_i))
    L_Q  = sum_k mean (Q^k_i(x, a) - y)^2                          (both critics)
    L_pi = mean (alpha_i log pi_i(a~_i | o_i) - min_k Q^k_i(x, a_1, .., a~_i, .., a_N)),
           a~_i ~ pi_i(. | o_i) reparameterised, the other agents' actions from the replay
    L_alpha = -mean log_alpha_i (log pi_i(a~_i | o_i) + H_target)       (H_target = -|A_i| = -2)

then Polyak updates of the target critics with ``tau``. L_alpha uses a fresh sample of the
just-updated policy, as CleanRL's sac_continuous_action does. The rest is MADDPG's
(:mod:`ugvbench.algos.maddpg`): replay, cadence, stacked critics, per-network gradient clipping,
the other agents' replayed actions in L_pi, bootstrapped truncations. The stacked critic holds
2A networks: 0..A-1 are Q^1 of each agent, A..2A-1 are Q^2 (as in :mod:`ugvbench.algos.matd3`).

Exploration samples from the policies; ``act(obs, explore=False)`` returns tanh(mu). Samples
are drawn from a torch generator of the learner's own, seeded from its seed, so a run does not
depend on torch's global random state.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import torch
import torch.nn.functional as F

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import Batch, SplitInput, adam, agent_rewards, set_lr, twin_min
from ugvbench.algos.maddpg import MADDPG, ActorCriticConfig
from ugvbench.fields import REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

__all__ = ["LOG_STD_MAX", "LOG_STD_MIN", "MASAC", "MASACConfig", "tanh_gaussian_log_prob"]

LOG_STD_MIN, LOG_STD_MAX = -20.0, 2.0  # haarnoja/sac's clamp of the actor's log-std


@config_dataclass
class MASACConfig(ActorCriticConfig):
    """MASAC hyperparameters: the shared off-policy ones ([P] the paper's Table 1 for the
    learning rates 1e-4 (SAC: 3e-4), minibatch 512 (SAC: 256), hidden 64 (SAC: 256);
    openai/maddpg's cadence and gradient clipping at 0.5, as MADDPG here for a like-for-like
    comparison (SAC: none)) and SAC's [R SAC] (Haarnoja et al. 2018, reference code
    haarnoja/sac and softlearning)."""

    tau: float = _f(0.005, "[R SAC]", "Target smoothing coefficient.", gt=0, le=1)
    alpha_lr: float = _f(
        1e-4,
        "[P Table 1]",
        "Temperature's Adam rate: SAC uses one learning rate for all three losses.",
        gt=0,
        le=1,
    )
    init_alpha: float = _f(
        1.0,
        "[R SAC]",
        "Initial temperature: log_alpha starts at 0 (softlearning; also BenchMARL's MASAC).",
        gt=0,
        le=REAL_MAX,
    )
    target_entropy: float | None = _f(
        None,
        "[R SAC]",
        'Entropy target of the temperature; None: -|A_i| = -act_dim ("auto").',
        ge=-REAL_MAX,
        le=REAL_MAX,
    )
    autotune: bool = _f(True, "[R SAC]", "Learn alpha; False keeps alpha = init_alpha.")


def tanh_gaussian_log_prob(
    u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor
) -> torch.Tensor:
    """log pi(tanh(u)) of the tanh-squashed N(mean, exp(log_std)^2), summed over the last axis:
    the Gaussian's log density of u minus log|d tanh(u)/du| = 2 (log 2 - u - softplus(-2u))."""
    gaussian = -0.5 * ((u - mean) / log_std.exp()).pow(2) - log_std - 0.5 * math.log(2 * math.pi)
    log_det = 2.0 * (math.log(2.0) - u - F.softplus(-2.0 * u))
    return (gaussian - log_det).sum(dim=-1)


class MASAC(MADDPG):
    """MASAC for continuous actions; see the module docstring for the losses.

    Update records, per agent: ``critic_loss`` (L_Q, the sum of its two critics' mean squared TD
    errors), ``actor_loss`` (L_pi) and ``alpha`` (the alpha used in that step's losses).
    """

    name: ClassVar[str] = "masac"
    #: what a controller may change during training
    hyperparameter_names: ClassVar[tuple[str, ...]] = (
        "actor_lr",
        "critic_lr",
        "alpha_lr",
        "tau",
        "batch_size",
    )
    #: the temperature each agent's losses used in the step
    record_columns: ClassVar[dict[str, str]] = {"alpha": "float64"}
    config: MASACConfig
    critics_per_agent: ClassVar[int] = 2
    target_actor: ClassVar[bool] = False  # SAC: a' is sampled from the current actors

    def __init__(self, spec: EnvSpec, config: MASACConfig, seed: int) -> None:
        super().__init__(spec, config, seed)
        c, a, d = self.config, spec.n_agents, spec.act_dim
        # one log_alpha per agent; Adam is elementwise, so one optimiser over the vector is the
        # same as one per agent
        self.log_alpha = torch.full((a,), math.log(c.init_alpha), requires_grad=True)
        self.alpha_opt = adam([self.log_alpha], lr=c.alpha_lr)
        self.target_entropy = -float(d) if c.target_entropy is None else c.target_entropy
        self.sample_gen = torch.Generator().manual_seed(int(self.rng.integers(2**63)))

    @property
    def actor_out(self) -> int:
        """The actors output (mean, log-std) per action dimension."""
        return 2 * self.spec.act_dim

    @property
    def alpha(self) -> torch.Tensor:
        """The entropy temperatures (A,), detached."""
        return self.log_alpha.detach().exp()

    # --- acting ----------------------------------------------------------------------------
    def dist_params(self, joint_obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The Gaussians' mean and clamped log-std, each (A, N, act_dim)."""
        out = self.actor(self.actor_inputs(joint_obs))
        mean, log_std = out.chunk(2, dim=-1)
        return mean, log_std.clamp(LOG_STD_MIN, LOG_STD_MAX)

    def policy(
        self, joint_obs: torch.Tensor, target: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The deterministic policy, as MADDPG's: tanh(mu), (A, N, act_dim), and mu (there is
        no target policy: ``target`` changes nothing)."""
        mean, _ = self.dist_params(joint_obs)
        return torch.tanh(mean), mean

    def sample(self, joint_obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Reparameterised samples a = tanh(mu + sigma eps), (A, N, act_dim), and log pi(a),
        (A, N)."""
        mean, log_std = self.dist_params(joint_obs)
        eps = torch.randn(mean.shape, generator=self.sample_gen)
        u = mean + log_std.exp() * eps
        return torch.tanh(u), tanh_gaussian_log_prob(u, mean, log_std)

    @torch.no_grad()
    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """A sample of each policy when exploring, else the deterministic tanh(mu)."""
        joint_obs = torch.from_numpy(self.joint(obs))
        action, _ = self.sample(joint_obs) if explore else self.policy(joint_obs)
        return action.transpose(0, 1).numpy().astype(np.float64)  # (B, A, act_dim)

    # --- learning --------------------------------------------------------------------------
    def td_target(self, batch: Batch) -> torch.Tensor:
        """y = r + gamma (1 - d) (min_k Q'^k_i(x', a') - alpha_i log pi_i(a'_i)), (A, N)."""
        with torch.no_grad():
            next_act, next_logp = self.sample(batch.next_obs)
            critic_in = self.critic_input(batch.next_obs, self.joint_actions(next_act))
            q_next = self.critic_target(critic_in).squeeze(-1)  # (2A, N)
            soft_v = twin_min(q_next) - self.alpha[:, None] * next_logp
            return agent_rewards(batch.rew) + self.config.gamma * (1.0 - batch.done) * soft_v

    def critic_loss(self, batch: Batch, y: torch.Tensor) -> torch.Tensor:
        """Per agent, the sum of its two critics' mean squared TD errors, (A,)."""
        joint_act = batch.act.reshape(batch.act.shape[0], -1)
        q = self.critic(self.critic_input(batch.obs, joint_act)).squeeze(-1)  # (2A, N)
        return (q.view(2, self.spec.n_agents, -1) - y).pow(2).mean(dim=-1).sum(dim=0)

    def actor_loss(self, batch: Batch) -> torch.Tensor:
        """Per agent, mean(alpha_i log pi_i - min_k Q^k_i) with agent i's action resampled from
        its policy and the others' from the replay, (A,)."""
        action, logp = self.sample(batch.obs)  # (A, N, act_dim), (A, N)
        q = self.q_for_actor(self.own_action_inputs(batch, action))
        return (self.alpha[:, None] * logp - q).mean(dim=-1)

    def q_for_actor(self, critic_in: torch.Tensor | SplitInput) -> torch.Tensor:
        """min(Q^1_i, Q^2_i) for agent i's actor loss, (A, N), from inputs (A, N, in) or split
        (agent i's input goes to both of its critics)."""
        if isinstance(critic_in, tuple):
            shared, own = critic_in
            q = self.critic((shared, own.repeat(2, 1, 1)))
        else:
            q = self.critic(critic_in.repeat(2, 1, 1))
        return twin_min(q.squeeze(-1))  # from (2A, N)

    def alpha_step(self, batch: Batch) -> torch.Tensor:
        """One Adam step of every agent's log_alpha on L_alpha; returns L_alpha, (A,)."""
        with torch.no_grad():
            _, logp = self.sample(batch.obs)  # (A, N)
        loss = -(self.log_alpha[:, None] * (logp + self.target_entropy)).mean(dim=-1)
        self.alpha_opt.zero_grad(set_to_none=True)
        loss.sum().backward()
        self.alpha_opt.step()
        return loss.detach()

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """MADDPG's critic step, actor step and target critics' Polyak step (with the losses
        above), then the temperatures' step."""
        alpha = self.alpha  # the temperatures used in this step's losses
        losses = super().update(batch)
        if self.config.autotune:
            self.alpha_step(batch)
        return {**losses, "alpha": alpha}

    # --- hyperparameters -------------------------------------------------------------------
    def set_hyperparameters(self, values: dict[str, float]) -> None:
        """Change hyperparameters during training; optimiser state is kept."""
        super().set_hyperparameters(values)
        set_lr(self.alpha_opt, self.config.alpha_lr)
