"""`ugvbench plan`'s estimates: the run's schedule and cadence priced by the fitted costs."""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ugvbench.bench.train_bench import _point
from ugvbench.cli import app
from ugvbench.experiment import cost
from ugvbench.experiment.cost import (
    COMPONENTS,
    SHIPPED,
    TimingsError,
    estimate,
    estimate_seconds,
    fit_timing,
    load_timings,
    longest_first,
    save_timing,
    timings_path,
    wall_seconds,
)
from ugvbench.experiment.runner import RunConfig, batch_schedule, run
from ugvbench.experiment.spec import PlannedRun, load_spec, plan_runs

FLAT = {k: [0.0, 0.0] for k in COMPONENTS}


def _runs(scale: str = "paper", **kw) -> dict[str, PlannedRun]:
    return {p.algorithm: p for p in plan_runs(load_spec("main-comparison"), scale, seeds=1, **kw)}


def _timings(**methods) -> dict:
    return {"methods": methods, "sources": {}, "machines": {}}


def test_the_shipped_timings_cover_every_method_of_the_paper():
    runs = _runs()
    timings = load_timings(SHIPPED)
    assert set(timings["methods"]) >= set(runs)
    for p in runs.values():
        assert estimate_seconds(p, timings) > 0


def test_an_estimate_prices_the_schedule_the_cadence_and_the_evaluations():
    m = {
        "env": [1e-4, 1e-5],
        "act": [2e-4, 0.0],
        "other": [0.0, 1e-6],
        "update": [1e-3, 1e-5],
        "eval": [5e-4, 2e-5],
    }
    p = _runs()["maddpg"]  # 60,000 episodes of 64 (the last batch 32), eval every 1,000 of 20
    est = estimate(p, _timings(maddpg=m))
    steps = 937 * 25, 25  # batch steps of 64 environments, then of 32
    assert est["env"] == pytest.approx(steps[0] * (1e-4 + 64e-5) + steps[1] * (1e-4 + 32e-5))
    assert est["act"] == pytest.approx(938 * 25 * 2e-4)
    assert est["update"] == pytest.approx(14_873 * (1e-3 + 512e-5))
    assert est["eval"] == pytest.approx(61 * 25 * (5e-4 + 20 * 2e-5))  # 60 rounds and one before
    assert est.total == pytest.approx(sum(est.values()))
    assert estimate(_runs()["rmatd3"], _timings(maddpg=m)) is None  # not measured: no guess


def test_the_estimate_of_a_calibration_run_is_its_measured_time():
    """Fitted on two real runs, the cost model gives back each run's own measured seconds: it
    counts batch steps, gradient steps and evaluation rounds as the runs took them."""
    base = RunConfig(algorithm="maddpg", episodes=96, num_envs=16, eval_every=48, eval_episodes=4)
    overrides = {"learning_starts": 200, "update_every": 20, "batch_size": 64}
    first = replace(base, algo_overrides=overrides)
    second = replace(
        base,
        episodes=24,
        num_envs=4,
        eval_every=12,
        eval_episodes=2,
        algo_overrides={**overrides, "batch_size": 32},
    )
    points = [_point(first), _point(second)]
    costs = fit_timing(points)

    def on_line(k: str) -> bool:  # a line through both points (not clamped for noise)
        c0, c1 = costs[k]
        return all(c0 + c1 * p[f"{k}_size"] == pytest.approx(p[f"{k}_s"]) for p in points)

    assert points[0]["updates"] > 0 and points[1]["updates"] > 0
    for p in points:  # the replay writes are the loop's: the gradient steps' time is the rest
        t = p["learn_s"] - p["update_total_s"]
        assert 0 < t < p["learn_s"] and p["other_s"] * p["episodes"] / p["env_size"] * 25 > t
    for cfg, point in zip((first, second), points, strict=True):
        planned = PlannedRun("x", "main", "maddpg", 0, cfg, "r")
        est = estimate(planned, _timings(maddpg=costs))
        if on_line("update"):
            assert est["update"] == pytest.approx(point["update_total_s"], rel=1e-9)
        if all(on_line(k) for k in COMPONENTS):
            assert est.total == pytest.approx(point["total_s"], rel=1e-9)


def test_the_schedule_is_the_runs():
    cfg = RunConfig(algorithm="random", episodes=10, num_envs=4, eval_every=3, eval_episodes=1)
    schedule = batch_schedule(cfg.episodes, cfg.num_envs, cfg.resolved_eval_every)
    assert schedule == [(4, True), (4, True), (2, True)]
    result = run(cfg)
    assert result.evals["eval_round"].nunique() == 1 + sum(e for _, e in schedule)
    assert result.timing["store_steps"] == 3 * 25  # no gradient step: every step only stores
    assert batch_schedule(60_000, 64, 1000)[:16] == [(64, False)] * 15 + [(64, True)]


def test_a_line_is_fitted_through_two_sizes_and_noise_never_makes_a_cost_negative():
    def pts(*ys):
        return [{"env_size": x, "env_s": y} for x, y in zip((16, 64), ys, strict=True)]

    assert fit_timing(pts(2.0, 5.0))["env"] == pytest.approx([1.0, 1 / 16])
    assert fit_timing(pts(5.0, 4.0))["env"] == pytest.approx([4.5, 0.0])  # falling: the mean
    assert fit_timing(pts(0.1, 6.4))["env"] == pytest.approx([0.0, 0.1])  # through zero
    assert fit_timing(pts(2.0, 5.0))["update"] == [0.0, 0.0]  # not measured: free


