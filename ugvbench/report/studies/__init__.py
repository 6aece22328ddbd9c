"""The report's studies: what each experiment is read for.

The paper's experiments have studies of their own (their figures, claims and report blocks, in
:mod:`ugvbench.report.build` and its siblings until they move here); any other experiment, a
user's own spec included, is read by :mod:`ugvbench.report.studies.generic`. :func:`is_paper`
says which is which.
"""

from __future__ import annotations

__all__ = ["PAPER_EXPERIMENTS", "is_paper"]

#: The experiments the paper's studies read (their names are the project's specs').
PAPER_EXPERIMENTS = frozenset(
    {
        "main-comparison",
        "generalisation-1",
        "generalisation-2",
        "mobile-vs-fixed-bs",
        "ga-ablation",
        "reward-sensitivity",
        "ugv-scaling",
        "validation-spread",
    }
)


def is_paper(name: str) -> bool:
    """Whether experiment ``name`` has a study of the paper's (else the generic study reads it)."""
    return name in PAPER_EXPERIMENTS
