"""reward-sensitivity (issue 17): do the paper's verdicts hold under other reward weights?

The paper never states the weights of its reward (eq. 6-8); SPEC 5 sets them at 1.
``experiments/reward-sensitivity.toml`` trains main-comparison's four leading methods with the
communication weight or the distance weight halved and doubled (one factor at a time); the
setting of both at 1 is main-comparison itself, read from it when it is stored at the study's
scale and budget (its runs of the study's methods only, so that every setting compares the same
four).

Each setting is an experiment of its own (:func:`settings`), on which claims 1-3 are checked by
the report's rule (:func:`~ugvbench.report.claims.judge`, on the study's methods: claim 1 is
"GA-MADDPG above the other three", claim 3 the pairs of MADDPG and R-MADDPG against the losers
the study has; the claims are :mod:`ugvbench.report.studies.main_comparison`'s).
:func:`robustness` says, per claim, whether its verdict is the same in every setting, or flips
(supported in one, not supported in another). :func:`extra_reward_sensitivity` draws the
final-return rank of each method per setting and the returns behind the ranks.

Findings (:func:`findings`, a :class:`SensitivityFindings`): the claims' verdicts per setting
(:class:`Robustness`), why main-comparison gives no setting of SPEC 5's weights where it does
not (:class:`BaselineGap`) and whether the study's fourth method is main-comparison's best
learner outside the paper's leaders (:class:`BestOther`). The sentences are written from them
in one place (:func:`gap_sentence`, :func:`best_other_sentence`, :func:`flip_sentences`), and
:func:`blocks` writes the table "Claims 1-3 under other reward weights".
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal

from ugvbench.env.config import REWARD_DEFAULTS, REWARD_VERSION
from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report.claims import ClaimResult, Verdict, fmt_interval, judge
from ugvbench.report.document import Block, Heading, Paragraph, Table
from ugvbench.report.drawing import Drawing, FigureEntry, MissingData, intervals_panel, need
from ugvbench.report.scores import final_scores, intervals
from ugvbench.report.studies.main_comparison import CLAIM3_LOSERS, CLAIMS
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

if TYPE_CHECKING:
    from ugvbench.report.stats import Interval

__all__ = [
    "BASELINE",
    "EXTRAS",
    "SENSITIVITY",
    "BaselineGap",
    "BestOther",
    "Robustness",
    "SensitivityFindings",
    "baseline_gap",
    "best_other",
    "best_other_sentence",
    "blocks",
    "expected_settings",
    "extra_reward_sensitivity",
    "findings",
    "flip_sentences",
    "gap_sentence",
    "partial_settings",
    "robustness",
    "settings",
]

SENSITIVITY = "reward-sensitivity"
#: The setting of SPEC 5's weights: main-comparison's runs of the study's methods.
BASELINE = "main-comparison"
#: The claims whose verdicts the study tests (the main comparison's orders).
TESTED = (1, 2, 3)
#: The methods the paper ranks first; the study adds the best of the others.
LEADERS = ("ga-maddpg", "maddpg", "r-maddpg")


def _weights(envs: list[dict[str, Any]]) -> str:
    """The reward weights of environment overrides that differ from their reward version's
    (SPEC 5), e.g. ``w_comm 0.25``; ``SPEC 5's weights`` when none does (distinct values
    joined with ``/``)."""
    parts = []
    for key in ("w_comm", "w_dist"):
        default = {
            float(REWARD_DEFAULTS.get(e.get("reward_version", REWARD_VERSION), {}).get(key, 1.0))
            for e in envs
        }
        values = sorted({float(e.get(key, *default)) for e in envs}) if len(default) == 1 else []
        if values and values != sorted(default):
            parts.append(f"{key} {'/'.join(f'{v:g}' for v in values)}")
    return ", ".join(parts) or "SPEC 5's weights"


def expected_settings(res: ExperimentResults) -> dict[str, str]:
    """Every setting the study names, label -> where its runs come from (main-comparison for
    SPEC 5's weights, else the variant), labelled from the spec's overrides (the variant's
    name where the spec cannot be read)."""
    envs = res.variant_envs
    out = {_weights([{}]): BASELINE}
    for v in res.expected_variants:
        label = _weights([envs[v]]) if v in envs else v
        out[label if label not in out else f"{label} ({v})"] = v
    return out


@dataclass(frozen=True)
class BaselineGap:
    """Why main-comparison gives no setting of SPEC 5's weights: it has no complete run
    (``no-run``), is stored at another scale or budget than the study (``mismatch``, with the
    loader's account of how), or has no run of the study's methods (``no-methods``)."""

    kind: Literal["no-run", "mismatch", "no-methods"]
    mismatch: str | None = None


def baseline_gap(results: Results) -> BaselineGap | None:
    """Why main-comparison gives no setting of SPEC 5's weights (None when it does, or without
    the study)."""
    res, main = results.get(SENSITIVITY), results.get(BASELINE)
    if res is None:
        return None
    if main is None:
        return BaselineGap("no-run")
    if why := main.mismatch(res):
        return BaselineGap("mismatch", why)
    if not main.select(methods=res.expected_methods).available:
        return BaselineGap("no-methods")
    return None


def settings(results: Results) -> dict[str, ExperimentResults]:
    """Each stored setting's runs of the study's methods and seeds, as an experiment, by the
    label of :func:`expected_settings`: main-comparison's (SPEC 5's weights; its first seeds,
    as many as the study's) unless :func:`baseline_gap`, then the study's variants with a
    complete run, in its spec's order."""
    res = results.get(SENSITIVITY)
    if res is None:
        return {}
    out: dict[str, ExperimentResults] = {}
    seeds = res.seed_count()
    stored = {m["scenario"] for m in res.manifests}
    main = results.get(BASELINE)
    for label, source in expected_settings(res).items():
        if source == BASELINE and main is not None and baseline_gap(results) is None:
            out[label] = main.select(methods=res.expected_methods, seeds=seeds)
        elif source in stored:
            out[label] = res.select(variants=[source], seeds=seeds)
    return out


@dataclass(frozen=True)
class BestOther:
    """The study's fourth method against main-comparison's best learner outside
    :data:`LEADERS` (final evaluation return, IQM), at the scale main-comparison is read."""

    #: the study's methods outside :data:`LEADERS`
    fourth: tuple[str, ...]
    #: main-comparison's learners outside :data:`LEADERS`
    others: int
    #: why main-comparison is not compared with the study (another scale or budget), or None
    mismatch: str | None = None
    #: main-comparison's best learner outside :data:`LEADERS` (None: not compared)
    best: str | None = None
    score: Interval | None = None
    scale: str | None = None

    @property
    def checked(self) -> bool:
        """Whether main-comparison's best other learner was found."""
        return self.best is not None

    @property
    def chosen(self) -> bool:
        """Whether the study names main-comparison's best other learner."""
        return self.best is not None and self.best in self.fourth

    @property
    def costs_claim3(self) -> bool:
        """Whether naming the best other would leave claim 3 none of its losers to test."""
        return self.best is not None and self.best not in CLAIM3_LOSERS


def best_other(results: Results) -> BestOther | None:
    """Whether the study's fourth method is main-comparison's best learner outside
    :data:`LEADERS` at the study's scale and budget (None without both experiments)."""
    res, main = results.get(SENSITIVITY), results.get(BASELINE)
    if res is None or main is None:
        return None
    fourth = tuple(m for m in res.expected_methods if m not in LEADERS)
    others = [m for m in main.learners() if m not in LEADERS]
    if why := main.mismatch(res):
        return BestOther(fourth, len(others), mismatch=why)
    if not others:
        return BestOther(fourth, 0)
    ivs = intervals(final_scores(main.evals[main.evals.algorithm.isin(others)]))
    best = max(ivs, key=lambda m: ivs[m].estimate)
    return BestOther(fourth, len(others), best=best, score=ivs[best], scale=main.scale)


@dataclass(frozen=True)
class Robustness:
    """One claim's verdict in every setting the study names (None: not stored), and what
    they say together."""

    number: int
    verdicts: dict[str, ClaimResult | None]

    @property
    def flips(self) -> bool:
        """Supported in one setting and not supported in another."""
        seen = {r.verdict for r in self.verdicts.values() if r is not None}
        return {Verdict.SUPPORTED, Verdict.NOT_SUPPORTED} <= seen

    def summary(self) -> str:
        """``kept: V in every setting`` (V supported or not supported), ``inconclusive in every
        setting``, ``flips: ...`` or ``changes: ...``; ``N of M settings`` and what is
        missing where some are not stored."""
        by_verdict: dict[str, list[str]] = {}
        for label, r in self.verdicts.items():
            if r is not None:
                by_verdict.setdefault(str(r.verdict), []).append(label)
        missing = [k for k, r in self.verdicts.items() if r is None]
        if not by_verdict:
            return "no setting stored"
        stored = len(self.verdicts) - len(missing)
        where = f"in the {stored} of {len(self.verdicts)} settings stored" if missing else ""
        lacking = f"; missing: {', '.join(missing)}" if missing else ""
        if len(by_verdict) == 1:
            v = next(iter(by_verdict))
            kept = "" if v == str(Verdict.INCONCLUSIVE) else "kept: "
            return f"{kept}{v} {where or 'in every setting'}{lacking}"
        word = "flips" if self.flips else "changes"
        body = "; ".join(f"{v} at {', '.join(s)}" for v, s in by_verdict.items())
        return f"{word}: {body}{lacking}"


def robustness(results: Results) -> list[Robustness]:
    """Claims 1-3 by the report's rule in every setting the study names (:func:`settings`;
    None where a setting is not stored)."""
    res = results.get(SENSITIVITY)
    if res is None:
        return []
    found = settings(results)
    labels = list(expected_settings(res))
    claims = [c for c in CLAIMS if c.number in TESTED]
    return [
        Robustness(c.number, {k: judge(c, found[k]) if k in found else None for k in labels})
        for c in claims
    ]


def partial_settings(
    res: ExperimentResults, per_setting: dict[str, dict[str, Interval]]
) -> dict[str, str]:
    """The settings that lack a method of the study, or some of a method's seeds (the spec's
    count, or the most stored where more), label -> what is missing. A rank among
    the methods a setting happens to hold would mislead (a method alone ranks first)."""
    want = max(res.expected_seeds or 0, res.seed_count())
    out = {}
    for label, ivs in per_setting.items():
        lacking = [method_label(m) for m in res.expected_methods if m not in ivs]
        short = [
            f"{method_label(m)} {ivs[m].n} of {want} seeds"
            for m in res.expected_methods
            if m in ivs and ivs[m].n < want
        ]
        if lacking or short:
            out[label] = "; ".join(([f"no {', '.join(lacking)}"] if lacking else []) + short)
    return out


def extra_reward_sensitivity(results: Results) -> Drawing:
    """(a) each method's rank by final evaluation return (IQM over seeds) per setting;
    (b) the final returns behind the ranks, IQM with 95% intervals, per setting."""
    res = need(results, SENSITIVITY)
    found = settings(results)
    if not found:
        raise MissingData(f"{SENSITIVITY}: no complete setting")
    methods = res.expected_methods
    per_setting = {k: intervals(final_scores(r.evals)) for k, r in found.items()}
    labels = list(found)
    partial = partial_settings(res, per_setting)
    with style_context():
        fig = new_figure(
            figsize=(9.0, max(3.4, 1.4 + 0.18 * len(labels) * len(methods))), layout="constrained"
        )
        left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.3]})
        rank = {  # per complete setting, 1 the highest IQM; a partial setting is not ranked
            k: {a: r + 1 for r, a in enumerate(sorted(ivs, key=lambda a: -ivs[a].estimate))}
            for k, ivs in per_setting.items()
            if k not in partial
        }
        for m in methods:
            xs = [x for x, k in enumerate(labels) if m in rank.get(k, {})]
            ranks = [rank[labels[x]][m] for x in xs]
            bold = m == "ga-maddpg"
            left.plot(
                xs,
                ranks,
                "o-",
                color=method_colour(m),
                lw=2.0 if bold else 1.2,
                label=method_label(m),
                zorder=3 + bold,
            )
        left.set_xticks(
            range(len(labels)),
            [
                k.replace(", ", "\n").replace("both ", "both\n") + "\n(partial)" * (k in partial)
                for k in labels
            ],
            fontsize=7,
        )
        for x, k in enumerate(labels):
            if k in partial:
                left.axvspan(x - 0.4, x + 0.4, color="0.9", zorder=0)
        left.set_yticks(range(1, len(methods) + 1))
        left.set_ylim(len(methods) + 0.5, 0.5)
        left.set_ylabel("rank by final return (1: highest)")
        left.set_title("(a) rank per setting")
        rows = {(k, m): ivs[m] for k, ivs in per_setting.items() for m in methods if m in ivs}
        intervals_panel(
            right,
            rows,
            method=lambda row: row[1],
            label=lambda row: f"{row[0]}: {method_label(row[1])}",
        )
        right.tick_params(axis="y", labelsize=6)
        right.invert_yaxis()
        right.set_xlabel("final evaluation return (IQM, 95% CI)")
        right.set_title("(b) the returns behind the ranks")
        for ax in (left, right):
            ax.grid(alpha=0.3, lw=0.5)
        fig.legend(*left.get_legend_handles_labels(), loc="outside lower center", ncol=len(methods))
    seeds = sorted({i.n for ivs in per_setting.values() for i in ivs.values()})
    caption = (
        f"{SENSITIVITY} at the {res.scale} scale: the final evaluation return (IQM over seeds, "
        "deterministic policies on the shared evaluation seeds) under each reward setting, one "
        "weight halved or doubled at a time, the setting of both at 1 being main-comparison's "
        "runs of the same methods where stored at this scale and budget. (a) Ranks by the IQM "
        "alone (overlapping intervals are not separated ranks; the section Beyond the paper "
        "applies the verdict rule); (b) the IQMs with 95% bootstrap intervals. Returns "
        "of different weights are on different scales. Seeds per point: "
        f"{'/'.join(map(str, seeds))}."
    )
    if partial:
        caption += (
            " Not ranked, as they lack some of the study's runs (shaded in (a), drawn in (b)): "
            + "; ".join(f"{k} ({why})" for k, why in partial.items())
            + "."
        )
    return Drawing(fig, caption)


