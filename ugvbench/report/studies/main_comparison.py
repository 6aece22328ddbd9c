"""main-comparison: GA-MADDPG and the nine baselines on the paper's main scenario.

Figures: Fig. 5 (GA-MADDPG's communication return, collisions and outside times over
training), Fig. 6 (every method's return over training; the reference policies as lines),
Fig. 7 (the critic loss of eq. 21, GA-MADDPG per agent and every method), Fig. 8 (the final
GA-MADDPG policy's UGV paths over the radio map of eq. 1-4) and, beyond the paper,
``extra-ga-hyperparameters`` (GA-MADDPG's genes over training, SPEC 8).

Claims (SPEC section 10, by the verdict rule of :mod:`ugvbench.report.claims`): 1 GA-MADDPG
ends highest; 2 it converges faster than MADDPG and R-MADDPG; 3 MADDPG and R-MADDPG beat
MASAC, MAPPO, RMAPPO, MAD3PG and MQMIX; 4 over training the comm return rises, collisions and
outside times fall (to near zero); 8 the critic loss converges. Claims 1-3 are also checked
under other reward weights (:mod:`ugvbench.report.studies.reward_sensitivity`).
"""

from __future__ import annotations

import numpy as np

from ugvbench.env.radio import RadioModel
from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report.claims import (
    TOLERANCE,
    CheckResult,
    Claim,
    Part,
    Verdict,
    below,
    fmt,
    fmt_interval,
    highest,
    interval,
    level,
    needs,
    order_parts,
    seed_counts,
    sign,
    trend,
    within,
)
from ugvbench.report.curves import smoothing_window
from ugvbench.report.drawing import (
    GA_BINS,
    METRIC_LABELS,
    Drawing,
    FigureEntry,
    MissingData,
    band_text,
    curves,
    draw_band,
    gene_bins,
    need,
    panel_label,
    return_comparison,
)
from ugvbench.report.radio_figures import draw_episode_paths, paths_legend
from ugvbench.report.scores import (
    episodes_to_threshold,
    final_scores,
    intervals,
    loss_change,
    window_scores,
)
from ugvbench.report.style import method_colour, method_label, new_figure, style_context

__all__ = [
    "CLAIM3_LOSERS",
    "CLAIM3_WINNERS",
    "CLAIMS",
    "EXTRAS",
    "FIGURES",
    "MAIN",
    "extra_ga_hyperparameters",
    "fig05_training_metrics",
    "fig06_return",
    "fig07_critic_loss",
    "fig08_paths",
]

MAIN = "main-comparison"
#: Outside times are "near zero" when their final IQM is at most this share of the start.
NEAR_ZERO = 0.10
#: The convergence level: this share of the way from the start to the worst final return.
CONVERGED_SHARE = 0.9


# --- Fig. 5 ----------------------------------------------------------------------------------
def fig05_training_metrics(results: Results) -> Drawing:
    """Fig. 5: GA-MADDPG's communication return, collisions and outside times over training."""
    res = need(results, MAIN)
    ep = res.episodes[res.episodes.algorithm == "ga-maddpg"]
    if ep.empty:
        raise MissingData("main-comparison: no GA-MADDPG run")
    metrics = ("comm_return", "collisions", "outside")
    with style_context():
        fig = new_figure(figsize=(9.0, 2.7), layout="constrained")
        axes = fig.subplots(1, 3)
        drawn = []
        for k, (ax, metric) in enumerate(zip(axes, metrics, strict=True)):
            for c in curves(ep, "algorithm", ["ga-maddpg"], "episode", metric):
                drawn.append(c)
                draw_band(ax, c, method_colour("ga-maddpg"), "GA-MADDPG")
            ax.set_title(f"({panel_label(k)}) {METRIC_LABELS[metric]}")
            ax.set_xlabel("episode")
            ax.grid(alpha=0.3, lw=0.5)
    caption = (
        "Fig. 5 analogue: GA-MADDPG's (a) communication return, (b) collisions and (c) outside "
        f"times per training episode, main-comparison at the {res.scale} scale. "
        + band_text(drawn, "episodes")
    )
    return Drawing(fig, caption)


