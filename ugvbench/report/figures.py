"""The paper's result figures (Fig. 5-11) and two beyond it, one function per figure.

Each function takes the loaded :class:`~ugvbench.evidence.results.Results` and returns a
:class:`Drawing` (the figure and its caption), or raises :class:`MissingData` saying what it
lacks. Curves are the interquartile mean (IQM) across seeds of a trailing mean, with a shaded
95% bootstrap band (:mod:`ugvbench.report.curves`); the caption states the window and seeds.
:data:`FIGURES` lists them all, in the report's order, with the file stem of each.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from ugvbench.env.radio import RadioModel
from ugvbench.env.render import sir_image_style
from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.report import validation
from ugvbench.report.arena import (
    arena_axes,
    draw_circles,
    draw_sites,
    entity_paths,
    legend_marker,
    panel_label,
)
from ugvbench.report.curves import Curve, curves
from ugvbench.report.radio_figures import sir_grid
from ugvbench.report.scores import final_scores, intervals, min_max_normalised, window_scores
from ugvbench.report.stats import (
    Interval,
    bootstrap_ci,
    iqm,
    probability_of_improvement,
    probability_of_improvement_across_tasks,
)
from ugvbench.report.style import (
    PALETTE,
    method_colour,
    method_label,
    new_figure,
    style_context,
    ugv_colour,
)

__all__ = ["FIGURES", "Drawing", "FigureEntry", "MissingData"]

METRIC_LABELS = {
    "return": "return per episode",
    "comm_return": "communication return",
    "collisions": "collisions per episode",
    "outside": "outside times per episode",
    "critic_loss": "critic loss",
}


class MissingData(LookupError):
    """A figure has nothing to draw; the message says what is missing."""


@dataclass
class Drawing:
    """A drawn figure and its caption."""

    figure: Figure
    caption: str


@dataclass(frozen=True)
class FigureEntry:
    """One figure of the report: file stem, title and the function that draws it."""

    stem: str
    title: str
    draw: Callable[[Results], Drawing]


# --- helpers -------------------------------------------------------------------------------
def need(results: Results, name: str) -> ExperimentResults:
    if name not in results.experiments:
        raise MissingData(f"experiment {name} was not asked for")
    res = results.get(name)
    if res is None:
        raise MissingData(f"experiment {name} has no complete run")
    return res


def draw_band(ax: Axes, c: Curve, colour: str, label: str, bold: bool = False) -> None:
    ax.fill_between(c.x, c.low, c.high, color=colour, alpha=0.18, lw=0, zorder=2 + bold)
    ax.plot(c.x, c.estimate, color=colour, lw=2.0 if bold else 1.2, label=label, zorder=3 + bold)


def _seeds_text(cs: Sequence[Curve]) -> str:
    runs = sorted({c.runs for c in cs}) or [0]
    n = str(runs[0]) if len(runs) == 1 else f"{runs[0]}-{runs[-1]}"
    return f"{n} seed{'s' if runs[-1] > 1 else ''}"


def band_text(cs: Sequence[Curve], unit: str) -> str:
    windows = sorted({c.span for c in cs})
    w = (
        f"{windows[0]} {unit}"
        if len(windows) == 1
        else f"a fiftieth of each curve ({windows[0]}-{windows[-1]} {unit})"
    )
    return (
        f"Lines: IQM across {_seeds_text(cs)} of a trailing mean over {w}; bands: 95% "
        "percentile bootstrap interval across seeds (none with one seed)."
    )


def _method_curves(
    res: ExperimentResults, metric: str, methods: Sequence[str], variant: str | None = None
) -> list[Curve]:
    ep = res.episodes if variant is None else res.episodes[res.episodes.scenario == variant]
    return curves(ep, "algorithm", methods, "episode", metric)


#: Line styles of the reference policies (horizontal or vertical lines, never bands).
REFERENCE_STYLES = {
    "zero": "--",
    "random": ":",
    "scripted": "-.",
    "navigator-bs": (0, (5, 1)),
    "comm-seeker": (0, (3, 1, 1, 1, 1, 1)),
    "bs-away": (0, (1, 2)),
}


def reference_levels(res: ExperimentResults, scores: pd.DataFrame) -> dict[str, float]:
    """Per reference policy: the IQM over its runs of their ``scores`` (one per run, from
    :mod:`ugvbench.report.scores`)."""
    return {
        m: float(iqm(scores[scores.algorithm == m]["score"].to_numpy())) for m in res.references()
    }


def reference_lines(ax: Axes, levels: dict[str, float], vertical: bool = False) -> None:
    """The reference policies' ``levels`` as horizontal (or vertical) lines, in their colours
    and line styles, labelled "(reference)"."""
    for m, level in levels.items():
        line = ax.axvline if vertical else ax.axhline
        line(
            level,
            color=method_colour(m),
            ls=REFERENCE_STYLES.get(m, "--"),
            lw=1.0,
            label=f"{method_label(m)} (reference)",
        )


def figure_legend(fig: Figure, axes: Sequence[Axes], **kwargs: Any) -> None:
    """One legend for ``fig`` of what ``axes`` label, each label once (the first handle of
    it), with matplotlib's ``kwargs`` (``loc``, ``ncol``); none if nothing is labelled."""
    handles: dict[str, object] = {}
    for ax in axes:
        for h, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, h)
    if handles:
        fig.legend(handles.values(), handles.keys(), **kwargs)


