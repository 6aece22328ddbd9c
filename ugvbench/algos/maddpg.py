"""MADDPG (Lowe et al. 2017), as openai/maddpg trains it, with the paper's Table 1 settings.

Each agent i has a deterministic actor mu_i(o_i) (tanh onto [-1, 1]^2) and a centralised critic
Q_i(x, a_1..a_N) over all observations and actions (CTDE). One gradient step, for every agent
(agents are stacked and updated together), on a minibatch drawn uniformly from the replay:

    y   = r + gamma (1 - d) Q'_i(x', mu'_1(o'_1), ..., mu'_N(o'_N))
    L_Q = mean (Q_i(x, a) - y)^2
    L_mu = -mean Q_i(x, a_1, .., mu_i(o_i), .., a_N) + actor_reg * mean(pre-tanh output^2)

then Polyak updates of the targets with ``tau``. Paper eq. 14 is the deterministic policy
gradient behind L_mu; eq. 21's loss is L_Q. openai/maddpg's other choices, kept here: gradient
norms clipped at 0.5, the 1e-3 regulariser on the actor's pre-activation, the other agents'
actions taken from the replay in the actor loss, time-limit truncations bootstrapped (the
environment never terminates). Where openai/maddpg updates agents one after the other, we
update them simultaneously; this only changes which target network a later agent sees within
one round of updates.
"""

from __future__ import annotations

import copy
from typing import ClassVar

import numpy as np
import torch
from torch import nn

from ugvbench.algos.base import EnvSpec, OffPolicyLearner
from ugvbench.algos.core import (
    Batch,
    ReplayBuffer,
    SplitInput,
    StackedMLP,
    adam,
    agent_rewards,
    clip_grad_norm_per_net,
    gaussian_explore,
    set_lr,
    soft_update,
)
from ugvbench.fields import INT_MAX, REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

__all__ = ["MADDPG", "ActorCriticConfig", "MADDPGConfig"]


@config_dataclass
class ActorCriticConfig:
    """What every off-policy actor-critic here shares (MADDPG and its variants, MASAC).
    Defaults: the paper's Table 1 [P], else openai/maddpg [R openai/maddpg]."""

    actor_lr: float = _f(
        1e-4, "[P Table 1]", "Actors' Adam rate (openai/maddpg: 1e-2).", gt=0, le=1
    )
    critic_lr: float = _f(1e-4, "[P Table 1]", "Critics' Adam rate.", gt=0, le=1)
    gamma: float = _f(0.99, "[P Table 1]", "Discount.", ge=0, le=1)
    tau: float = _f(
        0.01, "[R openai/maddpg]", "Polyak rate of the targets (polyak 1 - 1e-2).", gt=0, le=1
    )
    batch_size: int = _f(
        512, "[P Table 1]", "Minibatch, transitions (openai/maddpg: 1024).", ge=1, le=65_536
    )
    buffer_size: int = _f(1_000_000, "[P Table 1]", "Replay capacity, transitions.", ge=1, le=10**7)
    hidden: int = _f(64, "[P Table 1]", "Units per hidden layer.", ge=1, le=1_024)
    layers: int = _f(2, "[P Table 1]", "Hidden layers.", ge=1, le=8)
    update_every: int = _f(
        100,
        "[P Table 1, R openai/maddpg]",
        "Environment transitions per gradient step.",
        ge=1,
        le=INT_MAX,
    )
    learning_starts: int = _f(
        512 * 25,
        "[R openai/maddpg]",
        "Transitions in the replay before the first gradient step: batch x max episode length.",
        ge=0,
        le=INT_MAX,
    )
    grad_clip: float = _f(
        0.5, "[R openai/maddpg]", "Gradient-norm clip, per network.", gt=0, le=REAL_MAX
    )


@config_dataclass
class MADDPGConfig(ActorCriticConfig):
    """MADDPG hyperparameters: the shared ones, openai/maddpg's actor regulariser and the
    exploration noise. Every deterministic-actor method (GA-MADDPG, MATD3, MAD3PG, R-MADDPG,
    RMATD3) inherits them, the critic's rate included."""

    # DDPG (Lillicrap et al. 2015, sec. 7): the critic learns ten times as fast as the actor,
    # whose rate is Table 1's 1e-4: two timescales, so that the critic tracks the policy it
    # judges (docs/algorithms.md, "The critic's rate"; at 1e-4 the actors collapse, issue 13)
    critic_lr: float = _f(
        1e-3,
        "[R DDPG sec. 7]",
        "Critics' Adam rate: ten times the actors' (docs/algorithms.md, \"The critic's rate\").",
        gt=0,
        le=1,
    )
    actor_reg: float = _f(
        1e-3,
        "[R openai/maddpg]",
        "Penalty on the actor's pre-activation.",
        ge=-REAL_MAX,
        le=REAL_MAX,
    )
    noise_std: float = _f(
        0.1, "[C]", "Std of the Gaussian exploration on the [-1, 1] action box.", ge=0, le=REAL_MAX
    )


