"""A run whose losses or returns grow by orders of magnitude fails as diverged, as a NaN does:
the bounds come from the environment's reward (docs/algorithms.md, "Divergence")."""

from __future__ import annotations

import math

import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.env import scenario_config
from ugvbench.experiment.divergence import (
    UNKNOWN_REWARD_BOUND,
    VALUE_HORIZON,
    bounds_for,
    check_record,
    check_returns,
    reward_bound,
)
from ugvbench.experiment.runner import DivergedError, RunConfig, run
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore
from ugvbench.experiment.sweep import run_sweep

#: The issue's settings, all allowed, that take MADDPG's critic loss from about 2 to 1e10;
#: with a tiny replay so that gradient steps start at once.
BLOW_UP = {"critic_lr": 1.0, "actor_lr": 1.0, "gamma": 1.0}
FAST = {"batch_size": 16, "learning_starts": 50, "update_every": 5}


def test_the_bounds_follow_the_reward_of_the_environment():
    main = bounds_for(scenario_config("main"))
    step = reward_bound(scenario_config("main"))
    assert main.critic_loss == pytest.approx((VALUE_HORIZON * step) ** 2)
    assert 1e8 < main.critic_loss < 1e9 and 1e5 < main.actor_loss < 1e6
    # heavier weights: larger rewards, larger bounds (a legitimate scale, not divergence)
    heavy = bounds_for(scenario_config("main", w_dist=1000.0))
    assert heavy.critic_loss > 1e3 * main.critic_loss
    # the return: far beyond what an episode can give (a fault, never a policy)
    assert main.episode_return > 10 * 25 * step
    # an environment of unknown reward scale (PettingZoo): no return bound, fixed loss bounds
    other = bounds_for(None)
    assert other.episode_return == math.inf
    assert other.critic_loss == (VALUE_HORIZON * UNKNOWN_REWARD_BOUND) ** 2


def test_a_loss_or_return_beyond_its_bound_names_the_quantity_value_bound_and_step():
    b = bounds_for(scenario_config("main"))
    check_record({"agent": 0, "update": 7, "critic_loss": 2.27, "actor_loss": -40.0}, 96, b)
    with pytest.raises(DivergedError) as err:
        check_record({"agent": 1, "update": 7, "critic_loss": 1.26e10, "actor_loss": 1.0}, 96, b)
    assert str(err.value) == (
        f"diverged at episode 96: critic_loss of agent 1 at gradient step 7 is 1.26e+10, "
        f'beyond its bound of {b.critic_loss:.3g} (docs/algorithms.md, "Divergence"); the run '
        "is stored as failed"
    )
    with pytest.raises(DivergedError, match=r"actor_loss of agent 0 at gradient step 3 is -2e\+06"):
        check_record({"agent": 0, "update": 3, "critic_loss": 1.0, "actor_loss": -2e6}, 8, b)
    with pytest.raises(DivergedError, match=r"^diverged at episode 10: the return is -1e\+07, be"):
        check_returns([-50.0, -1e7], 8, b)
    with pytest.raises(DivergedError, match=r"^diverged at episode 8: an evaluation return is 1e"):
        check_returns([1e7], 8, b, evaluation=True)


def test_a_run_whose_critic_loss_blows_up_fails_as_diverged():
    cfg = RunConfig(episodes=32, num_envs=8, eval_episodes=2, algo_overrides={**FAST, **BLOW_UP})
    with pytest.raises(DivergedError, match=r"critic_loss of agent \d at gradient step \d+ is "):
        run(cfg)


def test_a_sweep_stores_a_blown_up_run_as_failed(tmp_path):
    spec = tmp_path / "blow-up.toml"
    scale = "episodes = 16\nseeds = 1\nnum_envs = 8\neval_episodes = 2\n"
    overrides = "".join(f"{k} = {v}\n" for k, v in {**FAST, **BLOW_UP}.items())
    spec.write_text(
        'name = "blow-up"\ndescription = "diverges"\nalgorithms = ["maddpg"]\n'
        '[[variants]]\nname = "main"\nscenario = "main"\n'
        + "".join(
            f"[scales.{s}]\n{scale}[scales.{s}.algo_overrides]\n{overrides}"
            for s in ("paper", "small", "smoke")
        )
    )
    runs = plan_runs(load_spec(str(spec)), "smoke")
    report = run_sweep(runs, tmp_path / "results", workers=1)
    assert not report.completed and len(report.failed) == 1
    manifest = ExperimentStore(tmp_path / "results", "blow-up").manifest(runs[0].run_id)
    assert manifest["status"] == "failed" and "beyond its bound" in manifest["error"]


def test_train_prints_a_blown_up_run_as_one_line_with_exit_code_1(tmp_path):
    args = ["train", "--algorithm", "maddpg", "--episodes", "16", "--num-envs", "8"]
    args += ["--eval-episodes", "2", "--out", str(tmp_path / "out")]
    for key, value in {**FAST, **BLOW_UP}.items():
        args += ["--set", f"{key}={value}"]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 1, res.output
    assert "Traceback" not in res.output
    line = next(x for x in res.output.splitlines() if x.startswith("error:"))
    assert "diverged at episode" in line and "critic_loss" in line and "beyond its bound" in line
    assert not any((tmp_path / "out").iterdir())  # no tables of a diverged run
