"""CPU-time estimates of planned runs, for ``ugvbench plan`` and the sweep's order.

A run's time is priced from its schedule (:func:`ugvbench.experiment.runner.batch_schedule`:
batches of ``num_envs`` episodes, evaluations between them) and its learner's cadence
(:meth:`ugvbench.algos.base.Learner.planned_updates`, the rule the learner trains by), with
per-method costs linear in what each step handles:

    run_s = sum over training batches of  T (env(b) + act(b) + other(b))   b: the batch's envs
          + gradient steps x update(m)                                     m: :func:`minibatch`
          + evaluation rounds x T x eval(n)                                n: eval_episodes

with ``T`` the episode length and each cost ``c0 + c1 x size`` (a fixed part, the Python and
kernel-launch overhead, and a part per environment or sample). The coefficients are data, not
code: ``ugvbench bench train --save`` fits them on the user's machine from two timed runs of
each method at two sizes (:func:`fit_timing`) and writes them to the calibration file
(:func:`timings_path`: ``$UGVBENCH_TIMINGS``, else ``timings.json`` in the user's cache
folder). Until a method is calibrated there, the timings shipped with ugvbench (measured on
the maintainers' machine; :data:`SHIPPED`) are used, and ``plan`` says so. Other settings
(hidden sizes, another scenario's entity counts) are not priced: an estimate, not a promise.
"""

from __future__ import annotations

import functools
import heapq
import json
import math
import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import platformdirs

from ugvbench.algos import registry
from ugvbench.env import scenario_config
from ugvbench.env.pz_batch import is_pettingzoo_scenario
from ugvbench.experiment.run_files import WriteError, atomic_write
from ugvbench.experiment.runner import batch_schedule
from ugvbench.experiment.spec import PlannedRun
from ugvbench.inputs import load_json

__all__ = [
    "CALIBRATION_SCENARIO",
    "COMPONENTS",
    "FORMAT",
    "SHIPPED",
    "Estimate",
    "TimingsError",
    "estimate",
    "estimate_seconds",
    "fit_timing",
    "load_timings",
    "longest_first",
    "minibatch",
    "save_timing",
    "timings_path",
    "unpriced_agents",
    "wall_seconds",
]

#: The timings shipped with ugvbench, measured by its maintainers (used until the user's own).
SHIPPED = Path(__file__).with_name("timings.json")
#: The scenario ``bench train`` times every method on: the timings are per step of its agents.
CALIBRATION_SCENARIO = "main"
#: The calibration file's format; files of another are refused with the command that remakes
#: them.
FORMAT = 2
#: The per-step costs of a method, each ``[c0, c1]`` (seconds, seconds per unit of size):
#: per training step of a batch (environment, acting, the rest of the loop: replay writes,
#: metrics) by its environments, per gradient step by its minibatch, per evaluation step by its
#: environments.
COMPONENTS = ("env", "act", "other", "update", "eval")


class TimingsError(ValueError):
    """A timings file that cannot be used; the message names it and the fix."""


def timings_path() -> Path:
    """Where ``bench train --save`` writes and ``plan`` reads this machine's calibration:
    ``$UGVBENCH_TIMINGS``, else ``timings.json`` in the user's cache folder (platformdirs)."""
    env = os.environ.get("UGVBENCH_TIMINGS")
    if env:
        return Path(env)
    return Path(platformdirs.user_cache_dir("ugvbench")) / "timings.json"


def _check(data: Any, path: Path) -> dict[str, Any]:
    fix = "rerun `ugvbench bench train --all --save`"
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise TimingsError(
            f"{path}: not a timings file of format {FORMAT} (an older ugvbench wrote it?); {fix}"
        )
    methods = data.get("methods")
    if not isinstance(methods, dict):
        raise TimingsError(f"{path}: no 'methods' table; {fix}")
    for name, m in methods.items():
        for k in COMPONENTS:
            pair = m.get(k) if isinstance(m, dict) else None
            if not (
                isinstance(pair, list)
                and len(pair) == 2
                and all(isinstance(v, int | float) and math.isfinite(v) and v >= 0 for v in pair)
            ):
                raise TimingsError(
                    f"{path}: methods.{name}.{k} must be two non-negative numbers [c0, c1]; {fix}"
                )
    return data


def _read(path: Path) -> dict[str, Any]:
    try:
        data = load_json(path.read_text())  # nesting bounded (ugvbench.inputs)
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise TimingsError(
            f"{path}: unreadable timings ({err}); rerun `ugvbench bench train --all --save`"
        ) from None
    return _check(data, path)


def load_timings(path: Path | None = None) -> dict[str, Any]:
    """The timings to estimate with: ``{"methods": {name: {component: [c0, c1], ...}},
    "sources": {name: path}}``. With ``path``, that file alone (absent: no methods). Otherwise
    this machine's calibration (:func:`timings_path`) for the methods it holds, and the
    shipped timings (:data:`SHIPPED`) for the others."""
    files = [path] if path is not None else [timings_path(), SHIPPED]
    methods: dict[str, Any] = {}
    sources: dict[str, str] = {}
    machines: dict[str, Any] = {}
    for f in files:
        if not f.exists():
            continue
        data = _read(f)
        for name, m in data["methods"].items():
            if name not in methods:
                methods[name], sources[name] = m, str(f)
        machines[str(f)] = data.get("machine", {})
    return {"methods": methods, "sources": sources, "machines": machines}


