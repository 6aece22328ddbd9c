"""MQMIX: QMIX (Rashid et al. 2018; reference code oxwhirl/pymarl, ``q_learner.py`` and
``qmix.yaml``) with MLP agent utilities and the mellowmax operator (Asadi & Littman 2017, "An
Alternative Softmax Operator for Reinforcement Learning") in place of the max of its target.

Each agent i has a utility network Q_i(o_i, .) over the environment's 5 discrete moves (an MLP,
separate per agent, SPEC 7; pymarl shares one recurrent network). A monotonic mixer
(:class:`ugvbench.algos.core.mixers.QMixer`) combines the chosen utilities into
Q_tot(s, a) = f(Q_1(o_1, a_1), .., Q_A(o_A, a_A); s), with non-negative, state-generated
weights. The state s is the joint observation: it holds what the environment's ``state()``
holds (every vehicle's position and velocity, the targets and obstacles through the UGVs'
relative offsets, every UGV's SIR) except the obstacles' velocities, which are zero.

The target. Mellowmax over n actions,

    mm_w(x) = (1/w) log( (1/n) sum_a exp(w x_a) ),

lies between the mean (w -> 0) and the max (w -> inf). QMIX's target takes, per agent, the max
of the next utilities, with double Q-learning (pymarl's ``double_q``): the online network picks
a* = argmax_a Q_i(o'_i, a) and the target network evaluates it. Here the online network picks a
distribution instead of an argmax: Asadi & Littman's maximum-entropy mellowmax policy of the
online utilities, which the target utilities then evaluate:

    pi_i(a)  = softmax_a(beta_i Q_i(o'_i, a)),  beta_i >= 0 the root of
               sum_a pi_i(a) (Q_i(o'_i, a) - mm_w(Q_i(o'_i, .))) = 0    (so E_pi[Q_i] = mm_w(Q_i))
    v_i      = sum_a pi_i(a) Q^-_i(o'_i, a)                            ("double mellowmax")
    y        = r + gamma (1 - d) Q^-_tot(v_1, .., v_A; s')          (target mixer on s')
    L        = mean (Q_tot(s, a) - y)^2

So v_i = mm_w(Q^-_i(o'_i, .)) exactly when the online and target utilities agree; as w -> inf,
pi_i becomes the online argmax and v_i pymarl's double-Q value (``omega = inf`` gives that target
exactly); as w -> 0, v_i tends to the mean of the target utilities. beta_i lies in [0, w] (by
convexity of log-mean-exp, E_softmax(w x)[x] >= mm_w(x)) and is found by bisection. As in QMIX,
the mixer is applied to the per-agent values, not to a maximum over joint actions of Q^-_tot
(the two agree for the max because the mixer is monotonic; for a soft operator they differ).

One gradient step trains the utility networks and the mixer together on L (one loss for the
team); the whole parameter set's gradient norm is clipped at 10 (pymarl's ``grad_norm_clip``).
The target networks (utilities and mixer) are hard copies, refreshed every
``target_update_every`` gradient steps. Exploration is epsilon-greedy over the utilities, epsilon
annealed linearly from ``epsilon_start`` to ``epsilon_finish`` over ``epsilon_anneal``
environment transitions (pymarl's t_env: a batched step of B environments counts B), greedy
when ``explore=False``. The replay is the shared :class:`ReplayBuffer`, the int actions stored in
its float action array (exact for 0..4). Truncations are bootstrapped (the environment never
terminates). Cadence and sizes are the paper's Table 1, as for every method here.

Update records: ``critic_loss`` is the team TD loss L, the same for every agent; ``actor_loss``
is NaN (there is no actor; the greedy policy is read off the utilities).
"""

from __future__ import annotations

import copy
import math
from typing import ClassVar

import numpy as np
import torch
import torch.nn.functional as F

from ugvbench.algos.base import EnvSpec, OffPolicyLearner
from ugvbench.algos.core import Batch, ReplayBuffer, StackedMLP, adam
from ugvbench.algos.core.mixers import QMixer
from ugvbench.fields import INT_MAX, REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

#: The source of the QMIX defaults: the reference code.
_Q = "[R oxwhirl/pymarl]"

__all__ = ["MQMIX", "MQMIXConfig", "double_mellowmax", "mellowmax", "mellowmax_policy"]

#: Bisection steps for the mellowmax policy's beta: it is found to within omega * 2^-21.
BISECTION_STEPS = 20


def mellowmax(x: torch.Tensor, omega: float, dim: int = -1) -> torch.Tensor:
    """mm_omega(x) = log(mean(exp(omega x))) / omega along ``dim`` (max for omega = inf).

    Shifted by the max as logsumexp is, so nothing overflows; expm1/log1p keep the small-omega
    limit (the mean) accurate in float32.
    """
    top = x.amax(dim=dim, keepdim=True)
    if math.isinf(omega):
        return top.squeeze(dim)
    mean = torch.expm1(omega * (x - top)).mean(dim=dim, keepdim=True)
    return (top + torch.log1p(mean) / omega).squeeze(dim)