# --- the findings and the report's section -----------------------------------------------------
@dataclass(frozen=True)
class SensitivityFindings:
    """What the study found: claims 1-3 per setting (none without the study), why
    main-comparison gives no setting of SPEC 5's weights, and the fourth method's check."""

    rows: list[Robustness]
    gap: BaselineGap | None
    fourth: BestOther | None

    @property
    def flipped(self) -> list[Robustness]:
        """The claims whose verdict flips between settings."""
        return [r for r in self.rows if r.flips]


def findings(results: Results) -> SensitivityFindings:
    """The study's findings from ``results``."""
    return SensitivityFindings(robustness(results), baseline_gap(results), best_other(results))


def gap_sentence(gap: BaselineGap) -> str:
    """Why main-comparison gives no setting of SPEC 5's weights, as the section says it."""
    if gap.kind == "no-run":
        return f"{BASELINE} has no complete run"
    if gap.kind == "mismatch":
        return f"{BASELINE} is {gap.mismatch}"
    return f"{BASELINE} has no run of the study's methods"


def best_other_sentence(found: BestOther) -> str:
    """The sentence on the study's fourth method: whether it is main-comparison's best
    learner outside :data:`LEADERS`, and what naming another would cost claim 3."""
    fourth = ", ".join(method_label(m) for m in found.fourth)
    if found.mismatch is not None:
        return (
            f"The study's fourth method ({fourth}) is not checked against main-comparison: it "
            f"is {found.mismatch}."
        )
    if found.best is None or found.score is None:
        return (
            f"The study's fourth method ({fourth}) is not checked: main-comparison holds no "
            "other learner yet."
        )
    text = (
        f"The study's fourth method, {fourth}, {'is' if found.chosen else 'is not'} the best of "
        f"main-comparison's other learners at the {found.scale} scale: "
        f"{method_label(found.best)} {fmt_interval(found.score)} (final evaluation return, IQM "
        f"[95% interval]; of {found.others} other learner{'s' * (found.others != 1)} stored)"
    )
    if found.chosen:
        return text + "."
    cost = (
        f" (claim 3 would then have none of its losers to test: {method_label(found.best)} is "
        "not one of them)"
        if found.costs_claim3
        else ""
    )
    return text + f"; the study should name it in experiments/{SENSITIVITY}.toml{cost}."


