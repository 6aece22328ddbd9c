"""Training on a PettingZoo environment: every method runs on mpe2's simple_spread through the
same runner and CLI as CommNav, with rewards per agent; CommNav keeps its own path."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from ugvbench.algos.registry import ALGORITHMS
from ugvbench.cli import app
from ugvbench.env.pz_batch import PettingZooError
from ugvbench.experiment.envs import (
    CommNavRunEnv,
    PettingZooAccumulator,
    PettingZooRunEnv,
    env_config,
    make_run_env,
)
from ugvbench.experiment.runner import RunConfig, run
from ugvbench.experiment.spec import SpecError, load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore
from ugvbench.experiment.sweep import run_sweep

SPREAD = "mpe2.simple_spread_v3"
#: a cadence that takes gradient steps within a few episodes (recurrent batches count episodes)
TINY = {
    "batch_size": 4,
    "learning_starts": 40,
    "update_every": 5,
    "update_population_rate": 2,
    "batch_size_bounds": (2, 1024),  # GA-MADDPG's config genes must lie within its bounds
}


def _cfg(method: str, **kw) -> RunConfig:
    allowed = set(ALGORITHMS[method].config.__dataclass_fields__)
    overrides = {k: v for k, v in TINY.items() if k in allowed}
    base = dict(episodes=8, num_envs=4, eval_every=8, eval_episodes=2, seed=0)
    return RunConfig(
        algorithm=method,
        scenario=SPREAD,
        env_overrides={"N": 3, "max_cycles": 10},
        algo_overrides=overrides,
        **{**base, **kw},
    )


@pytest.mark.parametrize(
    "method", sorted(m for m, e in ALGORITHMS.items() if not e.learner.commnav_only)
)
def test_every_method_trains_on_simple_spread(method: str):
    result = run(_cfg(method))
    eps = result.episodes
    assert list(eps.episode) == list(range(8)) and eps["return"].notna().all()
    assert eps["comm_return"].isna().all()  # CommNav's metrics have no meaning here
    assert (eps["return"] <= eps["return_per_agent"] + 1e-9).all()  # 3 agents' negative sum
    if ALGORITHMS[method].learner.trains:
        assert len(result.updates) > 0 and result.updates["critic_loss"].notna().all()
    assert result.config["env"]["module"].startswith("mpe2.simple_spread_v")
    assert result.trajectories.empty  # Fig. 8's paths are CommNav's


@pytest.mark.parametrize("method", ["mappo", "rmappo"])
def test_the_on_policy_methods_also_train_on_discrete_moves(method: str):
    cfg = _cfg(method)
    cfg.algo_overrides = {**cfg.algo_overrides, "discrete_actions": True}
    result = run(cfg)
    assert result.config["env"]["continuous_actions"] is False
    assert len(result.updates) > 0 and result.updates["entropy"].between(0, np.log(5)).all()


def test_a_run_on_simple_spread_is_a_pure_function_of_its_config():
    a, b = run(_cfg("maddpg", seed=3)), run(_cfg("maddpg", seed=3))
    pd.testing.assert_frame_equal(a.updates, b.updates)
    np.testing.assert_array_equal(a.evals["return"], b.evals["return"])
    c = run(_cfg("maddpg", seed=4))
    assert not np.array_equal(a.episodes["return"], c.episodes["return"])


def test_per_agent_rewards_come_from_the_env_and_reach_the_episode_metrics():
    env = make_run_env(SPREAD, {"N": 3, "local_ratio": 1.0, "max_cycles": 4}, discrete=False)
    assert isinstance(env, PettingZooRunEnv) and not env.spec.shared_reward
    batch = env.batch(2)
    batch.reset([np.random.SeedSequence(i) for i in range(2)])
    world = batch.envs.envs[0].unwrapped.world  # agents 0 and 1 collide in copy 0
    world.agents[0].state.p_pos = world.agents[1].state.p_pos + 0.01  # (0 apart: mpe2 NaNs)
    _, rew, done, _ = batch.step(np.zeros((2, 3, 5)))
    assert rew.shape == (2, 3) and rew[0, 0] == rew[0, 1] and rew[0, 0] < rew[0, 2]
    assert done.dtype == np.float32 and not done.any()
    acc = PettingZooAccumulator(2)
    acc.add(rew, None)
    acc.add(rew, None)
    out = acc.result()
    np.testing.assert_allclose(out["return"], 2 * rew.sum(-1))
    np.testing.assert_allclose(out["return_per_agent"], 2 * rew.mean(-1))


def test_the_methods_action_space_is_chosen_or_a_mismatch_named():
    assert make_run_env(SPREAD, {"N": 2}, discrete=True).spec.discrete
    assert make_run_env(SPREAD, {"N": 2}, discrete=False).spec.act_dim == 5
    with pytest.raises(PettingZooError, match="needs continuous actions"):
        make_run_env(SPREAD, {"N": 2, "continuous_actions": False}, discrete=False)
    assert isinstance(make_run_env("main", {}, discrete=True), CommNavRunEnv)


def test_configs_and_episode_lengths_of_both_kinds():
    assert env_config(SPREAD, {"N": 3}) == {"scenario": SPREAD, "N": 3}
    assert make_run_env(SPREAD, {"max_cycles": 7}).max_steps == 7
    assert make_run_env("main", {}).max_steps == 25
    with pytest.raises(PettingZooError, match="parallel_env"):
        env_config(SPREAD, {"N": 3, "colour": "red"})


def test_the_train_command_trains_on_simple_spread(tmp_path):
    args = ["train", "--algorithm", "matd3", "--scenario", SPREAD, "--env", "N=2"]
    args += ["--env", "max_cycles=10", "--episodes", "8", "--num-envs", "4", "--eval-episodes", "2"]
    args += ["--set", "batch_size=8", "--set", "learning_starts=40", "--set", "update_every=5"]
    args += ["--out", str(tmp_path / "r")]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 0, res.output
    meta = json.loads((tmp_path / "r" / "run.json").read_text())
    assert meta["config"]["env"]["N"] == 2 and meta["config"]["run"]["scenario"] == SPREAD
    assert len(pd.read_parquet(tmp_path / "r" / "updates.parquet")) > 0
    bad = CliRunner().invoke(app, [*args[:4], "mpe2.nowhere_v9", "--out", str(tmp_path / "x")])
    assert bad.exit_code == 2 and "cannot import" in bad.output and "Traceback" not in bad.output


SPREAD_SPEC = """
name = "tiny-spread"
description = "a sweep on simple_spread"
algorithms = ["maddpg", "mqmix"]

