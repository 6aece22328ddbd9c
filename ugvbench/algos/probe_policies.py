"""Reference policies that probe the reward (issue 30, SPEC 5): what a policy earns by the
radio map alone, by sending the mobile BS away, and by navigating with the BS in support.

Each plans with the scenario's constants (:attr:`CommNavLayout.config`: the site plan and the
reward's ``q_u``, as a planner with the operator's radio map would) and acts on its own
observation, like :mod:`ugvbench.algos.scripted_policy`:

- ``comm-seeker``: each UGV drives to a good-SIR spot and stays there; the mobile BS parks
  where it helps the spots most, inside the area. Spots and the BS's park are chosen once per
  scenario, to maximise the UGVs' expected ``q_u`` (over the Rayleigh fading, SPEC 3); in each
  episode the UGVs split the best spots among them, trading a spot's worth against the steps
  it takes to get there. It never goes near a target unless a spot happens to lie there.
- ``bs-away``: the same UGVs, with the BS driven to the point on or beyond the area's edge
  (max-norm 1 to 3 km from the centre) where the UGVs' spots are best: what leaving pays.
- ``navigator-bs``: the scripted navigator's UGVs (assigned to targets, PD steering) with the
  mobile BS steered, each step, to the point inside the area that gives the UGVs where they
  are now the largest summed ``q_u``: the BS serving the UGVs on their way.

Reading them: a reward poses the paper's task when ``navigator-bs`` and ``scripted`` score
clearly above ``comm-seeker``, ``bs-away``, ``zero`` and ``random`` (docs/environment.md,
"Reward versions").
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import ClassVar

import numpy as np

from ugvbench.algos.base import EnvSpec, FixedPolicy
from ugvbench.algos.scripted_policy import ScriptedNavigator, best_assignment
from ugvbench.env.config import CommNavConfig
from ugvbench.env.radio import RadioModel
from ugvbench.fields import REAL_MAX, config_dataclass
from ugvbench.fields import sourced as _f

__all__ = [
    "BSAway",
    "BSAwayConfig",
    "CommSeeker",
    "CommSeekerConfig",
    "NavigatorBS",
    "NavigatorBSConfig",
    "RadioPlan",
    "radio_plan",
]

#: Fading draws per point for the expected ``q_u`` of the plan.
_DRAWS = 32
#: Spots a UGV may choose among, per UGV.
_SPOTS_PER_UGV = 3
#: Top speed of a vehicle under full force (km a step): mpe2's damping 0.25, force 5, dt 0.1.
_STEP_KM = 0.2


@dataclass(frozen=True)
class RadioPlan:
    """Where a comm seeker goes in one scenario: the BS's park and the UGVs' spots, best first,
    with each spot's expected ``q_u`` (fading averaged) for that park."""

    bs: np.ndarray  #: (2,) the mobile BS's park
    spots: np.ndarray  #: (S, 2) spots, best first
    value: np.ndarray  #: (S,) expected q_u at each spot


def _grid(low: float, high: float, n: int) -> np.ndarray:
    g = np.linspace(low, high, n)
    return np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2)


def _expected_q(config: CommNavConfig, points: np.ndarray, parks: np.ndarray) -> np.ndarray:
    """Expected q_u (C, P) at ``points`` (P, 2) with the mobile BS at each park (C, 2)."""
    radio = RadioModel(config)
    mean = radio.mean_power_mw(points[None], radio.site_positions(parks[:, None]))  # (C, P, c)
    if config.fading == "none":
        return config.comm_quality(radio.sir_db(mean))
    rng = np.random.default_rng(0)  # a fixed plan: the same spots in every run
    q = np.zeros(mean.shape[:2])
    for _ in range(_DRAWS):
        q += config.comm_quality(radio.sir_db(mean, rng.exponential(size=mean.shape)))
    return q / _DRAWS


