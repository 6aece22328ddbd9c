"""The validation on mpe2 simple_spread (issue 12; docs/validation.md): our runs of
``validation-spread`` beside the published numbers, in the references' convention.

Every published number below is the team return G_ref of the original MPE scenario (the sum
over the 25 steps of the team reward, each agent's self-collision included; see
:mod:`ugvbench.report.spread` for the conversion of our mpe2 returns). :data:`REFERENCES` says
for each where it was checked and how far: the settings and conventions at the primary source
(the repository's script and code), the values where the paper's table itself was not
reachable by this project's tools at a secondary copy, said so.

Per run, the *final* score is the mean over the last evaluation round (deterministic policies
on the fixed evaluation seeds); the *best* score is the maximum over the evaluation rounds of
that mean (EPyMARL's "maximum return" protocol, biased upwards by the maximum). Across seeds:
the IQM with its 95% bootstrap interval, as everywhere in the report.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from ugvbench.evidence.results import ExperimentResults
from ugvbench.report.scores import best_scores, final_scores, intervals
from ugvbench.report.spread import reference_team_return
from ugvbench.report.stats import Interval

__all__ = [
    "EXPERIMENT",
    "PANELS",
    "REFERENCES",
    "REFERENCE_STYLES",
    "SPREAD_DEFAULTS",
    "Reference",
    "ValidationRow",
    "converted_evals",
    "spread_config",
    "validation_rows",
]

#: The experiment this module reads.
EXPERIMENT = "validation-spread"

#: mpe2 simple_spread's ``parallel_env`` defaults that the conversion needs (a stored config
#: holds only the arguments a spec set; tests check these against mpe2's signature).
SPREAD_DEFAULTS = {"N": 3, "local_ratio": 0.5, "max_cycles": 25}


@dataclass(frozen=True)
class Reference:
    """A published end point on simple_spread, as a team return G_ref."""

    label: str
    paper: str
    methods: tuple[str, ...]  # our methods it is set beside
    team_return: float
    steps: int  # environment steps behind it
    protocol: str
    source: str  # where it was checked, and how far


REFERENCES: tuple[Reference, ...] = (
    Reference(
        "on-policy MAPPO",
        "Yu et al. 2022",
        ("mappo", "rmappo"),
        -120.0,
        20_000_000,
        "team return of the training rollouts (mean reward x 25), discrete actions, "
        "128 rollout threads",
        "settings and reward: marlbenchmark/on-policy train_mpe_spread.sh and "
        "envs/mpe/scenarios/simple_spread.py (primary); the value: about -120 for the "
        "default script, the repository's issues #49 and #112 (the paper's figure was not "
        "reachable)",
    ),
    Reference(
        "EPyMARL QMIX",
        "Papoudakis et al. 2021",
        ("mqmix",),
        -126.62,
        2_000_000,
        "maximum over training of the mean of 100 greedy evaluation episodes",
        "protocol and convention: the paper as quoted in uoe-agents/epymarl issues #15 and "
        "#29, and its configs (primary); the value: Table 3 from a secondary copy",
    ),
    Reference(
        "EPyMARL MAPPO",
        "Papoudakis et al. 2021",
        ("mappo", "rmappo"),
        -133.54,
        20_000_000,
        "maximum over training of the mean of 100 greedy evaluation episodes",
        "as EPyMARL QMIX",
    ),
    Reference(
        "EPyMARL MADDPG",
        "Papoudakis et al. 2021",
        ("maddpg", "ga-maddpg", "matd3", "masac", "mad3pg", "r-maddpg", "rmatd3"),
        -141.70,
        2_000_000,
        "maximum over training of the mean of 100 greedy evaluation episodes",
        "as EPyMARL QMIX; the other actor-critics of the MADDPG family have no published "
        "simple_spread number and are set beside it",
    ),
)


@dataclass(frozen=True)
class ValidationRow:
    """One method's scores: native (mean per-agent mpe2 return) and converted (G_ref)."""

    method: str
    runs: int
    steps: int
    native: Interval
    final: Interval
    best: Interval
    reference: Reference | None
    versus_random: str  # "above", "overlaps", "below" or "-" (random itself, or no random run)

    @property
    def gap(self) -> float | None:
        """(final - reference) / |reference|: negative below the published end point."""
        if self.reference is None:
            return None
        return (self.final.estimate - self.reference.team_return) / abs(self.reference.team_return)


def spread_config(res: ExperimentResults) -> dict[str, float]:
    """N, local_ratio and max_cycles of the stored runs (all must agree)."""
    seen = set()
    for m in res.manifests:
        env = m["resolved"]["env"]
        seen.add(tuple(env.get(k, v) for k, v in SPREAD_DEFAULTS.items()))
    if len(seen) != 1:
        raise ValueError(f"{res.name}: runs of different environment arguments {sorted(seen)}")
    return dict(zip(SPREAD_DEFAULTS, seen.pop(), strict=True))


def converted_evals(res: ExperimentResults) -> pd.DataFrame:
    """The evaluation table with ``team_return`` (G_ref) and ``steps`` (environment steps of
    training before the evaluation) added."""
    cfg = spread_config(res)
    if cfg["local_ratio"] != 0.5:
        raise ValueError(
            f"{res.name}: local_ratio {cfg['local_ratio']}; the converted figures need 0.5 "
            "(the per-episode collision counts are not stored)"
        )
    ev = res.evals.copy()
    ev["team_return"] = reference_team_return(
        ev["return_per_agent"].to_numpy(), int(cfg["N"]), int(cfg["max_cycles"])
    )
    ev["steps"] = ev["after_episodes"] * int(cfg["max_cycles"])
    return ev


def validation_rows(res: ExperimentResults) -> list[ValidationRow]:
    """One row per method with a complete run, in the spec's order."""
    ev = converted_evals(res)
    native = intervals(final_scores(ev, "return_per_agent"))
    final = intervals(final_scores(ev, "team_return"))
    best = intervals(best_scores(ev, "team_return"))
    steps = int(ev["steps"].max())
    random = final.get("random")
    rows = []
    for m in res.methods():
        if m not in final:
            continue  # a run with no evaluation (eval_episodes = 0)
        f = final[m]
        if m == "random" or random is None:
            versus = "-"
        elif f.low > random.high:
            versus = "above"
        elif f.high < random.low:
            versus = "below"
        else:
            versus = "overlaps"
        ref = next((r for r in REFERENCES if m in r.methods), None)
        rows.append(ValidationRow(m, f.n, steps, native[m], f, best[m], ref, versus))
    return rows


#: The figure's panels (``extra-validation-spread``, drawn in :mod:`ugvbench.report.figures`):
#: the MADDPG family (continuous actions), then the rest.
PANELS = (
    (
        "actor-critics of the MADDPG family",
        ("maddpg", "ga-maddpg", "matd3", "masac", "mad3pg", "r-maddpg", "rmatd3"),
    ),
    ("MAPPO, RMAPPO and MQMIX", ("mappo", "rmappo", "mqmix")),
)
#: Line styles of the published end points in the figure.
REFERENCE_STYLES = ("--", "-.", ":", (0, (5, 1, 1, 1)))
