"""Policies that need no training, the reference lines of every comparison (issue 13): the
zero action (every vehicle stands still) and a scripted navigator for CommNav.

The scripted navigator is decentralised: each UGV reads only its own observation (SPEC 4;
:class:`~ugvbench.algos.base.CommNavLayout`). From it, the UGV rebuilds every UGV's and every
target's position and solves the team's assignment of UGVs to targets that minimises the summed
distance (an exhaustive search over the assignments, exact for the handful of vehicles here;
the Hungarian method gives the same). Every UGV solves the same problem, so the UGVs agree. It
then steers to its target by proportional-derivative control,

    a_u = clip(k_p (g_u - p_u) - k_d v_u, -1, 1),

and a UGV left without a target brakes (g_u = p_u). The mobile BS steers the same way to the
UGVs' centroid (or brakes where ``bs_follows`` is False). It ignores obstacles and the radio
map: it shows what plain navigation earns, not the best policy.
"""

from __future__ import annotations

from itertools import permutations
from typing import ClassVar

import numpy as np

from ugvbench.algos.base import EnvSpec, FixedPolicy
from ugvbench.fields import REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

__all__ = [
    "ScriptedNavigator",
    "ScriptedNavigatorConfig",
    "ZeroPolicy",
    "ZeroPolicyConfig",
    "best_assignment",
]


@config_dataclass
class ZeroPolicyConfig:
    """No settings: action 0 for every agent (continuous), or the no-op move (discrete)."""


class ZeroPolicy(FixedPolicy):
    """Every agent stands still (applies no force)."""

    name: ClassVar[str] = "zero"

    def __init__(self, spec: EnvSpec, config: ZeroPolicyConfig, seed: int) -> None:
        super().__init__(spec, config, seed)

    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """Zeros (B, A, act_dim), or move 0 (no-op) for every agent."""
        b, a = obs[0].shape[0], self.spec.n_agents
        if self.spec.discrete:
            return np.zeros((b, a), dtype=np.int64)
        return np.zeros((b, a, self.spec.act_dim))


@config_dataclass
class ScriptedNavigatorConfig:
    """The controller's gains (the values measured in issue 13)."""

    gain: float = _f(3.0, "[C] issue 13", "k_p, per km of error.", ge=0, le=REAL_MAX)
    damping: float = _f(1.0, "[C] issue 13", "k_d, per km/s of velocity.", ge=0, le=REAL_MAX)
    bs_follows: bool = _f(
        True, "[C]", "The mobile BS steers to the UGVs' centroid; False: it brakes."
    )


def _assignment(ugvs: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """(B, M) index of each UGV's target (-1: none) minimising the summed distance, over
    ``ugvs`` (B, M, 2) and ``targets`` (B, K, 2); ties go to the first assignment listed."""
    return best_assignment(np.linalg.norm(ugvs[:, :, None] - targets[:, None], axis=-1))


def best_assignment(cost: np.ndarray) -> np.ndarray:
    """(B, M) index of each UGV's goal (-1: none) minimising the summed ``cost`` (B, M, K) of
    UGV i taking goal j, each goal taken once, by exhaustive search (exact for the handful of
    vehicles here); ties go to the first assignment listed."""
    b, m, k = cost.shape
    if m <= k:  # every UGV gets a target
        options = np.array(list(permutations(range(k), m)))  # (P, M): UGV i -> target
        total = cost[:, np.arange(m), options].sum(axis=-1)  # (B, P)
        return options[total.argmin(axis=1)]
    options = np.array(list(permutations(range(m), k)))  # (P, K): target j -> UGV
    total = cost[:, options, np.arange(k)].sum(axis=-1)
    chosen = options[total.argmin(axis=1)]  # (B, K)
    out = np.full((b, m), -1)
    np.put_along_axis(out, chosen, np.broadcast_to(np.arange(k), chosen.shape), axis=1)
    return out


class ScriptedNavigator(FixedPolicy):
    """Assign UGVs to targets, steer there by PD control; see the module docstring."""

    name: ClassVar[str] = "scripted"
    commnav_only: ClassVar[bool] = True
    config: ScriptedNavigatorConfig

    def __init__(self, spec: EnvSpec, config: ScriptedNavigatorConfig, seed: int) -> None:
        if spec.layout is None:
            raise ValueError(f"{self.name}: reads CommNav's observations; this is another env")
        if spec.discrete:
            raise ValueError(f"{self.name} needs continuous actions (continuous_actions=True)")
        super().__init__(spec, config, seed)

    def _steer(self, goal: np.ndarray, pos: np.ndarray, vel: np.ndarray) -> np.ndarray:
        c = self.config
        return np.clip(c.gain * (goal - pos) - c.damping * vel, -1.0, 1.0)

    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """PD steering of every UGV to its assigned target and of the BS to the centroid."""
        lay = self.spec.layout
        assert lay is not None
        m, b = lay.n_ugvs, obs[0].shape[0]
        out = np.zeros((b, self.spec.n_agents, self.spec.act_dim))
        for u in range(m):
            vel, pos, rel_targets, rel_others = lay.ugv_parts(obs[u].astype(np.float64))
            targets, others = pos[:, None] + rel_targets, pos[:, None] + rel_others
            ugvs = np.concatenate([others[:, :u], pos[:, None], others[:, u:]], axis=1)
            mine = _assignment(ugvs, targets)[:, u]  # (B,)
            goal = np.where((mine >= 0)[:, None], targets[np.arange(b), np.maximum(mine, 0)], pos)
            out[:, u] = self._steer(goal, pos, vel)
        for i in range(m, m + lay.n_bs):
            vel, pos, rel_ugvs = lay.bs_parts(obs[i].astype(np.float64))
            centroid = pos + rel_ugvs.mean(axis=1)
            out[:, i] = self._steer(centroid if self.config.bs_follows else pos, pos, vel)
        return out
