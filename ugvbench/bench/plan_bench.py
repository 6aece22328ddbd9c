"""``ugvbench bench plan``: how close ``ugvbench plan``'s estimates come to the runs' times.

For each method of an experiment, one planned run (the first variant, the first seed) at the
chosen scale is estimated from the timings (:func:`ugvbench.experiment.cost.estimate`), then
trained in this process on one thread, and its measured time (training and evaluation, the
span the estimate prices) is set against the estimate. A benchmark, not a test: its figures
depend on the machine and on what else it runs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from ugvbench.experiment.cost import estimate
from ugvbench.experiment.runner import run
from ugvbench.experiment.spec import load_spec, plan_runs

__all__ = ["EstimateCheck", "run_plan_bench"]


@dataclass
class EstimateCheck:
    """One run's estimated and measured seconds."""

    algorithm: str
    episodes: int
    estimate_s: float | None
    measured_s: float

    @property
    def ratio(self) -> float | None:
        """Estimate over measurement (1 is exact)."""
        return None if self.estimate_s is None else self.estimate_s / self.measured_s

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict, with the ratio."""
        return {**asdict(self), "ratio": self.ratio}


def run_plan_bench(
    experiment: str,
    timings: dict[str, Any],
    scale: str = "small",
    episodes: int | None = None,
    algorithms: list[str] | None = None,
) -> list[EstimateCheck]:
    """Estimate, then train, one run per method of ``experiment`` at ``scale``."""
    runs = plan_runs(
        load_spec(experiment), scale, seeds=1, algorithms=algorithms, episodes=episodes
    )
    first: dict[str, Any] = {}
    for r in runs:
        first.setdefault(r.algorithm, r)
    checks = []
    for r in first.values():
        est = estimate(r, timings)
        result = run(r.config)
        checks.append(
            EstimateCheck(
                algorithm=r.algorithm,
                episodes=r.config.episodes,
                estimate_s=None if est is None else est.total,
                measured_s=result.timing["total_s"],
            )
        )
    return checks
