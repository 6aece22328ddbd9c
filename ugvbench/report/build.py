"""``ugvbench report``: every figure and the claims table, from the stored results alone.

:func:`make_report` loads the complete runs of the requested experiments (one scale), draws
the environment's figures (Fig. 2, 4) and every result figure that has data (Fig. 5-11 and the
``extra-`` ones), checks the paper's claims, and writes ``report.md`` (images linked) and
``report.html`` (images embedded) that say what they were made from and what is missing.
Nothing is trained; bootstrap draws are seeded, so the same results give the same report.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ProcessPoolExecutor
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ugvbench.evidence.results import (
    ExperimentResults,
    Results,
    check_results_root,
    load_results,
    resolve_experiments,
    trains,
)
from ugvbench.experiment.run_files import atomic_write, check_writable
from ugvbench.experiment.store import reward_version
from ugvbench.report.behaviour import behaviour
from ugvbench.report.beyond import BEYOND_FIGURES, check_beyond, frozen_genome_check
from ugvbench.report.claims import VERDICT_RULE, ClaimResult, Verdict, check_claims
from ugvbench.report.document import (
    Bullets,
    Code,
    Document,
    Heading,
    Image,
    Paragraph,
    Strong,
    Table,
)
from ugvbench.report.figures import FIGURES, FigureEntry, MissingData
from ugvbench.report.radio_figures import FIG_RADIO_MAP, FIG_SITE_LAYOUT, write_radio_figures
from ugvbench.report.scores import final_scores, intervals
from ugvbench.report.sensitivity import (
    SENSITIVITY,
    Robustness,
    baseline_gap,
    best_other,
    flip_sentences,
    robustness,
)
from ugvbench.report.stats import Interval
from ugvbench.report.studies import generic, is_paper
from ugvbench.report.style import check_formats, method_label, save_figure
from ugvbench.report.validation import EXPERIMENT as VALIDATION
from ugvbench.report.validation import REFERENCES, ValidationRow, spread_config, validation_rows

__all__ = ["ReportOutput", "make_report"]

#: The result figures in the report's order: the paper's, then those beyond it.
ALL_FIGURES = [*FIGURES, *BEYOND_FIGURES]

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


@dataclass
class ReportOutput:
    """What a report wrote and what it lacked."""

    out: Path
    figures: dict[str, list[Path]] = field(default_factory=dict)
    missing_figures: dict[str, str] = field(default_factory=dict)
    missing: list[str] = field(default_factory=list)
    claims: list[ClaimResult] = field(default_factory=list)
    #: the claims beyond the paper (:mod:`ugvbench.report.beyond`), numbered after its eight
    beyond: list[ClaimResult] = field(default_factory=list)
    #: claims 1-3 under every reward setting (:mod:`ugvbench.report.sensitivity`)
    sensitivity: list[Robustness] = field(default_factory=list)
    #: the reward versions (SPEC 5) of the runs read, e.g. "2" or "1 (3 runs), 2 (5 runs)"
    reward_versions: str = "-"
    #: per experiment the generic study reads (not one of the paper's), what it found
    studies: dict[str, generic.GenericFindings] = field(default_factory=dict)

    def summary(self) -> str:
        """The verdict counts of the paper's claims, and any verdict that flips with the
        reward weights: the report's and the README's first lines."""
        by_verdict = {
            str(v): [str(c.number) for c in self.claims if c.verdict is v]
            for v in (Verdict.SUPPORTED, Verdict.NOT_SUPPORTED, Verdict.INCONCLUSIVE)
        }
        counts = "; ".join(f"{v}: {', '.join(n) or 'none'}" for v, n in by_verdict.items())
        return " ".join([f"Claims {counts}.", *flip_sentences(self.sensitivity)])

    documents: list[Path] = field(default_factory=list)
    jobs: int = 1


def _seeds(res: ExperimentResults) -> str:
    counts = sorted(set(res.seeds().values()))
    if not counts:
        return "0"
    return str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"


def _made_from(results: Results) -> list[Table | Bullets | Paragraph]:
    rows = []
    manifests = []
    for name, res in results.experiments.items():
        manifests += res.manifests
        others = ", ".join(f"{n} at {s}" for s, n in sorted(res.other_scales.items()))
        rows.append(
            [
                name,
                res.scale or "-",
                str(len(res.manifests)),
                ", ".join(method_label(m) for m in res.methods()) or "-",
                _seeds(res),
                str(res.budget()) if res.available else "-",
                str(len(res.failed)),
                others or "-",
                _reward_versions(res.manifests),
            ]
        )
    table = Table(
        [
            "experiment",
            "scale",
            "complete runs",
            "methods",
            "seeds per method",
            "episodes per run",
            "failed runs",
            "other scales (not used)",
            "reward version",
        ],
        rows,
    )

    def values(key: Callable[[dict], object]) -> str:
        found = sorted({str(key(m)) for m in manifests})
        return ", ".join(found) if found else "-"

    versions = Bullets(
        [
            f"ugvbench: {values(lambda m: m['versions']['ugvbench'])}",
            f"torch: {values(lambda m: m['versions']['torch'])}; numpy: "
            f"{values(lambda m: m['versions']['numpy'])}; python: "
            f"{values(lambda m: m['versions']['python'])}",
            f"git commits: {values(lambda m: m.get('git_commit'))}",
            f"locked environments: {_locks(manifests)}",
            f"hosts: {values(lambda m: m.get('host'))}",
            "runs ended between "
            + (
                f"{min(str(m['ended']) for m in manifests)[:19]} and "
                f"{max(str(m['ended']) for m in manifests)[:19]} (UTC)"
                if manifests
                else "-"
            ),
        ]
    )
    return [
        Paragraph(f"Results folder: {results.root}. Only complete runs are used."),
        table,
        versions,
    ]


def _reward_versions(manifests: list[dict]) -> str:
    """The reward versions (SPEC 5) of the runs, e.g. ``2`` or ``1 (3 runs), 2 (5 runs)``;
    ``-`` for runs of other environments or none."""
    counts: dict[int, int] = {}
    for m in manifests:
        v = reward_version(m)
        if v is not None:
            counts[v] = counts.get(v, 0) + 1
    if len(counts) <= 1:
        return ", ".join(str(v) for v in counts) or "-"
    return ", ".join(f"{v} ({n} run{'s' * (n != 1)})" for v, n in sorted(counts.items()))


def _locks(manifests: list[dict]) -> str:
    """The lock files (sha256, first 12 hex digits) the runs were made under, with run counts."""
    counts: dict[str, int] = {}
    for m in manifests:
        lock = m.get("lock")
        if not isinstance(lock, dict) or not isinstance(lock.get("sha256"), str):
            key = "no lock recorded (not run from a locked checkout)"
        elif lock.get("matches") is True:
            key = f"{lock.get('file', 'lock')} sha256 {lock['sha256'][:12]}"
        else:
            differs = lock.get("differs") or ["unknown"]
            key = (
                f"{lock.get('file', 'lock')} sha256 {lock['sha256'][:12]}, but the installed "
                f"packages differed ({differs[0]}{', ...' if len(differs) > 1 else ''})"
            )
        counts[key] = counts.get(key, 0) + 1
    if not counts:
        return "-"
    return "; ".join(f"{key} ({n} run{'s' * (n != 1)})" for key, n in sorted(counts.items()))


def _runs_table(results: Results) -> Table:
    """Every run the report used: what, which seed, its id, budget and when it ended."""
    rows = [
        [
            name,
            str(m["scenario"]),
            method_label(str(m["algorithm"])),
            str(m["seed"]),
            str(m["run_id"]),
            str(m["run_config"]["episodes"]),
            str(m["ended"])[:19],
        ]
        for name, res in results.experiments.items()
        for m in res.manifests
    ]
    header = ["experiment", "variant", "method", "seed", "run id", "episodes", "ended (UTC)"]
    return Table(header, rows)


def _claims_blocks(
    claims: list[ClaimResult], rule: bool = True
) -> list[Heading | Paragraph | Table | Bullets]:
    table = Table(
        ["#", "experiment", "the paper says", "the stored results give", "verdict", "why"],
        [
            [str(c.number), c.experiment, c.paper, c.result, str(c.verdict), c.reason]
            for c in claims
        ],
    )
    blocks: list[Heading | Paragraph | Table | Bullets] = [
        *([Paragraph(f"Verdict rule. {VERDICT_RULE}")] if rule else []),
        table,
        Heading("Claim details", 3),
    ]
    for c in claims:
        items = [f"{p.what}: {p.verdict} ({p.numbers})" for p in c.parts]
        blocks += [
            Paragraph(f"Claim {c.number} ({c.verdict}): {c.paper}."),
            Bullets(items or ["-"]),
        ]
    return blocks


def _frozen_blocks(results: Results) -> list[Paragraph]:
    """The ablation's frozen genome checked against MADDPG, where both are stored."""
    said = frozen_genome_check(results)
    return [Paragraph(said)] if said else []