def _comparison(res: ExperimentResults, metric: str, title: str) -> Drawing:
    cs = _method_curves(res, metric, res.learners())
    if not cs:
        raise MissingData(f"{res.name}: no training episodes")
    # a fixed policy's episodes are all alike: the mean over all of them
    levels = reference_levels(res, window_scores(res.episodes, metric, "last", 1.0))
    with style_context():
        fig = new_figure(figsize=(6.4, 3.4), layout="constrained")
        ax = fig.subplots()
        for k, c in enumerate(cs):
            draw_band(
                ax, c, method_colour(c.label, k), method_label(c.label), c.label == "ga-maddpg"
            )
        reference_lines(ax, levels)
        ax.set_xlabel("episode")
        ax.set_ylabel(METRIC_LABELS[metric])
        ax.set_title(title)
        ax.grid(alpha=0.3, lw=0.5)
        fig.legend(loc="outside right center")
    refs = (
        " Lines marked (reference): policies that never train, at the IQM over their runs of "
        "the mean over their episodes."
        if levels
        else ""
    )
    caption = f"{title}, {res.name} at the {res.scale} scale. {band_text(cs, 'episodes')}{refs}"
    return Drawing(fig, caption)


# --- Fig. 5 ----------------------------------------------------------------------------------
def fig05_training_metrics(results: Results) -> Drawing:
    """Fig. 5: GA-MADDPG's communication return, collisions and outside times over training."""
    res = need(results, "main-comparison")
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


# --- Fig. 6, 9, 10 -----------------------------------------------------------------------------
def fig06_return(results: Results) -> Drawing:
    """Fig. 6: return over episodes of every method of the main comparison."""
    return _comparison(need(results, "main-comparison"), "return", "Return of all methods")


def fig09_generalisation_1(results: Results) -> Drawing:
    """Fig. 9: return over episodes in generalisation environment 1 (4 UGVs, 7 obstacles)."""
    res = need(results, "generalisation-1")
    return _comparison(res, "return", "Generalisation 1: 4 UGVs, 7 obstacles")


def fig10_generalisation_2(results: Results) -> Drawing:
    """Fig. 10: return over episodes in generalisation environment 2 (2 UGVs, 3 obstacles)."""
    res = need(results, "generalisation-2")
    return _comparison(res, "return", "Generalisation 2: 2 UGVs, 3 obstacles")