# --- Fig. 6 ----------------------------------------------------------------------------------
def fig06_return(results: Results) -> Drawing:
    """Fig. 6: return over episodes of every method of the main comparison."""
    return return_comparison(need(results, MAIN), "return", "Return of all methods")


# --- Fig. 7 ----------------------------------------------------------------------------------
def fig07_critic_loss(results: Results) -> Drawing:
    """Fig. 7: critic loss over updates, GA-MADDPG per agent and every method."""
    res = need(results, MAIN)
    up = res.updates.dropna(subset=["critic_loss"])
    if up.empty:
        raise MissingData("main-comparison: no gradient step recorded")
    ga = up[up.algorithm == "ga-maddpg"]
    agents = sorted(ga.agent.unique())
    per_agent = curves(ga, "agent", agents, "update", "critic_loss")
    methods = [m for m in res.methods() if m in set(up.algorithm)]
    per_method = curves(up, "algorithm", methods, "update", "critic_loss")
    with style_context():
        fig = new_figure(figsize=(9.0, 3.2), layout="constrained")
        left, right = fig.subplots(1, 2)
        n_ugvs = res.env_config(ga.run_id.iloc[0]).n_ugvs if not ga.empty else 0
        for k, c in enumerate(per_agent):
            name = f"UGV {c.label}" if int(c.label) < n_ugvs else "mobile BS"
            draw_band(left, c, f"C{k}", name)
        left.set_title("(a) GA-MADDPG, per agent")
        if per_agent:
            left.legend()
        else:  # as Fig. 8's and the final-performance figure's panels say it
            left.text(0.5, 0.5, "no GA-MADDPG run", ha="center", transform=left.transAxes)
        for k, c in enumerate(per_method):
            draw_band(
                right, c, method_colour(c.label, k), method_label(c.label), c.label == "ga-maddpg"
            )
        right.set_title("(b) every method (mean over agents)")
        if all((c.low > 0).all() for c in per_method):
            right.set_yscale("log")
        for ax in (left, right):
            ax.set_xlabel("gradient step")
            ax.set_ylabel("critic loss")
            ax.grid(alpha=0.3, lw=0.5)
        fig.legend(*right.get_legend_handles_labels(), loc="outside right center")
    drawn = per_agent + per_method
    caption = (
        "Fig. 7 analogue: the critic (TD) loss of eq. 21 over gradient steps, main-comparison at "
        f"the {res.scale} scale; (a) GA-MADDPG's agents, (b) each method's mean over agents "
        "(MAPPO/RMAPPO: value loss; MQMIX: the mixer's TD loss). "
        + band_text(drawn, "gradient steps")
    )
    return Drawing(fig, caption)


# --- Fig. 8 ----------------------------------------------------------------------------------
def fig08_paths(results: Results) -> Drawing:
    """Fig. 8: UGV paths of the final GA-MADDPG policy over the radio map."""
    res = need(results, MAIN)
    tr = res.trajectories[res.trajectories.algorithm == "ga-maddpg"]
    if tr.empty:
        raise MissingData("main-comparison: no GA-MADDPG trajectories")
    run = tr.sort_values("seed").run_id.iloc[0]
    tr = tr[tr.run_id == run]
    seed = int(tr.seed.iloc[0])
    cfg = res.env_config(run)
    ev = res.evals[res.evals.run_id == run]
    final = ev[ev.eval_round == ev.eval_round.max()].set_index("eval_episode")["return"]
    episodes = sorted(tr.eval_episode.unique())
    sites = RadioModel(cfg).fixed_sites
    ncols = min(2, len(episodes))
    nrows = -(-len(episodes) // ncols)
    with style_context():
        fig = new_figure(figsize=(3.3 * ncols + 0.8, 3.2 * nrows + 0.4), layout="constrained")
        axes = fig.subplots(nrows, ncols, squeeze=False)
        image = None
        for k, ax in enumerate(axes.flat):
            if k >= len(episodes):
                ax.set_axis_off()
                continue
            image = draw_episode_paths(ax, tr[tr.eval_episode == episodes[k]], cfg, sites)
            ret = final.get(episodes[k], np.nan)
            ax.set_title(f"({panel_label(k)}) evaluation episode {episodes[k]}: return {ret:.1f}")
        assert image is not None
        fig.colorbar(image, ax=axes, location="right", shrink=0.8, label="mean SIR (dB)")
        handles = paths_legend(int(tr[tr.entity == "ugv"]["index"].nunique()))
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 5))
    caption = (
        f"Fig. 8 analogue: paths of the final GA-MADDPG policy (seed {seed}, run {run}), "
        "deterministic evaluation episodes on the evaluation seeds shared by every run, "
        f"main-comparison at the {res.scale} scale. Background: mean SIR (eq. 1-4, no fading) "
        "with the mobile BS at its final position."
    )
    return Drawing(fig, caption)