class MADDPG(OffPolicyLearner):
    """MADDPG for continuous actions; see the module docstring for the losses."""

    name: ClassVar[str] = "maddpg"
    #: what GA-MADDPG adapts (SPEC 8), logged as it is in force
    hyperparameter_names: ClassVar[tuple[str, ...]] = (
        "actor_lr",
        "critic_lr",
        "tau",
        "batch_size",
        "noise_std",
    )
    config: MADDPGConfig
    #: critics per agent: 2 for twin-critic methods (the stack holds Q1 of every agent, then Q2)
    critics_per_agent: ClassVar[int] = 1
    #: whether the actors have target copies (SAC's target actions come from the actors)
    target_actor: ClassVar[bool] = True

    def __init__(self, spec: EnvSpec, config: MADDPGConfig, seed: int) -> None:
        if spec.discrete:
            raise ValueError(f"{self.name} needs continuous actions (continuous_actions=True)")
        super().__init__(spec, copy.copy(config), seed)  # a copy: hyperparameters may change
        c, a = self.config, spec.n_agents
        self.n_critics = self.critics_per_agent * a
        self.actor, self.critic = self.make_networks()
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.actor_target = (
            copy.deepcopy(self.actor).requires_grad_(False) if self.target_actor else self.actor
        )
        self.actor_opt = adam(self.actor.parameters(), lr=c.actor_lr)
        self.critic_opt = adam(self.critic.parameters(), lr=c.critic_lr)
        # (A, 1, A * act_dim): ones on agent i's own action slots, for the actor loss
        eye = torch.eye(a).repeat_interleave(spec.act_dim, dim=1)
        self._own = eye.unsqueeze(1)

    def make_networks(self) -> tuple[nn.Module, nn.Module]:
        """The stacked actors (one per agent, ``actor_out`` outputs) and critics
        (``n_critics``, ``critic_out`` outputs, over :attr:`critic_in_dim` inputs); the
        constructor builds their targets and optimisers."""
        c, s = self.config, self.spec
        actor = StackedMLP(
            s.n_agents, s.max_obs_dim, self.actor_out, c.hidden, c.layers, s.obs_dims
        )
        critic = StackedMLP(self.n_critics, self.critic_in_dim, self.critic_out, c.hidden, c.layers)
        return actor, critic

    @property
    def critic_in_dim(self) -> int:
        """A centralised critic's input: all observations and all actions."""
        return self.spec.joint_obs_dim + self.spec.n_agents * self.spec.act_dim

    @property
    def actor_out(self) -> int:
        """Outputs of each actor: the action (a Gaussian policy doubles it)."""
        return self.spec.act_dim

    @property
    def critic_out(self) -> int:
        """Outputs of each critic: one value (a categorical critic has one per atom)."""
        return 1

    def make_buffer(self) -> ReplayBuffer:
        """The transition replay (a method may store n-step transitions instead)."""
        return ReplayBuffer(
            self.config.buffer_size, self.spec.joint_obs_dim, self.spec.n_agents, self.spec.act_dim
        )

    # --- acting ----------------------------------------------------------------------------
    def policy(
        self, joint_obs: torch.Tensor, target: bool = False
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Deterministic actions (A, N, act_dim) and their pre-tanh values."""
        net = self.actor_target if target else self.actor
        pre = net(self.actor_inputs(joint_obs))
        return torch.tanh(pre), pre

    @torch.no_grad()
    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """mu(o) plus Gaussian noise (``noise_std``) when exploring, clipped to [-1, 1]."""
        action, _ = self.policy(torch.from_numpy(self.joint(obs)))
        a = action.transpose(0, 1).numpy().astype(np.float64)  # (B, A, act_dim)
        return gaussian_explore(a, self.config.noise_std, self.rng) if explore else a

    # --- learning (OffPolicyLearner.observe stores transitions and calls update) -------------
    def critic_input(self, joint_obs: torch.Tensor, joint_act: torch.Tensor) -> torch.Tensor:
        """The centralised critic's input (N, D + A * act_dim)."""
        return torch.cat([joint_obs, joint_act], dim=-1)

    def joint_actions(self, per_agent: torch.Tensor) -> torch.Tensor:
        """(A, N, act_dim) -> (N, A * act_dim)."""
        return per_agent.transpose(0, 1).reshape(per_agent.shape[1], -1)

    def td_target(self, batch: Batch) -> torch.Tensor:
        """y = r + gamma (1 - d) Q'_i(x', mu'(o')), shaped (A, N)."""
        with torch.no_grad():
            next_act, _ = self.policy(batch.next_obs, target=True)
            q_next = self.critic_target(
                self.critic_input(batch.next_obs, self.joint_actions(next_act))
            )
            r = agent_rewards(batch.rew)  # (A, N): r_i
            return r + self.config.gamma * (1.0 - batch.done) * q_next.squeeze(-1)

    def critic_loss(self, batch: Batch, y: torch.Tensor) -> torch.Tensor:
        """Per-agent mean squared TD error (A,)."""
        joint_act = batch.act.reshape(batch.act.shape[0], -1)
        q = self.critic(self.critic_input(batch.obs, joint_act)).squeeze(-1)
        return (q - y).pow(2).mean(dim=-1)

    def own_action_inputs(self, batch: Batch, own: torch.Tensor) -> SplitInput:
        """Critic inputs for the actor losses, as a :data:`SplitInput`: the observations (N, D),
        shared, and for agent i the replayed joint action with agent i's slots replaced by
        ``own[i]`` (A, N, act_dim), openai/maddpg's convention: (A, N, A * act_dim)."""
        n = batch.obs.shape[0]
        replay = batch.act.reshape(1, n, -1)
        mine = self.joint_actions(own).unsqueeze(0)  # every agent's action in its own slots
        return batch.obs, replay * (1.0 - self._own) + mine * self._own

    def with_own_actions(self, batch: Batch, own: torch.Tensor) -> torch.Tensor:
        """:meth:`own_action_inputs` concatenated, (A, N, D + A * act_dim)."""
        obs, joint = self.own_action_inputs(batch, own)
        return torch.cat([obs.unsqueeze(0).expand(self.spec.n_agents, -1, -1), joint], dim=-1)

    def actor_loss(self, batch: Batch) -> torch.Tensor:
        """Per-agent -Q_i with agent i's action from its policy, the others from the replay."""
        mu, pre = self.policy(batch.obs)  # (A, N, act_dim)
        q = self.q_for_actor(self.own_action_inputs(batch, mu))
        return -q.mean(dim=-1) + self.config.actor_reg * pre.pow(2).mean(dim=(1, 2))

    def q_for_actor(self, critic_in: torch.Tensor | SplitInput) -> torch.Tensor:
        """Q_i used by agent i's actor loss, (A, N), from inputs (A, N, in) or split."""
        return self.critic(critic_in).squeeze(-1)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient step of every agent's critic, then actor, then the targets."""
        values = self.critic_step(batch)
        self.updates += 1
        values["actor_loss"] = self.actor_step(batch)
        self.update_targets()
        return values

    def critic_step(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient step of every critic on L_Q; returns the record values: the losses
        before the step (``critic_loss``) and what :meth:`after_critic_step` adds."""
        y = self.td_target(batch)
        critic_loss = self.critic_loss(batch, y)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.sum().backward()
        clip_grad_norm_per_net(self.critic.parameters(), self.config.grad_clip)
        self.critic_opt.step()
        loss = critic_loss.detach()
        return {"critic_loss": loss, **self.after_critic_step(batch, y, loss)}

    def after_critic_step(
        self, batch: Batch, y: torch.Tensor, loss_before: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """Called right after each critic step with its minibatch, targets and losses; returns
        values to record with the step (none here)."""
        return {}

    def update_targets(self) -> None:
        """Polyak updates of the target critics and (if there are) actors with ``tau``."""
        soft_update(self.critic_target, self.critic, self.config.tau)
        if self.target_actor:
            soft_update(self.actor_target, self.actor, self.config.tau)

    def actor_step(self, batch: Batch) -> torch.Tensor:
        """One gradient step of every actor through its (frozen) critic; returns the losses."""
        self.critic.requires_grad_(False)  # only the actors' gradients are needed
        try:
            actor_loss = self.actor_loss(batch)
            self.actor_opt.zero_grad(set_to_none=True)
            actor_loss.sum().backward()
        finally:
            self.critic.requires_grad_(True)
        clip_grad_norm_per_net(self.actor.parameters(), self.config.grad_clip)
        self.actor_opt.step()
        return actor_loss.detach()

    # --- hyperparameters and weights -------------------------------------------------------
    def set_hyperparameters(self, values: dict[str, float]) -> None:
        """Change hyperparameters during training; optimiser state is kept (SPEC 8)."""
        for k, v in values.items():
            if k not in self.hyperparameters():
                raise ValueError(f"{k}: not an adaptable hyperparameter of {self.name}")
            setattr(self.config, k, round(v) if k == "batch_size" else float(v))
        set_lr(self.actor_opt, self.config.actor_lr)
        set_lr(self.critic_opt, self.config.critic_lr)

    def policy_state_dict(self) -> dict[str, torch.Tensor]:
        """The stacked actors' weights, with the agents' observation sizes."""
        state = {f"actor.{k}": v.detach().clone() for k, v in self.actor.state_dict().items()}
        state["obs_dims"] = torch.tensor(self.spec.obs_dims)
        return state
