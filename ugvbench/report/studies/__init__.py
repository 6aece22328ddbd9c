"""The report's studies: what each experiment is read for, and the registry of the paper's.

A :class:`Study` declares, as the learners' registry (:mod:`ugvbench.algos.registry`) does a
method: the experiments it reads (its own first), the report section it writes into
(:attr:`Study.slot`), its figures (the paper's analogues, then those beyond the paper), its
claims, and three hooks: :attr:`~Study.findings` computes its typed findings once per report,
:attr:`~Study.blocks` writes its report blocks from them and :attr:`~Study.headline` the
sentences it adds to the report's first line of verdicts. Each study is a module here that
holds those pieces; :data:`STUDIES` registers them, in the report's order:

- :mod:`~ugvbench.report.studies.main_comparison`: Fig. 5-8, claims 1-4 and 8, GA-MADDPG's
  hyperparameters;
- :mod:`~ugvbench.report.studies.generalisation`: Fig. 9, 10, claims 5, 6, and the
  final-performance figure over main-comparison and both generalisations;
- :mod:`~ugvbench.report.studies.mobile_bs`: Fig. 11, claim 7;
- :mod:`~ugvbench.report.studies.paper`: the context of the paper's claims over its
  comparisons (the reference policies, "What the policies do");
- :mod:`~ugvbench.report.studies.validation`: the validation on mpe2 simple_spread;
- :mod:`~ugvbench.report.studies.ga_ablation`: the fitness ablation, claims 9, 10, the
  frozen-genome check;
- :mod:`~ugvbench.report.studies.reward_sensitivity`: claims 1-3 under other reward weights;
- :mod:`~ugvbench.report.studies.ugv_scaling`: more UGVs, claim 11.

The report draws every study's paper figures, then every study's ``extra-`` ones
(:data:`FIGURES`), and writes each study's blocks in its slot's section in this order. Any
other experiment, a user's own spec included, is read by
:mod:`ugvbench.report.studies.generic`; :func:`is_paper` says which is which.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

from ugvbench.evidence.results import Results
from ugvbench.report.claims import Claim, ClaimResult, check_claim
from ugvbench.report.document import Block
from ugvbench.report.drawing import FigureEntry
from ugvbench.report.studies import (
    ga_ablation,
    generalisation,
    main_comparison,
    mobile_bs,
    paper,
    reward_sensitivity,
    ugv_scaling,
    validation,
)

__all__ = [
    "FIGURES",
    "PAPER_EXPERIMENTS",
    "SLOTS",
    "STUDIES",
    "Slot",
    "Study",
    "check_claims",
    "is_paper",
]

#: The report's sections that the paper's studies write into, in the report's order: the
#: paper's claims (with the context of its reference policies and what the policies do), the
#: claims beyond the paper, and the validation on a public benchmark.
Slot = Literal["paper", "beyond", "validation"]
SLOTS: tuple[Slot, ...] = ("paper", "beyond", "validation")


@dataclass(frozen=True)
class Study:
    """One study of the report: what it reads, where it writes, what it draws and claims."""

    #: the study's name (its module's)
    name: str
    #: the experiments it reads, its own first
    experiments: tuple[str, ...]
    #: the section its claims and blocks go to
    slot: Slot
    #: the paper's figures it draws (Fig. N analogues), in the report's order
    figures: Sequence[FigureEntry] = ()
    #: its figures beyond the paper's (``extra-``), drawn after every study's paper figures
    extras: Sequence[FigureEntry] = ()
    #: the claims it decides, in its slot's claims table (ordered by number)
    claims: Sequence[Claim] = ()
    #: its typed findings, computed once per report (None: nothing to say)
    findings: Callable[[Results], Any] | None = None
    #: its report blocks, written from its findings (not called where they are None)
    blocks: Callable[[Any], list[Block]] | None = None
    #: sentences from its findings for the report's (and the README's) first line of verdicts
    headline: Callable[[Any], list[str]] | None = None


#: The paper's studies, in the report's order.
STUDIES: tuple[Study, ...] = (
    Study(
        "main_comparison",
        (main_comparison.MAIN,),
        "paper",
        figures=main_comparison.FIGURES,
        extras=main_comparison.EXTRAS,
        claims=main_comparison.CLAIMS,
    ),
    Study(
        "generalisation",
        generalisation.COMPARISONS[1:],
        "paper",
        figures=generalisation.FIGURES,
        extras=generalisation.EXTRAS,
        claims=generalisation.CLAIMS,
    ),
    Study(
        "mobile_bs",
        (mobile_bs.MOBILE,),
        "paper",
        figures=mobile_bs.FIGURES,
        claims=mobile_bs.CLAIMS,
    ),
    Study(
        "paper",
        paper.BEHAVIOUR_EXPERIMENTS,
        "paper",
        findings=paper.findings,
        blocks=paper.blocks,
    ),
    Study(
        "validation",
        (validation.EXPERIMENT,),
        "validation",
        extras=validation.EXTRAS,
        findings=validation.findings,
        blocks=validation.blocks,
    ),
    Study(
        "ga_ablation",
        (ga_ablation.ABLATION, main_comparison.MAIN),
        "beyond",
        extras=ga_ablation.EXTRAS,
        claims=ga_ablation.CLAIMS,
        findings=ga_ablation.frozen_genome_check,
        blocks=ga_ablation.blocks,
    ),
    Study(
        "reward_sensitivity",
        (reward_sensitivity.SENSITIVITY, reward_sensitivity.BASELINE),
        "beyond",
        extras=reward_sensitivity.EXTRAS,
        findings=reward_sensitivity.findings,
        blocks=reward_sensitivity.blocks,
        headline=reward_sensitivity.flip_sentences,
    ),
    Study(
        "ugv_scaling",
        (ugv_scaling.SCALING, *ugv_scaling.SOURCES),
        "beyond",
        extras=ugv_scaling.EXTRAS,
        claims=[ugv_scaling.SCALING_CLAIM],
    ),
)

#: The result figures of the paper's studies in the report's order: the paper's (Fig. 5-11),
#: then those beyond it (``extra-``).
FIGURES: list[FigureEntry] = [
    *(f for s in STUDIES for f in s.figures),
    *(f for s in STUDIES for f in s.extras),
]

#: The experiments the paper's studies read (their names are the project's specs').
PAPER_EXPERIMENTS = frozenset(n for s in STUDIES for n in s.experiments)


def is_paper(name: str) -> bool:
    """Whether experiment ``name`` has a study of the paper's (else the generic study reads it)."""
    return name in PAPER_EXPERIMENTS


def check_claims(results: Results, slot: Slot = "paper") -> list[ClaimResult]:
    """The claims of the studies of ``slot`` by number, by the verdict rule: ``paper`` the
    paper's eight (SPEC section 10), ``beyond`` those it implies (9-11)."""
    claims = sorted(
        (c for s in STUDIES if s.slot == slot for c in s.claims), key=lambda c: c.number
    )
    return [check_claim(c, results) for c in claims]
