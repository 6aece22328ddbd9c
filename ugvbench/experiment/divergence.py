"""When a run has diverged: a loss or return that is not finite, or beyond a bound that the
environment's reward sets (docs/algorithms.md, "Divergence").

A run whose values blow up but stay finite (a critic loss going from 2 to 1e10 under
``--set critic_lr=1 --set actor_lr=1 --set gamma=1``) is no result: :class:`DivergedError`
fails it, and a sweep stores it as failed, never as complete, just as a NaN loss.

The bounds come from the per-step team reward, which a CommNav config bounds
(:func:`reward_bound`): the SIR is clipped, the boundary penalty is capped at 10 per coordinate,
collisions count at most every pair, and a UGV can only be so far from a target.

- ``critic_loss`` (a squared TD error): at most ``(VALUE_HORIZON * R)**2``, ``R`` the most a
  step's reward can be with every vehicle inside the arena. A critic's values are discounted
  sums of rewards: with the paper's gamma of 0.99 they lie within ``VALUE_HORIZON`` (100) steps
  of the largest reward, and a TD error beyond that scale is the critic leaving every reachable
  value. A gamma of 1 on episodes that bootstrap through their truncation has no finite value:
  such a run diverges by construction. Normal runs stay 5 to 7 orders of magnitude below
  (main: a bound of about 2e8; the learners' losses are 1-1e3, a paper-scale 8-UGV run's
  1e5).
- ``actor_loss`` (a value, -Q, or a normalised surrogate): ``ACTOR_MARGIN`` (10) times the
  values' scale ``VALUE_HORIZON * R``.
- the return of a training or evaluation episode: ``RETURN_MARGIN`` (10) times
  ``max_steps * R_reach``, ``R_reach`` the step's reward bound with every vehicle as far as every
  force at its largest (actions and contacts) could have carried it in an episode: no policy
  can reach it, so it trips only on a fault of the environment or of the numbers.

Environments of other reward scales (PettingZoo's, e.g. mpe2 simple_spread) have no known
bound: their returns are not checked, and their losses are checked against the bounds of a
per-step reward of :data:`UNKNOWN_REWARD_BOUND` (1,000; mpe2's are of order 1 to 10).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ugvbench.env.config import CommNavConfig

__all__ = [
    "ACTOR_MARGIN",
    "RETURN_MARGIN",
    "UNKNOWN_REWARD_BOUND",
    "VALUE_HORIZON",
    "Bounds",
    "DivergedError",
    "bounds_for",
    "check_record",
    "check_returns",
    "reward_bound",
]

#: Steps of reward a critic's values span (1 / (1 - gamma) for the paper's gamma of 0.99).
VALUE_HORIZON = 100
#: How many times the values' scale an actor loss may reach.
ACTOR_MARGIN = 10
#: How many times the largest return the environment can give an episode's return may reach.
RETURN_MARGIN = 10
#: The per-step reward bound assumed for an environment whose reward has no known bound.
UNKNOWN_REWARD_BOUND = 1_000.0
#: simple_tag's boundary penalty is capped at 10 per coordinate (mpe2's ``bound``).
_BOUNDARY_CAP = 10.0
#: Where the docs explain the bounds (named in every message).
_DOCS = 'docs/algorithms.md, "Divergence"'


class DivergedError(RuntimeError):
    """A run whose losses or returns became non-finite, or grew beyond their bounds
    (:class:`Bounds`): it is stored as failed, never as complete."""


@dataclass(frozen=True)
class Bounds:
    """The largest magnitude each quantity may reach (inf: not checked)."""

    critic_loss: float
    actor_loss: float
    episode_return: float


def _reach(c: CommNavConfig) -> float:
    """How far (km) a vehicle can travel in an episode with every force on it at its largest:
    its action (``sensitivity`` per unit, in the [-1, 1]^2 box) and a contact with every other
    entity, each at most ``contact_force`` times the pair's radii plus ``margin * ln 2``."""
    entities = c.n_vehicles + c.n_obstacles + c.n_targets
    radius = max(c.ugv_radius, c.bs_radius, c.obstacle_radius)
    contact = c.contact_force * (2 * radius + c.contact_margin * math.log(2))
    force = c.sensitivity * math.sqrt(2) + max(entities - 1, 0) * contact
    steps = c.max_steps if c.damping == 0 else min(c.max_steps, 1.0 / c.damping)
    speed = force / c.mass * c.dt * steps  # v_t <= F dt / m * sum_i (1 - damping)^i
    if c.max_speed is not None:
        speed = min(speed, c.max_speed)
    return c.max_steps * c.dt * speed


