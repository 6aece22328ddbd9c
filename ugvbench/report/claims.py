"""The paper's eight claims (SPEC section 10), each checked against the stored results.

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
from ugvbench.report.curves import smoothing_window
from ugvbench.report.scores import (
    episodes_to_threshold,
    final_scores,
    intervals,
    loss_change,
    window_scores,
)
from ugvbench.report.stats import Interval, bootstrap_ci, iqm
from ugvbench.report.style import method_label

__all__ = [
    "MIN_SEEDS",
    "TOLERANCE",
    "VERDICT_RULE",
    "Claim",
    "ClaimResult",
    "Part",
    "Verdict",
    "above",
    "check_claims",
    "combine",
    "fmt",
    "judge",
    "sign",
    "within",
]

#: Fewer seeds than this per compared method make a claim inconclusive.
MIN_SEEDS = 3
#: A loss "has converged" when its relative change over the last tenth is within this.
TOLERANCE = 0.10
#: Outside times are "near zero" when their final IQM is at most this share of the start.
NEAR_ZERO = 0.10
#: The convergence level: this share of the way from the start to the worst final return.
CONVERGED_SHARE = 0.9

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


def _order_parts(
    ivs: dict[str, Interval], winners: Sequence[str], losers: Sequence[str]
) -> list[Part]:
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


def _needs(present: Sequence[str], names: Sequence[str]) -> list[str]:
    return [n for n in names if n not in present]


def _seeds(scores: pd.DataFrame, names: Sequence[str]) -> dict[str, int]:
    counts = scores.groupby("algorithm", observed=True)["run_id"].nunique()
    return {n: int(counts.get(n, 0)) for n in names if n in counts}


# --- the eight claims --------------------------------------------------------------------------
def _highest(res: ExperimentResults, best: str, rivals: Sequence[str]) -> CheckResult:
    scores = final_scores(res.evals)
    ivs = intervals(scores)
    names = [best, *rivals]
    parts = _order_parts(ivs, [best], rivals)
    present = [r for r in rivals if r in ivs]
    summary = "missing"
    if best in ivs:
        top = max(present, key=lambda r: ivs[r].estimate, default=None)
        summary = f"{method_label(best)} {fmt_interval(ivs[best])}"
        if top is not None:
            summary += f"; best rival {method_label(top)} {fmt_interval(ivs[top])}"
    return parts, summary, _needs(list(ivs), names), _seeds(scores, names)


def _claim1(res: ExperimentResults) -> CheckResult:
    rivals = [m for m in res.expected_methods if m != "ga-maddpg" and trains(m)]
    return _highest(res, "ga-maddpg", rivals)


def _claim2(res: ExperimentResults) -> CheckResult:
    names = ["ga-maddpg", "maddpg", "r-maddpg"]
    ep = res.episodes[res.episodes.algorithm.isin(names)]
    missing = _needs(list(ep.algorithm.unique()), names)
    if ep.empty:
        return [], "missing", missing, {}
    start = float(iqm(window_scores(ep, "return", "first")["score"]))
    last = intervals(window_scores(ep, "return", "last"))
    # a method that ends at or below the common start never converges: its runs count the
    # budget (censored times) rather than making the claim untestable
    improving = {a: i.estimate for a, i in last.items() if i.estimate > start}
    if not improving:
        part = Part("any of them improves", Verdict.INCONCLUSIVE, "no learning to time")
        return [part], f"no method improves on its start ({fmt(start)})", missing, _seeds(ep, names)
    end = min(improving.values())
    level = start + CONVERGED_SHARE * (end - start)
    window = smoothing_window(res.budget())
    hits = episodes_to_threshold(ep, level, window)
    ivs = intervals(hits)
    parts = []
    for rival in names[1:]:
        if "ga-maddpg" in ivs and rival in ivs:
            parts.append(
                Part(
                    f"{method_label('ga-maddpg')} faster than {method_label(rival)}",
                    above(_negated(ivs["ga-maddpg"]), _negated(ivs[rival])),
                    f"{fmt_interval(ivs['ga-maddpg'])} vs {fmt_interval(ivs[rival])} episodes",
                )
            )
    never = hits.groupby("algorithm", observed=True)["reached"].apply(lambda r: int((~r).sum()))
    censored = ", ".join(f"{method_label(a)} {n}" for a, n in never.items() if n)
    flat = ", ".join(method_label(a) for a in last if a not in improving)
    summary = (
        f"episodes until the {window}-episode mean return reaches {fmt(level)} "
        f"({CONVERGED_SHARE:.0%} of the way from {fmt(start)} to the worst final {fmt(end)} "
        f"of the methods that improve"
        + (f"; {flat} ends at or below the start" if flat else "")
        + "): "
        + "; ".join(f"{method_label(a)} {fmt_interval(i)}" for a, i in ivs.items())
        + (f" (runs that never reach it count their budget: {censored})" if censored else "")
    )
    return parts, summary, missing, _seeds(hits, names)


def _negated(i: Interval) -> Interval:
    return Interval(-i.estimate, -i.high, -i.low, i.n)


#: Claim 3's methods: the two that the paper says beat the five.
CLAIM3_WINNERS = ["maddpg", "r-maddpg"]
CLAIM3_LOSERS = ["masac", "mappo", "rmappo", "mad3pg", "mqmix"]


def _claim3(res: ExperimentResults) -> CheckResult:
    """The pairwise orders among the methods the experiment names (all seven in
    main-comparison; a study of fewer methods tests the pairs it has)."""
    winners = [m for m in CLAIM3_WINNERS if m in res.expected_methods]
    losers = [m for m in CLAIM3_LOSERS if m in res.expected_methods]
    scores = final_scores(res.evals)
    ivs = intervals(scores)
    parts = _order_parts(ivs, winners, losers)
    held = sum(p.verdict is Verdict.SUPPORTED for p in parts)
    summary = f"{held} of {len(parts)} pairwise orders hold with separated intervals"
    return parts, summary, _needs(list(ivs), winners + losers), _seeds(scores, winners + losers)


def _change(res: ExperimentResults, algorithm: str, metric: str) -> tuple[Interval, Interval]:
    ep = res.episodes[res.episodes.algorithm == algorithm]
    first = window_scores(ep, metric, "first").set_index("run_id")["score"]
    last = window_scores(ep, metric, "last").set_index("run_id")["score"]
    change = (last - first.reindex(last.index)).to_numpy()
    return bootstrap_ci(change, iqm), bootstrap_ci(last.to_numpy(), iqm)


def _claim4(res: ExperimentResults) -> CheckResult:
    name = "ga-maddpg"
    ep = res.episodes[res.episodes.algorithm == name]
    if ep.empty:
        return [], "missing", [name], {}
    parts = []
    trends = (
        ("comm_return", "comm return rises", True),
        ("collisions", "collisions fall", False),
        ("outside", "outside times fall", False),
    )
    finals = {}
    for metric, what, rises in trends:
        change, finals[metric] = _change(res, name, metric)
        parts.append(Part(what, sign(change, rises), f"change {fmt_interval(change)}"))
    final = finals["outside"]
    start = float(iqm(window_scores(ep, "outside", "first")["score"]))
    bound = NEAR_ZERO * start
    near = (
        Verdict.SUPPORTED
        if final.high <= bound
        else Verdict.NOT_SUPPORTED
        if final.low > bound
        else Verdict.INCONCLUSIVE
    )
    parts.append(
        Part(
            f"outside times end near zero (at most {NEAR_ZERO:.0%} of their start)",
            near,
            f"final {fmt_interval(final)} vs start {fmt(start)}",
        )
    )
    summary = "; ".join(f"{p.what}: {p.numbers}" for p in parts)
    return parts, summary, [], {name: int(ep.run_id.nunique())}


def _claim6(res: ExperimentResults) -> CheckResult:
    rivals = [m for m in res.expected_methods if m != "ga-maddpg" and trains(m)]
    parts, summary, missing, seeds = _highest(res, "ga-maddpg", rivals)
    ivs = intervals(final_scores(res.evals))
    parts += _order_parts(ivs, ["maddpg"], [m for m in rivals if m != "maddpg"])
    if "maddpg" in ivs:
        summary += f"; {method_label('maddpg')} {fmt_interval(ivs['maddpg'])}"
    return parts, summary, missing, seeds


def _claim7(res: ExperimentResults) -> CheckResult:
    ep = res.episodes[res.episodes.algorithm == "ga-maddpg"]
    variants = ["mobile-bs", "fixed-bs"]
    missing = _needs(list(ep.scenario.unique()), variants)
    parts, numbers = [], []
    for where, what in (("first", "in the first tenth"), ("last", "in the last tenth")):
        ivs = intervals(window_scores(ep, "comm_return", where), by="scenario")
        if all(v in ivs for v in variants):
            a, b = ivs["mobile-bs"], ivs["fixed-bs"]
            parts.append(
                Part(
                    f"mobile above fixed {what}",
                    above(a, b),
                    f"{fmt_interval(a)} vs {fmt_interval(b)}",
                )
            )
            numbers.append(f"{what}: mobile {fmt_interval(a)}, fixed {fmt_interval(b)}")
    counts = ep.groupby("scenario", observed=True)["run_id"].nunique()
    seeds = {f"ga-maddpg ({v})": int(counts[v]) for v in variants if v in counts}
    return parts, "; ".join(numbers) or "missing", [f"variant {v}" for v in missing], seeds


def _claim8(res: ExperimentResults) -> CheckResult:
    name = "ga-maddpg"
    changes = loss_change(res.updates[res.updates.algorithm == name])
    if changes.empty:
        return [], "missing", [name], {}
    i = bootstrap_ci(changes["score"].to_numpy(), iqm)
    part = Part(
        f"critic loss changes by at most {TOLERANCE:.0%} over the last tenth",
        within(i, TOLERANCE),
        f"relative change {fmt_interval(i)}",
    )
    return [part], f"relative change of the critic loss {fmt_interval(i)}", [], {name: i.n}


CLAIMS: list[Claim] = [
    Claim(
        1,
        "main-comparison",
        "GA-MADDPG reaches the highest final return of all ten (about -1200 vs -1600 for "
        "MADDPG and R-MADDPG, Fig. 6)",
        _claim1,
    ),
    Claim(
        2,
        "main-comparison",
        "GA-MADDPG converges faster than MADDPG and R-MADDPG (about 2,000 vs 5,000 episodes)",
        _claim2,
    ),
    Claim(
        3,
        "main-comparison",
        "MADDPG and R-MADDPG beat MASAC, MAPPO, RMAPPO, MAD3PG and MQMIX",
        _claim3,
    ),
    Claim(
        4,
        "main-comparison",
        "Over training, comm return rises, collisions fall, outside times fall to near zero "
        "(Fig. 5)",
        _claim4,
    ),
    Claim(
        5,
        "generalisation-1",
        "GA-MADDPG highest (about -3000 vs at best -3300, Fig. 9)",
        _claim1,
    ),
    Claim(
        6,
        "generalisation-2",
        "GA-MADDPG highest, MADDPG second (about 200 vs 150, Fig. 10)",
        _claim6,
    ),
    Claim(
        7,
        "mobile-vs-fixed-bs",
        "The mobile BS gives a higher comm return than the fixed BS from the start (Fig. 11)",
        _claim7,
    ),
    Claim(8, "main-comparison", "The critic loss converges (Fig. 7)", _claim8),
]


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


def check_claims(results: Results) -> list[ClaimResult]:
    """All eight claims of SPEC section 10."""
    return [check_claim(c, results) for c in CLAIMS]