def _sensitivity_blocks(
    results: Results, rows: list[Robustness]
) -> list[Heading | Paragraph | Table]:
    """Claims 1-3 in every reward setting of reward-sensitivity, and whether each is kept."""
    head = Heading("Claims 1-3 under other reward weights", 3)
    if not rows:
        return [head, Paragraph(f"{SENSITIVITY}: no complete run stored.")]
    labels = list(rows[0].verdicts)
    notes = [
        f"{SENSITIVITY}: claims 1-3 checked by the same rule on the study's methods and seeds in "
        "each setting (one reward weight halved or doubled; both at 1 is main-comparison's runs "
        "of the same methods and first seeds, where stored at the same scale and budget). A "
        "verdict flips when it is supported in one setting and not supported in another."
    ]
    gap = baseline_gap(results)
    if gap:
        notes.append(f"No setting of SPEC 5's weights: {gap}.")
    fourth = best_other(results)
    if fourth:
        notes.append(fourth)
    table = Table(
        ["claim", *labels, "in every setting"],
        [
            [
                str(r.number),
                *(
                    str(v.verdict) if (v := r.verdicts[k]) is not None else "missing"
                    for k in labels
                ),
                r.summary(),
            ]
            for r in rows
        ],
    )
    return [head, Paragraph(" ".join(notes)), table]


