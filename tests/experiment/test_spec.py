"""Spec validation names the file, the field and what is allowed; the run matrix and ids."""

from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.algos.test_registry import PAPER_TEN
from ugvbench.algos import registry
from ugvbench.cli import app
from ugvbench.experiment.spec import (
    SpecError,
    experiment_names,
    ignored_overrides,
    load_spec,
    plan_runs,
)

from .conftest import SPEC


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return p


def test_the_four_paper_experiments_and_the_validation_load_with_their_methods():
    assert experiment_names() == [
        "generalisation-1",
        "generalisation-2",
        "main-comparison",
        "mobile-vs-fixed-bs",
        "validation-spread",
    ]
    spread = load_spec("validation-spread")
    assert set(spread.algorithms) == set(registry.ALGORITHMS) - {"zero", "scripted"}
    assert spread.variants[0].scenario == "mpe2.simple_spread_v3" and not spread.paper_figures
    paper = plan_runs(spread, "paper")
    assert len(paper) == 33 and {r.config.episodes for r in paper} == {10_000}
    by_method = {r.algorithm: r.config.algo_overrides for r in paper}
    assert by_method["mappo"] == {"discrete_actions": True}
    assert by_method["maddpg"]["actor_lr"] == 1e-2 and by_method["maddpg"]["gamma"] == 0.95
    main = load_spec("main-comparison")
    references = {"zero", "random", "scripted"}  # in every comparison (issue 13)
    assert set(main.algorithms) == PAPER_TEN | references
    assert main.variants[0].scenario == "main"
    five = {"ga-maddpg", "masac", "mad3pg", "maddpg", "r-maddpg"}
    assert set(load_spec("generalisation-1").algorithms) == five | references
    assert set(load_spec("generalisation-2").algorithms) == five | references
    ablation = load_spec("mobile-vs-fixed-bs")
    assert [v.env["mobile_bs"] for v in ablation.variants] == [True, False]
    assert main.scales["paper"].episodes == 60_000 and main.scales["paper"].seeds == 5


def test_the_matrix_ids_are_content_hashes(tiny_spec):
    spec = load_spec(str(tiny_spec))
    runs = plan_runs(spec, "smoke")
    assert len(runs) == 4  # 2 methods x 2 seeds
    assert len({r.run_id for r in runs}) == 4
    again = plan_runs(load_spec(str(tiny_spec)), "smoke")
    assert [r.run_id for r in runs] == [r.run_id for r in again]
    longer = plan_runs(spec, "smoke", episodes=32)
    assert not {r.run_id for r in runs} & {r.run_id for r in longer}
    one = plan_runs(spec, "smoke", seeds=1, algorithms=["maddpg"])
    assert [(r.algorithm, r.seed) for r in one] == [("maddpg", 0)]
    assert one[0].run_id == runs[0].run_id
    assert runs[0].config.algo_overrides == {
        "batch_size": 16,
        "learning_starts": 50,
        "update_every": 5,
    }
    assert runs[2].config.algo_overrides == {}  # random has none of these fields


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            (
                "episodes = 16\nseeds = 2\nnum_envs = 8\neval_every",
                "episodes = -4\nseeds = 2\nnum_envs = 8\neval_every",
            ),
            r"scales\.smoke\.episodes \(line \d+\): Input should be greater than 0",
        ),
        (('"maddpg", "random"', '"madpg", "random"'), r"unknown algorithm\(s\) \['madpg'\]"),
        (
            ("n_obstacles = 1", "n_obstacle = 1"),
            r"variants\[small-world\].*n_obstacle: unknown field",
        ),
        (
            ("num_envs = 8\n\n[scales.smoke]", "num_env = 8\n\n[scales.smoke]"),
            r"scales\.small\.num_env \(line \d+\): unknown field",
        ),
        (
            ("learning_starts = 50", "learning_start = 50"),
            r"algo_overrides\.learning_start \(line \d+\): not a config field",
        ),
        (("[scales.paper]\nepisodes = 100\nseeds = 1\n", ""), r"missing scale\(s\) \['paper'\]"),
        (('name = "tiny"', "name = tiny"), r"not valid TOML"),
    ],
)
def test_spec_errors_name_the_file_and_the_field(tmp_path, change, message):
    old, new = change
    assert old in SPEC
    path = _write(tmp_path, SPEC.replace(old, new))
    with pytest.raises(SpecError, match=message) as err:
        load_spec(str(path))
    assert str(path) in str(err.value)


