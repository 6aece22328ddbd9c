"""Stored results as marl-eval's raw-data JSON (Gorsane et al. 2022), for the field's plots.

marl-eval (instadeepai/marl-eval) reads one JSON object::

    {environment: {task: {algorithm: {run: {"step_<k>": {"step_count": int,
                                                         metric: [one value per episode]},
                                            ...,
                                            "absolute_metrics": {metric: [...]}}}}}}

:func:`marl_eval_data` writes, for every experiment loaded: the experiment as the environment,
each variant as a task, each method (reference policies included) as an algorithm, each seed
as ``seed_<seed>``; ``step_<k>`` is the run's evaluation round ``k`` (``step_count`` the
environment steps trained by then: episodes times steps per episode) with one value per
evaluation episode of each metric of :data:`METRICS`; ``absolute_metrics`` the final round's
values. marl-eval's absolute metric is the best policy evaluated again on ten times the
episodes; ugvbench keeps no such evaluation, so the final round stands in for it (the
report's own final-performance figures use the same round). A metric with a missing value
anywhere in an experiment (e.g. a version-1 run's BS metrics) is left out of that experiment.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from ugvbench.evidence.results import (
    ExperimentResults,
    Results,
    check_results_root,
    load_results,
    resolve_experiments,
)
from ugvbench.experiment.run_files import StoreError, atomic_write, check_writable

__all__ = ["METRICS", "export_marl_eval", "marl_eval_data", "write_marl_eval"]

#: The evaluation metrics exported (those present in an experiment's evaluations).
METRICS = (
    "return",
    "comm_return",
    "targets_covered",
    "final_distance",
    "collisions",
    "outside",
    "mean_sir_db",
)


def _steps_per_episode(res: ExperimentResults, run_id: str) -> int:
    m = next(m for m in res.manifests if m["run_id"] == run_id)
    env = (m.get("resolved") or {}).get("env") or {}
    steps = env.get("max_steps")
    if isinstance(steps, int) and steps > 0:
        return steps
    from ugvbench.experiment.runner import RunConfig, episode_length  # a PettingZoo scenario

    return episode_length(RunConfig(**m["run_config"]))


def _experiment(res: ExperimentResults) -> dict[str, Any]:
    evals = res.evals
    metrics = [c for c in METRICS if c in evals and evals[c].notna().all()]
    tasks: dict[str, Any] = {}
    for (variant, method, seed, run_id), rows in evals.groupby(
        ["scenario", "algorithm", "seed", "run_id"], observed=True, sort=True
    ):
        per_episode = _steps_per_episode(res, str(run_id))
        run: dict[str, Any] = {}
        for k, (_, got) in enumerate(rows.sort_values("eval_episode").groupby("eval_round")):
            step: dict[str, Any] = {"step_count": int(got["after_episodes"].iloc[0]) * per_episode}
            run[f"step_{k}"] = step | {c: [float(v) for v in got[c]] for c in metrics}
        last = run[f"step_{len(run) - 1}"]  # a group holds at least one round
        run["absolute_metrics"] = {c: list(last[c]) for c in metrics}
        tasks.setdefault(str(variant), {}).setdefault(str(method), {})[f"seed_{int(seed)}"] = run
    return tasks


def marl_eval_data(results: Results) -> dict[str, Any]:
    """The loaded ``results`` in marl-eval's layout (module doc); experiments without an
    evaluation are left out."""
    return {
        name: _experiment(res)
        for name, res in results.experiments.items()
        if res.available and not res.evals.empty
    }


def write_marl_eval(path: Path, data: dict[str, Any]) -> Path:
    """Write ``data`` as JSON at ``path`` in one step (a new file renamed into place); a value
    that is not finite (JSON has no NaN) is a ValueError and writes nothing."""
    try:
        text = json.dumps(data, indent=1, sort_keys=True, allow_nan=False)
    except ValueError as err:
        raise ValueError(f"marl-eval's JSON: a value that is not finite ({err})") from None
    return atomic_write(Path(path), lambda tmp: Path(tmp).write_text(text + "\n"))


def export_marl_eval(
    results: Path, out: Path, experiments: Sequence[str] | None, scale: str | None = None
) -> dict[str, Any]:
    """``ugvbench export --format marl-eval``: the experiments (names or spec files; default
    every spec) of the store or bundle at ``results``, at ``scale`` (default the largest
    stored), written to ``out``; the data written. Nothing to export is a StoreError."""
    check_results_root(results)
    names, specs = resolve_experiments(experiments)
    data = marl_eval_data(load_results(results, names, scale, specs=specs))
    if not data:
        raise StoreError(f"{results}: no evaluation of {names} to export")
    check_writable(Path(out).parent)
    write_marl_eval(out, data)
    return data
