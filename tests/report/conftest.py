"""Synthetic stored results with known answers, written through the real store."""

from __future__ import annotations

import dataclasses
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ugvbench.experiment.envs import env_config
from ugvbench.experiment.runner import RunResult
from ugvbench.experiment.spec import ExperimentSpec, PlannedRun, load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore

EPISODES = 100
AGENTS = 4
UPDATES = 60


def _tables(
    algorithm: str,
    scenario: str,
    seed: int,
    level: float,
    spread: float,
    tau: float = 15.0,
    worsening: bool = False,
    length: int = EPISODES,
    n_updates: int = UPDATES,
):
    """A run whose return climbs from -40 to ``level`` with time constant ``tau`` episodes
    (+ seeded noise of ``spread``); comm return, collisions, outside times and the critic loss
    improve over training (or, ``worsening``, the other way), with a seeded noise of 5%."""
    rng = np.random.default_rng([seed, zlib.crc32(algorithm.encode())])
    ep = np.arange(length)
    rise = 1.0 - np.exp(-ep / tau)
    ret = -40.0 + (level + 40.0) * rise + rng.normal(0.0, spread, length)
    trend = -rise if worsening else rise

    def noisy(x: np.ndarray) -> np.ndarray:
        return x * (1.0 + rng.normal(0.0, 0.05, np.shape(x)))

    episodes = pd.DataFrame(
        {
            "episode": ep,
            "return": ret,
            "comm_return": noisy(30.0 + 20.0 * trend) + (5.0 if scenario != "fixed-bs" else 0.0),
            "mean_sir_db": 5.0,
            "outage_rate": 0.1,
            "collisions": noisy(30.0 - 10.0 * trend),
            "outside": noisy(20.0 * (1.0 - rise) if not worsening else 20.0 + 10.0 * rise),
            "final_distance": 1.0,
            "targets_covered": 1.0,
            "hp_actor_lr": np.where(ep < 50, 1e-4, 1.2e-4),
            "hp_critic_lr": 1e-3,
            "hp_tau": 0.01,
            "hp_batch_size": 512.0,
            "hp_noise_std": 0.1,
            "wall_s": ep * 0.01,
        }
    )
    u, a = np.meshgrid(np.arange(n_updates), np.arange(AGENTS), indexing="ij")
    updates = pd.DataFrame(
        {
            "update": u.ravel(),
            "agent": a.ravel(),
            "transitions": u.ravel() * 100,
            "critic_loss": noisy(
                1.0 + 9.0 * np.exp(-u.ravel() / 5.0) if not worsening else np.exp(u.ravel() / 20)
            ),
            "actor_loss": -1.0,
            "hp_actor_lr": np.where(u.ravel() < n_updates // 2, 1e-4, 1.2e-4),
            "hp_critic_lr": 1e-3,
            "hp_tau": 0.01,
            "hp_batch_size": 512.0,
            "hp_noise_std": 0.1,
        }
    )
    rounds = []
    for r, after in enumerate((0, length // 2, length)):
        share = after / length
        for e in range(4):
            rounds.append(
                {
                    "eval_round": r,
                    "after_episodes": after,
                    "eval_episode": e,
                    "return": -40.0 + (level + 40.0) * share + rng.normal(0.0, spread),
                }
            )
    evals = pd.DataFrame(rounds)
    evals["return_per_agent"] = evals["return"]  # (on CommNav the same; spread: G_bar)
    evals["final_distance"] = 1.0
    steps = np.arange(26)
    rows = []
    for e in range(2):
        for i in range(3):
            rows += [
                {
                    "eval_episode": e,
                    "step": int(t),
                    "entity": "ugv",
                    "index": i,
                    "x": -0.5 + 0.02 * t,
                    "y": -0.5 + 0.3 * i,
                    "sir_db": 3.0,
                }
                for t in steps
            ]
        rows += [
            {"eval_episode": e, "step": int(t), "entity": "bs", "index": 0, "x": 0.01 * t, "y": 0.0}
            for t in steps
        ]
        rows += [
            {
                "eval_episode": e,
                "step": 0,
                "entity": "obstacle",
                "index": i,
                "x": 0.5,
                "y": -0.6 + 0.3 * i,
            }
            for i in range(5)
        ]
        rows += [
            {"eval_episode": e, "step": 0, "entity": "target", "index": i, "x": 0.8, "y": 0.3 * i}
            for i in range(3)
        ]
    return episodes, updates, evals, pd.DataFrame(rows)


Levels = dict[str, float]


def write_synthetic(
    root: Path,
    experiment: str,
    levels: Levels,
    seeds: int = 5,
    spread: float = 1.0,
    scale: str = "small",
    taus: Levels | None = None,
    worsening: bool = False,
    budget: int = EPISODES,
    tag: str = "",
    n_updates: int = UPDATES,
    variant_levels: Levels | None = None,
    cell_levels: dict[str, Levels] | None = None,
    variants: list[str] | None = None,
    spec: ExperimentSpec | None = None,
) -> Path:
    """A synthetic store of the experiment's variants under ``root``: each method's final
    return near ``levels[m]``, reached with time constant ``taus[m]`` (default 15 episodes);
    ``budget`` is the episodes recorded in the manifest and in the tables (at least the
    fixture's 100; ``n_updates`` gradient steps), ``tag`` makes other run ids;
    ``variant_levels`` adds a level per variant, ``cell_levels[variant][method]`` one per
    method in a variant; ``variants`` writes only those; ``spec`` (default the experiment's
    own) makes the runs' configs. Each run's manifest records a wall time of one minute per
    UGV."""
    spec = spec or load_spec(experiment)
    store = ExperimentStore(root, experiment)
    store.check_schema(create=True)
    for variant in spec.variants:
        if variants is not None and variant.name not in variants:
            continue
        env = env_config(variant.scenario, variant.env)
        for algorithm, level in levels.items():
            tau = (taus or {}).get(algorithm, 15.0)
            # the spec's own configs (a report uses only the runs its spec makes)
            planned = {
                (r.variant, r.seed): r.config
                for r in plan_runs(spec, scale, seeds=seeds, algorithms=[algorithm])
            }
            for seed in range(seeds):
                cfg = dataclasses.replace(planned[variant.name, seed], episodes=budget)
                run_id = f"{experiment[:4]}-{variant.name}-{algorithm}-{seed}-{scale}{tag}"
                run = PlannedRun(experiment, variant.name, algorithm, seed, cfg, run_id, scale)
                ep, up, ev, tr = _tables(
                    algorithm,
                    variant.name,
                    seed,
                    level
                    + (variant_levels or {}).get(variant.name, 0.0)
                    + (cell_levels or {}).get(variant.name, {}).get(algorithm, 0.0),
                    spread,
                    tau,
                    worsening,
                    max(budget, EPISODES),
                    n_updates,
                )
                timing = {"total_s": 60.0 * env.get("n_ugvs", 1)}
                result = RunResult(ep, up, ev, tr, policy={}, timing=timing, config={"env": env})
                store.write_run(run, result, started="2026-01-01T00:00:00")
    return root


def write_store_and_bundle(root: Path, seeds: int) -> Path:
    """A store of main-comparison at ``root`` (MADDPG, ``seeds`` seeds) and its bundle beside
    it (``root.parent / "b"``): the inputs the command-line tests damage."""
    from ugvbench.evidence.export import export_bundle

    write_synthetic(root, "main-comparison", {"maddpg": 1.0}, seeds=seeds)
    export_bundle(root, root.parent / "b", ["main-comparison"])
    return root


@pytest.fixture
def write_results(tmp_path: Path) -> Callable[..., Path]:
    """``write_results(experiment, levels, **options)``: :func:`write_synthetic` into a
    temporary results folder (the same folder for every call of one test)."""
    root = tmp_path / "results"
    return lambda experiment, levels, **kw: write_synthetic(root, experiment, levels, **kw)


ALL_TEN = {
    "ga-maddpg": 20.0,
    "maddpg": 10.0,
    "r-maddpg": 9.0,
    "mappo": -10.0,
    "rmappo": -11.0,
    "mqmix": -12.0,
    "masac": -13.0,
    "mad3pg": -14.0,
    "matd3": 0.0,
    "rmatd3": -1.0,
}
FIVE = {"ga-maddpg": 20.0, "maddpg": 10.0, "masac": 0.0, "mad3pg": -5.0, "r-maddpg": 5.0}

#: Per-agent mpe2 returns (G_bar) for validation-spread: random at -24, the rest above or below.
SPREAD = {
    "random": -24.0,
    "maddpg": -15.0,
    "ga-maddpg": -15.5,
    "matd3": -16.0,
    "masac": -17.0,
    "mad3pg": -18.0,
    "r-maddpg": -19.0,
    "rmatd3": -19.5,
    "mappo": -12.0,
    "rmappo": -13.0,
    "mqmix": -30.0,
}

#: The reference policies' levels: the navigators above every method, so that a claim that
#: took one for a rival would fail.
REFERENCES = {
    "zero": 0.0,
    "random": -35.0,
    "scripted": 30.0,
    "navigator-bs": 32.0,
    "comm-seeker": -3.0,
    "bs-away": -6.0,
}
