"""Learning diagnostics of the deterministic-actor family (issue 13): is a collapse coming?

:func:`probe` rolls the current deterministic policy out on fixed seeds and measures, over
every state it visits, what the actors do and what their critics tell them:

- **saturation**: the mean |a| of the actions and the share of action components beyond
  0.99 (a tanh actor there has a gradient near 0, so its penalty cannot pull it back);
- **gradient consistency**: per agent, |mean over states of dQ_i/da_i / |dQ_i/da_i||, the
  length of the mean unit action gradient: 1 when the critic pushes the same way in every
  state (an actor that follows it saturates), near 0 when the push depends on the state;
- **target alignment** (CommNav only): the mean cosine between a UGV's dQ_i/da_i and the
  direction to its nearest target: near 1 when the critic has learnt that approaching pays;
- **velocity alignment** (CommNav only): the mean cosine between a moving UGV's dQ_i/da_i and
  its own velocity: positive when the critic says "keep going", negative when it says "brake".
  An immature critic says "keep going" (+0.3 to +0.6 as MADDPG collapses on ``main``); one
  trained for long enough on a fixed policy says "brake" and "approach" (docs/algorithms.md);
- **Q against the return**: the mean over agents and start states of Q_i(s_0, mu(s_0)) beside
  the discounted return of the same episodes, sum_t gamma^t r_t over their T steps (the critic
  bootstraps past the time limit, so a fit Q lies at or below it by gamma^T times the value
  there, not 50 times off).

Every learner whose actions come from ``policy(joint_obs)`` and whose actors follow
``q_for_actor(with_own_actions(batch, mu))`` (MADDPG, GA-MADDPG, MATD3, MASAC's mean action,
MAD3PG's expected value) can be probed; the recurrent ones cannot (their critics need the
episode's history) and are refused by name.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from ugvbench.algos.core import Batch
from ugvbench.algos.maddpg import MADDPG
from ugvbench.algos.r_maddpg import RMADDPG

__all__ = ["MOVING", "ONE_WAY", "SATURATED", "SATURATING", "Probe", "check_probeable", "probe"]

#: |a| beyond which an action component counts as saturated.
SATURATED = 0.99
#: The share of saturated action components from which :meth:`Probe.warnings` warns.
SATURATING = 0.5
#: The gradient consistency from which :meth:`Probe.warnings` calls a trained critic one-way.
ONE_WAY = 0.7


@dataclass(frozen=True)
class Probe:
    """One measurement of a learner (see the module docstring)."""

    episodes: int  # training episodes before it
    updates: int  # gradient steps before it
    mean_abs_action: float
    saturated: float
    gradient_consistency: float
    target_alignment: float | None
    velocity_alignment: float | None
    q_start: float
    return_start: float

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict."""
        return asdict(self)

    def warnings(self) -> list[str]:
        """What points at a collapse: saturating actions, a one-way critic (once trained)."""
        out = []
        if self.saturated >= SATURATING:
            out.append("actions saturate")
        if self.updates and self.gradient_consistency >= ONE_WAY:
            out.append("one-way critic")
        return out


def check_probeable(cls: type) -> None:
    """ValueError, naming why, unless :func:`probe` can measure learners of class ``cls``."""
    name = getattr(cls, "name", cls.__name__)
    if not issubclass(cls, MADDPG):
        raise ValueError(
            f"diagnose: {name} has no deterministic actor and critic Q(x, a) to probe; "
            "the MADDPG family can be diagnosed (maddpg, ga-maddpg, matd3, masac, mad3pg)"
        )
    if issubclass(cls, RMADDPG):
        raise ValueError(f"diagnose: {name}'s recurrent critics are not probed")


def _rollout(learner: MADDPG, env: Any, n: int, seeds: Any) -> tuple[list, np.ndarray]:
    """The per-agent observations of every step, and the rewards (T, n, A)."""
    envs = env.batch(n)
    obs = envs.reset(seeds)
    learner.begin_episodes(n, explore=False)
    states, rewards = [], []
    for _ in range(env.max_steps):
        states.append(obs)
        obs, reward, _, _ = envs.step(learner.act(obs, explore=False))
        r = np.asarray(reward, dtype=np.float64).reshape(n, -1)
        rewards.append(np.broadcast_to(r, (n, learner.spec.n_agents)))
    return states, np.stack(rewards)