def test_unknown_experiment_and_bad_overrides():
    with pytest.raises(SpecError, match=r"EXPERIMENT: unknown experiment 'main'.*main-comparison"):
        load_spec("main")
    spec = load_spec("main-comparison")
    with pytest.raises(SpecError, match="--scale"):
        plan_runs(spec, "huge")
    with pytest.raises(SpecError, match="--seeds"):
        plan_runs(spec, "smoke", seeds=0)
    with pytest.raises(SpecError, match="--episodes"):
        plan_runs(spec, "smoke", episodes=-1)
    with pytest.raises(SpecError, match="--algorithms"):
        plan_runs(spec, "smoke", algorithms=["mpe2"])


def test_method_overrides_apply_to_one_method_and_are_validated(tmp_path):
    text = SPEC + "[scales.smoke.method_overrides.maddpg]\nbatch_size = 7\n"
    runs = plan_runs(load_spec(str(_write(tmp_path, text))), "smoke")
    assert runs[0].config.algo_overrides["batch_size"] == 7
    bad = SPEC + "[scales.smoke.method_overrides.maddpg]\nbatch = 7\n"
    with pytest.raises(SpecError, match=r"method_overrides\.maddpg\.batch \(line \d+\)"):
        load_spec(str(_write(tmp_path, bad)))
    other = SPEC + "[scales.smoke.method_overrides.matd3]\nbatch_size = 7\n"
    with pytest.raises(SpecError, match="not one of the spec's algorithms"):
        load_spec(str(_write(tmp_path, other)))


def test_plan_names_the_methods_that_ignore_a_scale_override():
    ignored = ignored_overrides(load_spec("main-comparison"), "small")
    assert ignored["update_every"] == ["mappo", "rmappo"]  # on-policy: trains per rollout
    assert "ga-maddpg" not in ignored["update_population_rate"]
    assert ignored["batch_size"] == ["mappo", "rmappo"]  # on-policy: no replay minibatch
    r = CliRunner().invoke(app, ["plan", "main-comparison", "--scale", "small"])
    assert r.exit_code == 0, r.output
    out = " ".join(r.output.split())
    assert "override not applied: algo_overrides.update_every is no setting of mappo" in out


@pytest.mark.parametrize(
    "name", ["main-comparison", "generalisation-1", "generalisation-2", "mobile-vs-fixed-bs"]
)
def test_the_small_scale_keeps_the_paper_rates_and_scales_the_schedules(name):
    spec = load_spec(name)
    small = spec.scales["small"]
    assert small.seeds >= 3  # so that the claims can give verdicts
    transitions = small.episodes * 25
    paper = {r.algorithm: r for r in plan_runs(spec, "paper", seeds=1)}
    for run in plan_runs(spec, "small", seeds=1):
        if not registry.ALGORITHMS[run.algorithm].learner.trains:
            continue
        cfg = registry.make_config(run.algorithm, **run.config.algo_overrides)
        ref = registry.make_config(run.algorithm, **paper[run.algorithm].config.algo_overrides)
        for k in ("lr", "actor_lr", "critic_lr", "alpha_lr"):
            if hasattr(cfg, k):
                assert getattr(cfg, k) == getattr(ref, k), (run.algorithm, k)
        if hasattr(cfg, "epsilon_anneal"):
            assert cfg.epsilon_anneal <= transitions / 10, run.algorithm