def reward_bound(c: CommNavConfig, reach: float = 0.0) -> float:
    """The largest magnitude of one step's team reward (SPEC 5) with every vehicle within
    ``reach`` km of the arena (or of the spawn box, whichever is larger)."""
    low, high = c.sir_clip_low_db, c.sir_clip_high_db
    comm = abs(c.w_comm) / c.sir_scale_db * c.n_ugvs * max(abs(low), abs(high), high - low)
    half = max(c.arena_half, c.spawn_half)
    distance = abs(c.w_dist) * c.n_targets * math.sqrt(2) * (2 * half + reach)
    pairs = c.n_vehicles * (c.n_vehicles + c.n_obstacles + c.n_targets)
    collisions = abs(c.w_coll) * pairs
    boundary = abs(c.w_bound) * 2 * c.n_vehicles * _BOUNDARY_CAP
    return comm + distance + collisions + boundary


def bounds_for(env_config: Any) -> Bounds:
    """The bounds of a run on this environment (a :class:`CommNavConfig`; anything else is an
    environment of unknown reward scale)."""
    if isinstance(env_config, CommNavConfig):
        step = max(reward_bound(env_config), 1.0)  # all weights 0: still a scale of 1
        episode = env_config.max_steps * reward_bound(env_config, _reach(env_config))
        episode_return = RETURN_MARGIN * max(episode, 1.0)
    else:
        step, episode_return = UNKNOWN_REWARD_BOUND, math.inf
    values = VALUE_HORIZON * step
    return Bounds(values * values, ACTOR_MARGIN * values, episode_return)


#: No bound at all (only non-finite values are divergence).
UNBOUNDED = Bounds(math.inf, math.inf, math.inf)


def check_returns(
    returns: np.ndarray, first: int, bounds: Bounds = UNBOUNDED, evaluation: bool = False
) -> None:
    """Training episodes ``first + 1 ..`` (or the evaluation after ``first`` episodes) must
    have finite returns within ``bounds.episode_return``."""
    what = "an evaluation return" if evaluation else "the return"
    bad = np.flatnonzero(~np.isfinite(returns))
    if len(bad):
        i = int(bad[0])
        raise DivergedError(
            f"diverged at episode {first if evaluation else first + i + 1}: {what} is "
            f"{returns[i]} (a non-finite action or reward); the run is stored as failed"
        )
    big = np.flatnonzero(np.abs(returns) > bounds.episode_return)
    if len(big):
        i = int(big[0])
        raise DivergedError(
            f"diverged at episode {first if evaluation else first + i + 1}: {what} is "
            f"{returns[i]:.4g}, beyond its bound of +-{bounds.episode_return:.3g} (ten times the "
            f"most an episode of this environment can give; {_DOCS}); the run is stored as failed"
        )


#: The record values bounded by size (a field of :class:`Bounds` each).
_SIZED = ("critic_loss", "actor_loss")


def check_record(record: dict[str, Any], episode: int, bounds: Bounds = UNBOUNDED) -> None:
    """The critic's loss must be finite; any other value may be NaN (a loss the step did
    not compute, e.g. TD3's delayed actor) but not infinite. The critic's and the actor's
    losses must lie within ``bounds`` (``episode``: the batch's last)."""
    where = f"of agent {record.get('agent')} at gradient step {record.get('update')}"
    for key, v in record.items():
        if not isinstance(v, float):
            continue
        if math.isinf(v) or (key == "critic_loss" and v != v):
            raise DivergedError(
                f"diverged at episode {episode}: {key} of agent {record.get('agent')} is {v} "
                f"at gradient step {record.get('update')}; the run is stored as failed"
            )
        if key in _SIZED and abs(v) > getattr(bounds, key):
            raise DivergedError(
                f"diverged at episode {episode}: {key} {where} is {v:.4g}, beyond its bound "
                f"of {getattr(bounds, key):.3g} ({_DOCS}); the run is stored as failed"
            )