def _ci(i: Interval) -> str:
    return f"{i.estimate:.1f} [{i.low:.1f}, {i.high:.1f}]"


def _validation_row(r: ValidationRow) -> list[str]:
    ref = "-" if r.reference is None else f"{r.reference.team_return:g} ({r.reference.label})"
    gap = "-" if r.gap is None else f"{100 * r.gap:+.0f}%"
    return [
        method_label(r.method),
        str(r.runs),
        f"{r.steps:,}",
        _ci(r.native),
        _ci(r.final),
        _ci(r.best),
        ref,
        gap,
        r.versus_random,
    ]


def _validation_blocks(res: ExperimentResults) -> list[Heading | Paragraph | Table | Bullets]:
    """Our simple_spread numbers beside the published ones (docs/validation.md)."""
    try:
        rows, cfg = validation_rows(res), spread_config(res)
    except ValueError as err:
        return [Paragraph(f"Not compared: {err}.")]
    n, t = int(cfg["N"]), int(cfg["max_cycles"])
    header = [
        "method",
        "runs",
        "steps",
        "final G_bar (mpe2, per agent)",
        "final G_ref",
        "best G_ref over evaluations",
        "published end point (G_ref)",
        "final vs published",
        "vs random",
    ]
    return [
        Paragraph(
            f"{res.name} at the {res.scale} scale: every method on mpe2 simple_spread. Our "
            "returns are converted to the original MPE team return, G_ref = 2 N G_bar - N T "
            f"(= {2 * n} G_bar - {n * t} for N = {n} agents, T = {t} steps, local_ratio 0.5), "
            "G_bar the mean over agents of their mpe2 episode returns. Scores: IQM across "
            "seeds [95% bootstrap interval] of the last evaluation round (final) and of the "
            "best one (EPyMARL's protocol). 'vs random': whether the final interval lies above the "
            "random policy's, overlaps it, or lies below. The published end points come "
            "after far more steps (below)."
        ),
        Table(header, [_validation_row(r) for r in rows]),
        Bullets(
            [
                f"{r.label} ({r.paper}): {r.team_return:g} after {r.steps:,} steps; {r.protocol}. "
                f"Checked: {r.source}."
                for r in REFERENCES
            ]
        ),
    ]