def flip_sentences(found: SensitivityFindings) -> list[str]:
    """One sentence per claim whose verdict flips between settings (the report's summary)."""
    return [
        f"Claim {r.number}'s verdict flips with the reward weights (reward-sensitivity): "
        f"{r.summary().removeprefix('flips: ')}."
        for r in found.flipped
    ]


def blocks(found: SensitivityFindings) -> list[Block]:
    """Claims 1-3 in every reward setting of reward-sensitivity, and whether each is kept."""
    head = Heading("Claims 1-3 under other reward weights", 3)
    rows = found.rows
    if not rows:
        return [head, Paragraph(f"{SENSITIVITY}: no complete run stored.")]
    labels = list(rows[0].verdicts)
    notes = [
        f"{SENSITIVITY}: claims 1-3 checked by the same rule on the study's methods and seeds in "
        "each setting (one reward weight halved or doubled; both at 1 is main-comparison's runs "
        "of the same methods and first seeds, where stored at the same scale and budget). A "
        "verdict flips when it is supported in one setting and not supported in another."
    ]
    if found.gap is not None:
        notes.append(f"No setting of SPEC 5's weights: {gap_sentence(found.gap)}.")
    if found.fourth is not None:
        notes.append(best_other_sentence(found.fourth))
    table = Table(
        ["claim", *labels, "in every setting"],
        [
            [
                str(r.number),
                *(
                    str(v.verdict) if (v := r.verdicts[k]) is not None else "missing"
                    for k in labels
                ),
                r.summary(),
            ]
            for r in rows
        ],
    )
    return [head, Paragraph(" ".join(notes)), table]


#: The study's figure (beyond the paper).
EXTRAS = [
    FigureEntry(
        "extra-reward-sensitivity", "Ranks under other reward weights", extra_reward_sensitivity
    ),
]