#: A UGV moves (for the velocity alignment) from this speed (km per unit time).
MOVING = 0.05


def _own_velocities(learner: MADDPG, obs: list[np.ndarray]) -> np.ndarray | None:
    """(M, N, 2) each UGV's own velocity (CommNav's layout), or None."""
    lay = learner.spec.layout
    if lay is None:
        return None
    return np.stack([lay.ugv_parts(obs[u])[0] for u in range(lay.n_ugvs)])


def _nearest_target_directions(learner: MADDPG, obs: list[np.ndarray]) -> np.ndarray | None:
    """(M, N, 2) unit vectors from each UGV to its nearest target (CommNav's layout), or None."""
    lay = learner.spec.layout
    if lay is None or lay.n_targets == 0:
        return None
    out = []
    for u in range(lay.n_ugvs):
        rel = lay.ugv_parts(obs[u])[2]
        nearest = rel[np.arange(len(rel)), np.linalg.norm(rel, axis=-1).argmin(axis=1)]
        out.append(nearest / np.maximum(np.linalg.norm(nearest, axis=-1, keepdims=True), 1e-9))
    return np.stack(out)


def probe(learner: MADDPG, env: Any, episodes: int, n: int = 16, seeds: Any = None) -> Probe:
    """Measure ``learner`` on ``n`` deterministic episodes of ``env`` (a run environment,
    :mod:`ugvbench.experiment.envs`) reset with ``seeds``; ``episodes``: training so far."""
    check_probeable(type(learner))
    states, rewards = _rollout(learner, env, n, seeds)
    obs = [np.concatenate([s[i] for s in states]) for i in range(learner.spec.n_agents)]
    joint = torch.from_numpy(learner.joint(obs))  # (T n, D), steps stacked
    with torch.no_grad():
        mu, _ = learner.policy(joint)  # (A, T n, act_dim)
    own = mu.clone().requires_grad_(True)
    dummy = torch.zeros(joint.shape[0])
    batch = Batch(obs=joint, act=mu.transpose(0, 1), rew=dummy, next_obs=joint, done=dummy)
    q = learner.q_for_actor(learner.with_own_actions(batch, own))  # (A, T n)
    (grad,) = torch.autograd.grad(q.sum(), own)  # dQ_i/da_i: q[i] sees own[i] only
    g = grad.numpy().astype(np.float64)
    unit = g / np.maximum(np.linalg.norm(g, axis=-1, keepdims=True), 1e-12)
    consistency = float(np.linalg.norm(unit.mean(axis=1), axis=-1).mean())
    directions = _nearest_target_directions(learner, obs)
    alignment = None
    if directions is not None:
        m = directions.shape[0]
        alignment = float((unit[:m] * directions).sum(axis=-1).mean())
    velocity = None
    vel = _own_velocities(learner, obs)
    if vel is not None:
        speed = np.linalg.norm(vel, axis=-1)
        moving = speed > MOVING
        if moving.any():
            cos = (unit[: len(vel)] * vel).sum(axis=-1) / np.maximum(speed, 1e-12)
            velocity = float(cos[moving].mean())
    a = mu.numpy()
    gamma = float(learner.config.gamma)
    discounts = gamma ** np.arange(rewards.shape[0])
    returns = np.tensordot(discounts, rewards, axes=1)  # (n, A)
    return Probe(
        episodes=episodes,
        updates=int(learner.updates),
        mean_abs_action=float(np.abs(a).mean()),
        saturated=float((np.abs(a) > SATURATED).mean()),
        gradient_consistency=consistency,
        target_alignment=alignment,
        velocity_alignment=velocity,
        q_start=float(q.detach()[:, :n].mean()),  # the first n states are the starts
        return_start=float(returns.mean()),
    )
