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
the study has). :func:`robustness` says, per claim, whether its verdict is the same in every
setting, or flips (supported in one, not supported in another). :func:`extra_reward_sensitivity`
draws the final-return rank of each method per setting and the returns behind the ranks.
"""

from __future__ import annotations

from dataclasses import dataclass

from ugvbench.report.claims import CLAIMS, ClaimResult, Verdict, fmt_interval, judge
from ugvbench.report.figures import Drawing, MissingData, need
from ugvbench.report.results import ExperimentResults, Results
from ugvbench.report.scores import final_scores, intervals
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = [
    "BASELINE",
    "SENSITIVITY",
    "Robustness",
    "best_other",
    "extra_reward_sensitivity",
    "flip_sentences",
    "robustness",
    "settings",
    "weights_label",
]

SENSITIVITY = "reward-sensitivity"
#: The setting of both weights at 1: main-comparison's runs of the study's methods.
BASELINE = "main-comparison"
#: The claims whose verdicts the study tests (the main comparison's orders).
TESTED = (1, 2, 3)
#: The methods the paper ranks first; the study adds the best of the others.
LEADERS = ("ga-maddpg", "maddpg", "r-maddpg")


def weights_label(res: ExperimentResults) -> str:
    """The reward weights the runs were trained with (from their manifests) that differ from
    SPEC 5's 1, e.g. ``w_comm 0.5``; ``both weights 1`` when none does (distinct values joined
    with ``/`` where runs differ)."""
    envs = [m["resolved"]["env"] for m in res.manifests]
    parts = []
    for key in ("w_comm", "w_dist"):
        values = sorted({float(e.get(key, 1.0)) for e in envs}) or [1.0]
        if values != [1.0]:
            parts.append(f"{key} {'/'.join(f'{v:g}' for v in values)}")
    return ", ".join(parts) or "both weights 1"


def settings(results: Results) -> dict[str, ExperimentResults]:
    """Each setting's runs of the study's methods as an experiment, by its weights
    (:func:`weights_label`): main-comparison's (both weights at 1) when it is stored at the
    study's scale and budget, then the study's variants in its spec's order (those with a
    complete run)."""
    res = results.get(SENSITIVITY)
    if res is None:
        return {}
    out: dict[str, ExperimentResults] = {}
    main = results.get(BASELINE)
    if main is not None and main.scale == res.scale and main.budget() == res.budget():
        base = main.select(methods=res.expected_methods)
        if base.available:
            out[weights_label(base)] = base
    stored = {m["scenario"] for m in res.manifests}
    for v in res.expected_variants:
        if v in stored:
            part = res.select(variants=[v])
            out[weights_label(part)] = part
    return out


def best_other(results: Results) -> str | None:
    """The sentence on the study's fourth method: whether it is main-comparison's best
    learner outside :data:`LEADERS` at the study's scale (None without both experiments)."""
    res, main = results.get(SENSITIVITY), results.get(BASELINE)
    if res is None or main is None:
        return None
    fourth = [m for m in res.expected_methods if m not in LEADERS]
    others = [m for m in main.learners() if m not in LEADERS]
    if main.scale != res.scale or not others:
        return (
            f"The study's fourth method ({', '.join(map(method_label, fourth))}) is not checked "
            f"against main-comparison: it is stored at the {main.scale} scale, the study at "
            f"the {res.scale}."
        )
    ivs = intervals(final_scores(main.evals[main.evals.algorithm.isin(others)]))
    best = max(ivs, key=lambda m: ivs[m].estimate)
    verdict = "is" if best in fourth else "is not"
    return (
        f"The study's fourth method, {', '.join(map(method_label, fourth))}, {verdict} the best "
        f"of main-comparison's other learners at the {main.scale} scale: "
        f"{method_label(best)} {fmt_interval(ivs[best])} (final evaluation return, IQM [95% "
        f"interval]; of {len(others)} other learner{'s' * (len(others) != 1)} stored)"
        + ("." if best in fourth else "; the study should name it (experiments/).")
    )


@dataclass(frozen=True)
class Robustness:
    """One claim's verdict in every setting, and what they say together."""

    number: int
    verdicts: dict[str, ClaimResult]

    @property
    def flips(self) -> bool:
        """Supported in one setting and not supported in another."""
        seen = {r.verdict for r in self.verdicts.values()}
        return {Verdict.SUPPORTED, Verdict.NOT_SUPPORTED} <= seen

    def summary(self) -> str:
        """``kept: V in every setting``, ``flips: ...`` or ``changes: ...``."""
        by_verdict: dict[str, list[str]] = {}
        for label, r in self.verdicts.items():
            by_verdict.setdefault(str(r.verdict), []).append(label)
        if not self.verdicts:
            return "no setting stored"
        if len(by_verdict) == 1:
            return f"kept: {next(iter(by_verdict))} in every setting"
        word = "flips" if self.flips else "changes"
        return f"{word}: " + "; ".join(f"{v} at {', '.join(s)}" for v, s in by_verdict.items())


def robustness(results: Results) -> list[Robustness]:
    """Claims 1-3 by the report's rule in every setting of :func:`settings`."""
    found = settings(results)
    claims = [c for c in CLAIMS if c.number in TESTED]
    return [Robustness(c.number, {k: judge(c, r) for k, r in found.items()}) for c in claims]


def flip_sentences(rows: list[Robustness]) -> list[str]:
    """One sentence per claim whose verdict flips between settings (the report's summary)."""
    return [
        f"Claim {r.number}'s verdict flips with the reward weights (reward-sensitivity): "
        f"{r.summary().removeprefix('flips: ')}."
        for r in rows
        if r.flips
    ]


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
    with style_context():
        fig = new_figure(
            figsize=(9.0, max(3.4, 1.4 + 0.18 * len(labels) * len(methods))), layout="constrained"
        )
        left, right = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.0, 1.3]})
        for m in methods:
            xs, ranks = [], []
            for x, k in enumerate(labels):
                ivs = per_setting[k]
                if m in ivs:
                    order = sorted(ivs, key=lambda a: -ivs[a].estimate)
                    xs.append(x)
                    ranks.append(order.index(m) + 1)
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
            [k.replace(", ", "\n").replace("both ", "both\n") for k in labels],
            fontsize=7,
        )
        left.set_yticks(range(1, len(methods) + 1))
        left.set_ylim(len(methods) + 0.5, 0.5)
        left.set_ylabel("rank by final return (1: highest)")
        left.set_title("(a) rank per setting")
        rows = [(k, m) for k in labels for m in methods if m in per_setting[k]]
        for y, (k, m) in enumerate(rows):
            i = per_setting[k][m]
            right.plot([i.low, i.high], [y, y], color=method_colour(m), lw=4, alpha=0.5)
            right.plot([i.estimate], [y], "|", color="k", ms=9, mew=1.3)
        right.set_yticks(range(len(rows)), [f"{k}: {method_label(m)}" for k, m in rows])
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
    return Drawing(fig, caption)