def test_calibrations_round_trip_and_the_users_come_before_the_shipped(monkeypatch, tmp_path):
    user = tmp_path / "user-timings.json"
    monkeypatch.setenv("UGVBENCH_TIMINGS", str(user))
    assert timings_path() == user
    save_timing({**FLAT, "update": [0.5, 0.0]}, "rmatd3")
    save_timing(FLAT, "maddpg")
    data = json.loads(user.read_text())
    assert data["format"] == 2 and list(data["methods"]) == ["maddpg", "rmatd3"]
    timings = load_timings()
    assert timings["methods"]["rmatd3"]["update"] == [0.5, 0.0]
    assert timings["sources"]["rmatd3"] == str(user)
    assert timings["sources"]["mappo"] == str(SHIPPED)  # not calibrated here: the shipped
    assert set(load_timings(user)["methods"]) == {"maddpg", "rmatd3"}  # one file alone


def test_saving_a_calibration_never_writes_through_a_planted_link(tmp_path: Path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    folder = tmp_path / "cache"
    folder.mkdir()
    path = folder / "timings.json"
    (folder / "timings.json.tmp").symlink_to(victim)  # where the old code wrote first
    save_timing(FLAT, "maddpg", path)
    assert victim.read_text() == "precious" and "maddpg" in load_timings(path)["methods"]
    linked = tmp_path / "linked"
    linked.symlink_to(folder, target_is_directory=True)
    with pytest.raises(TimingsError, match=r"linked: a symbolic link"):
        save_timing(FLAT, "mappo", linked / "timings.json")
    assert "mappo" not in load_timings(path)["methods"]


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("{not json", "unreadable timings"),
        ('{"methods": {"maddpg": {"update_s": 0.1, "episode_s": 0.1, "batch": 512}}}', "format 2"),
        ('{"format": 2, "methods": {"maddpg": {"env": [-1, 0]}}}', r"methods\.maddpg\.env"),
        ('{"format": 2, "methods": {"maddpg": {"env": [1e999, 0]}}}', r"methods\.maddpg\.env"),
        ('{"format": 2}', "no 'methods' table"),
    ],
)
def test_a_bad_calibration_names_itself_and_the_fix(tmp_path: Path, content: str, message: str):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(TimingsError, match=message) as err:
        load_timings(path)
    assert str(path) in str(err.value) and "bench train --all --save" in str(err.value)


def test_runs_go_longest_first_and_the_wall_time_is_the_pools():
    runs = list(_runs().values())
    timings = load_timings(SHIPPED)
    ordered = longest_first(runs, timings)
    est = [estimate_seconds(r, timings) for r in ordered]
    assert est == sorted(est, reverse=True) and sorted(ordered, key=id) == sorted(runs, key=id)
    unpriced = PlannedRun("x", "v", "nope", 0, runs[0].config, "r")
    assert longest_first([*runs, unpriced], timings)[0] is unpriced  # unknown: first
    assert longest_first(runs, None) == runs
    assert wall_seconds([4, 3, 2, 2, 1], 2) == 6  # 4+2 | 3+2+1
    assert wall_seconds([4, 3, 2, 2, 1], 1) == 12
    assert wall_seconds([], 3) == 0


def test_plan_prints_cpu_and_wall_time_and_where_the_timings_come_from(tmp_path: Path):
    args = ["plan", "main-comparison", "--scale", "paper", "--results", str(tmp_path)]
    res = CliRunner().invoke(app, [*args, "--workers", "2"])
    assert res.exit_code == 0, res.output
    out = " ".join(res.output.split())
    said = r"still to run about [\d.]+ min of CPU time, [\d.]+ min of wall time on 2 worker"
    assert re.search(said, out), out
    assert f"timings: {SHIPPED}" in out and "bench train --all --save" in out


def test_plan_names_the_methods_not_measured(tmp_path: Path):
    path = tmp_path / "timings.json"
    save_timing(FLAT, "maddpg", path)
    res = CliRunner().invoke(
        app,
        [
            "plan",
            "generalisation-2",
            "--scale",
            "smoke",
            "--results",
            str(tmp_path),
            "--timings",
            str(path),
        ],
    )
    assert res.exit_code == 0, res.output
    out = " ".join(res.output.split())  # rich may wrap the line
    assert "not measured" in out and "bench train -a " in out and "-a ga-maddpg" in out


def test_a_bad_calibration_is_an_error_of_plan_not_a_traceback(tmp_path: Path):
    path = tmp_path / "timings.json"
    path.write_text('{"methods": {}}')
    args = ["plan", "main-comparison", "--results", str(tmp_path), "--timings", str(path)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "format 2" in res.output and "Traceback" not in res.output


def test_a_pettingzoo_scenario_gets_no_estimate_rather_than_commnavs(tmp_path: Path):
    spec = tmp_path / "spread.toml"
    spec.write_text(
        'name = "spread"\ndescription = "d"\nalgorithms = ["maddpg"]\n'
        '[[variants]]\nname = "s"\nscenario = "mpe2.simple_spread_v3"\n'
        "[scales.paper]\nepisodes = 100\nseeds = 1\n[scales.small]\nepisodes = 10\nseeds = 1\n"
        "[scales.smoke]\nepisodes = 10\nseeds = 1\n[scales.smoke.algo_overrides]\n"
        "learning_starts = 50\n"
    )
    (planned,) = plan_runs(load_spec(str(spec)), "smoke")
    assert estimate_seconds(planned, load_timings()) is None
    res = CliRunner().invoke(
        app, ["plan", str(spec), "--scale", "smoke", "--results", str(tmp_path / "r")]
    )
    assert res.exit_code == 0, res.output
    assert "no estimate" in res.output and "mpe2.simple_spread_v3" in res.output


def test_the_module_reads_the_calibration_it_names(monkeypatch, tmp_path: Path):
    monkeypatch.delenv("UGVBENCH_TIMINGS")
    assert cost.timings_path().name == "timings.json"
    assert "ugvbench" in str(cost.timings_path())
