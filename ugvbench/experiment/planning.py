"""What ``ugvbench plan`` shows, computed: the run matrix with each run's status in the store
and its estimated CPU time, what a sweep has left and its wall time, and what the estimates
cannot price (:mod:`ugvbench.experiment.cost`). The command line only renders it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from ugvbench.env.pz_batch import is_pettingzoo_scenario
from ugvbench.experiment.cost import SHIPPED, estimate_seconds, unpriced_agents, wall_seconds
from ugvbench.experiment.spec import ExperimentSpec, PlannedRun, ignored_overrides
from ugvbench.experiment.store import ExperimentStore
from ugvbench.experiment.sweep import classify

__all__ = ["BUNDLED", "Plan", "PlanRow", "TimingsSource", "make_plan"]

#: The status of a run that a bundle holds and the store does not.
BUNDLED = "bundled"
#: The statuses of runs a sweep does not make again.
DONE = ("complete", BUNDLED)


@dataclass(frozen=True)
class PlanRow:
    """One planned run: its status in the store (``bundled`` where a bundle holds it and the
    store does not) and its estimated CPU seconds (None: the timings cannot price it)."""

    run: PlannedRun
    status: str
    seconds: float | None


@dataclass(frozen=True)
class TimingsSource:
    """A timings file the estimates used: where it was measured, whether it is the shipped one."""

    path: str
    machine: str | None
    shipped: bool


@dataclass(frozen=True)
class Plan:
    """The plan of one experiment at one scale against one store."""

    experiment: str
    scale: str
    rows: list[PlanRow]
    workers: int
    sources: list[TimingsSource] = field(default_factory=list)
    #: agent counts priced as if they were the calibration scenario's
    unpriced_agents: list[int] = field(default_factory=list)
    #: a scale's algo_overrides key -> the methods that lack it
    ignored: dict[str, list[str]] = field(default_factory=dict)
    #: PettingZoo scenarios the timings do not cover; methods they have not measured
    other_envs: list[str] = field(default_factory=list)
    unmeasured: list[str] = field(default_factory=list)

    @property
    def complete(self) -> int:
        """Runs already stored complete."""
        return sum(r.status == "complete" for r in self.rows)

    @property
    def bundled(self) -> int:
        """Runs a bundle holds that the store does not (``run --skip-bundled`` skips them)."""
        return sum(r.status == BUNDLED for r in self.rows)

    @property
    def without_estimate(self) -> int:
        """Runs the timings cannot price."""
        return sum(r.seconds is None for r in self.rows)

    def todo_seconds(self) -> list[float]:
        """The estimated CPU seconds of the runs still to make that have an estimate, longest
        first (the sweep's order)."""
        left = [r.seconds for r in self.rows if r.status not in DONE and r.seconds is not None]
        return sorted(left, reverse=True)

    @property
    def cpu_seconds(self) -> float:
        """CPU time still to spend (the priced runs)."""
        return sum(self.todo_seconds())

    @property
    def wall_seconds(self) -> float:
        """Wall time still to spend on :attr:`workers` parallel runs, longest first."""
        return wall_seconds(self.todo_seconds(), self.workers)


def make_plan(
    spec: ExperimentSpec,
    scale: str,
    runs: list[PlannedRun],
    store: ExperimentStore,
    timings: dict[str, Any],
    workers: int,
    bundled: frozenset[str] = frozenset(),
) -> Plan:
    """The plan of ``runs`` (``spec`` at ``scale``) against ``store``, priced by ``timings``
    (:func:`ugvbench.experiment.cost.load_timings`) for ``workers`` parallel runs; the run ids
    in ``bundled`` (a bundle's, :func:`~ugvbench.evidence.bundle.bundled_run_ids`) count as
    made where the store lacks them."""
    status = classify(runs, store)
    for r in runs:
        if r.run_id in bundled and status[r.run_id] != "complete":
            status[r.run_id] = BUNDLED
    rows = [PlanRow(r, status[r.run_id], estimate_seconds(r, timings)) for r in runs]
    unpriced = [r.run for r in rows if r.seconds is None]
    pz = {r.run_id for r in unpriced if is_pettingzoo_scenario(r.config.scenario)}
    machines, by_method = timings["machines"], timings["sources"]
    used = sorted({by_method[r.algorithm] for r in runs if r.algorithm in by_method})
    sources = [
        TimingsSource(s, (machines.get(s) or {}).get("cpu"), s == str(SHIPPED)) for s in used
    ]
    return Plan(
        experiment=spec.name,
        scale=scale,
        rows=rows,
        workers=workers,
        sources=sources,
        unpriced_agents=sorted({a for r in runs if (a := unpriced_agents(r)) is not None}),
        ignored=ignored_overrides(spec, scale),
        other_envs=sorted({r.config.scenario for r in unpriced if r.run_id in pz}),
        unmeasured=sorted({r.algorithm for r in unpriced if r.run_id not in pz}),
    )
