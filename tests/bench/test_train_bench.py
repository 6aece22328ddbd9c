"""The training benchmark's projection counts gradient steps as the learners do."""

import json

import pytest
from typer.testing import CliRunner

from tests.algos.learning import CadenceProbe
from ugvbench.bench.train_bench import paper_projection, paper_runs, run_train_bench
from ugvbench.cli import app
from ugvbench.experiment.cost import (
    COMPONENTS,
    SHIPPED,
    estimate_seconds,
    load_timings,
    longest_first,
    wall_seconds,
)


@pytest.mark.parametrize("episodes", [100, 512, 6000])
def test_planned_steps_are_the_steps_the_cadence_takes(episodes):
    learner = CadenceProbe(update_every=100, learning_starts=12_800)
    steps = sum(learner.updates_due(64, 64 * (t + 1)) for t in range(episodes * 25 // 64))
    transitions = (episodes * 25 // 64) * 64
    expected = 0 if transitions < 12_800 else transitions // 100 - 128 + 1
    assert steps == expected


def test_bench_runs_twice_fits_and_projects():
    r = run_train_bench("maddpg", episodes=64, num_envs=16)
    assert r.updates == 0 and r.projected_updates == 14_873
    assert [p["env_size"] for p in r.points] == [16, 4]  # a quarter of the environments
    assert [p["update_size"] for p in r.points] == [512, 256]  # and half the minibatch
    assert set(r.costs) == set(COMPONENTS) == set(r.projected)
    with pytest.raises(ValueError, match="no gradient step"):  # nothing to price a step with
        r.timing()
    assert r.total_s >= r.env_s + r.act_s
    assert r.projected_full_s == pytest.approx(sum(r.projected.values()))
    assert r.projected_full_s > r.total_s
    with pytest.raises(ValueError, match="unknown algorithm"):
        run_train_bench("madpg", episodes=8)
    with pytest.raises(ValueError, match="must be at least 4"):
        run_train_bench("maddpg", episodes=2, num_envs=16)


def test_on_policy_projection_counts_ppo_steps_per_rollout():
    r = run_train_bench("mappo", episodes=128, num_envs=64)
    assert r.updates == 2 * 10  # two rollouts of ppo_epoch = 10 steps (one minibatch)
    assert r.projected_updates == -(-60_000 // 64) * 10  # the last rollout is half a batch
    timing = r.timing()
    first = r.points[0]
    assert first["update_s"] == pytest.approx(r.update_s / r.updates)
    assert [p["update_size"] for p in r.points] == [64, 16]  # the rollout's share
    assert timing["points"] == r.points and timing["machine"]["cpu"]


def test_a_reference_policy_is_priced_without_gradient_steps():
    r = run_train_bench("scripted", episodes=64, num_envs=16)
    timing = r.timing()  # no gradient step, and none needed
    assert r.updates == 0 and timing["update"] == [0.0, 0.0] and r.projected["update"] == 0
    assert r.projected["env"] > 0 and r.projected["eval"] > 0


@pytest.mark.slow
def test_the_whole_paper_is_every_run_of_the_specs_with_paper_figures():
    timings = load_timings(SHIPPED)
    paper = paper_projection(timings, workers=2)
    runs = paper_runs()
    assert paper["runs"] == len(runs) and {r.experiment for r in runs} == {
        "main-comparison",
        "generalisation-1",
        "generalisation-2",
        "mobile-vs-fixed-bs",
    }
    assert paper["priced"] == paper["runs"] and not paper["unpriced"]
    total = sum(estimate_seconds(r, timings) for r in runs)
    assert paper["cpu_s"] == pytest.approx(total) == paper["wall_s"]["1"]
    assert total / 2 <= paper["wall_s"]["2"] < total
    per_experiment = 0.0  # one sweep after the other
    for name in ("main-comparison", "generalisation-1", "generalisation-2", "mobile-vs-fixed-bs"):
        mine = longest_first([r for r in runs if r.experiment == name], timings)
        per_experiment += wall_seconds([estimate_seconds(r, timings) for r in mine], 2)
    assert paper["wall_s"]["2"] == pytest.approx(per_experiment)
    partial = paper_projection({"methods": {"maddpg": timings["methods"]["maddpg"]}}, 2)
    assert "rmatd3" in partial["unpriced"] and partial["priced"] < partial["runs"]


def test_bench_train_prints_the_split_and_the_paper_as_json(tmp_path):
    out = tmp_path / "t.json"
    args = ["bench", "train", "-a", "random", "--episodes", "16", "--num-envs", "4", "--json"]
    res = CliRunner().invoke(app, [*args, "--save", "--timings", str(out), "--workers", "3"])
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    method = data["methods"]["random"]
    assert set(method["split_s"]) == set(COMPONENTS)
    assert method["projected_s"] == pytest.approx(sum(method["split_s"].values()))
    assert set(data["paper"]["wall_s"]) == {"1", "3"}
    assert list(load_timings(out)["methods"]) == ["random"]  # --save, to --timings
