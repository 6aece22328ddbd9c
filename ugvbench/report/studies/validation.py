"""validation-spread: the validation on mpe2 simple_spread (issue 12; docs/validation.md), our
runs of ``validation-spread`` beside the published numbers, in the references' convention.

Every published number below is the team return G_ref of the original MPE scenario (the sum
over the 25 steps of the team reward, each agent's self-collision included; the conversion of
our mpe2 returns is below, :func:`reference_team_return`). :data:`REFERENCES` says
for each where it was checked and how far: the settings and conventions at the primary source
(the repository's script and code), the values where the paper's table itself was not
reachable by this project's tools at a secondary copy, said so.

Per run, the *final* score is the mean over the last evaluation round (deterministic policies
on the fixed evaluation seeds); the *best* score is the maximum over the evaluation rounds of
that mean (EPyMARL's "maximum return" protocol, biased upwards by the maximum). Across seeds:
the IQM with its 95% bootstrap interval, as everywhere in the report.

Figure ``extra-validation-spread`` (:func:`extra_validation_spread`): every method's
evaluation team return over training steps beside the random policy and the published end
points; findings (:func:`findings`: :class:`ValidationFindings` of :class:`ValidationRow`) and
the report's section of the validation (:func:`blocks`), written from them.

**The conversion** (:func:`reference_team_return`). mpe2 (and PettingZoo since PR #894) gives
agent i at step t

    r_i,t = -(1 - lambda) D_t - lambda K_i,t

with D_t the sum over landmarks of the nearest agent's distance, K_i,t the number of *other*
agents overlapping agent i and lambda = ``local_ratio`` (default 0.5) (mpe2
``simple_spread.py`` ``reward`` and ``global_reward``; ``_mpe_utils/simple_env.py``). The original
MPE scenario, which marlbenchmark/on-policy and EPyMARL's MPE fork keep, counts the agent
itself among its collisions (a constant -1 per agent per step) and shares the sum over agents:

    R_t = -N D_t - N - sum_i K_i,t

(marlbenchmark/on-policy ``onpolicy/envs/mpe/scenarios/simple_spread.py`` ``reward`` and
``environment.py`` ``shared_reward``; its runner logs ``mean(rewards) * episode_length``, the
25-step sum of R_t; EPyMARL divides its logged sum over agents by N for the paper, its
maintainer says in uoe-agents/epymarl issue #29, which is the same quantity). With
S_t = sum_i r_i,t, D_t = -(S_t + lambda sum_i K_i,t) / (N (1 - lambda)), so

    R_t = S_t / (1 - lambda) + sum_i K_i,t (2 lambda - 1) / (1 - lambda) - N,

exact at lambda = 0.5 without the collision counts: summed over T steps,
G_ref = 2 N G_bar - N T, with G_bar the mean over agents of their T-step returns (the episodes
table's ``return_per_agent``): G_ref = 6 G_bar - 75 for N = 3, T = 25. The states differ a
little between the codebases (on-policy spawns landmarks in 0.8 U(-1, 1); PettingZoo's v3
integrates position before velocity), so converted numbers are comparable, not identical.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report.document import Block, Bullets, Paragraph, Table
from ugvbench.report.drawing import (
    Drawing,
    FigureEntry,
    curves,
    draw_band,
    need,
    panel_label,
    seeds_text,
)
from ugvbench.report.scores import best_scores, final_scores, intervals
from ugvbench.report.stats import Interval, iqm
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = [
    "EXPERIMENT",
    "EXTRAS",
    "PANELS",
    "REFERENCES",
    "REFERENCE_STYLES",
    "SPREAD_DEFAULTS",
    "Reference",
    "ValidationFindings",
    "ValidationRow",
    "blocks",
    "converted_evals",
    "extra_validation_spread",
    "findings",
    "reference_team_return",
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


#: The figure's panels (``extra-validation-spread``): the MADDPG family (continuous actions),
#: then the rest.
PANELS = (
    (
        "actor-critics of the MADDPG family",
        ("maddpg", "ga-maddpg", "matd3", "masac", "mad3pg", "r-maddpg", "rmatd3"),
    ),
    ("MAPPO, RMAPPO and MQMIX", ("mappo", "rmappo", "mqmix")),
)
#: Line styles of the published end points in the figure.
REFERENCE_STYLES = ("--", "-.", ":", (0, (5, 1, 1, 1)))


# --- mpe2 returns in the references' convention ----------------------------------------------
def reference_team_return(
    mean_agent_return: np.ndarray | float,
    n_agents: int = 3,
    steps: int = 25,
    local_ratio: float = 0.5,
    collisions: np.ndarray | float | None = None,
) -> np.ndarray | float:
    """G_ref of episodes from their mean per-agent mpe2 return (see the module docstring).

    ``collisions``: per episode, the sum over steps and agents of K_i,t; needed unless
    ``local_ratio`` is 0.5, where the collision terms cancel.
    """
    if not 0.0 <= local_ratio < 1.0:
        raise ValueError(f"local_ratio: must lie in [0, 1), got {local_ratio}")
    team = n_agents * np.asarray(mean_agent_return, dtype=np.float64)  # sum_t S_t
    if collisions is None:
        if local_ratio != 0.5:
            raise ValueError("collisions: needed to convert unless local_ratio = 0.5")
        collisions = 0.0
    k = np.asarray(collisions, dtype=np.float64)
    out = team / (1.0 - local_ratio) + k * (2.0 * local_ratio - 1.0) / (1.0 - local_ratio)
    out = out - n_agents * steps
    return float(out) if out.ndim == 0 else out


# --- the figure ------------------------------------------------------------------------------
def extra_validation_spread(results: Results) -> Drawing:
    """Every method on mpe2 simple_spread beside the published end points (issue 12): the
    evaluation team return G_ref over training steps, per panel of
    :data:`~ugvbench.report.PANELS`, with the random policy and the end points that
    concern the panel's methods."""
    res = need(results, EXPERIMENT)
    ev = converted_evals(res)
    have = res.methods()
    random = final_scores(ev[ev.algorithm == "random"], "team_return")["score"]
    drawn = []
    with style_context():
        fig = new_figure(figsize=(10.0, 4.6), layout="constrained")
        axes = fig.subplots(1, len(PANELS), sharey=True)
        for k, (ax, (title, methods)) in enumerate(zip(axes, PANELS, strict=True)):
            cs = curves(ev, "algorithm", [m for m in methods if m in have], "steps", "team_return")
            drawn += cs
            for j, c in enumerate(cs):
                draw_band(ax, c, method_colour(c.label, j), method_label(c.label))
            if len(random):
                ax.axhline(
                    float(iqm(random.to_numpy())),
                    color=method_colour("random"),
                    lw=1.2,
                    label="random policy (ours)",
                )
            refs = [r for r in REFERENCES if set(r.methods) & set(methods)]
            for style, r in zip(REFERENCE_STYLES, refs, strict=False):
                ax.axhline(
                    r.team_return,
                    color="k",
                    ls=style,
                    lw=0.9,
                    label=f"{r.label}: {r.team_return:g} at {r.steps / 1e6:g}M steps",
                )
            ax.set_title(f"({panel_label(k)}) {title}")
            ax.set_xlabel("environment steps of training")
            ax.grid(alpha=0.3, lw=0.5)
            ax.legend(fontsize=6.5, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
        axes[0].set_ylabel("evaluation team return G_ref")
    caption = (
        f"Validation on mpe2 simple_spread ({res.name}, {res.scale} scale): the evaluation "
        "return (deterministic policies, fixed evaluation seeds) converted to the original "
        "MPE team return G_ref = 2 N G_bar - N T (docs/validation.md), IQM across "
        f"{seeds_text(drawn)} with 95% bootstrap bands; horizontal lines: the random "
        "policy's final IQM and the published end points, reached after the step budgets "
        "named (far beyond these runs')."
    )
    return Drawing(fig, caption)


# --- the report's section -----------------------------------------------------------------------
@dataclass(frozen=True)
class ValidationFindings:
    """What the validation found: a row per method, at the runs' environment arguments, or
    why the runs could not be compared."""

    experiment: str
    scale: str | None
    rows: list[ValidationRow]
    #: N, local_ratio and max_cycles of the runs (:func:`spread_config`)
    config: dict[str, float]
    #: why the runs are not compared (then ``rows`` is empty)
    error: str | None = None


def findings(results: Results) -> ValidationFindings | None:
    """The validation's rows (None without a complete run of :data:`EXPERIMENT`)."""
    res = results.get(EXPERIMENT)
    if res is None:
        return None
    try:
        rows, cfg = validation_rows(res), spread_config(res)
    except ValueError as err:
        return ValidationFindings(res.name, res.scale, [], {}, str(err))
    return ValidationFindings(res.name, res.scale, rows, cfg)


def _row(r: ValidationRow) -> list[str]:
    ref = "-" if r.reference is None else f"{r.reference.team_return:g} ({r.reference.label})"
    gap = "-" if r.gap is None else f"{100 * r.gap:+.0f}%"
    return [
        method_label(r.method),
        str(r.runs),
        f"{r.steps:,}",
        r.native.text(),
        r.final.text(),
        r.best.text(),
        ref,
        gap,
        r.versus_random,
    ]


def blocks(found: ValidationFindings) -> list[Block]:
    """Our simple_spread numbers beside the published ones (docs/validation.md)."""
    if found.error is not None:
        return [Paragraph(f"Not compared: {found.error}.")]
    n, t = int(found.config["N"]), int(found.config["max_cycles"])
    header = [
        "method",
        "runs",
        "steps",
        "final G_bar (mpe2, per agent)",
        "final G_ref",
        "best G_ref over evaluations",
        "published end point (G_ref)",
        "final vs published",
        "vs random",
    ]
    return [
        Paragraph(
            f"{found.experiment} at the {found.scale} scale: every method on mpe2 simple_spread. "
            "Our returns are converted to the original MPE team return, G_ref = 2 N G_bar - N T "
            f"(= {2 * n} G_bar - {n * t} for N = {n} agents, T = {t} steps, local_ratio 0.5), "
            "G_bar the mean over agents of their mpe2 episode returns. Scores: IQM across "
            "seeds [95% bootstrap interval] of the last evaluation round (final) and of the "
            "best one (EPyMARL's protocol). 'vs random': whether the final interval lies above the "
            "random policy's, overlaps it, or lies below. The published end points come "
            "after far more steps (below)."
        ),
        Table(header, [_row(r) for r in found.rows]),
        Bullets(
            [
                f"{r.label} ({r.paper}): {r.team_return:g} after {r.steps:,} steps; {r.protocol}. "
                f"Checked: {r.source}."
                for r in REFERENCES
            ]
        ),
    ]


#: The validation's figure (beyond the paper).
EXTRAS = [
    FigureEntry(
        "extra-validation-spread", "Validation on mpe2 simple_spread", extra_validation_spread
    ),
]
