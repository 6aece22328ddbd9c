"""``ugvbench probe``: does a reward pose the paper's task? The reference policies, scored.

A reward poses the task (SPEC 5) when a navigator that reaches the targets scores above every
reference policy that does not, with separated 95% intervals, in every scenario. This module
evaluates the reference policies (:data:`PROBES`) on fresh episodes of a scenario under a
reward version (or any environment overrides) and says whether that holds:
:func:`probe_scenario` gives one row per policy (return with its interval, comm return,
targets covered, final distance, mean SIR, collisions, the BS's steps outside), and
:func:`separation` the margin between the weakest navigator and the strongest non-navigator.
The calibration table of docs/environment.md ("Reward versions") is this module's output.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from scipy import stats

from ugvbench.algos import registry
from ugvbench.algos.base import EnvSpec
from ugvbench.env import CommNavCore, EpisodeAccumulator, scenario_config

__all__ = ["PROBES", "Probe", "probe_scenario", "probe_table", "separation"]


@dataclass(frozen=True)
class Probe:
    """One reference policy of the probe: a registry name, its config overrides, a label and
    whether it navigates (steers the UGVs to the targets)."""

    label: str
    algorithm: str
    navigates: bool
    overrides: dict[str, Any] = field(default_factory=dict)


#: The reference policies probed, navigators first.
PROBES: tuple[Probe, ...] = (
    Probe("navigator-bs", "navigator-bs", True),
    Probe("scripted", "scripted", True),
    Probe("scripted (BS parked)", "scripted", True, {"bs_follows": False}),
    Probe("comm-seeker", "comm-seeker", False),
    Probe("bs-away", "bs-away", False),
    Probe("zero", "zero", False),
    Probe("random", "random", False),
)

#: The metrics of a probe's row (SPEC 6), means over its episodes.
_COLUMNS = (
    "comm_return",
    "targets_covered",
    "final_distance",
    "mean_sir_db",
    "collisions",
    "bs_outside",
)


def _episodes(
    probe: Probe, scenario: str, overrides: dict[str, Any], episodes: int, seed: int
) -> dict[str, np.ndarray]:
    cfg = scenario_config(scenario, **overrides)
    core = CommNavCore(cfg, num_envs=episodes)
    learner = registry.make_learner(
        probe.algorithm, EnvSpec.from_core(core), seed, **probe.overrides
    )
    acc = EpisodeAccumulator(episodes, cfg.outage_db, bs_metrics=True)
    obs = core.reset(seed=seed)
    learner.begin_episodes(episodes, explore=False)
    done = False
    while not done:
        obs, reward, done, info = core.step(learner.act(obs, explore=False))
        acc.add(reward, info)
    return acc.result()


def probe_scenario(
    scenario: str,
    overrides: dict[str, Any] | None = None,
    episodes: int = 64,
    seed: int = 0,
    probes: Sequence[Probe] = PROBES,
) -> pd.DataFrame:
    """One row per reference policy on the same ``episodes`` episodes of ``scenario`` (seeded
    alike, so every policy meets the same starts and fading): the mean return and its 95%
    t interval, and the means of the other metrics."""
    if episodes < 2:
        raise ValueError(f"episodes: at least 2 are needed for an interval, got {episodes}")
    rows = []
    for p in probes:
        m = _episodes(p, scenario, dict(overrides or {}), episodes, seed)
        ret = m["return"]
        low, high = stats.t.interval(0.95, len(ret) - 1, loc=ret.mean(), scale=stats.sem(ret))
        rows.append(
            {
                "scenario": scenario,
                "policy": p.label,
                "navigates": p.navigates,
                "return": float(ret.mean()),
                "return_low": float(low),
                "return_high": float(high),
                **{c: float(np.mean(m[c])) for c in _COLUMNS},
            }
        )
    return pd.DataFrame(rows)


def probe_table(
    scenarios: Sequence[str],
    overrides: dict[str, Any] | None = None,
    episodes: int = 64,
    seed: int = 0,
) -> pd.DataFrame:
    """:func:`probe_scenario` for each of ``scenarios``, one table."""
    return pd.concat(
        [probe_scenario(s, overrides, episodes, seed) for s in scenarios], ignore_index=True
    )


def separation(table: pd.DataFrame) -> pd.DataFrame:
    """Per scenario: the weakest navigator's interval against the strongest non-navigator's;
    ``margin`` is the gap between the navigator's lower bound and the other's upper bound
    (positive: separated, the reward poses the task there)."""
    rows = []
    for scenario, df in table.groupby("scenario", sort=False):
        nav = df[df.navigates].sort_values("return").iloc[0]
        other = df[~df.navigates].sort_values("return").iloc[-1]
        rows.append(
            {
                "scenario": scenario,
                "navigator": nav.policy,
                "navigator_low": nav.return_low,
                "best_other": other.policy,
                "other_high": other.return_high,
                "margin": nav.return_low - other.return_high,
            }
        )
    return pd.DataFrame(rows)