@lru_cache(maxsize=32)
def radio_plan(config: CommNavConfig, away: bool) -> RadioPlan:
    """The comm seeker's plan for ``config``: the park (inside the area, or with ``away`` on or
    beyond its edge) whose best distinct spots hold the most expected q_u, and those spots."""
    m = config.n_ugvs
    inner = config.boundary_start - config.ugv_radius  # spots where no boundary term applies
    spots = _grid(-inner, inner, 25)
    if away:
        angles = np.linspace(0.0, 2 * np.pi, 16, endpoint=False)
        ring = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
        ring /= np.abs(ring).max(axis=1, keepdims=True)  # on the unit square's edge
        scale = config.arena_half * np.array([1.0, 1.5, 2.0, 3.0])
        parks = (scale[:, None, None] * ring[None]).reshape(-1, 2)
    else:
        parks = _grid(-inner, inner, 9)
    q = _expected_q(config, spots, parks)  # (C, P)
    gap = 2 * config.ugv_radius + 0.05  # distinct spots: UGVs parked apart do not touch
    clear = config.ugv_radius + config.bs_radius + 0.05  # and none on the BS
    best, best_total = None, -np.inf
    for c in range(len(parks)):
        order = np.argsort(-q[c], kind="stable")
        chosen: list[int] = []
        for i in order:
            p = spots[i]
            if np.linalg.norm(p - parks[c]) < clear:
                continue
            if all(np.linalg.norm(p - spots[j]) >= gap for j in chosen):
                chosen.append(int(i))
            if len(chosen) == _SPOTS_PER_UGV * m:
                break
        total = float(q[c, chosen[:m]].sum())
        if total > best_total:
            best, best_total = (c, chosen), total
    assert best is not None
    c, chosen = best
    return RadioPlan(parks[c].copy(), spots[chosen].copy(), q[c, chosen].copy())


def _steer(goal: np.ndarray, pos: np.ndarray, vel: np.ndarray, gain: float, damping: float):
    return np.clip(gain * (goal - pos) - damping * vel, -1.0, 1.0)


@config_dataclass
class CommSeekerConfig:
    """The PD gains of the scripted navigator (issue 13); the plan comes from the scenario."""

    gain: float = _f(3.0, "[C] issue 13", "k_p, per km of error.", ge=0, le=REAL_MAX)
    damping: float = _f(1.0, "[C] issue 13", "k_d, per km/s of velocity.", ge=0, le=REAL_MAX)


class CommSeeker(FixedPolicy):
    """UGVs to good-SIR spots, the BS to its park inside the area; see the module docstring."""

    name: ClassVar[str] = "comm-seeker"
    commnav_only: ClassVar[bool] = True
    away: ClassVar[bool] = False
    config: CommSeekerConfig

    def __init__(self, spec: EnvSpec, config: CommSeekerConfig, seed: int) -> None:
        lay = spec.layout
        if lay is None or lay.config is None:
            raise ValueError(f"{self.name}: plans with CommNav's radio map; this is another env")
        if spec.discrete:
            raise ValueError(f"{self.name} needs continuous actions (continuous_actions=True)")
        super().__init__(spec, config, seed)
        self.plan = radio_plan(lay.config, self.away)

    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """Each UGV to its share of the plan's spots, the BS to the plan's park."""
        lay = self.spec.layout
        assert lay is not None
        m, b, c = lay.n_ugvs, obs[0].shape[0], self.config
        plan = self.plan
        horizon = float(self.spec.max_steps)
        out = np.zeros((b, self.spec.n_agents, self.spec.act_dim))
        for u in range(m):
            vel, pos, _, rel_others = lay.ugv_parts(obs[u].astype(np.float64))
            others = pos[:, None] + rel_others
            ugvs = np.concatenate([others[:, :u], pos[:, None], others[:, u:]], axis=1)
            steps = np.linalg.norm(ugvs[:, :, None] - plan.spots[None, None], axis=-1) / _STEP_KM
            worth = plan.value * np.maximum(horizon - steps, 0.0)  # (B, M, S)
            mine = best_assignment(-worth)[:, u]
            out[:, u] = _steer(plan.spots[mine], pos, vel, c.gain, c.damping)
        for i in range(m, m + lay.n_bs):
            vel, pos, _ = lay.bs_parts(obs[i].astype(np.float64))
            out[:, i] = _steer(plan.bs, pos, vel, c.gain, c.damping)
        return out