#: The experiments whose methods' behaviour the report tabulates beside the claims.
BEHAVIOUR_EXPERIMENTS = (
    "main-comparison",
    "generalisation-1",
    "generalisation-2",
    "mobile-vs-fixed-bs",
)


def _behaviour_blocks(results: Results) -> list[Heading | Paragraph | Table]:
    """Per comparison (and variant): every method's final return beside what it does, so
    that a reader sees whether a winner solves the task (issue 30)."""
    blocks: list[Heading | Paragraph | Table] = []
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
            sources = sorted({b.bs_from for b in rows} - {"-"})
            blocks += [
                Heading(f"What the policies do: {label}", 3),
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
                            _ci(b.score),
                            f"{b.comm_return:.1f}",
                            f"{b.targets_covered:.2f}"
                            + (f" of {b.n_targets}" if b.n_targets is not None else ""),
                            f"{b.final_distance:.2f}",
                            "-" if np.isnan(b.bs_outside) else f"{100 * b.bs_outside:.0f}%",
                            "-" if np.isnan(b.bs_ugv_distance) else f"{b.bs_ugv_distance:.2f}",
                        ]
                        for b in rows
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


def _references_blocks(results: Results) -> list[Paragraph | Bullets]:
    """The reference policies' final evaluation return and final distance per experiment:
    the context of the claims (how far each method is from doing nothing and from a
    hand-written controller)."""
    items = []
    for name, res in results.experiments.items():
        refs = res.references() if name != VALIDATION else []
        if not refs:
            continue
        ev = res.evals[res.evals.algorithm.isin(refs)]
        ret = intervals(final_scores(ev, "return"))
        dist = intervals(final_scores(ev, "final_distance").dropna(subset=["score"]))
        items.append(
            f"{name}: "
            + "; ".join(
                f"{method_label(m)} {_ci(ret[m])}"
                + (f" (final distance {dist[m].estimate:.2f})" if m in dist else "")
                for m in refs
                if m in ret
            )
        )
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
    fmts = check_formats(formats)
    if "png" not in fmts:
        fmts = ("png", *fmts)  # the documents show PNGs
    out = Path(out)
    check_results_root(Path(results_dir))
    check_writable(out)
    names, specs = resolve_experiments(experiments)
    results = load_results(Path(results_dir), names, scale, verify=verify, specs=specs)
    report = ReportOutput(out=out, missing=results.missing())
    report.reward_versions = _reward_versions(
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
    doc.add(Heading("What this report was made from"), *_made_from(results))
    doc.add(Heading("Missing"))
    doc.add(Bullets(report.missing) if report.missing else Paragraph("Nothing is missing."))

    if paper:
        _paper_sections(doc, results, report)
    for name, found in report.studies.items():
        doc.add(Heading(f"Experiment {name}"), *generic.blocks(found))

    doc.add(Heading("Figures"))
    report.jobs = jobs if jobs is not None else min(2, os.cpu_count() or 1)
    entries = [*(ALL_FIGURES if paper else [])]
    entries += [e for n in own for e in generic.figure_entries(n)]
    drawn = _draw_all(results, out, fmts, report.jobs, on_figure, entries, paper)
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

    doc.add(Heading("Runs used"), _runs_table(results))
    md = doc.to_markdown()
    page = doc.to_html(out, "ugvbench report")
    report.documents = [
        atomic_write(out / "report.md", lambda p: p.write_text(md)),
        atomic_write(out / "report.html", lambda p: p.write_text(page)),
    ]
    return report


def _paper_sections(doc: Document, results: Results, report: ReportOutput) -> None:
    """The paper's claims, the reference policies, what the policies do, the claims beyond
    the paper and the validation: the report's sections for the paper's experiments."""
    report.claims = check_claims(results)
    report.sensitivity = robustness(results)
    doc.add(
        Heading("The paper's claims"),
        Paragraph(report.summary()),
        *_claims_blocks(report.claims),
    )
    doc.add(*_references_blocks(results))
    doc.add(*_behaviour_blocks(results))
    report.beyond = check_beyond(results)
    doc.add(
        Heading("Beyond the paper"),
        Paragraph(
            "Claims the paper implies but never tests, checked by the same rule on the "
            'experiments of issue 17 (docs/report.md, "Beyond the paper").'
        ),
        *_claims_blocks(report.beyond, rule=False),
        *_frozen_blocks(results),
        *_sensitivity_blocks(results, report.sensitivity),
    )
    validation = results.get(VALIDATION)
    if validation is not None:
        doc.add(Heading("Validation on a public benchmark"), *_validation_blocks(validation))


@dataclass(frozen=True)
class _Drawn:
    """A figure job's outcome: the files written, or why none were."""

    stem: str
    title: str
    caption: str = ""
    paths: list[Path] = field(default_factory=list)
    missing: str | None = None


#: What the figure jobs share; set before a pool of forked workers starts, which inherit it.
_SHARED: dict[str, object] = {}


def _job(index: int) -> _Drawn:
    """Figure job ``index``: -1 the two environment figures, else the report's ``index``-th
    figure entry (:func:`_draw_all`)."""
    results, out, fmts = _SHARED["results"], _SHARED["out"], _SHARED["formats"]
    entries = _SHARED["entries"]
    assert isinstance(results, Results) and isinstance(out, Path) and isinstance(fmts, tuple)
    assert isinstance(entries, list)
    if index < 0:
        write_radio_figures(out, formats=fmts)
        return _Drawn("fig02-radio-map, fig04-site-layout", "environment figures")
    entry = entries[index]
    try:
        drawing = entry.draw(results)
    except MissingData as err:
        return _Drawn(entry.stem, entry.title, missing=str(err))
    except (ValueError, KeyError, IndexError) as err:  # one bad figure spoils no other
        why = f"drawing failed ({type(err).__name__}: {err}); please report this"
        return _Drawn(entry.stem, entry.title, missing=why)
    paths = save_figure(drawing.figure, out, entry.stem, fmts)
    return _Drawn(entry.stem, entry.title, drawing.caption, paths)


def _draw_all(
    results: Results,
    out: Path,
    fmts: tuple[str, ...],
    jobs: int,
    on_figure: Callable[[str], None] | None,
    entries: Sequence[FigureEntry] = tuple(ALL_FIGURES),
    environment: bool = True,
) -> list[_Drawn]:
    """Every figure of ``entries`` in their order, the environment figures first where
    ``environment``; ``on_figure(stem)`` as each is drawn (not for one that is not).

    Matplotlib renders on one core, so the figures are spread over ``jobs`` forked
    processes (they inherit the loaded results; each figure is a pure function of them, so
    the files do not depend on ``jobs``). Where fork is not available, they are drawn here.
    """
    _SHARED.update(results=results, out=out, formats=fmts, entries=list(entries))
    indices = [*([-1] if environment else []), *range(len(entries))]
    done: list[_Drawn] = []
    try:
        with ExitStack() as stack:
            run: Callable[..., Iterable[_Drawn]] = map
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


def _image(stem: str, title: str, caption: str, fmts: Sequence[str]) -> Image:
    return Image(title, f"{stem}.png", caption, [f"{stem}.{f}" for f in fmts if f != "png"])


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