# --- Fig. 7 ----------------------------------------------------------------------------------
def fig07_critic_loss(results: Results) -> Drawing:
    """Fig. 7: critic loss over updates, GA-MADDPG per agent and every method."""
    res = need(results, "main-comparison")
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
    res = need(results, "main-comparison")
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
    half = cfg.arena_half
    sites = RadioModel(cfg).fixed_sites
    n = 120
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
            e = tr[tr.eval_episode == episodes[k]]
            bs = entity_paths(e, "bs")
            image = ax.imshow(
                sir_grid(bs[:, -1] if cfg.n_bs else (0.0, 0.0), n, cfg),
                extent=(-half, half, -half, half),
                origin="lower",
                zorder=0,
                **sir_image_style(cfg),
            )
            draw_sites(ax, sites, size=8.0)
            static = e[e.step == 0]
            draw_circles(
                ax,
                static[static.entity == "obstacle"][["x", "y"]].to_numpy(),
                cfg.obstacle_radius,
                PALETTE["obstacle"],
                4,
            )
            draw_circles(
                ax,
                static[static.entity == "target"][["x", "y"]].to_numpy(),
                cfg.target_radius,
                PALETTE["target"],
                4,
            )
            for i, path in enumerate(entity_paths(e, "ugv")):
                colour = ugv_colour(i)
                ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.3, zorder=5)
                ax.plot(*path[0], "o", ms=5, mfc="white", mec=colour, mew=1.4, zorder=6)
                draw_circles(ax, path[-1:], cfg.ugv_radius, colour, 6)
                ax.annotate(
                    str(i + 1),
                    path[-1],
                    xytext=(4, 4),
                    textcoords="offset points",
                    color=colour,
                    fontsize=7,
                    fontweight="bold",
                    zorder=7,
                )
            for path in bs:
                ax.plot(
                    path[:, 0], path[:, 1], color=PALETTE["mobile_bs"], lw=1.2, ls=":", zorder=5
                )
                draw_circles(ax, path[-1:], cfg.bs_radius, PALETTE["mobile_bs"], 6)
            ax.add_patch(Rectangle((-half, -half), 2 * half, 2 * half, fill=False, lw=0.8))
            arena_axes(ax, half)
            ret = final.get(episodes[k], np.nan)
            ax.set_title(f"({panel_label(k)}) evaluation episode {episodes[k]}: return {ret:.1f}")
        assert image is not None
        fig.colorbar(image, ax=axes, location="right", shrink=0.8, label="mean SIR (dB)")
        ugvs = int(tr[tr.entity == "ugv"]["index"].nunique())
        handles = [
            *(
                Line2D([], [], color=ugv_colour(i), lw=1.3, label=f"UGV {i + 1}")
                for i in range(ugvs)
            ),
            Line2D([], [], ls="none", marker="o", ms=5, mfc="white", mec="0.3", label="start"),
            legend_marker("0.3", size=6.0, label="end"),
            Line2D([], [], color=PALETTE["mobile_bs"], lw=1.2, ls=":", label="mobile BS path"),
            legend_marker(PALETTE["obstacle"], size=8.0, label="obstacle"),
            legend_marker(PALETTE["target"], label="target"),
            legend_marker(PALETTE["site"], marker="*", size=9.0, label="fixed site"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 5))
    caption = (
        f"Fig. 8 analogue: paths of the final GA-MADDPG policy (seed {seed}, run {run}), "
        "deterministic evaluation episodes on the evaluation seeds shared by every run, "
        f"main-comparison at the {res.scale} scale. Background: mean SIR (eq. 1-4, no fading) "
        "with the mobile BS at its final position."
    )
    return Drawing(fig, caption)


