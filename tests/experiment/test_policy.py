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


def _bundle_without_weights(bundle):
    """``bundle`` as one exported before bundles kept weights: bundle.json without them."""
    import json

    from ugvbench.experiment.store import manifest_digest

    meta = json.loads((bundle / "bundle.json").read_text())
    for entry in meta["experiments"].values():
        entry.pop("policies", None)
    meta["digest"] = manifest_digest(meta)
    (bundle / "bundle.json").write_text(json.dumps(meta))
    for p in bundle.glob("*/policies/*.pt"):
        p.unlink()


def test_eval_of_a_bundle_run_by_id_reproduces_it_and_names_what_it_lacks(tmp_path):
    """The bundle keeps each run's weights byte for byte; a run id of the bundle is evaluated
    as the store's; a bundle without them says so, and `export --add` from a store holding
    the same run gives them back; a damaged weights file is refused naming it."""
    runner, store, bundle = CliRunner(), tmp_path / "store", tmp_path / "bundle"
    smoke = ["main-comparison", "--scale", "smoke", "-a", "maddpg", "-a", "rmappo"]
    assert runner.invoke(app, ["run", *smoke, "--results", str(store)]).exit_code == 0
    r = runner.invoke(app, ["export", "--results", str(store), "--out", str(bundle)])
    assert r.exit_code == 0 and "2 runs at the smoke scale, each with its weights" in r.output
    run_ids = sorted(p.stem for p in (store / "main-comparison" / "policies").glob("*.pt"))
    for run_id in run_ids:
        held = bundle / "main-comparison" / "policies" / f"{run_id}.pt"
        assert (
            held.read_bytes() == (store / "main-comparison/policies" / f"{run_id}.pt").read_bytes()
        )
        r = runner.invoke(app, ["eval", run_id, "--results", str(bundle)])
        assert r.exit_code == 0 and "reproduced exactly" in " ".join(r.output.split()), r.output
    a = ugvbench.load_policy(run_ids[0], results=bundle).evaluate(episodes=3, first_seed=5)
    b = ugvbench.load_policy(run_ids[0], results=store).evaluate(episodes=3, first_seed=5)
    pd.testing.assert_frame_equal(a, b, check_exact=True)

    held = bundle / "main-comparison" / "policies" / f"{run_ids[0]}.pt"
    data = bytearray(held.read_bytes())
    data[len(data) // 2] ^= 0xFF
    held.write_bytes(bytes(data))
    r = runner.invoke(app, ["eval", run_ids[0], "--results", str(bundle)])
    assert r.exit_code == 2 and f"{run_ids[0]}.pt: its content is not what" in r.output

    _bundle_without_weights(bundle)
    r = runner.invoke(app, ["eval", run_ids[1], "--results", str(bundle)])
    said = " ".join(r.output.split())
    assert r.exit_code == 2 and "without its weights (exported before bundles kept" in said
    r = runner.invoke(app, ["export", "--results", str(store), "--out", str(bundle), "--add"])
    assert r.exit_code == 0 and "(0 added), each with its weights" in r.output, r.output
    r = runner.invoke(app, ["eval", run_ids[1], "--results", str(bundle)])
    assert r.exit_code == 0 and "reproduced exactly" in " ".join(r.output.split()), r.output


def test_a_stored_run_made_before_reward_versions_acts_under_version_1():
    """A run of the first bundle (its manifest written before reward versions existed) becomes
    a policy of its own reward, version 1, whether read from a store or a bundle."""
    import io
    import json
    from pathlib import Path

    import torch

    from ugvbench.experiment.policy import stored_policy

    bundle = Path(__file__).resolve().parents[2] / "results" / "paper-v1" / "main-comparison"
    manifest = json.loads((bundle / "manifests.json").read_text())["runs"][0]
    assert "reward_version" not in manifest["run_config"]["env_overrides"]
    buf = io.BytesIO()
    torch.save({}, buf)
    buf.seek(0)
    policy = stored_policy(manifest, pd.DataFrame(), buf, "a v1 run")
    assert policy.run_config.env_overrides["reward_version"] == 1
    assert policy.final_evaluation is None
