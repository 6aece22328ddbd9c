"""MAPPO (Yu et al. 2022, "The Surprising Effectiveness of PPO in Cooperative Multi-Agent Games";
reference code marlbenchmark/on-policy, its separated-policy runner): PPO with a centralised
value function, one actor and one critic per agent (agents stacked, updated together).

Agent i's policy is a diagonal Gaussian with a state-independent learnable log-std, as the
reference's DiagGaussian: u ~ N(mu_i(o_i), diag(sigma_i^2)). The environment gets clip(u, -1, 1)
while log pi_i(u | o_i) is that of the unclipped sample u (as the reference); evaluation acts with
clip(mu_i(o_i)). Agent i's critic V_i(x) sees the joint observation x = (o_1, .., o_N).

Schedule: a rollout is one batch of B training episodes (B = num_envs, T = 25 steps each, so
the same environment episodes as every other method). When it is complete, GAE (lambda 0.95,
:func:`ugvbench.algos.core.rollout.gae`) runs on denormalised values, bootstrapping the
truncation at the episode end with V_i(x_T) of the last next observation; advantages are
normalised per agent; then ``ppo_epoch`` epochs of ``num_mini_batch`` minibatch steps, each
one Adam step of every actor and one of every critic, on (rho = pi_i(u | o_i) / pi_old(u | o_i))

    L_pi = -mean min(rho A, clip(rho, 1 - eps, 1 + eps) A) - c_H H[pi_i]
    R~   = ValueNorm_i(R)              (the running statistics first take in this minibatch's R)
    V^c  = V_old + clip(V - V_old, -eps, eps)                        (normalised values)
    L_V  = c_V mean max(huber(R~ - V), huber(R~ - V^c))             (huber delta 10)

with gradient norms clipped at 10 per agent and network. The rollout is then dropped.
The update runs in ``end_episodes``, when the batch of episodes that fills the rollout ends,
and returns its records: one per
agent and minibatch step, ``actor_loss`` (the clipped surrogate, without the entropy bonus),
``critic_loss`` (L_V / c_V), ``entropy`` and ``approx_kl`` (mean (rho - 1) - log rho, before the
step).

Budget and settings: every method gets the same environment episodes; MAPPO's update schedule
is its own, one PPO update (``ppo_epoch`` x ``num_mini_batch`` minibatch steps) per batch of B
episodes, so a 60,000-episode run at B = 64 makes 938 updates, 9,380 minibatch steps per agent
(on 1,600 samples each). Defaults are the reference's MPE settings rather than Table 1's, which
are the off-policy methods' (replay, minibatch 512, lr 1e-4 do not apply to PPO): lr 7e-4 for
actor and critic (train_mpe_*.sh), 10 epochs (train_mpe_spread.sh, cooperative navigation, the
task closest to ours; config.py's default and the other MPE scripts use 15), one minibatch.

Choices [C] against the reference: no LayerNorm on the inputs (ours are of order 1), and
PyTorch's default initialisation instead of orthogonal, except the action-mean layer scaled by
0.01 (the reference's gain). One permutation of the samples is shared by all agents' minibatches.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from ugvbench.algos.base import EnvSpec, Learner, UpdateRecord
from ugvbench.algos.core import StackedMLP, adam, clip_grad_norm_per_net, masked_mean
from ugvbench.algos.core.rollout import Rollout, RolloutBuffer, gae
from ugvbench.algos.core.value_norm import ValueNorm
from ugvbench.fields import REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

#: The source of most defaults: the reference code.
_ON = "[R marlbenchmark/on-policy]"

__all__ = [
    "MAPPO",
    "MAPPOConfig",
    "Minibatch",
    "clipped_surrogate",
    "gaussian_entropy",
    "gaussian_log_prob",
]


@config_dataclass
class MAPPOConfig:
    """MAPPO hyperparameters. [R marlbenchmark/on-policy]: its config.py and its MPE training
    scripts, train_mpe_*.sh; [P]: the paper's Table 1; [C]: ours."""

    actor_lr: float = _f(
        7e-4,
        "[R marlbenchmark/on-policy train_mpe_*.sh]",
        "Actors' Adam rate (Table 1's 1e-4 is the off-policy setting).",
        gt=0,
        le=1,
    )
    critic_lr: float = _f(
        7e-4, "[R marlbenchmark/on-policy train_mpe_*.sh]", "Critics' Adam rate.", gt=0, le=1
    )
    adam_eps: float = _f(1e-5, _ON, "Adam's epsilon (opti_eps).", gt=0, le=REAL_MAX)
    gamma: float = _f(0.99, f"[P Table 1, {_ON[1:]}", "Discount.", ge=0, le=1)
    gae_lambda: float = _f(0.95, _ON, "GAE's lambda.", ge=0, le=1)
    ppo_epoch: int = _f(
        10,
        _ON,
        "PPO epochs per rollout: train_mpe_spread.sh (cooperative navigation; config.py: 15).",
        ge=1,
        le=1_000,
    )
    num_mini_batch: int = _f(1, _ON, "Minibatches per epoch (the MPE scripts).", ge=1, le=1_024)
    clip_param: float = _f(0.2, _ON, "PPO's ratio clip.", gt=0, lt=1)
    entropy_coef: float = _f(0.01, _ON, "Weight of the entropy bonus.", ge=0, le=REAL_MAX)
    value_loss_coef: float = _f(1.0, _ON, "Weight of the value loss.", ge=0, le=REAL_MAX)
    clip_value_loss: bool = _f(True, _ON, "Clip the value loss (use_clipped_value_loss).")
    huber_delta: float | None = _f(
        10.0,
        _ON,
        "Huber loss delta of the value loss (use_huber_loss); None: squared error (0.5 e^2).",
        gt=0,
        le=REAL_MAX,
    )
    max_grad_norm: float = _f(10.0, _ON, "Gradient-norm clip, per network.", gt=0, le=REAL_MAX)
    hidden: int = _f(64, f"[P Table 1, {_ON[1:]}", "Units per hidden layer.", ge=1, le=1_024)
    layers: int = _f(
        2, f"[P Table 1, {_ON[1:]}", "Hidden layers (fc1 plus layer_N = 1).", ge=1, le=8
    )
    discrete_actions: bool = _f(
        False,
        "[C]",
        "False: Gaussian actions; True: a categorical policy over the environment's moves (the "
        "reference's MPE runs are discrete).",
    )
    init_log_std: float = _f(
        0.0,
        _ON,
        "Initial log-std of the Gaussian (DiagGaussian: 0, sigma = 1).",
        ge=-REAL_MAX,
        le=REAL_MAX,
    )
    output_gain: float = _f(
        0.01, _ON, "Gain of the action-mean layer's initial weights.", gt=0, le=REAL_MAX
    )
    value_norm_beta: float = _f(0.99999, _ON, "ValueNorm's running-mean decay.", gt=0, lt=1)