[[variants]]
name = "spread"
scenario = "mpe2.simple_spread_v3"
[variants.env]
N = 2
max_cycles = 10

[scales.paper]
episodes = 100
seeds = 1

[scales.small]
episodes = 16
seeds = 1

[scales.smoke]
episodes = 8
seeds = 2
num_envs = 4
eval_every = 8
eval_episodes = 2
[scales.smoke.algo_overrides]
batch_size = 8
learning_starts = 40
update_every = 5
"""


@pytest.mark.slow
def test_a_sweep_stores_runs_on_simple_spread_and_resumes(tmp_path):
    path = tmp_path / "tiny-spread.toml"
    path.write_text(SPREAD_SPEC)
    runs = plan_runs(load_spec(str(path)), "smoke")
    report = run_sweep(runs, tmp_path / "results", workers=2)
    assert len(report.completed) == 4 and not report.failed
    store = ExperimentStore(tmp_path / "results", "tiny-spread")
    eps = store.read("episodes", strict=True)
    assert len(eps) == 4 * 8 and set(eps.scenario) == {"spread"}
    assert eps["return_per_agent"].notna().all() and eps["comm_return"].isna().all()
    assert len(store.read("updates", strict=True)) > 0
    assert len(run_sweep(runs, tmp_path / "results", workers=2).skipped) == 4
    # a bad environment argument in a spec is an error naming the variant
    path.write_text(SPREAD_SPEC.replace("N = 2", "N = 2\ncolour = 1"))
    with pytest.raises(SpecError, match=r"variants\[spread\].*parallel_env"):
        load_spec(str(path))
