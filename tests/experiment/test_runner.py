"""The training loop: determinism, the paper's cadence whatever B, tables, the train command."""

from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest
import torch
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.env import CommNavCore, scenario_config
from ugvbench.env.metrics import EPISODE_METRICS
from ugvbench.experiment.run_files import RUN_FILES, load_policy
from ugvbench.experiment.runner import (
    EVAL_SEED,
    TRAJECTORY_EPISODES,
    WALL_COLUMNS,
    RunConfig,
    _episode_seeds,
    run,
)

SMALL = {"batch_size": 32, "learning_starts": 200, "update_every": 10}


def _cfg(**kw):
    base = dict(algorithm="maddpg", episodes=48, num_envs=16, eval_every=24, eval_episodes=4)
    return RunConfig(**{**base, "algo_overrides": SMALL, **kw})


def _drop_wall(df: pd.DataFrame) -> pd.DataFrame:
    return df.drop(columns=[c for c in WALL_COLUMNS if c in df])


def test_a_run_is_a_pure_function_of_its_config():
    a, b = run(_cfg(seed=3)), run(_cfg(seed=3))
    for name in ("episodes", "updates", "evals", "trajectories"):
        pd.testing.assert_frame_equal(_drop_wall(getattr(a, name)), _drop_wall(getattr(b, name)))
    for k in a.policy:
        assert torch.equal(a.policy[k], b.policy[k])
    c = run(_cfg(seed=4))
    assert not np.allclose(a.episodes["return"], c.episodes["return"])


def test_tables_have_the_metrics_and_one_row_per_episode_and_agent():
    r = run(_cfg())
    assert list(r.episodes.episode) == list(range(48))
    assert set(EPISODE_METRICS) <= set(r.episodes.columns)
    assert {"update", "agent", "critic_loss", "actor_loss", "transitions"} <= set(r.updates.columns)
    assert set(r.updates.agent) == {0, 1, 2, 3}
    assert sorted(r.evals.eval_round.unique()) == [0, 1, 2]
    assert (r.evals.groupby("eval_round").size() == 4).all()
    assert set(r.timing) >= {"env_s", "act_s", "learn_s", "total_s"}


def test_trajectories_are_the_final_evaluation_paths():
    cfg = _cfg(episodes=24, eval_every=24)
    r = run(cfg)
    t = r.trajectories
    keep = min(cfg.eval_episodes, TRAJECTORY_EPISODES)
    steps = 25  # main: max_steps
    per_kind = t.groupby("entity").size().to_dict()
    # UGVs and the BS every step (0..25); obstacles and targets once, at step 0
    assert per_kind == {
        "ugv": keep * 3 * 26,
        "bs": keep * 26,
        "obstacle": keep * 5,
        "target": keep * 3,
    }
    core = CommNavCore(scenario_config("main"), num_envs=cfg.eval_episodes)
    core.reset(seed=_episode_seeds(EVAL_SEED, 0, cfg.eval_episodes))
    start = t[(t.step == 0) & (t.entity == "ugv")].sort_values(["eval_episode", "index"])
    np.testing.assert_array_equal(start[["x", "y"]].to_numpy(), core.pos[:keep, :3].reshape(-1, 2))
    np.testing.assert_array_equal(start.sir_db.to_numpy(), core.sir[:keep].ravel())
    targets = t[t.entity == "target"].sort_values(["eval_episode", "index"])
    np.testing.assert_array_equal(
        targets[["x", "y"]].to_numpy(), core.targets[:keep].reshape(-1, 2)
    )
    # the UGVs move, and the last step's SIR is the final evaluation's
    last = t[(t.step == steps) & (t.entity == "ugv")]
    assert not np.allclose(last[["x", "y"]].to_numpy(), start[["x", "y"]].to_numpy())
    assert last.sir_db.notna().all() and t[t.entity == "bs"].sir_db.isna().all()


def test_gradient_steps_per_transition_do_not_depend_on_the_batch_of_envs():
    counts = {b: run(_cfg(num_envs=b, episodes=40)).updates["update"].nunique() for b in (1, 8, 40)}
    # 40 episodes x 25 steps = 1000 transitions; a step every 10 once 200 are stored
    assert set(counts.values()) == {81}, counts  # ticks 20, 30, ..., 100 (x 10 transitions)


def test_evaluation_and_training_episodes_do_not_depend_on_the_batch_of_envs():
    """Episode seeds come from (seed, episode index), evaluation seeds are fixed: the untrained
    policy's evaluation and the first training episodes (before any update) coincide."""
    a = run(_cfg(seed=0, episodes=16, num_envs=16))
    b = run(_cfg(seed=0, episodes=16, num_envs=4))
    pd.testing.assert_frame_equal(
        a.evals[a.evals.eval_round == 0], b.evals[b.evals.eval_round == 0]
    )