def mellowmax_policy(x: torch.Tensor, omega: float) -> torch.Tensor:
    """Asadi & Littman's maximum-entropy mellowmax policy over the last axis: softmax(beta x)
    with beta in [0, omega] such that its expectation of x equals mm_omega(x); one-hot argmax for
    omega = inf."""
    if math.isinf(omega):
        return F.one_hot(x.argmax(dim=-1), x.shape[-1]).to(x.dtype)
    gap = x - mellowmax(x, omega).unsqueeze(-1)
    lo = torch.zeros_like(gap[..., 0])
    hi = torch.full_like(lo, omega)
    for _ in range(BISECTION_STEPS):  # E_softmax(beta x)[gap] increases with beta
        mid = 0.5 * (lo + hi)
        # the sign of sum_a exp(beta gap_a) gap_a is that of E_softmax[gap]; beta gap_a is at
        # most omega (max x - mm) <= log n, so exp cannot overflow
        below = (torch.exp(mid.unsqueeze(-1) * gap) * gap).sum(-1) < 0
        lo, hi = torch.where(below, mid, lo), torch.where(below, hi, mid)
    return torch.softmax(0.5 * (lo + hi).unsqueeze(-1) * gap, dim=-1)


def double_mellowmax(online: torch.Tensor, target: torch.Tensor, omega: float) -> torch.Tensor:
    """v = sum_a pi(a) target_a, pi the mellowmax policy of ``online`` (last axis: actions)."""
    return (mellowmax_policy(online, omega) * target).sum(-1)


@config_dataclass
class MQMIXConfig:
    """MQMIX hyperparameters. [P]: the paper's Table 1; [R oxwhirl/pymarl]: QMIX as pymarl
    runs it (qmix.yaml, default.yaml); [C]: ours."""

    lr: float = _f(1e-4, "[P Table 1]", "Adam rate (pymarl: 5e-4 with RMSprop).", gt=0, le=1)
    gamma: float = _f(0.99, f"[P Table 1, {_Q[1:]}", "Discount.", ge=0, le=1)
    batch_size: int = _f(
        512, "[P Table 1]", "Minibatch, transitions (pymarl: 32 episodes).", ge=1, le=65_536
    )
    buffer_size: int = _f(
        1_000_000,
        "[P Table 1]",
        "Replay capacity, transitions (pymarl: 5000 episodes).",
        ge=1,
        le=10**7,
    )
    hidden: int = _f(
        64,
        f"[P Table 1, {_Q[1:]}",
        "Utility MLP width (pymarl: rnn_hidden_dim 64).",
        ge=1,
        le=1_024,
    )
    layers: int = _f(2, "[P Table 1]", "Hidden layers of each utility MLP.", ge=1, le=8)
    update_every: int = _f(
        100, "[P Table 1]", "Environment transitions per gradient step.", ge=1, le=INT_MAX
    )
    learning_starts: int = _f(
        512 * 25,
        "[P]",
        "Transitions in the replay before the first gradient step: batch x max episode length.",
        ge=0,
        le=INT_MAX,
    )
    grad_clip: float = _f(
        10.0,
        _Q,
        "Gradient-norm clip over all parameters together (grad_norm_clip).",
        gt=0,
        le=REAL_MAX,
    )
    omega: float = _f(
        10.0,
        "[C]",
        "Mellowmax parameter; inf gives pymarl's double-Q max.",
        gt=0,
        allow_inf_nan=True,
    )
    target_update_every: int = _f(
        200,
        _Q,
        "Gradient steps between hard target copies (pymarl: 200 episodes at one gradient step "
        "per episode).",
        ge=1,
        le=INT_MAX,
    )
    epsilon_start: float = _f(1.0, _Q, "Initial exploration rate.", ge=0, le=1)
    epsilon_finish: float = _f(0.05, _Q, "Final exploration rate.", ge=0, le=1)
    epsilon_anneal: int = _f(
        50_000,
        _Q,
        "Environment transitions of the linear anneal (epsilon_anneal_time).",
        ge=1,
        le=INT_MAX,
    )
    mixing_embed: int = _f(32, _Q, "Mixer width (mixing_embed_dim).", ge=1, le=1_024)
    hypernet_layers: int = _f(2, _Q, "Layers of the hypernetworks.", ge=1, le=2)
    hypernet_embed: int = _f(64, _Q, "Hypernetwork width.", ge=1, le=1_024)