def gaussian_log_prob(u: torch.Tensor, mean: torch.Tensor, log_std: torch.Tensor) -> torch.Tensor:
    """log N(u; mean, diag(exp(log_std)^2)) summed over the last axis; ``log_std`` broadcasts."""
    z = (u - mean) * torch.exp(-log_std)
    return (-0.5 * z.pow(2) - log_std - 0.5 * math.log(2 * math.pi)).sum(dim=-1)


def gaussian_entropy(log_std: torch.Tensor) -> torch.Tensor:
    """Entropy of a diagonal Gaussian, summed over the last axis."""
    return (log_std + 0.5 * (1.0 + math.log(2 * math.pi))).sum(dim=-1)


def clipped_surrogate(ratio: torch.Tensor, adv: torch.Tensor, clip: float) -> torch.Tensor:
    """PPO's per-sample loss -min(rho A, clip(rho, 1 - clip, 1 + clip) A)."""
    return -torch.min(ratio * adv, ratio.clamp(1.0 - clip, 1.0 + clip) * adv)


@dataclass
class Minibatch:
    """Samples of one PPO step. obs (N, D) joint observations; act (A, N, act_dim) unclipped
    samples; logp, value (normalised), ret (the GAE returns) and adv (A, N); mask (N,): 1 for a
    real step, 0 for padding (None: all real). Recurrent learners (N = L n for n sequences of
    L steps, time first): hidden: name -> (A, n, H), the states at each sequence's start;
    episode_start (N,): 1 at an episode's first step, where the state is reset."""

    obs: torch.Tensor
    act: torch.Tensor
    logp: torch.Tensor
    value: torch.Tensor
    ret: torch.Tensor
    adv: torch.Tensor
    mask: torch.Tensor | None = None
    hidden: dict[str, torch.Tensor] | None = None
    episode_start: torch.Tensor | None = None


