"""The context of the paper's claims, over its comparisons: how each method compares with the
reference policies, and what the policies do at the end of training (issue 30).

Findings (:func:`findings`, typed): per experiment, the reference policies' final evaluation
return and final distance (:class:`ReferenceScore`; the zero action, random, scripted, ... never
train, so they are context for the claims, not rivals in them), and per comparison and variant
(main-comparison, both generalisations, each variant of mobile-vs-fixed-bs) every method's
final return beside its comm return, targets covered, final distance and where the mobile BS
ended (:class:`BehaviourTable`, rows of :func:`ugvbench.report.behaviour.behaviour`).
:func:`blocks` writes them in the section of the paper's claims, after its claims table.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from ugvbench.evidence.results import Results, trains
from ugvbench.report.behaviour import Behaviour, behaviour
from ugvbench.report.document import Block, Bullets, Heading, Paragraph, Table
from ugvbench.report.scores import final_scores, intervals
from ugvbench.report.studies.validation import EXPERIMENT as VALIDATION
from ugvbench.report.style import method_label

if TYPE_CHECKING:
    from ugvbench.report.stats import Interval

__all__ = [
    "BEHAVIOUR_EXPERIMENTS",
    "BehaviourTable",
    "PaperContext",
    "ReferenceScore",
    "blocks",
    "findings",
]

#: The experiments whose methods' behaviour the report tabulates beside the claims.
BEHAVIOUR_EXPERIMENTS = (
    "main-comparison",
    "generalisation-1",
    "generalisation-2",
    "mobile-vs-fixed-bs",
)


@dataclass(frozen=True)
class ReferenceScore:
    """A reference policy's final evaluation return (IQM over its runs) in one experiment."""

    method: str
    score: Interval
    #: its final distance (IQM over its runs), where its evaluations record one
    final_distance: float | None


@dataclass(frozen=True)
class BehaviourTable:
    """What the methods of one comparison (and variant) do in their final evaluations."""

    label: str
    rows: list[Behaviour]

    @property
    def sources(self) -> list[str]:
        """Where the BS's end was read from: ``evaluations`` and/or ``paths``."""
        return sorted({b.bs_from for b in self.rows} - {"-"})


@dataclass(frozen=True)
class PaperContext:
    """The reference policies per experiment (those that have them, in the results' order)
    and the behaviour tables."""

    references: dict[str, list[ReferenceScore]]
    behaviour: list[BehaviourTable]


def _references(results: Results) -> dict[str, list[ReferenceScore]]:
    out = {}
    for name, res in results.experiments.items():
        refs = res.references() if name != VALIDATION else []  # validation: its own section
        if not refs:
            continue
        ev = res.evals[res.evals.algorithm.isin(refs)]
        ret = intervals(final_scores(ev, "return"))
        dist = intervals(final_scores(ev, "final_distance").dropna(subset=["score"]))
        out[name] = [
            ReferenceScore(m, ret[m], dist[m].estimate if m in dist else None)
            for m in refs
            if m in ret
        ]
    return out


def _behaviour(results: Results) -> list[BehaviourTable]:
    tables = []
    for name in BEHAVIOUR_EXPERIMENTS:
        res = results.get(name)
        if res is None or res.evals.empty:
            continue
        for variant in sorted(set(res.evals["scenario"])):
            rows = behaviour(res, variant)
            if not rows:
                continue
            label = (
                name
                if variant == name or res.evals["scenario"].nunique() == 1
                else (f"{name} ({variant})")
            )
            tables.append(BehaviourTable(label, rows))
    return tables


def findings(results: Results) -> PaperContext:
    """The reference policies' scores and what the policies do, from ``results``."""
    return PaperContext(_references(results), _behaviour(results))


def _references_blocks(found: PaperContext) -> list[Block]:
    """The reference policies' final evaluation return and final distance per experiment:
    the context of the claims (how far each method is from doing nothing and from a
    hand-written controller)."""
    items = [
        f"{name}: "
        + "; ".join(
            f"{method_label(r.method)} {r.score.text()}"
            + (f" (final distance {r.final_distance:.2f})" if r.final_distance is not None else "")
            for r in refs
        )
        for name, refs in found.references.items()
    ]
    if not items:
        return []
    return [
        Paragraph(
            "Reference policies, which never train, on the same evaluation seeds (final "
            "evaluation return, IQM [95% interval]): the zero action stands still, random acts "
            "uniformly, scripted assigns UGVs to targets and steers there. They are context "
            "for the claims, not rivals in them."
        ),
        Bullets(items),
    ]


def _behaviour_blocks(found: PaperContext) -> list[Block]:
    """Per comparison (and variant): every method's final return beside what it does, so
    that a reader sees whether a winner solves the task (issue 30)."""
    blocks: list[Block] = []
    for t in found.behaviour:
        sources = t.sources
        blocks += [
            Heading(f"What the policies do: {t.label}", 3),
            Table(
                [
                    "method",
                    "final return, IQM [95% CI]",
                    "comm return",
                    "targets covered",
                    "final distance",
                    "BS ends outside",
                    "BS-UGV distance (km)",
                ],
                [
                    [
                        method_label(b.method) + ("" if trains(b.method) else " (reference)"),
                        b.score.text(),
                        f"{b.comm_return:.1f}",
                        f"{b.targets_covered:.2f}"
                        + (f" of {b.n_targets}" if b.n_targets is not None else ""),
                        f"{b.final_distance:.2f}",
                        "-" if np.isnan(b.bs_outside) else f"{100 * b.bs_outside:.0f}%",
                        "-" if np.isnan(b.bs_ugv_distance) else f"{b.bs_ugv_distance:.2f}",
                    ]
                    for b in t.rows
                ],
            ),
            Paragraph(
                "Means over the runs' final evaluation round; the BS's end is read from "
                + (
                    "the evaluations (every episode)"
                    if sources == ["evaluations"]
                    else "the final-evaluation paths (the episodes each run kept)"
                    if sources == ["paths"]
                    else "the evaluations where recorded (reward version 2), else the paths"
                )
                + ". Reference policies never train: zero stands still, random acts "
                "uniformly, scripted and navigator + BS reach the targets, comm seeker and "
                "BS away do not (they probe the reward, docs/environment.md)."
            ),
        ]
    return blocks


def blocks(found: PaperContext) -> list[Block]:
    """The reference policies' list, then one table per comparison of what the policies do."""
    return [*_references_blocks(found), *_behaviour_blocks(found)]
