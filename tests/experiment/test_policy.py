"""A stored policy used again: loaded from a run folder or a store, it reproduces its run's
final evaluation exactly, and acts elsewhere where the shapes allow."""

import pandas as pd
import pytest
from typer.testing import CliRunner

import ugvbench
from ugvbench.cli import app
from ugvbench.experiment.policy import PolicyError
from ugvbench.experiment.run_files import write_run_dir
from ugvbench.experiment.runner import run
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.sweep import run_sweep

from .conftest import small_config

SMALL = {"batch_size": 16, "learning_starts": 100, "update_every": 5}


def _trained(tmp_path, algorithm: str):
    cfg = small_config(algorithm, SMALL, episodes=16, num_envs=4, eval_every=8, eval_episodes=3)
    folder = tmp_path / algorithm
    write_run_dir(run(cfg), folder)
    return folder


@pytest.mark.parametrize("algorithm", ["maddpg", "r-maddpg", "rmappo", "mqmix", "navigator-bs"])
def test_a_loaded_policy_reproduces_its_runs_final_evaluation(tmp_path, algorithm):
    policy = ugvbench.load_policy(_trained(tmp_path, algorithm))
    again = policy.evaluate()
    final = policy.final_evaluation
    pd.testing.assert_series_equal(again["return"], final["return"], check_exact=True)
    other = policy.evaluate(episodes=5, first_seed=7)  # other seeds: other episodes
    assert len(other) == 5 and not other["return"].iloc[:3].equals(final["return"])


def test_a_policy_acts_on_another_setting_and_refuses_other_shapes(tmp_path):
    policy = ugvbench.load_policy(_trained(tmp_path, "maddpg"))
    fixed = policy.evaluate(env={"mobile_bs": False})
    assert len(fixed) == 3
    with pytest.raises(PolicyError, match="cannot act on generalisation-1: the policy acts on"):
        policy.evaluate(scenario="generalisation-1")
    with pytest.raises(PolicyError, match="not a finished run's folder"):
        ugvbench.load_policy(tmp_path / "nothing")


def test_eval_of_a_store_run_by_id_reproduces_it(tiny_spec, tmp_path):
    runs = plan_runs(load_spec(str(tiny_spec)), "smoke", algorithms=["maddpg"], seeds=1)
    run_sweep(runs, tmp_path / "r", workers=1)
    res = CliRunner().invoke(app, ["eval", runs[0].run_id, "--results", str(tmp_path / "r")])
    assert res.exit_code == 0, res.output
    said = " ".join(res.output.split())
    assert said.startswith("maddpg main seed 0 (")
    assert "on main (the run's scenario): 2 episodes on evaluation seeds 0-1" in said
    assert "reproduced exactly" in said
    res = CliRunner().invoke(app, ["eval", "0123456789abcdef", "--results", str(tmp_path / "r")])
    assert res.exit_code == 2 and "no run of that id" in res.output