# --- Fig. 11 ---------------------------------------------------------------------------------
def fig11_mobile_vs_fixed(results: Results) -> Drawing:
    """Fig. 11: GA-MADDPG's communication return with the mobile versus the fixed BS."""
    res = need(results, "mobile-vs-fixed-bs")
    variants = [v for v in res.expected_variants if v in set(res.episodes.scenario)]
    cs = curves(res.episodes, "scenario", variants, "episode", "comm_return")
    if not cs:
        raise MissingData("mobile-vs-fixed-bs: no training episodes")
    with style_context():
        fig = new_figure(figsize=(5.2, 3.2), layout="constrained")
        ax = fig.subplots()
        for k, c in enumerate(cs):
            draw_band(ax, c, method_colour(c.label, k), method_label(c.label))
        ax.set_xlabel("episode")
        ax.set_ylabel(METRIC_LABELS["comm_return"])
        ax.set_title("GA-MADDPG: mobile versus fixed BS")
        ax.grid(alpha=0.3, lw=0.5)
        ax.legend()
    caption = (
        "Fig. 11 analogue: GA-MADDPG's communication return with the mobile BS and with the "
        f"BS fixed at its start, at the {res.scale} scale. " + band_text(cs, "episodes")
    )
    return Drawing(fig, caption)


# --- beyond the paper ------------------------------------------------------------------------
HYPERPARAMETERS = {
    "hp_actor_lr": ("actor learning rate", True),
    "hp_critic_lr": ("critic learning rate", True),
    "hp_tau": ("tau (target update)", True),
    "hp_batch_size": ("batch size", False),
    "hp_noise_std": ("exploration noise std", False),
}


#: bins of gradient steps per line of the GA figure
GA_BINS = 40