def test_a_run_config_validates_its_method_config_or_takes_the_one_made():
    from ugvbench.algos.registry import make_config
    from ugvbench.fields import FieldError

    with pytest.raises(FieldError, match=r"^batch_size: must be at least 1"):
        RunConfig(algo_overrides={"batch_size": 0})
    made = make_config("maddpg", **SMALL)
    cfg = RunConfig(algo_overrides=SMALL, algo_config=made)
    assert cfg.method_config == made and cfg.method_config is not made
    assert "algo_config" not in asdict(cfg)  # not a field: what a run records is unchanged
    with pytest.raises(ValueError, match="algo_config: not maddpg's config"):
        RunConfig(algo_overrides={**SMALL, "batch_size": 64}, algo_config=made)
    with pytest.raises(ValueError, match="algo_config: not mappo's config"):
        RunConfig(algorithm="mappo", algo_config=made)


def test_bad_budgets_name_the_field():
    with pytest.raises(ValueError, match="episodes"):
        RunConfig(episodes=-1)
    with pytest.raises(ValueError, match="num_envs"):
        RunConfig(num_envs=0)


def test_train_command_writes_loadable_files_and_repeats(tmp_path):
    args = ["train", "--algorithm", "maddpg", "--episodes", "32", "--num-envs", "16"]
    args += ["--set", "batch_size=32", "--set", "learning_starts=200", "--eval-episodes", "2"]
    for name in ("a", "b"):
        res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / name)])
        assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted(RUN_FILES)
    for table in ("episodes", "updates", "evals"):
        a = pd.read_parquet(tmp_path / "a" / f"{table}.parquet")
        b = pd.read_parquet(tmp_path / "b" / f"{table}.parquet")
        pd.testing.assert_frame_equal(_drop_wall(a), _drop_wall(b))
    assert "actor.net.0.weight" in load_policy(tmp_path / "a" / "policy.pt")


def test_train_command_refuses_unknown_methods_and_fields(tmp_path):
    res = CliRunner().invoke(app, ["train", "--algorithm", "madpg", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "unknown algorithm" in res.output
    res = CliRunner().invoke(
        app, ["train", "--algorithm", "maddpg", "--out", str(tmp_path), "--set", "batchsize=3"]
    )
    assert res.exit_code == 2 and "batchsize" in res.output
    assert not any(tmp_path.iterdir())


TINY_ENV = {"n_ugvs": 1, "n_bs": 1, "n_targets": 1, "n_obstacles": 1}
FAST = {"batch_size": 16, "learning_starts": 50, "update_every": 5}


def test_a_run_whose_actions_turn_non_finite_fails_as_diverged(monkeypatch):
    from ugvbench.algos.maddpg import MADDPG
    from ugvbench.experiment.runner import DivergedError

    act = MADDPG.act
    calls = {"n": 0}

    def nan_after_a_while(self, obs, explore):
        calls["n"] += 1
        out = act(self, obs, explore)
        return out * np.nan if calls["n"] > 25 * 3 else out  # from the fourth batch on

    monkeypatch.setattr(MADDPG, "act", nan_after_a_while)
    no_updates = {**FAST, "learning_starts": 10**6}  # the return, not a loss, tells
    cfg = RunConfig(
        episodes=64,
        num_envs=8,
        eval_every=64,
        eval_episodes=2,
        env_overrides=TINY_ENV,
        algo_overrides=no_updates,
    )
    # calls: 25 for the first evaluation, then 25 per batch of 8 episodes: the third batch
    with pytest.raises(DivergedError, match=r"^diverged at episode 17: the return is nan"):
        run(cfg)


def test_a_run_whose_critic_loss_turns_non_finite_fails_as_diverged(monkeypatch):
    from ugvbench.algos.base import Learner
    from ugvbench.experiment.runner import DivergedError

    records = Learner.records

    def nan_loss(self, values):
        out = records(self, values)
        return [{**r, "critic_loss": float("nan")} if self.updates >= 3 else r for r in out]

    monkeypatch.setattr(Learner, "records", nan_loss)
    cfg = RunConfig(
        episodes=64, num_envs=8, eval_episodes=2, env_overrides=TINY_ENV, algo_overrides=FAST
    )
    with pytest.raises(DivergedError, match=r"critic_loss of agent 0 is nan at gradient step 3"):
        run(cfg)


def test_a_loss_a_step_did_not_compute_is_no_divergence():
    """MATD3's delayed actor records NaN for the steps without an actor update."""
    cfg = RunConfig(
        "matd3",
        episodes=32,
        num_envs=8,
        eval_episodes=2,
        env_overrides=TINY_ENV,
        algo_overrides=FAST,
    )
    result = run(cfg)
    assert result.updates["actor_loss"].isna().any() and result.updates["critic_loss"].notna().all()
