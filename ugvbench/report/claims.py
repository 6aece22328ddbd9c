"""The claims' verdict machinery: how a claim is checked against the stored results.

A :class:`Claim` names what a paper (or a study beyond it) says and the function that checks
it; :func:`check_claim` and :func:`judge` apply the verdict rule to what the check gives (its
:class:`Part` verdicts, a summary, what is missing, the seeds per method) and return a
:class:`ClaimResult`. The concrete claims are their studies' (:mod:`ugvbench.report.studies`:
the paper's eight of SPEC section 10 in ``main_comparison``, ``generalisation`` and
``mobile_bs``; claims 9-11 in ``ga_ablation`` and ``ugv_scaling``), built from the parts here
(:func:`highest`, :func:`order_parts`, :func:`trend`, :func:`below`, ...);
:func:`claims_blocks` writes a list of results as the report's table and details.

Verdict rule (:data:`VERDICT_RULE`, printed in the report):

- Every estimate is an interquartile mean (IQM) over seeds with a seeded 95% percentile
  bootstrap interval (:mod:`ugvbench.report.stats`).
- An order claim "A above B" is *supported* when A's interval lies wholly above B's, *not
  supported* when it lies wholly below, and *inconclusive* when the intervals overlap.
- A trend claim ("rises", "falls") tests the per-seed change between the first and the last
  tenth of training: supported when its interval excludes 0 on the claimed side, not supported
  when it excludes 0 on the other side, inconclusive otherwise.
- A convergence claim tests the relative change of the loss between the last two tenths of the
  updates: supported when its interval lies within +-:data:`TOLERANCE`, not supported when it
  lies wholly outside, inconclusive otherwise.
- A claim of several parts is supported when every part is, not supported when any part is
  not, and inconclusive otherwise.
- A claim is inconclusive, whatever its estimates, when a method or experiment it needs is
  missing or when any method it compares has fewer than :data:`MIN_SEEDS` seeds.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from enum import StrEnum

import pandas as pd

from ugvbench.evidence.results import ExperimentResults, Results, trains
from ugvbench.report.document import Bullets, Heading, Paragraph, Table
from ugvbench.report.scores import final_scores, intervals, window_scores
from ugvbench.report.stats import Interval, bootstrap_ci, iqm
from ugvbench.report.style import method_label

__all__ = [
    "MIN_SEEDS",
    "TOLERANCE",
    "VERDICT_RULE",
    "CheckResult",
    "Claim",
    "ClaimResult",
    "Part",
    "Verdict",
    "above",
    "below",
    "check_claim",
    "claims_blocks",
    "combine",
    "fmt",
    "fmt_interval",
    "highest",
    "interval",
    "judge",
    "level",
    "needs",
    "order_parts",
    "seed_counts",
    "sign",
    "trend",
    "within",
]

#: Fewer seeds than this per compared method make a claim inconclusive.
MIN_SEEDS = 3
#: A loss "has converged" when its relative change over the last tenth is within this.
TOLERANCE = 0.10

VERDICT_RULE = (
    "Estimates are interquartile means (IQM) over seeds with seeded 95% percentile bootstrap "
    "intervals. An order claim (A above B) is supported when A's interval lies wholly above "
    "B's, not supported when it lies wholly below, inconclusive when they overlap. A trend "
    "claim tests the per-seed change from the first to the last tenth of training: supported "
    "when its interval excludes 0 on the claimed side, not supported when it excludes 0 on "
    "the other side. A convergence claim tests the relative change of the critic loss "
    f"between the last two tenths of the updates: supported when its interval lies within "
    f"+-{TOLERANCE:g}, not supported when wholly outside. A claim of several parts is "
    "supported when every part is and not supported when any part is not. Whatever the "
    "estimates, a claim is inconclusive when a method or experiment it needs is missing or "
    f"when a compared method has fewer than {MIN_SEEDS} seeds."
)


class Verdict(StrEnum):
    """The outcome of checking a claim."""

    SUPPORTED = "supported"
    NOT_SUPPORTED = "not supported"
    INCONCLUSIVE = "inconclusive"


@dataclass(frozen=True)
class Part:
    """One tested part of a claim: what, its verdict and the numbers behind it."""

    what: str
    verdict: Verdict
    numbers: str


@dataclass(frozen=True)
class ClaimResult:
    """A claim with what the stored results give."""

    number: int
    experiment: str
    paper: str
    result: str
    verdict: Verdict
    reason: str
    parts: list[Part] = field(default_factory=list)


def fmt(value: float) -> str:
    """A number for the report: 3 significant figures, no exponent for ordinary magnitudes."""
    a = abs(value)
    if a >= 100:
        return f"{value:.0f}"
    if a >= 1:
        return f"{value:.2f}"
    return f"{value:.3f}" if a >= 1e-3 or a == 0 else f"{value:.2e}"


def fmt_interval(i: Interval) -> str:
    """``estimate [low, high]``."""
    return f"{fmt(i.estimate)} [{fmt(i.low)}, {fmt(i.high)}]"


def above(a: Interval, b: Interval) -> Verdict:
    """A above B: supported if A's interval is wholly above B's, not if wholly below."""
    if a.low > b.high:
        return Verdict.SUPPORTED
    if a.high < b.low:
        return Verdict.NOT_SUPPORTED
    return Verdict.INCONCLUSIVE


def sign(change: Interval, positive: bool) -> Verdict:
    """A rise (``positive``) or a fall: the interval of the change excludes 0 on that side."""
    low, high = (change.low, change.high) if positive else (-change.high, -change.low)
    if low > 0:
        return Verdict.SUPPORTED
    if high < 0:
        return Verdict.NOT_SUPPORTED
    return Verdict.INCONCLUSIVE


def within(i: Interval, tolerance: float) -> Verdict:
    """The interval lies within +-tolerance (supported) or wholly outside (not supported)."""
    if -tolerance <= i.low and i.high <= tolerance:
        return Verdict.SUPPORTED
    if i.low > tolerance or i.high < -tolerance:
        return Verdict.NOT_SUPPORTED
    return Verdict.INCONCLUSIVE


def below(a: Interval, b: Interval) -> Verdict:
    """A below B (fewer episodes: faster): supported if A's interval is wholly below B's, not
    if wholly above."""
    return above(b, a)


def combine(verdicts: Sequence[Verdict]) -> Verdict:
    """All parts supported: supported; any not supported: not supported; else inconclusive."""
    if verdicts and all(v is Verdict.SUPPORTED for v in verdicts):
        return Verdict.SUPPORTED
    if any(v is Verdict.NOT_SUPPORTED for v in verdicts):
        return Verdict.NOT_SUPPORTED
    return Verdict.INCONCLUSIVE


#: What a claim's check gives: its parts, a one-line summary, what is missing, seeds per method.
CheckResult = tuple[list[Part], str, list[str], dict[str, int]]


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and the function that checks it; ``gather`` gives the results it
    checks (by default those of ``experiment``; a claim over several experiments merges
    them)."""

    number: int
    experiment: str
    paper: str
    check: Callable[[ExperimentResults], CheckResult]
    gather: Callable[[Results], ExperimentResults | None] | None = None