def gene_bins(steps: pd.DataFrame, column: str, log: bool) -> pd.DataFrame:
    """A gene over ``steps`` (rows sorted by ``update``) in :data:`GA_BINS` equal spans: the
    median step and the mean gene of each (geometric where ``log``: rates and tau)."""
    bins = np.minimum(np.arange(len(steps)) * GA_BINS // len(steps), GA_BINS - 1)
    values = np.log(steps[column]) if log else steps[column]
    frame = pd.DataFrame({"update": steps["update"], "value": values})
    per_bin = frame.groupby(bins).agg(update=("update", "median"), value=("value", "mean"))
    if log:
        per_bin["value"] = np.exp(per_bin["value"])
    return per_bin


def extra_ga_hyperparameters(results: Results) -> Drawing:
    """GA-MADDPG's genes over training: per seed, the mean over each bin of gradient steps of
    the genes in force (geometric for the rates and tau). The genome rotates through the
    population within a generation (SPEC 8), so this is the population's centre."""
    res = need(results, "main-comparison")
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


COMPARISONS = ("main-comparison", "generalisation-1", "generalisation-2")


@dataclass(frozen=True)
class _Row:
    """One row of the final-performance figure: intervals per method and P(GA > method)."""

    title: str
    xlabel: str
    intervals: dict[str, Interval]
    improvement: dict[str, Interval]
    references: dict[str, float] = field(default_factory=dict)
    #: each method's targets covered at the end (mean over its final evaluations), of how many
    targets: dict[str, float] = field(default_factory=dict)
    n_targets: int | None = None

    def tick(self, method: str) -> str:
        """A method's label, with the targets it covers where known: does it solve the task?"""
        if method not in self.targets:
            return method_label(method)
        of = f"/{self.n_targets}" if self.n_targets is not None else ""
        return f"{method_label(method)}: {self.targets[method]:.1f}{of} targets"


def intervals_panel(
    ax: Axes,
    ivs: Mapping[Any, Interval],
    names: Sequence[Any] | None = None,
    method: Callable[[Any], str] = str,
    label: Callable[[Any], str] | None = None,
) -> None:
    """One row per key of ``names`` (default: every key of ``ivs``, in order), top down: the
    95% interval as a band in the colour of ``method(key)``, the estimate as a tick; labelled
    ``label(key)`` (default: the method's name)."""
    names = list(ivs) if names is None else names
    for y, key in enumerate(names):
        i, m = ivs[key], method(key)
        ax.plot([i.low, i.high], [y, y], color=method_colour(m, y), lw=5, alpha=0.45)
        ax.plot([i.estimate], [y], "|", color="k", ms=12, mew=1.5)
    ticks = [label(key) if label else method_label(method(key)) for key in names]
    ax.set_yticks(range(len(names)), ticks)


def _final_rows(exps: Sequence[ExperimentResults]) -> list[_Row]:
    rows, per_task = [], []
    for res in exps:
        every = final_scores(res.evals).assign(experiment=res.name)
        scores = every[every.algorithm.isin(res.learners())]  # references are lines
        per_task.append(scores)
        base = scores[scores.algorithm == "ga-maddpg"]["score"].to_numpy()
        pois = {
            m: probability_of_improvement(base, g["score"].to_numpy())
            for m, g in scores.groupby("algorithm", observed=True)
            if m != "ga-maddpg" and base.size
        }
        refs = reference_levels(res, every)
        covered = final_scores(res.evals, "targets_covered").groupby("algorithm", observed=True)
        targets = {str(m): float(g["score"].mean()) for m, g in covered}
        rows.append(
            _Row(
                res.name,
                "final evaluation return",
                intervals(scores),
                pois,
                refs,
                targets,
                _targets_of(res),
            )
        )
    common = set.intersection(*(set(t.algorithm) for t in per_task))
    one_scale = len({res.scale for res in exps}) == 1  # never pool different budgets
    if len(per_task) > 1 and len(common) > 1 and one_scale:
        both = pd.concat(per_task, ignore_index=True)
        both = min_max_normalised(both[both.algorithm.isin(common)], by="experiment")
        ivs = {
            m: bootstrap_ci(g["score"].to_numpy(), iqm, tasks=g["experiment"].to_numpy())
            for m, g in both.groupby("algorithm", observed=True)
        }
        pois = {}
        if "ga-maddpg" in common:
            tasks = sorted(set(both.experiment))
            for m in sorted(common - {"ga-maddpg"}):
                x = [
                    both[(both.experiment == t) & (both.algorithm == "ga-maddpg")]["score"]
                    for t in tasks
                ]
                y = [both[(both.experiment == t) & (both.algorithm == m)]["score"] for t in tasks]
                pois[m] = probability_of_improvement_across_tasks(x, y)
        title = f"all {len(per_task)} environments, min-max normalised"
        rows.append(_Row(title, "normalised final return", ivs, pois))
    return rows


def _targets_of(res: ExperimentResults) -> int | None:
    """The number of targets of an experiment's scenario (from its runs' resolved config)."""
    found = {(m.get("resolved") or {}).get("env", {}).get("n_targets") for m in res.manifests} - {
        None
    }
    return int(found.pop()) if len(found) == 1 else None


def extra_final_performance(results: Results) -> Drawing:
    """Final evaluation return: IQM with 95% intervals, and P(GA-MADDPG > baseline), per
    environment and aggregated over the environments (stratified bootstrap)."""
    present = [results.get(n) for n in COMPARISONS]
    exps = [r for r in present if r is not None and not r.evals.empty]
    if not exps:
        raise MissingData("no evaluation of main-comparison or either generalisation")
    rows = _final_rows(exps)
    with style_context():
        fig = new_figure(figsize=(8.4, 2.4 * len(rows) + 0.4), layout="constrained")
        axes = fig.subplots(len(rows), 2, squeeze=False)
        for k, row in enumerate(rows):
            left, right = axes[k]
            names = sorted(row.intervals, key=lambda m: row.intervals[m].estimate)
            intervals_panel(left, row.intervals, names, label=row.tick)
            reference_lines(left, row.references, vertical=True)
            left.set_xlabel(f"{row.xlabel} (IQM, 95% CI)")
            left.set_title(f"({panel_label(2 * k)}) {row.title}")
            rivals = [m for m in names if m in row.improvement]
            if rivals:
                intervals_panel(right, row.improvement, rivals)
                right.axvline(0.5, color="0.4", ls="--", lw=0.8)
                right.set_xlim(-0.02, 1.02)
            else:
                right.text(0.5, 0.5, "no GA-MADDPG run", ha="center", transform=right.transAxes)
            right.set_xlabel("P(GA-MADDPG > method), 95% CI")
            right.set_title(f"({panel_label(2 * k + 1)}) probability of improvement")
            for ax in (left, right):
                ax.grid(alpha=0.3, lw=0.5, axis="x")
        # the reference lines, once (below the panels)
        figure_legend(fig, axes[:, 0], loc="outside lower center", ncol=3)
    n = sorted({i.n for row in rows[: len(exps)] for i in row.intervals.values()})
    aggregate = (
        " The last row pools the environments: each environment's scores are min-max "
        "normalised over its runs, the IQM interval is a bootstrap stratified by environment, "
        "and the probability of improvement is the mean over environments."
        if len(rows) > len(exps)
        else ""
    )
    refs = (
        " Vertical lines: the reference policies (which never train), at the IQM of their "
        "final evaluation return; they are left out of the pooled row (the report's tables "
        "'What the policies do' give their targets)."
        if any(row.references for row in rows)
        else ""
    )
    caption = (
        "Final performance in the manner of Agarwal et al. (2021): per method, the IQM over "
        "seeds of the mean return of the last evaluation round (deterministic policies, shared "
        "evaluation seeds), with a seeded 95% percentile bootstrap interval; right, the "
        "probability that a GA-MADDPG run scores above a run of each baseline, with its "
        "bootstrap interval (0.5: no difference). Beside each method: the targets its final "
        f"evaluations cover on average, of the scenario's.{aggregate}{refs} Seeds per method: "
        f"{'/'.join(map(str, n))}."
    )
    return Drawing(fig, caption)


# --- validation ------------------------------------------------------------------------------
def extra_validation_spread(results: Results) -> Drawing:
    """Every method on mpe2 simple_spread beside the published end points (issue 12): the
    evaluation team return G_ref over training steps, per panel of
    :data:`~ugvbench.report.validation.PANELS`, with the random policy and the end points that
    concern the panel's methods."""
    res = need(results, validation.EXPERIMENT)
    ev = validation.converted_evals(res)
    have = res.methods()
    random = final_scores(ev[ev.algorithm == "random"], "team_return")["score"]
    drawn = []
    with style_context():
        fig = new_figure(figsize=(10.0, 4.6), layout="constrained")
        axes = fig.subplots(1, len(validation.PANELS), sharey=True)
        for k, (ax, (title, methods)) in enumerate(zip(axes, validation.PANELS, strict=True)):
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
            refs = [r for r in validation.REFERENCES if set(r.methods) & set(methods)]
            for style, r in zip(validation.REFERENCE_STYLES, refs, strict=False):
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
        f"{_seeds_text(drawn)} with 95% bootstrap bands; horizontal lines: the random "
        "policy's final IQM and the published end points, reached after the step budgets "
        "named (far beyond these runs')."
    )
    return Drawing(fig, caption)


FIGURES: list[FigureEntry] = [
    FigureEntry("fig05-training-metrics", "Fig. 5: evaluation indicators", fig05_training_metrics),
    FigureEntry("fig06-return-all-methods", "Fig. 6: return of all methods", fig06_return),
    FigureEntry("fig07-critic-loss", "Fig. 7: critic loss", fig07_critic_loss),
    FigureEntry("fig08-ugv-paths", "Fig. 8: UGV paths of GA-MADDPG", fig08_paths),
    FigureEntry("fig09-generalisation-1", "Fig. 9: generalisation 1", fig09_generalisation_1),
    FigureEntry("fig10-generalisation-2", "Fig. 10: generalisation 2", fig10_generalisation_2),
    FigureEntry(
        "fig11-mobile-vs-fixed-bs", "Fig. 11: mobile versus fixed BS", fig11_mobile_vs_fixed
    ),
    FigureEntry(
        "extra-ga-hyperparameters", "GA-MADDPG's hyperparameters", extra_ga_hyperparameters
    ),
    FigureEntry("extra-final-performance", "Final performance", extra_final_performance),
    FigureEntry(
        "extra-validation-spread", "Validation on mpe2 simple_spread", extra_validation_spread
    ),
]
