"""A tiny experiment for sweep tests (two methods x two seeds, seconds per run), and small run
configs for the tests of one run."""

import dataclasses
from pathlib import Path

import pandas as pd
import pytest

from ugvbench.algos.registry import make_config
from ugvbench.experiment.runner import RunConfig

SPEC = """
name = "tiny"
description = "test sweep"
algorithms = ["maddpg", "random"]

[[variants]]
name = "small-world"
scenario = "main"
[variants.env]
n_ugvs = 1
n_bs = 1
n_targets = 1
n_obstacles = 1

[scales.paper]
episodes = 100
seeds = 1

[scales.small]
episodes = 16
seeds = 2
num_envs = 8

[scales.smoke]
episodes = 16
seeds = 2
num_envs = 8
eval_every = 8
eval_episodes = 2
[scales.smoke.algo_overrides]
batch_size = 16
learning_starts = 50
update_every = 5
"""


@pytest.fixture
def tiny_spec(tmp_path: Path) -> Path:
    p = tmp_path / "tiny.toml"
    p.write_text(SPEC)
    return p


def stored_tables(results: Path, experiment: str = "tiny") -> dict[str, pd.DataFrame]:
    """The tables of a results folder, wall-clock columns dropped, in a fixed order."""
    out = {}
    for t in ("episodes", "updates", "evals", "trajectories"):
        df = pd.read_parquet(results / experiment / t).drop(columns=["wall_s"], errors="ignore")
        order = ("run_id", "episode", "update", "agent", "eval_round", "eval_episode")
        order += ("entity", "index", "step")
        out[t] = df.sort_values([c for c in order if c in df]).reset_index(drop=True)
    return out


def small_config(algorithm: str, overrides: dict, **settings) -> RunConfig:
    """A run of ``algorithm`` at a test's budget: ``overrides`` where the method has those
    fields, with the minibatches its family needs (GA-MADDPG's within its genes' bounds, the
    recurrent methods' in whole episodes)."""
    fields = {f.name for f in dataclasses.fields(make_config(algorithm))}
    over = {k: v for k, v in overrides.items() if k in fields}
    if algorithm == "ga-maddpg":
        over["batch_size"] = 64
    if algorithm in ("r-maddpg", "rmatd3"):
        over["batch_size"] = 4
    return RunConfig(algorithm=algorithm, algo_overrides=over, **settings)