# --- the parts a claim's check is made of -----------------------------------------------------
def order_parts(
    ivs: dict[str, Interval], winners: Sequence[str], losers: Sequence[str]
) -> list[Part]:
    """Each "W above L" of ``winners`` and ``losers`` that ``ivs`` holds (one per method)."""
    parts = []
    for w in winners:
        for loser in losers:
            if w in ivs and loser in ivs and w != loser:
                parts.append(
                    Part(
                        f"{method_label(w)} above {method_label(loser)}",
                        above(ivs[w], ivs[loser]),
                        f"{fmt_interval(ivs[w])} vs {fmt_interval(ivs[loser])}",
                    )
                )
    return parts


def needs(present: Sequence[str], names: Sequence[str]) -> list[str]:
    """The ``names`` that ``present`` lacks."""
    return [n for n in names if n not in present]


def seed_counts(scores: pd.DataFrame, names: Sequence[str]) -> dict[str, int]:
    """Per method of ``names`` with scores: its runs (seeds)."""
    counts = scores.groupby("algorithm", observed=True)["run_id"].nunique()
    return {n: int(counts.get(n, 0)) for n in names if n in counts}


def highest(res: ExperimentResults, best: str, rivals: Sequence[str] | None = None) -> CheckResult:
    """``best``'s final evaluation return above each of ``rivals``'s (by default every other
    learner the experiment names: claims 1 and 5)."""
    if rivals is None:
        rivals = [m for m in res.expected_methods if m != best and trains(m)]
    scores = final_scores(res.evals)
    ivs = intervals(scores)
    names = [best, *rivals]
    parts = order_parts(ivs, [best], rivals)
    present = [r for r in rivals if r in ivs]
    summary = "missing"
    if best in ivs:
        top = max(present, key=lambda r: ivs[r].estimate, default=None)
        summary = f"{method_label(best)} {fmt_interval(ivs[best])}"
        if top is not None:
            summary += f"; best rival {method_label(top)} {fmt_interval(ivs[top])}"
    return parts, summary, needs(list(ivs), names), seed_counts(scores, names)


