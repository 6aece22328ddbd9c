"""``ugvbench run``: plan -> skip what is stored -> dispatch the rest -> store as they finish.

Resume is the default: a run whose results are complete and valid (every file of the content
hash its manifest records) is skipped; missing, failed, partial and changed ones are (re)run,
and the sweep says which and why; ``force`` reruns everything, and a forced rerun that fails
keeps the complete result stored before. The output folder must be writable before any run
starts, and the store's lock keeps two sweeps off one folder. Progress: a rich display of
runs done / running / failed with an ETA, and one episode bar per running run, on a
terminal; plain lines in a log (:mod:`ugvbench.experiment.progress`). Runs are
dispatched longest first by their estimated time (:mod:`ugvbench.experiment.cost`), so that a
pool of workers does not end on one long run.

Each run trains in ``<store>/running/<run_id>/``: its tables grow there as it goes, and it
checkpoints there every ``checkpoint_every`` episodes (:mod:`ugvbench.experiment.checkpoint`).
Interrupted (Ctrl-C, SIGTERM), every running run checkpoints at its next batch end; killed,
it has its last checkpoint. The next sweep resumes each such run from its checkpoint, so an
interruption costs at most one checkpoint interval per running run; the folder goes once the
run is stored. ``--force`` starts every run from episode 0.
"""

from __future__ import annotations

import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.markup import escape

from ugvbench.experiment.checkpoint import (
    DEFAULT_CHECKPOINT_EVERY,
    CheckpointError,
    clear_run_folder,
    read_manifest,
)
from ugvbench.experiment.cost import TimingsError, load_timings, longest_first
from ugvbench.experiment.dispatch import LocalPool, Outcome, RayPool, check_ray_address
from ugvbench.experiment.progress import ProgressBars, ProgressLines, format_eta, is_terminal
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
    checkpoint_every: int = DEFAULT_CHECKPOINT_EVERY,
    tensorboard: Path | None = None,
) -> SweepReport:
    """Run what is not stored yet; see the module docstring. ``backend``: local or ray;
    ``checkpoint_every``: episodes between a run's checkpoints (0: only when interrupted);
    ``tensorboard``: a folder for TensorBoard logs, one subfolder per run
    (``<experiment>/<method>-<variant>-seed<k>-<run_id>``)."""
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
        if force:
            for r in todo:
                clear_run_folder(store.running_dir(r.run_id))
        _say_resumed(console, store, todo)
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

            def extras(r: PlannedRun) -> dict[str, Any]:
                folder = store.running_dir(r.run_id)
                out: dict[str, Any] = {
                    "checkpoint": {
                        "folder": str(folder),
                        "every": checkpoint_every,
                        "on_refused": "restart",
                    }
                }
                if tensorboard is not None:
                    name = f"{r.algorithm}-{r.variant}-seed{r.seed}-{r.run_id}"
                    out["tensorboard"] = str(Path(tensorboard) / r.experiment / name)
                return out

            with _sigterm_interrupts():
                ordered = longest_first(todo, _timings(console))
                _dispatch(ordered, store, pool, console, report, extras)
    _say_summary(console, report)
    return report


@contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM (``kill``, a scheduler's stop) ends the sweep as Ctrl-C does: the running runs
    are asked to checkpoint before their processes end."""

    def interrupt(signum: int, frame: Any) -> None:
        raise KeyboardInterrupt

    try:
        previous = signal.signal(signal.SIGTERM, interrupt)
    except ValueError:  # not the main thread: leave signals as they are
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _say_resumed(console: Console, store: ExperimentStore, todo: list[PlannedRun]) -> None:
    """Which runs resume from a checkpoint, and from which episode; which start again because
    their checkpoint's record cannot be read. (A record of another config, version or content
    is found out by the run, which sets it aside and starts again: ``on_refused="restart"``.)"""
    resumed, unreadable = [], []
    for r in todo:
        try:
            meta = read_manifest(store.running_dir(r.run_id))
        except CheckpointError as err:
            unreadable.append(str(err))
            continue
        if meta is not None:
            resumed.append((r, meta["episodes"]))
    if unreadable:
        console.print(
            f"[yellow]{len(unreadable)} run(s) start again from episode 0[/], their checkpoint "
            f"unusable, e.g. {escape(unreadable[0])}",
            soft_wrap=True,
        )
    if resumed:
        r, at = resumed[0]
        console.print(
            f"resuming {len(resumed)} run(s) from their checkpoints, e.g. {escape(_label(r))} "
            f"at episode {at:,} of {r.config.episodes:,}"
        )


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
    extras: Any = None,
) -> None:
    bars = ProgressBars(console) if is_terminal(console) else None  # else lines, for a log
    lines = ProgressLines(console)
    counts = {"running": 0, "failed": 0, "done": 0}
    began = time.monotonic()

    def refresh() -> None:
        if bars is not None:
            bars.set_info("runs", f"{counts['running']} running · {counts['failed']} failed")

    def on_start(r: PlannedRun) -> None:
        counts["running"] += 1
        if bars is not None:
            bars.add(r.run_id, f"  {escape(_label(r))}", r.config.episodes)
        else:
            console.print(f"started {escape(_label(r))}", soft_wrap=True)
        refresh()

    def on_progress(r: PlannedRun, done: int, total: int, ret: float, ev: float) -> None:
        if bars is not None:
            bars.update(r.run_id, done, ret, ev)
        else:
            lines.update(_label(r), done, total, ret, ev)

    def on_done(o: Outcome) -> None:
        counts["running"] -= 1
        counts["done"] += 1
        if o.ok:
            store.write_run(o.run, o.result, o.started)  # type: ignore[arg-type]
            clear_run_folder(store.running_dir(o.run.run_id))
            report.completed.append(o.run)
            if bars is None:
                elapsed = time.monotonic() - began
                eta = elapsed / counts["done"] * (len(todo) - counts["done"])
                console.print(
                    f"stored {escape(_label(o.run))} ({counts['done']} of {len(todo)} run(s) "
                    f"done; sweep ETA {format_eta(eta)})",
                    soft_wrap=True,
                )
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
        if bars is not None:
            bars.remove(o.run.run_id)
            bars.advance("runs")
        refresh()

    with bars if bars is not None else nullcontext():
        if bars is not None:
            bars.add("runs", "runs", len(todo))
        pool.execute(todo, on_start, on_progress, on_done, extras)


def _last_line(text: str | None) -> str:
    lines = [line for line in (text or "").strip().splitlines() if line.strip()]
    return lines[-1] if lines else "unknown error"


def _say_summary(console: Console, report: SweepReport) -> None:
    console.print(
        f"done: {len(report.completed)} completed, {len(report.skipped)} skipped, "
        f"{len(report.failed)} failed"
    )
