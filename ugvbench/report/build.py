"""``ugvbench report``: every figure and the claims table, from the stored results alone.

:func:`make_report` loads the complete runs of the requested experiments (one scale), asks the
registry of the paper's studies (:data:`ugvbench.report.studies.STUDIES`) for their claims,
findings, report blocks and figures, reads any other experiment by the generic study
(:mod:`ugvbench.report.studies.generic`), draws the environment's figures (Fig. 2, 4) and every
result figure that has data (Fig. 5-11 and the ``extra-`` ones; :mod:`ugvbench.report.jobs`),
and writes ``report.md`` (images linked) and ``report.html`` (images embedded) that say what
they were made from (:mod:`ugvbench.report.provenance`) and what is missing.

The document's skeleton is here: the title, what the report was made from, what is missing;
for the paper's experiments the section of the paper's claims (its first line of verdicts, the
claims table, then the blocks of the studies of slot ``paper``), "Beyond the paper" (claims 9-11
and the blocks of slot ``beyond``) and the validation (slot ``validation``, where it has
blocks); each other experiment's section; the figures; the runs used. Nothing is trained;
bootstrap draws are seeded, so the same results give the same report.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ugvbench.evidence.results import (
    Results,
    check_results_root,
    load_results,
    resolve_experiments,
)
from ugvbench.experiment.run_files import atomic_write, check_writable
from ugvbench.report.claims import ClaimResult, Verdict, claims_blocks
from ugvbench.report.document import Block, Bullets, Document, Heading, Image, Paragraph
from ugvbench.report.jobs import ENVIRONMENT_FIGURES, draw_all, figure_formats
from ugvbench.report.provenance import made_from, reward_versions, runs_table
from ugvbench.report.studies import FIGURES, STUDIES, Slot, check_claims, generic, is_paper

__all__ = ["ALL_FIGURES", "ReportOutput", "make_report"]

#: The result figures of the paper's studies in the report's order: the paper's, then those
#: beyond it.
ALL_FIGURES = FIGURES


@dataclass
class ReportOutput:
    """What a report wrote and what it lacked."""

    out: Path
    figures: dict[str, list[Path]] = field(default_factory=dict)
    missing_figures: dict[str, str] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    claims: list[ClaimResult] = field(default_factory=list)
    #: the claims beyond the paper (slot ``beyond``), numbered after its eight
    beyond: list[ClaimResult] = field(default_factory=list)
    #: per paper study (by name) that found something: its typed findings
    findings: dict[str, Any] = field(default_factory=dict)
    #: the studies' sentences for the first line of verdicts (a verdict that flips with the
    #: reward weights, :mod:`ugvbench.report.studies.reward_sensitivity`)
    headlines: list[str] = field(default_factory=list)
    #: the reward versions (SPEC 5) of the runs read, e.g. "2" or "1 (3 runs), 2 (5 runs)"
    reward_versions: str = "-"
    #: per experiment the generic study reads (not one of the paper's), what it found
    studies: dict[str, generic.GenericFindings] = field(default_factory=dict)
    documents: list[Path] = field(default_factory=list)
    jobs: int = 1

    def summary(self) -> str:
        """The verdict counts of the paper's claims, and the studies' headlines (any verdict
        that flips with the reward weights): the report's and the README's first lines."""
        by_verdict = {
            str(v): [str(c.number) for c in self.claims if c.verdict is v]
            for v in (Verdict.SUPPORTED, Verdict.NOT_SUPPORTED, Verdict.INCONCLUSIVE)
        }
        counts = "; ".join(f"{v}: {', '.join(n) or 'none'}" for v, n in by_verdict.items())
        return " ".join([f"Claims {counts}.", *self.headlines])


def make_report(
    results_dir: Path,
    out: Path,
    experiments: Sequence[str] | None = None,
    scale: str | None = None,
    formats: Sequence[str] = ("png", "pdf"),
    on_figure: Callable[[str], None] | None = None,
    jobs: int | None = None,
    verify: bool = True,
) -> ReportOutput:
    """Write every figure, ``report.md`` and ``report.html`` into ``out``.

    ``experiments``: names or spec files (by default every spec in ``experiments/``); the
    paper's experiments get the paper's sections and figures, any other the generic study's
    (:mod:`ugvbench.report.studies.generic`); ``scale``: by default the
    largest scale stored per experiment; ``on_figure(stem)`` is called as each figure is
    done; ``jobs``: processes drawing figures (default: up to 2, the cores there are);
    ``verify``: hash every table read against its manifest (``--no-verify`` skips it). The
    output folder must be writable before anything is read.
    """
    if jobs is not None and jobs < 1:
        raise ValueError(f"jobs: must be at least 1, got {jobs}")
    fmts = figure_formats(formats)
    out = Path(out)
    check_results_root(Path(results_dir))
    check_writable(out)
    names, specs = resolve_experiments(experiments)
    results = load_results(Path(results_dir), names, scale, verify=verify, specs=specs)
    report = ReportOutput(out=out, missing=results.missing())
    report.reward_versions = reward_versions(
        [m for res in results.experiments.values() for m in res.manifests]
    )
    paper = any(is_paper(n) for n in names)
    own = [n for n in names if not is_paper(n) and results.get(n) is not None]
    report.studies = {n: generic.findings(results.experiments[n]) for n in own}

    doc = Document()
    if paper:
        doc.add(Heading("ugvbench report: GA-MADDPG and nine baselines, reproduced", 1))
        doc.add(
            Paragraph(
                "Made by ugvbench report from stored results alone (no training). Figures are "
                "named after the paper's figure numbers; extra- figures go beyond the paper."
            )
        )
    else:
        doc.add(Heading(f"ugvbench report: {', '.join(names)}", 1))
        doc.add(
            Paragraph(
                "Made by ugvbench report from stored results alone (no training), by the "
                "generic study of an experiment (docs/report.md)."
            )
        )
    doc.add(Heading("What this report was made from"), *made_from(results))
    doc.add(Heading("Missing"))
    doc.add(Bullets(report.missing) if report.missing else Paragraph("Nothing is missing."))

    if paper:
        _paper_sections(doc, results, report)
    for name, found in report.studies.items():
        doc.add(Heading(f"Experiment {name}"), *generic.blocks(found))

    doc.add(Heading("Figures"))
    report.jobs = jobs if jobs is not None else min(2, os.cpu_count() or 1)
    entries = [*(ALL_FIGURES if paper else [])]
    # the generic study's figures draw from its findings, computed once above
    entries += [e for n, found in report.studies.items() for e in generic.figure_entries(n, found)]
    drawn = draw_all(results, out, fmts, report.jobs, on_figure, entries, paper)
    if paper:
        for stem, title, caption in ENVIRONMENT_FIGURES:  # drawn by the first job
            report.figures[stem] = [out / f"{stem}.{f}" for f in fmts]
            doc.add(Heading(title, 3), _image(stem, title, caption, fmts))
    for job in drawn:
        if job.missing is not None:
            report.missing_figures[job.stem] = job.missing
            doc.add(Heading(job.title, 3), Paragraph(f"Not drawn: {job.missing}."))
            continue
        report.figures[job.stem] = job.paths
        doc.add(Heading(job.title, 3), _image(job.stem, job.title, job.caption, fmts))

    doc.add(Heading("Runs used"), runs_table(results))
    md = doc.to_markdown()
    page = doc.to_html(out, "ugvbench report")
    report.documents = [
        atomic_write(out / "report.md", lambda p: p.write_text(md)),
        atomic_write(out / "report.html", lambda p: p.write_text(page)),
    ]
    return report


def _paper_sections(doc: Document, results: Results, report: ReportOutput) -> None:
    """The paper's claims (with the blocks of slot ``paper``: the reference policies, what
    the policies do), the claims beyond the paper (slot ``beyond``) and the validation (slot
    ``validation``): the report's sections for the paper's experiments."""
    for study in STUDIES:  # each study's findings, once
        found = study.findings(results) if study.findings else None
        if found is not None:
            report.findings[study.name] = found
            report.headlines += study.headline(found) if study.headline else []
    report.claims = check_claims(results, "paper")
    doc.add(
        Heading("The paper's claims"),
        Paragraph(report.summary()),
        *claims_blocks(report.claims),
        *_slot_blocks(report, "paper"),
    )
    report.beyond = check_claims(results, "beyond")
    doc.add(
        Heading("Beyond the paper"),
        Paragraph(
            "Claims the paper implies but never tests, checked by the same rule on the "
            'experiments of issue 17 (docs/report.md, "Beyond the paper").'
        ),
        *claims_blocks(report.beyond, rule=False),
        *_slot_blocks(report, "beyond"),
    )
    validation = _slot_blocks(report, "validation")
    if validation:
        doc.add(Heading("Validation on a public benchmark"), *validation)


def _slot_blocks(report: ReportOutput, slot: Slot) -> list[Block]:
    """The blocks of the studies of ``slot``, in the registry's order, from their findings."""
    return [
        block
        for study in STUDIES
        if study.slot == slot and study.blocks and study.name in report.findings
        for block in study.blocks(report.findings[study.name])
    ]


def _image(stem: str, title: str, caption: str, fmts: Sequence[str]) -> Image:
    return Image(title, f"{stem}.png", caption, [f"{stem}.{f}" for f in fmts if f != "png"])
