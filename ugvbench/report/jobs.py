"""The report's figure jobs: every figure drawn, in order, over a pool of forked processes.

Matplotlib renders on one core, so :func:`draw_all` spreads the figures over ``jobs`` forked
processes; they inherit what the jobs share (the loaded results, the figure entries and
whatever the entries' draw functions were bound to, such as a study's findings) from
:data:`_SHARED`, set before the pool starts. Each figure is a pure function of them, so the
files do not depend on ``jobs``. The first job draws the environment's figures (Fig. 2, 4:
:data:`ENVIRONMENT_FIGURES`, :func:`~ugvbench.report.radio_figures.write_radio_figures`).
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

from ugvbench.evidence.results import Results
from ugvbench.report.drawing import FigureEntry, MissingData
from ugvbench.report.radio_figures import FIG_RADIO_MAP, FIG_SITE_LAYOUT, write_radio_figures
from ugvbench.report.style import check_formats, save_figure

__all__ = ["ENVIRONMENT_FIGURES", "Drawn", "draw_all", "figure_formats"]

#: The environment's figures: (file stem, title, caption); drawn by the first job.
ENVIRONMENT_FIGURES = [
    (
        FIG_RADIO_MAP,
        "Fig. 2: radio map as the mobile BS moves",
        "Fig. 2 analogue: mean SIR (eq. 1-4, no fading) over the arena while the mobile BS "
        "moves from the centre to (0.6, -0.6); drawn from the environment, no runs.",
    ),
    (
        FIG_SITE_LAYOUT,
        "Fig. 4: site layout",
        "Fig. 4 analogue: the seven three-sector sites, their boresights and serving-cell "
        "regions; drawn from the environment, no runs.",
    ),
]


def figure_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """The file formats to write each figure in: ``formats`` checked
    (:func:`~ugvbench.report.style.check_formats`), PNG first where not among them (the
    documents show PNGs)."""
    fmts = check_formats(formats)
    if "png" not in fmts:
        fmts = ("png", *fmts)  # the documents show PNGs
    return fmts


@dataclass(frozen=True)
class Drawn:
    """A figure job's outcome: the files written, or why none were."""

    stem: str
    title: str
    caption: str = ""
    paths: list[Path] = field(default_factory=list)
    missing: str | None = None


#: What the figure jobs share; set before a pool of forked workers starts, which inherit it.
_SHARED: dict[str, object] = {}


def _job(index: int) -> Drawn:
    """Figure job ``index``: -1 the two environment figures, else the report's ``index``-th
    figure entry (:func:`draw_all`)."""
    results, out, fmts = _SHARED["results"], _SHARED["out"], _SHARED["formats"]
    entries = _SHARED["entries"]
    assert isinstance(results, Results) and isinstance(out, Path) and isinstance(fmts, tuple)
    assert isinstance(entries, list)
    if index < 0:
        write_radio_figures(out, formats=fmts)
        return Drawn("fig02-radio-map, fig04-site-layout", "environment figures")
    entry = entries[index]
    try:
        drawing = entry.draw(results)
    except MissingData as err:
        return Drawn(entry.stem, entry.title, missing=str(err))
    except (ValueError, KeyError, IndexError) as err:  # one bad figure spoils no other
        why = f"drawing failed ({type(err).__name__}: {err}); please report this"
        return Drawn(entry.stem, entry.title, missing=why)
    paths = save_figure(drawing.figure, out, entry.stem, fmts)
    return Drawn(entry.stem, entry.title, drawing.caption, paths)


def draw_all(
    results: Results,
    out: Path,
    fmts: tuple[str, ...],
    jobs: int,
    on_figure: Callable[[str], None] | None,
    entries: Sequence[FigureEntry],
    environment: bool = True,
) -> list[Drawn]:
    """Every figure of ``entries`` in their order, the environment figures first where
    ``environment``; ``on_figure(stem)`` as each is drawn (not for one that is not).

    Matplotlib renders on one core, so the figures are spread over ``jobs`` forked
    processes (they inherit the loaded results; each figure is a pure function of them, so
    the files do not depend on ``jobs``). Where fork is not available, they are drawn here.
    """
    _SHARED.update(results=results, out=out, formats=fmts, entries=list(entries))
    indices = [*([-1] if environment else []), *range(len(entries))]
    done: list[Drawn] = []
    try:
        with ExitStack() as stack:
            run: Callable[..., Iterable[Drawn]] = map
            if jobs > 1 and "fork" in mp.get_all_start_methods():
                pool = ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork"))
                run = stack.enter_context(pool).map
            for d in run(_job, indices):  # in order, as each is done
                done.append(d)
                if on_figure is not None and d.missing is None:
                    on_figure(d.stem)
    finally:
        _SHARED.clear()
    return done[1:] if environment else done