class MAPPO(Learner):
    """MAPPO with Gaussian actions, or (``discrete_actions``) a categorical policy over the
    environment's moves; see the module docstring for the losses and schedule."""

    name: ClassVar[str] = "mappo"
    hyperparameter_names: ClassVar[tuple[str, ...]] = ("actor_lr", "critic_lr")
    #: the policy's entropy and the approximate KL divergence of the PPO step
    record_columns: ClassVar[dict[str, str]] = {"entropy": "float64", "approx_kl": "float64"}
    config: MAPPOConfig

    def __init__(self, spec: EnvSpec, config: MAPPOConfig, seed: int) -> None:
        if spec.discrete != config.discrete_actions:
            kind = "discrete" if config.discrete_actions else "continuous"
            raise ValueError(
                f"{self.name} with discrete_actions={config.discrete_actions} needs {kind} actions"
            )
        super().__init__(spec, copy.copy(config), seed)
        c, a = self.config, spec.n_agents
        self.build_networks()
        self.log_std = nn.Parameter(torch.full((a, spec.act_dim), float(c.init_log_std)))
        gaussian = [] if c.discrete_actions else [self.log_std]
        self.actor_params = [*self.actor.parameters(), *gaussian]
        self.critic_params = list(self.critic.parameters())
        self.actor_opt = adam(self.actor_params, lr=c.actor_lr, eps=c.adam_eps)
        self.critic_opt = adam(self.critic_params, lr=c.critic_lr, eps=c.adam_eps)
        self.value_norm = ValueNorm(a, c.value_norm_beta)
        self.rollout = RolloutBuffer()
        self.sample_gen = torch.Generator().manual_seed(int(self.rng.integers(2**63)))
        self.transitions = 0
        self.updates = 0
        self._pending: tuple[torch.Tensor, ...] | None = None

    @classmethod
    def uses_discrete_actions(cls, config: MAPPOConfig) -> bool:
        """The config chooses: ``discrete_actions``."""
        return config.discrete_actions

    @property
    def actor_out(self) -> int:
        """Each actor's outputs: the action means, or one logit per move."""
        return self.spec.n_actions if self.config.discrete_actions else self.spec.act_dim

    def build_networks(self) -> None:
        """``self.actor`` (action means or logits) and ``self.critic`` (values), one per agent."""
        c, s = self.config, self.spec
        self.actor = StackedMLP(
            s.n_agents, s.max_obs_dim, self.actor_out, c.hidden, c.layers, s.obs_dims
        )
        self.critic = StackedMLP(s.n_agents, s.joint_obs_dim, 1, c.hidden, c.layers)
        with torch.no_grad():  # the reference's small initial action means
            self.actor.net[-1].weight.mul_(c.output_gain)
            self.actor.net[-1].bias.zero_()

    # --- the networks on one step, and on a minibatch --------------------------------------
    def step_mean(self, joint_obs: torch.Tensor) -> torch.Tensor:
        """Action means (A, B, act_dim) for the current step (recurrent: advances the state)."""
        return self.actor(self.actor_inputs(joint_obs))

    def step_value(self, joint_obs: torch.Tensor) -> torch.Tensor:
        """Normalised values (A, B) for the current step (recurrent: advances the state)."""
        return self.critic(joint_obs).squeeze(-1)

    def step_hidden(self) -> dict[str, torch.Tensor]:
        """The recurrent states entering the current step (none here)."""
        return {}

    def bootstrap_value(self, rollout: Rollout) -> torch.Tensor:
        """Normalised V_i(x_T) of the last next observation, (A, B)."""
        return self.critic(rollout.next_obs).squeeze(-1)

    def evaluate(self, mb: Minibatch) -> tuple[torch.Tensor, torch.Tensor]:
        """Action means (A, N, act_dim) and normalised values (A, N) of a minibatch."""
        return self.actor(self.actor_inputs(mb.obs)), self.critic(mb.obs).squeeze(-1)

    # --- acting ----------------------------------------------------------------------------
    @torch.no_grad()
    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """u ~ N(mu(o), sigma^2) when exploring (its log-prob and the values are kept for the
        rollout), else mu(o), clipped to [-1, 1]; discrete: a move drawn from the softmax of
        the logits when exploring, else the most likely, (B, A)."""
        x = torch.from_numpy(self.joint(obs))
        hidden = self.step_hidden() if explore else {}
        out = self.step_mean(x)  # (A, B, act_dim) means or (A, B, n_actions) logits
        if self.config.discrete_actions:
            if explore:
                probs = out.softmax(dim=-1).flatten(0, 1)
                u = torch.multinomial(probs, 1, generator=self.sample_gen).view(*out.shape[:2], 1)
                u = u.to(out.dtype)  # (A, B, 1): the move, stored as a float like the actions
                self._pending = (u, self.log_prob(u, out), self.step_value(x), hidden)
                return u[..., 0].long().T.numpy()
            return out.argmax(dim=-1).T.numpy()
        if explore:
            std = self.log_std.exp().unsqueeze(1)
            u = out + std * torch.randn(out.shape, generator=self.sample_gen)
            logp = gaussian_log_prob(u, out, self.log_std.unsqueeze(1))
            self._pending = (u, logp, self.step_value(x), hidden)
        else:
            u = out
        return u.clamp(-1.0, 1.0).transpose(0, 1).numpy().astype(np.float64)

    def log_prob(self, act: torch.Tensor, out: torch.Tensor) -> torch.Tensor:
        """log pi(act) (A, N) of actions (A, N, act_dim) (or moves (A, N, 1)) under the actor
        outputs ``out``: Gaussian means with ``log_std``, or logits."""
        if self.config.discrete_actions:
            return out.log_softmax(dim=-1).gather(-1, act.long()).squeeze(-1)
        return gaussian_log_prob(act, out, self.log_std.unsqueeze(1))

    def entropy(self, out: torch.Tensor, mask: torch.Tensor | None) -> torch.Tensor:
        """The policies' entropy per agent (A,): the Gaussian's (state-independent), or the
        categorical's averaged over the (valid) samples."""
        if self.config.discrete_actions:
            logp = out.log_softmax(dim=-1)
            return masked_mean(-(logp.exp() * logp).sum(dim=-1), mask)
        return gaussian_entropy(self.log_std)

    # --- learning --------------------------------------------------------------------------
    def observe(self, obs, actions, reward, next_obs, done) -> list[UpdateRecord]:
        """Store B transitions with the pending (action, log-prob, value); the rollout is
        trained on when the batch of episodes ends (:meth:`end_episodes`)."""
        if self._pending is None:
            raise RuntimeError(f"{self.name}: observe() without a preceding act(explore=True)")
        u, logp, value, hidden = self._pending
        self._pending = None
        self.rollout.add(
            obs=torch.from_numpy(self.joint(obs)),
            act=u,
            logp=logp,
            value=value,
            reward=torch.as_tensor(reward, dtype=torch.float32),
            done=torch.as_tensor(done, dtype=torch.float32),
            next_obs=torch.from_numpy(self.joint(next_obs)),
            hidden=hidden,
        )
        self.transitions += len(actions)
        return []

    def end_episodes(self, episodes_done: int, returns: np.ndarray) -> list[UpdateRecord]:
        """Train on the rollout of the batch of episodes that just ended."""
        return self.train() if len(self.rollout) else []

    @classmethod
    def planned_updates(cls, config: Any, episodes: int, num_envs: int, max_steps: int) -> int:
        """``ppo_epoch`` x ``num_mini_batch`` steps per batch of ``num_envs`` episodes."""
        return -(-episodes // num_envs) * config.ppo_epoch * config.num_mini_batch

    def train(self) -> list[UpdateRecord]:
        """GAE on the stored rollout, then ``ppo_epoch`` x ``num_mini_batch`` PPO steps."""
        data = self.rollout.get()
        self.rollout.clear()
        adv, ret = self.advantages_and_returns(data)
        adv = (adv - adv.mean(dim=(1, 2), keepdim=True)) / (
            adv.std(dim=(1, 2), keepdim=True, correction=0) + 1e-5
        )  # per agent, as the reference's separated runner
        records: list[UpdateRecord] = []
        for _ in range(self.config.ppo_epoch):
            for mb in self.minibatches(data, adv, ret):
                self.updates += 1
                records += self.records(self.ppo_update(mb))
        return records

    @torch.no_grad()
    def advantages_and_returns(self, data: Rollout) -> tuple[torch.Tensor, torch.Tensor]:
        """GAE advantages and returns (A, T, B) on denormalised values; the truncation after
        the last step bootstraps with V_i of the last next observation."""
        value = self.value_norm.denormalize(data.value.transpose(0, 1))  # (A, T, B)
        last = self.value_norm.denormalize(self.bootstrap_value(data))  # (A, B)
        adv, ret = gae(
            data.reward,  # (T, A, B): every agent's reward
            value.transpose(0, 1),
            last,
            data.done.unsqueeze(1),
            self.config.gamma,
            self.config.gae_lambda,
        )
        return adv.transpose(0, 1), ret.transpose(0, 1)

    def minibatches(
        self, data: Rollout, adv: torch.Tensor, ret: torch.Tensor
    ) -> Iterator[Minibatch]:
        """Feed-forward minibatches: the T B samples shuffled and split ``num_mini_batch`` ways
        (``adv`` and ``ret`` are (A, T, B))."""
        t, a = data.steps, self.spec.n_agents
        n = t * data.obs.shape[1]

        def per_agent(x: torch.Tensor) -> torch.Tensor:  # (T, A, B, ...) -> (A, T B, ...)
            return x.transpose(0, 1).reshape(a, n, *x.shape[3:])

        obs = data.obs.reshape(n, -1)
        act, logp, value = per_agent(data.act), per_agent(data.logp), per_agent(data.value)
        adv, ret = adv.reshape(a, n), ret.reshape(a, n)
        perm = torch.from_numpy(self.rng.permutation(n))
        for idx in perm.tensor_split(self.config.num_mini_batch):
            yield Minibatch(
                obs[idx], act[:, idx], logp[:, idx], value[:, idx], ret[:, idx], adv[:, idx]
            )

    def ppo_update(self, mb: Minibatch) -> dict[str, torch.Tensor]:
        """One Adam step of every actor on L_pi and of every critic on L_V; losses (A,)."""
        c = self.config
        out, value = self.evaluate(mb)  # actor outputs: means or logits
        log_ratio = self.log_prob(mb.act, out) - mb.logp
        ratio = log_ratio.exp()
        policy_loss = masked_mean(clipped_surrogate(ratio, mb.adv, c.clip_param), mb.mask)
        entropy = self.entropy(out, mb.mask)  # (A,)
        self.actor_opt.zero_grad(set_to_none=True)
        (policy_loss - c.entropy_coef * entropy).sum().backward()
        clip_grad_norm_per_net(self.actor_params, c.max_grad_norm)
        self.actor_opt.step()

        self.value_norm.update(mb.ret if mb.mask is None else mb.ret[:, mb.mask > 0])
        value_loss = masked_mean(
            self.value_loss(value, mb.value, self.value_norm.normalize(mb.ret)), mb.mask
        )
        self.critic_opt.zero_grad(set_to_none=True)
        (c.value_loss_coef * value_loss).sum().backward()
        clip_grad_norm_per_net(self.critic_params, c.max_grad_norm)
        self.critic_opt.step()
        with torch.no_grad():
            approx_kl = masked_mean((ratio - 1.0) - log_ratio, mb.mask)
        return {
            "critic_loss": value_loss.detach(),
            "actor_loss": policy_loss.detach(),
            "entropy": entropy.detach(),
            "approx_kl": approx_kl,
        }

    def value_loss(
        self, value: torch.Tensor, old_value: torch.Tensor, target: torch.Tensor
    ) -> torch.Tensor:
        """Per-sample (clipped) Huber value loss, all in normalised units, (A, N)."""
        c = self.config

        def err(v: torch.Tensor) -> torch.Tensor:
            if c.huber_delta is None:
                return 0.5 * (target - v).pow(2)
            return F.huber_loss(v, target, reduction="none", delta=c.huber_delta)

        loss = err(value)
        if c.clip_value_loss:
            clipped = old_value + (value - old_value).clamp(-c.clip_param, c.clip_param)
            loss = torch.max(loss, err(clipped))
        return loss

    # --- weights ---------------------------------------------------------------------------
    def policy_state_dict(self) -> dict[str, torch.Tensor]:
        """The stacked actors' weights and log-stds, with the agents' observation sizes."""
        state = {f"actor.{k}": v.detach().clone() for k, v in self.actor.state_dict().items()}
        if not self.config.discrete_actions:
            state["log_std"] = self.log_std.detach().clone()
        state["obs_dims"] = torch.tensor(self.spec.obs_dims)
        return state