class MQMIX(OffPolicyLearner):
    """QMIX with MLP utilities and a double-mellowmax target; see the module docstring."""

    name: ClassVar[str] = "mqmix"
    discrete_actions: ClassVar[bool] = True
    #: the exploration rate in force, and each agent's mean utility of the replayed moves
    record_columns: ClassVar[dict[str, str]] = {"epsilon": "float64", "utility": "float64"}
    config: MQMIXConfig

    def __init__(self, spec: EnvSpec, config: MQMIXConfig, seed: int) -> None:
        if not spec.discrete:
            raise ValueError(f"{self.name} needs discrete actions (continuous_actions=False)")
        super().__init__(spec, copy.copy(config), seed)
        c, a = self.config, spec.n_agents
        self.agent = StackedMLP(
            a, spec.max_obs_dim, spec.n_actions, c.hidden, c.layers, spec.obs_dims
        )
        self.mixer = QMixer(
            a, spec.joint_obs_dim, c.mixing_embed, c.hypernet_layers, c.hypernet_embed
        )
        self.agent_target = copy.deepcopy(self.agent).requires_grad_(False)
        self.mixer_target = copy.deepcopy(self.mixer).requires_grad_(False)
        self.params = [*self.agent.parameters(), *self.mixer.parameters()]
        self.opt = adam(self.params, lr=c.lr)

    def make_buffer(self) -> ReplayBuffer:
        """A transition replay whose action slot holds the move index."""
        return ReplayBuffer(self.config.buffer_size, self.spec.joint_obs_dim, self.spec.n_agents, 1)

    # --- acting ----------------------------------------------------------------------------
    def utilities(self, joint_obs: torch.Tensor, target: bool = False) -> torch.Tensor:
        """Every agent's utilities Q_i(o_i, .), shaped (A, N, n_actions)."""
        net = self.agent_target if target else self.agent
        return net(self.actor_inputs(joint_obs))

    @property
    def epsilon(self) -> float:
        """Exploration rate after the transitions seen so far (linear, then flat)."""
        c = self.config
        frac = min(self.transitions / c.epsilon_anneal, 1.0)
        return c.epsilon_start + frac * (c.epsilon_finish - c.epsilon_start)

    @torch.no_grad()
    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """Greedy moves (B, A) int64; when exploring, each replaced by a uniform one w.p. eps."""
        q = self.utilities(torch.from_numpy(self.joint(obs)))
        greedy = q.argmax(dim=-1).T.numpy()
        if not explore:
            return greedy
        shape = greedy.shape
        random = self.rng.integers(0, self.spec.n_actions, size=shape)
        return np.where(self.rng.random(shape) < self.epsilon, random, greedy)

    # --- learning --------------------------------------------------------------------------
    def stored_actions(self, actions: np.ndarray) -> np.ndarray:
        """The moves (B, A) as (B, A, 1), ints stored as floats."""
        return np.asarray(actions)[..., None]

    @torch.no_grad()
    def td_target(self, batch: Batch) -> torch.Tensor:
        """y = r + gamma (1 - d) Q^-_tot(v; s') with the double-mellowmax values v, shaped (N,)."""
        online = self.utilities(batch.next_obs)
        target = self.utilities(batch.next_obs, target=True)
        v = double_mellowmax(online, target, self.config.omega)  # (A, N)
        q_next = self.mixer_target(v.T, batch.next_obs)
        return self.team_reward(batch.rew) + self.config.gamma * (1.0 - batch.done) * q_next

    def team_reward(self, rew: torch.Tensor) -> torch.Tensor:
        """QMIX's one reward (N,): a team reward as it is; per-agent rewards (N, A) of a shared
        reward (CommNav: the same in every column) its value, else their sum (EPyMARL's
        convention for MPE)."""
        if rew.dim() == 1:
            return rew
        return rew[:, 0] if self.spec.shared_reward else rew.sum(dim=-1)

    def chosen_utilities(self, batch: Batch) -> torch.Tensor:
        """Q_i(o_i, a_i) of the replayed moves, (A, N)."""
        moves = batch.act[..., 0].long().T.unsqueeze(-1)  # (A, N, 1)
        return self.utilities(batch.obs).gather(-1, moves).squeeze(-1)

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """One gradient step of the utilities and the mixer on L; hard target copy when due."""
        chosen = self.chosen_utilities(batch)
        q_tot = self.mixer(chosen.T, batch.obs)  # Q_tot(s, a), (N,)
        loss = (q_tot - self.td_target(batch)).pow(2).mean()
        self.opt.zero_grad(set_to_none=True)
        loss.backward()
        torch.nn.utils.clip_grad_norm_(self.params, self.config.grad_clip)
        self.opt.step()
        self.updates += 1
        if self.updates % self.config.target_update_every == 0:
            self.agent_target.load_state_dict(self.agent.state_dict())
            self.mixer_target.load_state_dict(self.mixer.state_dict())
        a = self.spec.n_agents
        return {
            "critic_loss": loss.detach().expand(a),
            "actor_loss": torch.full((a,), math.nan),
            "epsilon": torch.full((a,), self.epsilon, dtype=torch.float64),
            "utility": chosen.detach().mean(dim=-1),
        }

    # --- weights ---------------------------------------------------------------------------
    def policy_state_dict(self) -> dict[str, torch.Tensor]:
        """The stacked utility networks' weights (the greedy policies), with the obs sizes."""
        state = {f"agent.{k}": v.detach().clone() for k, v in self.agent.state_dict().items()}
        state["obs_dims"] = torch.tensor(self.spec.obs_dims)
        return state