# --- GA-MADDPG's hyperparameters (beyond the paper) --------------------------------------------
HYPERPARAMETERS = {
    "hp_actor_lr": ("actor learning rate", True),
    "hp_critic_lr": ("critic learning rate", True),
    "hp_tau": ("tau (target update)", True),
    "hp_batch_size": ("batch size", False),
    "hp_noise_std": ("exploration noise std", False),
}


def extra_ga_hyperparameters(results: Results) -> Drawing:
    """GA-MADDPG's genes over training: per seed, the mean over each bin of gradient steps of
    the genes in force (geometric for the rates and tau). The genome rotates through the
    population within a generation (SPEC 8), so this is the population's centre."""
    res = need(results, MAIN)
    up = res.updates[(res.updates.algorithm == "ga-maddpg") & (res.updates.agent == 0)]
    if up.empty:
        raise MissingData("main-comparison: no GA-MADDPG gradient step")
    with style_context():
        fig = new_figure(figsize=(10.0, 2.5), layout="constrained")
        axes = fig.subplots(1, len(HYPERPARAMETERS))
        for k, (ax, (col, (label, log))) in enumerate(
            zip(axes, HYPERPARAMETERS.items(), strict=True)
        ):
            for s, (seed, g) in enumerate(up.sort_values("update").groupby("seed")):
                per_bin = gene_bins(g, col, log)
                ax.plot(
                    per_bin["update"], per_bin["value"], color=f"C{s}", lw=1.0, label=f"seed {seed}"
                )
            if log:
                ax.set_yscale("log")
            ax.set_title(f"({panel_label(k)}) {label}")
            ax.set_xlabel("gradient step")
            ax.grid(alpha=0.3, lw=0.5)
        fig.legend(*axes[0].get_legend_handles_labels(), loc="outside right center")
    caption = (
        "GA-MADDPG's hyperparameters over training (SPEC 8), main-comparison at the "
        f"{res.scale} scale: per seed, the mean gene of the gradient steps in each of "
        f"{GA_BINS} equal spans of the run (geometric for the rates and tau). The active genome "
        "rotates through the population within each generation, so that every genome is "
        "measured; the mean follows where selection moves the population."
    )
    return Drawing(fig, caption)