def level(scores: pd.DataFrame) -> float:
    """The IQM over every run's score (``scores``: one per run, any methods)."""
    return float(iqm(scores["score"]))


def interval(scores: pd.DataFrame) -> Interval:
    """The IQM over every run's score with its 95% bootstrap interval."""
    return bootstrap_ci(scores["score"].to_numpy(), iqm)


def trend(episodes: pd.DataFrame, metric: str) -> tuple[Interval, Interval]:
    """A trend claim's numbers: the per-seed change of ``metric`` from the first to the last
    tenth of training, and the last tenth's, each as an IQM interval over the runs of
    ``episodes``."""
    first = window_scores(episodes, metric, "first").set_index("run_id")["score"]
    last = window_scores(episodes, metric, "last").set_index("run_id")["score"]
    change = (last - first.reindex(last.index)).to_numpy()
    return bootstrap_ci(change, iqm), bootstrap_ci(last.to_numpy(), iqm)


def check_claim(claim: Claim, results: Results) -> ClaimResult:
    """One claim against the results, with the verdict rule applied."""
    try:
        res = claim.gather(results) if claim.gather else results.get(claim.experiment)
    except ValueError as err:  # e.g. runs that cannot be merged
        return _failed(claim, err)
    return judge(claim, res)


def _failed(claim: Claim, err: ValueError) -> ClaimResult:
    """An inconclusive claim whose check could not be computed, saying why."""
    why = f"check failed: {err}"
    return ClaimResult(
        claim.number,
        claim.experiment,
        claim.paper,
        "could not be computed",
        Verdict.INCONCLUSIVE,
        why,
    )


def judge(claim: Claim, res: ExperimentResults | None) -> ClaimResult:
    """One claim against one experiment's results (None: missing), by the verdict rule."""
    if res is None:
        return ClaimResult(
            claim.number,
            claim.experiment,
            claim.paper,
            "no results",
            Verdict.INCONCLUSIVE,
            f"experiment {claim.experiment} is missing",
        )
    try:
        parts, summary, missing, seeds = claim.check(res)
    except ValueError as err:  # e.g. non-finite scores of a diverged run
        return _failed(claim, err)
    verdict = combine([p.verdict for p in parts])
    reasons = []
    if missing:
        reasons.append(f"missing: {', '.join(missing)}")
    few = {k: n for k, n in seeds.items() if n < MIN_SEEDS}
    if few:
        counts = sorted(set(few.values()))
        reasons.append(f"too few seeds: {'/'.join(map(str, counts))} (the rule needs {MIN_SEEDS})")
    if reasons and verdict is not Verdict.INCONCLUSIVE:
        reasons.append(f"the estimates alone would say {verdict}")
        verdict = Verdict.INCONCLUSIVE
    if few:  # a part's verdict on too few seeds is no verdict either (its interval degenerates)
        parts = [
            p
            if p.verdict is Verdict.INCONCLUSIVE
            else Part(
                p.what, Verdict.INCONCLUSIVE, f"{p.numbers}; the estimates alone: {p.verdict}"
            )
            for p in parts
        ]
    if not parts and not reasons:
        reasons.append("nothing to compare")
    if not reasons:
        held = sum(p.verdict is Verdict.SUPPORTED for p in parts)
        reasons.append(f"{held} of {len(parts)} parts supported")
    return ClaimResult(
        claim.number,
        claim.experiment,
        claim.paper,
        summary,
        verdict,
        "; ".join(reasons),
        parts,
    )


def claims_blocks(
    claims: list[ClaimResult], rule: bool = True
) -> list[Heading | Paragraph | Table | Bullets]:
    """The report's table of ``claims`` (after the verdict rule where ``rule``) and each
    claim's parts."""
    table = Table(
        ["#", "experiment", "the paper says", "the stored results give", "verdict", "why"],
        [
            [str(c.number), c.experiment, c.paper, c.result, str(c.verdict), c.reason]
            for c in claims
        ],
    )
    blocks: list[Heading | Paragraph | Table | Bullets] = [
        *([Paragraph(f"Verdict rule. {VERDICT_RULE}")] if rule else []),
        table,
        Heading("Claim details", 3),
    ]
    for c in claims:
        items = [f"{p.what}: {p.verdict} ({p.numbers})" for p in c.parts]
        blocks += [
            Paragraph(f"Claim {c.number} ({c.verdict}): {c.paper}."),
            Bullets(items or ["-"]),
        ]
    return blocks