def save_timing(entry: dict[str, Any], method: str, path: Path | None = None) -> Path:
    """Record one method's fitted costs in the calibration file (default :func:`timings_path`),
    keeping the other methods'; returns the file."""
    path = timings_path() if path is None else path
    data = _read(path) if path.exists() else {"format": FORMAT, "methods": {}}
    data["methods"][method] = entry
    data["methods"] = dict(sorted(data["methods"].items()))
    data["machine"] = entry.get("machine", data.get("machine", {}))
    _check(data, path)
    text = json.dumps(data, indent=2, sort_keys=True) + "\n"
    try:  # a new temporary file renamed into place: never written through a planted link
        atomic_write(path, lambda p: p.write_text(text))
    except WriteError as err:
        raise TimingsError(str(err)) from None
    return path


def fit_timing(points: Sequence[dict[str, float]]) -> dict[str, list[float]]:
    """Each component's ``[c0, c1]`` from measured points: each point gives, per component,
    ``<k>_size`` and ``<k>_s`` (seconds per step at that size). Two sizes give the line through
    them; where noise made its slope negative (or with a single size) the cost is the mean, a
    constant, and where it made the fixed part negative, the line through zero and the largest.
    """
    fitted: dict[str, list[float]] = {}
    for k in COMPONENTS:
        pts = [(p[f"{k}_size"], p[f"{k}_s"]) for p in points if p.get(f"{k}_s") is not None]
        sizes = {x for x, _ in pts}
        mean = sum(y for _, y in pts) / len(pts) if pts else 0.0
        if len(sizes) < 2:
            fitted[k] = [mean, 0.0]
            continue
        (x0, y0), (x1, y1) = min(pts), max(pts)
        slope = (y1 - y0) / (x1 - x0)
        if slope < 0:
            fitted[k] = [mean, 0.0]
        elif y0 - slope * x0 < 0:
            fitted[k] = [0.0, y1 / x1]
        else:
            fitted[k] = [y0 - slope * x0, slope]
    return fitted


def minibatch(config: Any, num_envs: int) -> float:
    """What one gradient step's cost scales with: the minibatch, or an on-policy rollout's
    share (``num_envs`` episodes over ``num_mini_batch``)."""
    if hasattr(config, "batch_size"):
        return float(config.batch_size)
    return float(num_envs) / getattr(config, "num_mini_batch", 1)


def _cost(pair: Sequence[float], size: float) -> float:
    return pair[0] + pair[1] * size


class Estimate(dict):
    """Seconds of one run by component: ``env``, ``act``, ``other``, ``update``, ``eval``
    (``total`` is their sum)."""

    @property
    def total(self) -> float:
        """The run's estimated seconds."""
        return sum(self.values())


def estimate(run: PlannedRun, timings: dict[str, Any]) -> Estimate | None:
    """The estimated seconds of one run by component (:class:`Estimate`); None when its
    method is not in ``timings``, or for a PettingZoo scenario (the timings are measured on
    CommNav, whose environments step as one array program; a PettingZoo environment's are a
    Python loop over its copies)."""
    c = run.config
    if is_pettingzoo_scenario(c.scenario):
        return None
    m = timings["methods"].get(run.algorithm)
    if m is None:
        return None
    entry = registry.get(run.algorithm)
    cfg = run.method_config
    t = scenario_config(c.scenario, **c.env_overrides).max_steps
    est = Estimate(env=0.0, act=0.0, other=0.0)
    rounds = 1  # the evaluation before training
    for b, evaluate in batch_schedule(c.episodes, c.num_envs, c.resolved_eval_every):
        for k in ("env", "act", "other"):
            est[k] += t * _cost(m[k], b)
        rounds += evaluate
    steps = entry.learner.planned_updates(cfg, c.episodes, c.num_envs, t)
    est["update"] = steps * _cost(m["update"], minibatch(cfg, c.num_envs)) if steps else 0.0
    evals = rounds * t * _cost(m["eval"], c.eval_episodes) if c.eval_episodes else 0.0
    est["eval"] = evals
    return est


def unpriced_agents(run: PlannedRun) -> int | None:
    """The run's number of agents where it differs from :data:`CALIBRATION_SCENARIO`'s (its
    estimate is then priced at the calibration's agent count, not scaled: low for more agents,
    high for fewer); None where it is the same, or for a PettingZoo scenario."""
    c = run.config
    if is_pettingzoo_scenario(c.scenario):
        return None
    agents = scenario_config(c.scenario, **c.env_overrides).n_vehicles
    return None if agents == _calibration_agents() else agents


@functools.cache
def _calibration_agents() -> int:
    return scenario_config(CALIBRATION_SCENARIO).n_vehicles


def estimate_seconds(run: PlannedRun, timings: dict[str, Any] | None = None) -> float | None:
    """:func:`estimate`'s total (default timings: :func:`load_timings`)."""
    est = estimate(run, timings if timings is not None else load_timings())
    return None if est is None else est.total


def longest_first(runs: Sequence[PlannedRun], timings: dict[str, Any] | None) -> list[PlannedRun]:
    """The runs in the order a sweep dispatches them: the longest estimated first (a pool of
    workers then ends on short runs), those without an estimate first of all, the plan's order
    kept among equals."""
    if timings is None:
        return list(runs)
    cost = [estimate_seconds(r, timings) for r in runs]
    key = [math.inf if c is None else c for c in cost]
    order = sorted(range(len(runs)), key=lambda i: -key[i])
    return [runs[i] for i in order]


def wall_seconds(seconds: Iterable[float], workers: int) -> float:
    """Wall time of runs taking ``seconds`` each, in that order, on ``workers`` parallel
    workers that each take the next run when free (the local pool's rule)."""
    free = [0.0] * max(1, workers)
    for s in seconds:
        heapq.heappush(free, heapq.heappop(free) + s)
    return max(free)
