"""``ugvbench run``: plan -> skip what is stored -> dispatch the rest -> store as they finish.

Resume is the default: a run whose results are complete and valid (every file of the content
hash its manifest records) is skipped; missing, failed, partial and changed ones are (re)run,
and the sweep says which and why; ``force`` reruns everything, and a forced rerun that fails
keeps the complete result stored before. The output folder must be writable before any run
starts, and the store's lock keeps two sweeps off one folder. Progress: a rich display of
runs done / running / failed with an ETA, and one episode bar per running run. Runs are
dispatched longest first by their estimated time (:mod:`ugvbench.experiment.cost`), so that a
pool of workers does not end on one long run.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from ugvbench.experiment.cost import TimingsError, load_timings, longest_first
from ugvbench.experiment.dispatch import LocalPool, Outcome, RayPool, check_ray_address
from ugvbench.experiment.run_files import check_writable
from ugvbench.experiment.spec import PlannedRun
from ugvbench.experiment.store import ExperimentStore, RunState

__all__ = ["SweepReport", "classify", "run_sweep"]


@dataclass
class SweepReport:
    """What a sweep did."""

    skipped: list[PlannedRun] = field(default_factory=list)
    completed: list[PlannedRun] = field(default_factory=list)
    failed: list[tuple[PlannedRun, str]] = field(default_factory=list)
    rerun: dict[str, str] = field(default_factory=dict)  # run id -> previous status
    kept: list[PlannedRun] = field(default_factory=list)  # failed reruns of complete runs


def classify(runs: list[PlannedRun], store: ExperimentStore) -> dict[str, str]:
    """Each run's stored status: complete, failed, partial, changed or missing."""
    return {r.run_id: store.status(r.run_id) for r in runs}


def _label(r: PlannedRun) -> str:
    return f"{r.algorithm} {r.variant} seed {r.seed}"


def run_sweep(
    runs: list[PlannedRun],
    results: Path,
    workers: int | None = None,
    force: bool = False,
    console: Console | None = None,
    backend: str = "local",
    ray_address: str | None = None,
) -> SweepReport:
    """Run what is not stored yet; see the module docstring. ``backend``: local or ray."""
    if backend not in ("local", "ray"):
        raise ValueError(f"--backend: unknown backend {backend!r}; choose local or ray")
    if backend == "ray" and ray_address and runs:
        check_ray_address(ray_address)  # seconds, before the store is touched (not a hang)
    console = console or Console()
    report = SweepReport()
    if not runs:
        return report
    experiments = sorted({r.experiment for r in runs})
    if len(experiments) > 1:
        raise ValueError(
            f"runs: one sweep writes one experiment's folder, got {experiments}; "
            "sweep each experiment on its own"
        )
    store = ExperimentStore(results, runs[0].experiment)
    store.check_schema()
    check_writable(store.dir)
    with store.lock():
        store.check_schema(create=True)
        states = {r.run_id: store.check(r.run_id) for r in runs}
        todo = []
        for r in runs:
            s = states[r.run_id].status
            if s == "complete" and not force:
                report.skipped.append(r)
            else:
                if s != "missing":
                    report.rerun[r.run_id] = s
                todo.append(r)
        _say_plan(console, report, todo, states)
        store.manifests()  # what lies in the folder but is not its runs: said, never used
        foreign = {p: why for p, why in store.skipped.items() if p.stem not in states}
        if foreign:
            path, why = next(iter(foreign.items()))
            console.print(
                f"[yellow]ignoring {len(foreign)} file(s) that are not runs of this folder[/], "
                f"e.g. {escape(str(path))}: {escape(why)}",
                soft_wrap=True,
            )
        if todo:
            pool = RayPool(ray_address) if backend == "ray" else LocalPool(workers)
            _dispatch(longest_first(todo, _timings(console)), store, pool, console, report)
    _say_summary(console, report)
    return report


def _timings(console: Console) -> dict | None:
    """The timings that order the runs (longest first), or None (the plan's order) when the
    calibration file cannot be read, which is said."""
    try:
        return load_timings()
    except TimingsError as err:
        console.print(f"[yellow]runs in the plan's order[/]: {escape(str(err))}", soft_wrap=True)
        return None


#: Why a run of each stored status is run again.
_RERUN_WHY = {
    "failed": "failed",
    "partial": "incomplete (a file missing or of another size, or an unreadable manifest)",
    "changed": "changed since they were stored (a file's content hash is not its manifest's)",
    "complete": "complete (--force)",
}


def _say_plan(
    console: Console, report: SweepReport, todo: list[PlannedRun], states: dict[str, RunState]
) -> None:
    if report.skipped:
        console.print(f"skipping {len(report.skipped)} run(s) already complete")
    for kind, why in _RERUN_WHY.items():
        ids = [r for r, s in report.rerun.items() if s == kind]
        if ids:
            first = states[ids[0]].reason if kind in ("partial", "changed") else ""
            console.print(
                f"rerunning {len(ids)} run(s) that were {why}"
                + (f", e.g. {escape(first)}" if first else "")
            )
    console.print(f"running {len(todo)} run(s)")


def _dispatch(
    todo: list[PlannedRun],
    store: ExperimentStore,
    pool: LocalPool | RayPool,
    console: Console,
    report: SweepReport,
) -> None:
    columns = [
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    ]
    with Progress(*columns, console=console) as bar:
        overall = bar.add_task("runs", total=len(todo), info="")
        tasks: dict[str, TaskID] = {}
        counts = {"running": 0, "failed": 0}

        def refresh() -> None:
            bar.update(overall, info=f"{counts['running']} running · {counts['failed']} failed")

        def on_start(r: PlannedRun) -> None:
            counts["running"] += 1
            tasks[r.run_id] = bar.add_task(f"  {_label(r)}", total=r.config.episodes, info="")
            refresh()

        def on_progress(r: PlannedRun, done: int, total: int, ret: float) -> None:
            if r.run_id in tasks:
                bar.update(tasks[r.run_id], completed=done, info=f"return {ret:8.1f}")

        def on_done(o: Outcome) -> None:
            counts["running"] -= 1
            if o.ok:
                store.write_run(o.run, o.result, o.started)  # type: ignore[arg-type]
                report.completed.append(o.run)
            else:
                report.failed.append((o.run, o.error or ""))
                counts["failed"] += 1
                line = f"[red]failed[/]: {escape(_label(o.run))}: {escape(_last_line(o.error))}"
                if store.status(o.run.run_id) == "complete":  # a forced rerun: keep the result
                    report.kept.append(o.run)
                    line += "; the complete result stored before is kept"
                else:
                    store.write_failure(o.run, o.error or "unknown error", o.started)
                console.print(line)
            bar.remove_task(tasks.pop(o.run.run_id))
            bar.advance(overall)
            refresh()

        pool.execute(todo, on_start, on_progress, on_done)


def _last_line(text: str | None) -> str:
    lines = [line for line in (text or "").strip().splitlines() if line.strip()]
    return lines[-1] if lines else "unknown error"


def _say_summary(console: Console, report: SweepReport) -> None:
    console.print(
        f"done: {len(report.completed)} completed, {len(report.skipped)} skipped, "
        f"{len(report.failed)} failed"
    )
