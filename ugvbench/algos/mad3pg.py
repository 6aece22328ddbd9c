"""MAD3PG: MADDPG with D4PG's categorical critic and n-step returns (Barth-Maron et al. 2018,
"Distributed Distributional Deterministic Policy Gradients"; C51 projection of Bellemare et al.
2017). The paper [P 4.3] names MAD3PG among its baselines without details; this is D4PG's
learner on MADDPG's centralised critics, minus the distributed actors and prioritised replay.

Agent i's critic Z_i(x, a_1..a_N) is a categorical distribution with probabilities
p_k = softmax(logits)_k on the fixed support z_k = v_min + k dz, k = 0..K-1 (K = 51). From an
n-step transition (x, a, R = sum_{k<n} gamma^k r_{t+k}, x', d, gamma^n) (ugvbench.algos.core.nstep):

    p'_j  = softmax Z'_i(x', mu'_1(o'_1), ..., mu'_N(o'_N))_j
    m_k   = sum_j p'_j [1 - |clip(R + gamma^n (1 - d) z_j, v_min, v_max) - z_k| / dz]_0^1
    L_Z   = -mean sum_k m_k log p_k(x, a)                      (cross-entropy, target m fixed)
    L_mu  = -mean sum_k p_k(x, a_1, .., mu_i(o_i), .., a_N) z_k + actor_reg mean(pre-tanh^2)

i.e. the target is the C51 projection (:func:`categorical_projection`) of the shifted atoms onto
the support, and each actor ascends its critic's expected value E[Z_i] with the other agents'
actions from the replay (the MADDPG convention). Actors, exploration, update cadence, gradient
clipping and soft target updates are MADDPG's (:mod:`ugvbench.algos.maddpg`).

Default support [v_min, v_max] = [-300, 300]. Truncations are bootstrapped, so the critic learns
the infinite-horizon discounted value, about r_bar / (1 - gamma) = 100 r_bar for a policy whose
long-run per-step team reward is r_bar. Measured on `main` (512 episodes): the random policy earns
-1.9 per step on average and -3.8 on its last step (it drifts to the boundary), so -300 (r_bar
= -3) holds the values of policies worth telling apart; the steps below it (collisions,
boundary penalties, down to about -12 per step) are transients whose values are clipped to the
bottom atom. The comm term is SIR_dB / 10 per UGV (at most +6 for 3 UGVs); standing still, it
averages +1.9 per step (mean SIR 6.5 dB), so a policy that covers the targets (distance term
near 0) at about 10 dB earns +3 per step: +300. The per-step extremes [-12, +6] would give
[-1200, +600] and spend most of the 51 atoms (dz = 12 here) on values no policy keeps.

n_step = 5: D4PG's N (Barth-Maron et al. 2018, whose experiments use N = 5; deepmind/acme
D4PGConfig.n_step = 5). The truncated 25-step episodes end in tails of 4..1 steps that bootstrap
with gamma^k. Like D4PG, the n-step return is not corrected for being off-policy.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import torch

from ugvbench.algos.base import EnvSpec, UpdateRecord
from ugvbench.algos.core.networks import SplitInput
from ugvbench.algos.core.nstep import NStepBatch, NStepReplayBuffer
from ugvbench.algos.core.replay import Batch
from ugvbench.algos.core.training import agent_rewards
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.fields import REAL_MAX, FieldError, config_dataclass
from ugvbench.fields import sourced as _f

__all__ = ["MAD3PG", "MAD3PGConfig", "categorical_projection"]


@config_dataclass
class MAD3PGConfig(MADDPGConfig):
    """MAD3PG hyperparameters: MADDPG's (Table 1 [P]) plus the categorical critic's support and
    the n-step return. [R D4PG] = Barth-Maron et al. 2018 / deepmind/acme D4PGConfig."""

    v_min: float = _f(
        -300.0,
        "[C]",
        "Lowest atom: a long-run -3 per step (module docstring).",
        ge=-REAL_MAX,
        le=REAL_MAX,
    )
    v_max: float = _f(
        300.0,
        "[C]",
        "Highest atom: a long-run +3 per step (module docstring).",
        ge=-REAL_MAX,
        le=REAL_MAX,
    )
    n_atoms: int = _f(51, "[R D4PG]", "Atoms of the support (C51's 51).", ge=2, le=1_001)
    n_step: int = _f(
        5,
        "[R D4PG]",
        "Steps of the n-step return: D4PG's N = 5 (acme D4PGConfig.n_step = 5); 1: one-step.",
        ge=1,
        le=1_000,
    )

    def __post_init__(self) -> None:
        if not self.v_min < self.v_max:
            raise FieldError("v_min", f"must be below v_max, got {self.v_min:g} >= {self.v_max:g}")


def categorical_projection(
    next_probs: torch.Tensor,
    rewards: torch.Tensor,
    discounts: torch.Tensor,
    support: torch.Tensor,
) -> torch.Tensor:
    """C51 projection of the distribution of ``rewards + discounts * Z`` onto ``support``.

    next_probs (..., N, K): probabilities of Z on the atoms ``support`` (K,), evenly spaced;
    rewards and discounts (N,) (broadcast against next_probs' leading axes). Each shifted atom,
    clipped to [support[0], support[-1]], gives its mass to its two neighbouring atoms in
    proportion to closeness (all of it to an atom it falls on): the triangle kernel of the module
    docstring, computed with two scatters instead of a (K, K) weight matrix. Returns (..., N, K).
    """
    k, v_min = support.numel(), float(support[0])
    dz = (float(support[-1]) - v_min) / (k - 1)
    shifted = rewards.unsqueeze(-1) + discounts.unsqueeze(-1) * support
    b = ((shifted - v_min) / dz).clamp(0, k - 1)  # fractional atom index, clipped to the ends
    b = b.expand_as(next_probs)
    lower = b.floor().clamp(max=k - 2)  # the upper neighbour lower + 1 always exists
    upper_share = b - lower  # 0 on an atom, 1 on the last atom
    projected = torch.zeros_like(next_probs)
    projected.scatter_add_(-1, lower.long(), next_probs * (1.0 - upper_share))
    projected.scatter_add_(-1, lower.long() + 1, next_probs * upper_share)
    return projected


class MAD3PG(MADDPG):
    """MADDPG with a categorical centralised critic per agent and n-step returns."""

    name: ClassVar[str] = "mad3pg"
    config: MAD3PGConfig

    def __init__(self, spec: EnvSpec, config: MAD3PGConfig, seed: int) -> None:
        super().__init__(spec, config, seed)
        c = self.config
        self.support = torch.linspace(c.v_min, c.v_max, c.n_atoms)  # (K,)

    def make_buffer(self) -> NStepReplayBuffer:
        """Replay of n-step transitions (o_t, a_t, sum_k gamma^k r_{t+k}, o_{t+n}, d, gamma^n)."""
        c, spec = self.config, self.spec
        return NStepReplayBuffer(
            c.buffer_size,
            spec.joint_obs_dim,
            spec.n_agents,
            spec.act_dim,
            n_step=c.n_step,
            gamma=c.gamma,
            episode_length=spec.max_steps,
        )

    @property
    def critic_out(self) -> int:
        """The critic outputs one logit per atom."""
        return self.config.n_atoms

    @classmethod
    def replay_fill(cls, config: Any, before: int, step: int, num_envs: int, max_steps: int) -> int:
        """A step is stored once ``n_step - 1`` more have followed it; the episode's last steps
        (the tails) when it ends."""
        if step == max_steps:
            return min(before + num_envs * max_steps, config.buffer_size)
        return min(before + max(step - config.n_step + 1, 0) * num_envs, config.buffer_size)

    def end_episodes(self, episodes_done: int, returns: np.ndarray) -> list[UpdateRecord]:
        """Store the n-step tails still pending (``observe`` stores them after max_steps)."""
        self.buffer.flush()
        return super().end_episodes(episodes_done, returns)

    def td_target(self, batch: NStepBatch) -> torch.Tensor:
        """The projected target distribution m, shaped (A, N, K)."""
        with torch.no_grad():
            next_act, _ = self.policy(batch.next_obs, target=True)
            logits = self.critic_target(
                self.critic_input(batch.next_obs, self.joint_actions(next_act))
            )
            discounts = batch.discount * (1.0 - batch.done)
            r = agent_rewards(batch.rew)
            return categorical_projection(logits.softmax(-1), r, discounts, self.support)

    def critic_loss(self, batch: Batch, y: torch.Tensor) -> torch.Tensor:
        """Per-agent cross-entropy between the target m = y and the predicted distribution (A,)."""
        joint_act = batch.act.reshape(batch.act.shape[0], -1)
        logits = self.critic(self.critic_input(batch.obs, joint_act))
        return -(y * logits.log_softmax(-1)).sum(-1).mean(-1)

    def q_for_actor(self, critic_in: torch.Tensor | SplitInput) -> torch.Tensor:
        """E[Z_i] = sum_k p_k z_k for agent i's actor loss, (A, N)."""
        return self.critic(critic_in).softmax(-1) @ self.support