@config_dataclass
class BSAwayConfig(CommSeekerConfig):
    """As the comm seeker's."""


class BSAway(CommSeeker):
    """The comm seeker with the BS driven to the area's edge or beyond."""

    name: ClassVar[str] = "bs-away"
    away: ClassVar[bool] = True


@config_dataclass
class NavigatorBSConfig:
    """The scripted navigator's gains; the BS's candidate parks are a grid of this many points
    a side over the area."""

    gain: float = _f(3.0, "[C] issue 13", "k_p, per km of error.", ge=0, le=REAL_MAX)
    damping: float = _f(1.0, "[C] issue 13", "k_d, per km/s of velocity.", ge=0, le=REAL_MAX)
    bs_grid: int = _f(9, "[C]", "Candidate BS parks a side of the grid over the area.", ge=2, le=25)
    bs_follows: ClassVar[bool] = True  # the navigator's BS moves (this class steers it)


class NavigatorBS(ScriptedNavigator):
    """The scripted navigator, with the mobile BS steered to serve the UGVs where they are."""

    name: ClassVar[str] = "navigator-bs"
    config: NavigatorBSConfig  # type: ignore[assignment]
    #: the radio model and the scenario's constants are rebuilt from the spec
    checkpoint_exclude: ClassVar[tuple[str, ...]] = ("spec", "_radio", "_env")

    def __init__(self, spec: EnvSpec, config: NavigatorBSConfig, seed: int) -> None:
        lay = spec.layout
        if lay is None or lay.config is None:
            raise ValueError(f"{self.name}: plans with CommNav's radio map; this is another env")
        if lay.n_bs != 1:
            raise ValueError(f"{self.name}: plans for one mobile BS, the scenario has {lay.n_bs}")
        super().__init__(spec, config, seed)  # type: ignore[arg-type]
        cfg = lay.config
        self._radio = RadioModel(cfg)
        self._env = cfg
        inner = cfg.boundary_start - cfg.bs_radius
        self._parks = _grid(-inner, inner, config.bs_grid)  # (C, 2)

    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """The navigator's UGVs; the BS to the park of largest summed q_u at the UGVs."""
        out = super().act(obs, explore)
        lay = self.spec.layout
        assert lay is not None
        m = lay.n_ugvs
        for i in range(m, m + lay.n_bs):
            vel, pos, rel_ugvs = lay.bs_parts(obs[i].astype(np.float64))
            ugvs = pos[:, None] + rel_ugvs  # (B, M, 2)
            # the mean SIR at each UGV with the BS at every park: the ring's cells once, the
            # BS's cells per park, (C, B, M, cells)
            ring = self._radio.mean_power_mw(ugvs, self._radio.fixed_sites[None])  # (B, M, 18)
            mobile = self._radio.mean_power_mw(ugvs[None], self._parks[:, None, None])
            power = np.concatenate(
                [mobile, np.broadcast_to(ring, (len(self._parks), *ring.shape))], -1
            )
            sir = self._radio.sir_db(power)  # (C, B, M)
            near = np.linalg.norm(ugvs[None] - self._parks[:, None, None], axis=-1)  # (C, B, M)
            clear = self._env.ugv_radius + self._env.bs_radius + 0.05
            worth = self._env.comm_quality(sir).sum(axis=-1) - 10.0 * (near < clear).sum(-1)
            goal = self._parks[worth.argmax(axis=0)]  # (B, 2)
            out[:, i] = self._steer(goal, pos, vel)
        return out
