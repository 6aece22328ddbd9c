"""``ugvbench bench train``: time each method's training on this machine, fit its costs, and
project the paper-scale runs.

Each method trains twice on ``main``, on one thread, with its paper-scale config: ``episodes``
with ``num_envs`` environments stepped together, then a quarter of them with a quarter of the
environments and half the minibatch (off-policy methods; an on-policy minibatch is a share of
the rollout, so it shrinks with the environments). The runs' time, split into environment
steps, acting, the rest of the loop, gradient steps and evaluation, gives two points of each
per-step cost, through which :func:`ugvbench.experiment.cost.fit_timing` draws a line
(a fixed part and a part per environment or sample). Those costs price any planned run
(:func:`ugvbench.experiment.cost.estimate`): the paper-scale run of each method (60,000
episodes of ``main``), and the whole paper (the runs of every spec with paper figures, at the
paper scale) on one core and on ``workers``. ``--save`` records the costs in this machine's
calibration file, which ``ugvbench plan`` and the sweep's order read.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from datetime import UTC, datetime
from typing import Any

from ugvbench.algos.registry import get, make_config
from ugvbench.bench.machine import machine
from ugvbench.env import scenario_config
from ugvbench.experiment.cost import (
    estimate,
    fit_timing,
    longest_first,
    minibatch,
    wall_seconds,
)
from ugvbench.experiment.runner import RunConfig, run
from ugvbench.experiment.spec import PlannedRun, experiment_names, load_spec, plan_runs

__all__ = ["TrainBenchResult", "paper_projection", "run_train_bench"]

#: The experiment whose paper-scale run of each method is projected.
REFERENCE = "main-comparison"


@dataclass
class TrainBenchResult:
    """What one method's two timed runs measured, the costs fitted, and the projection of its
    paper-scale run (seconds by component: env, act, other, update, eval)."""

    algorithm: str
    episodes: int
    num_envs: int
    env_s: float
    act_s: float
    update_s: float
    total_s: float
    updates: int
    points: list[dict[str, float]]
    costs: dict[str, list[float]]
    projected: dict[str, float]
    projected_full_s: float
    projected_updates: int
    measured: str = field(default_factory=lambda: datetime.now(UTC).date().isoformat())

    def to_json(self) -> dict:
        """A JSON-ready dict."""
        return asdict(self)

    def timing(self) -> dict[str, Any]:
        """The calibration entry ``--save`` writes: the fitted costs, the measured points, and
        where and when. A method that trains but took no gradient step in a run cannot price
        one (ValueError)."""
        if get(self.algorithm).learner.trains and any(p["updates"] == 0 for p in self.points):
            raise ValueError(
                f"bench train: {self.algorithm} took no gradient step in one of its runs "
                f"({self.episodes} and {self.episodes // 4} episodes), so no step time can be "
                "saved; use more --episodes (learning starts after 512 at the paper's cadence)"
            )
        return {
            **self.costs,
            "points": self.points,
            "measured": self.measured,
            "machine": machine(),
        }


def _point(cfg: RunConfig) -> dict[str, float]:
    """One timed run: each component's seconds per step and the size it steps."""
    result = run(cfg)
    t = result.timing
    config = cfg.method_config
    steps_per_episode = scenario_config(cfg.scenario).max_steps
    batch_steps = -(-cfg.episodes // cfg.num_envs) * steps_per_episode
    updates = int(result.updates["update"].nunique()) if len(result.updates) else 0
    rounds = int(result.evals["eval_round"].nunique()) if len(result.evals) else 0
    other = t["total_s"] - t["env_s"] - t["act_s"] - t["learn_s"] - t["eval_s"]
    # the replay writes of every step, timed on the steps that took no gradient step, belong to
    # the loop (other), not to the gradient steps
    store = t["store_s"] / t["store_steps"] if t["store_steps"] else 0.0
    learn = max(t["learn_s"] - store * batch_steps, 0.0)  # the gradient steps' own time
    return {
        "episodes": cfg.episodes,
        "updates": updates,
        "env_size": cfg.num_envs,
        "env_s": t["env_s"] / batch_steps,
        "act_size": cfg.num_envs,
        "act_s": t["act_s"] / batch_steps,
        "other_size": cfg.num_envs,
        "other_s": max(other, 0.0) / batch_steps + store,
        "update_size": minibatch(config, cfg.num_envs),
        "update_s": learn / updates if updates else None,
        "eval_size": cfg.eval_episodes,
        "eval_s": t["eval_s"] / (rounds * steps_per_episode) if rounds else None,
        "total_s": t["total_s"],
        "learn_s": t["learn_s"],
        "update_total_s": learn,
        "raw_env_s": t["env_s"],
        "raw_act_s": t["act_s"],
    }


def run_train_bench(
    algorithm: str = "maddpg", episodes: int = 4_000, num_envs: int = 64, seed: int = 0
) -> TrainBenchResult:
    """Time ``algorithm`` (two runs, see the module docstring), fit its costs, project its
    paper-scale run."""
    entry = get(algorithm)  # a clear error for an unknown method
    if num_envs < 4 or episodes < 4:
        raise ValueError(
            f"bench train: --num-envs and --episodes must be at least 4 (the second run has a "
            f"quarter of each); got {num_envs} and {episodes}"
        )
    config = make_config(algorithm)
    half = {"batch_size": max(1, config.batch_size // 2)} if hasattr(config, "batch_size") else {}
    base = {"algorithm": algorithm, "seed": seed, "threads": 1}
    first = RunConfig(
        **base, episodes=episodes, num_envs=num_envs, eval_every=episodes // 2, eval_episodes=20
    )
    second = RunConfig(
        **base,
        episodes=episodes // 4,
        num_envs=num_envs // 4,
        eval_every=episodes // 8,
        eval_episodes=5,
        algo_overrides=half,
    )
    points = [_point(first), _point(second)]
    costs = fit_timing(points)
    paper = _paper_run(algorithm)
    projected = estimate(paper, {"methods": {algorithm: costs}})
    assert projected is not None  # a CommNav run of a method just timed
    c = paper.config
    p = points[0]
    return TrainBenchResult(
        algorithm=algorithm,
        episodes=episodes,
        num_envs=num_envs,
        env_s=p["raw_env_s"],
        act_s=p["raw_act_s"],
        update_s=p["update_total_s"],
        total_s=p["total_s"],
        updates=int(p["updates"]),
        points=points,
        costs=costs,
        projected=dict(projected),
        projected_full_s=projected.total,
        projected_updates=entry.learner.planned_updates(
            paper.method_config,
            c.episodes,
            c.num_envs,
            scenario_config(c.scenario, **c.env_overrides).max_steps,
        ),
    )


def _paper_run(algorithm: str) -> PlannedRun:
    """The reference experiment's paper-scale run of ``algorithm`` (seed 1), or its settings
    with this method when the experiment does not hold it."""
    runs = plan_runs(load_spec(REFERENCE), "paper", seeds=1)
    by = {r.algorithm: r for r in runs}
    if algorithm in by:
        return by[algorithm]
    r = next(iter(by.values()))
    cfg = RunConfig(**{**asdict(r.config), "algorithm": algorithm, "algo_overrides": {}})
    return PlannedRun(r.experiment, r.variant, algorithm, r.seed, cfg, r.run_id, r.scale)


def paper_runs() -> list[PlannedRun]:
    """Every run of the paper: each spec with paper figures, at the paper scale."""
    runs: list[PlannedRun] = []
    for name in experiment_names():
        spec = load_spec(name)
        if spec.paper_figures:
            runs += plan_runs(spec, "paper")
    return runs


def paper_projection(timings: dict[str, Any], workers: int) -> dict[str, Any]:
    """The whole paper's estimated seconds: CPU time, and wall time on 1 and ``workers`` cores,
    each experiment swept after the other as ``ugvbench run`` does (longest runs first within
    each); runs of methods without timings are counted, not priced."""
    runs = paper_runs()
    costs = [estimate(r, timings) for r in runs]
    wall = {"1": 0.0, str(workers): 0.0}
    for name in dict.fromkeys(r.experiment for r in runs):
        mine = longest_first([r for r in runs if r.experiment == name], timings)
        seconds = [e.total for e in (estimate(r, timings) for r in mine) if e is not None]
        for n in (1, workers):
            wall[str(n)] += wall_seconds(seconds, n)
    priced = [c.total for c in costs if c is not None]
    return {
        "runs": len(runs),
        "priced": len(priced),
        "cpu_s": sum(priced),
        "wall_s": wall,
        "unpriced": sorted({r.algorithm for r, c in zip(runs, costs, strict=True) if c is None}),
    }
