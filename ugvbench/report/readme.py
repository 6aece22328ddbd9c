"""The README's claims block of a results bundle (``ugvbench report --readme``).

:func:`readme_block` writes a report's claims table (the paper's eight: what the paper says,
what the results give with their 95% intervals, the verdict and why), its first line of
verdicts, the reward version, what is missing and Fig. 6; :func:`write_readme_block` replaces
the block between its markers (:func:`readme_markers`, one block per bundle) in a README.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from ugvbench.experiment.run_files import atomic_write
from ugvbench.report.claims import VERDICT_RULE
from ugvbench.report.document import Bullets, Code, Document, Image, Paragraph, Strong, Table

if TYPE_CHECKING:
    from ugvbench.report.build import ReportOutput

__all__ = [
    "FIG6",
    "README_BEGIN",
    "README_END",
    "readme_block",
    "readme_markers",
    "write_readme_block",
]

#: The figure the README's block shows (Fig. 6).
FIG6 = "fig06-return-all-methods"
#: The markers of the README's block that :func:`readme_block` fills.
README_BEGIN = "<!-- paper-claims:begin (written by `ugvbench report --readme`; do not edit) -->"
README_END = "<!-- paper-claims:end -->"


def readme_markers(results: str) -> tuple[str, str]:
    """The lines that open and close the README block of the results at ``results``: those of
    :data:`README_BEGIN` and :data:`README_END`, naming the folder (one block per bundle)."""
    name = results.replace("--", "-").rstrip("/")
    return README_BEGIN.replace(":begin", f":begin {name}"), README_END.replace(
        ":end", f":end {name}"
    )


def readme_block(made: ReportOutput, results: str, figure: str) -> str:
    """The README's claims block of the results at ``results``: the claims table of a report
    (claim, the paper says, what the results give with their 95% intervals, verdict), the
    reward version, what it was read from and what is missing, and the image ``figure`` (a
    link, Fig. 6)."""
    begin, end = readme_markers(results)
    doc = Document()
    doc.add(
        Paragraph(
            (
                "Read from ",
                Code(f"ugvbench report --results {results}"),
                f" (reward version {made.reward_versions}). {made.summary()}",
            )
        ),
        Paragraph(VERDICT_RULE),
        Table(
            ["#", "experiment", "the paper says", "we measured (IQM [95% interval])", "verdict"],
            [
                [
                    str(c.number),
                    c.experiment,
                    c.paper,
                    c.result,
                    (Strong(str(c.verdict)), f": {c.reason}"),
                ]
                for c in made.claims
            ],
        ),
    )
    if made.missing:
        doc.add(
            Paragraph(f"Missing from {results} ({len(made.missing)}; the report lists them):"),
            Bullets(made.missing),
        )
    if FIG6 in made.figures:
        caption = f"Fig. 6 of the report of {results}."
        doc.add(Image("Fig. 6 analogue: the return of every method", figure, caption))
    return f"{begin}\n{doc.to_markdown()}{end}\n"


def write_readme_block(path: Path, block: str) -> None:
    """Replace the block of ``block``'s own markers (its first and last lines, from
    :func:`readme_markers`) in ``path``."""
    lines = block.strip().splitlines()
    begin, end = lines[0], lines[-1]
    text = Path(path).read_text()
    start, stop = text.find(begin), text.find(end)
    if start < 0 or stop < start:
        raise ValueError(
            f"{path}: no claims block to replace; add the two lines {begin!r} and "
            f"{end!r} where the claims table belongs"
        )
    new = text[:start] + block.removesuffix("\n") + text[stop + len(end) :]
    atomic_write(Path(path), lambda p: p.write_text(new))