# --- the claims --------------------------------------------------------------------------------
def _claim2(res: ExperimentResults) -> CheckResult:
    names = ["ga-maddpg", "maddpg", "r-maddpg"]
    ep = res.episodes[res.episodes.algorithm.isin(names)]
    missing = needs(list(ep.algorithm.unique()), names)
    if ep.empty:
        return [], "missing", missing, {}
    start = level(window_scores(ep, "return", "first"))
    last = intervals(window_scores(ep, "return", "last"))
    # a method that ends at or below the common start never converges: its runs count the
    # budget (censored times) rather than making the claim untestable
    improving = {a: i.estimate for a, i in last.items() if i.estimate > start}
    if not improving:
        part = Part("any of them improves", Verdict.INCONCLUSIVE, "no learning to time")
        summary = f"no method improves on its start ({fmt(start)})"
        return [part], summary, missing, seed_counts(ep, names)
    end = min(improving.values())
    target = start + CONVERGED_SHARE * (end - start)
    window = smoothing_window(res.budget())
    hits = episodes_to_threshold(ep, target, window)
    ivs = intervals(hits)
    parts = []
    for rival in names[1:]:
        if "ga-maddpg" in ivs and rival in ivs:
            parts.append(
                Part(
                    f"{method_label('ga-maddpg')} faster than {method_label(rival)}",
                    below(ivs["ga-maddpg"], ivs[rival]),
                    f"{fmt_interval(ivs['ga-maddpg'])} vs {fmt_interval(ivs[rival])} episodes",
                )
            )
    never = hits.groupby("algorithm", observed=True)["reached"].apply(lambda r: int((~r).sum()))
    censored = ", ".join(f"{method_label(a)} {n}" for a, n in never.items() if n)
    flat = ", ".join(method_label(a) for a in last if a not in improving)
    summary = (
        f"episodes until the {window}-episode mean return reaches {fmt(target)} "
        f"({CONVERGED_SHARE:.0%} of the way from {fmt(start)} to the worst final {fmt(end)} "
        f"of the methods that improve"
        + (f"; {flat} ends at or below the start" if flat else "")
        + "): "
        + "; ".join(f"{method_label(a)} {fmt_interval(i)}" for a, i in ivs.items())
        + (f" (runs that never reach it count their budget: {censored})" if censored else "")
    )
    return parts, summary, missing, seed_counts(hits, names)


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
    parts = order_parts(ivs, winners, losers)
    held = sum(p.verdict is Verdict.SUPPORTED for p in parts)
    summary = f"{held} of {len(parts)} pairwise orders hold with separated intervals"
    return parts, summary, needs(list(ivs), winners + losers), seed_counts(scores, winners + losers)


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
        change, finals[metric] = trend(ep, metric)
        parts.append(Part(what, sign(change, rises), f"change {fmt_interval(change)}"))
    final = finals["outside"]
    start = level(window_scores(ep, "outside", "first"))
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


def _claim8(res: ExperimentResults) -> CheckResult:
    name = "ga-maddpg"
    changes = loss_change(res.updates[res.updates.algorithm == name])
    if changes.empty:
        return [], "missing", [name], {}
    i = interval(changes)
    part = Part(
        f"critic loss changes by at most {TOLERANCE:.0%} over the last tenth",
        within(i, TOLERANCE),
        f"relative change {fmt_interval(i)}",
    )
    return [part], f"relative change of the critic loss {fmt_interval(i)}", [], {name: i.n}


#: The paper's claims on the main comparison.
CLAIMS: list[Claim] = [
    Claim(
        1,
        MAIN,
        "GA-MADDPG reaches the highest final return of all ten (about -1200 vs -1600 for "
        "MADDPG and R-MADDPG, Fig. 6)",
        lambda res: highest(res, "ga-maddpg"),
    ),
    Claim(
        2,
        MAIN,
        "GA-MADDPG converges faster than MADDPG and R-MADDPG (about 2,000 vs 5,000 episodes)",
        _claim2,
    ),
    Claim(
        3,
        MAIN,
        "MADDPG and R-MADDPG beat MASAC, MAPPO, RMAPPO, MAD3PG and MQMIX",
        _claim3,
    ),
    Claim(
        4,
        MAIN,
        "Over training, comm return rises, collisions fall, outside times fall to near zero "
        "(Fig. 5)",
        _claim4,
    ),
    Claim(8, MAIN, "The critic loss converges (Fig. 7)", _claim8),
]


#: The paper's figures of the main comparison, and beyond the paper.
FIGURES = [
    FigureEntry("fig05-training-metrics", "Fig. 5: evaluation indicators", fig05_training_metrics),
    FigureEntry("fig06-return-all-methods", "Fig. 6: return of all methods", fig06_return),
    FigureEntry("fig07-critic-loss", "Fig. 7: critic loss", fig07_critic_loss),
    FigureEntry("fig08-ugv-paths", "Fig. 8: UGV paths of GA-MADDPG", fig08_paths),
]
EXTRAS = [
    FigureEntry(
        "extra-ga-hyperparameters", "GA-MADDPG's hyperparameters", extra_ga_hyperparameters
    ),
]
