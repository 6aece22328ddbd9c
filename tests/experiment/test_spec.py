"""Spec validation names the file, the field and what is allowed; the run matrix and ids."""

from dataclasses import asdict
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


def _at(field: str, line: int, message: str = "Input should be a valid integer") -> str:
    return rf"scales\.{field} \(line {line}\): {message}"


def _override(field: str, line: int, message: str) -> str:
    return rf"scales\.smoke\.algo_overrides\.{field} \(line {line}\), for maddpg: {message}"


def test_the_four_paper_experiments_and_the_validation_load_with_their_methods():
    assert experiment_names() == [
        "ga-ablation",
        "generalisation-1",
        "generalisation-2",
        "main-comparison",
        "mobile-vs-fixed-bs",
        "reward-sensitivity",
        "ugv-scaling",
        "validation-spread",
    ]
    spread = load_spec("validation-spread")
    commnav_only = {m for m, e in registry.ALGORITHMS.items() if e.learner.commnav_only}
    assert set(spread.algorithms) == set(registry.ALGORITHMS) - {"zero"} - commnav_only
    assert spread.variants[0].scenario == "mpe2.simple_spread_v3" and not spread.paper_figures
    paper = plan_runs(spread, "paper")
    assert len(paper) == 33 and {r.config.episodes for r in paper} == {10_000}
    by_method = {r.algorithm: r.config.algo_overrides for r in paper}
    assert by_method["mappo"] == {"discrete_actions": True}
    assert by_method["maddpg"]["actor_lr"] == 1e-2 and by_method["maddpg"]["gamma"] == 0.95
    main = load_spec("main-comparison")
    # in every comparison (issue 13), and the reward's probes (issue 30)
    references = {"zero", "random", "scripted", "navigator-bs", "comm-seeker", "bs-away"}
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


def test_a_planned_run_carries_its_method_config_made_once(tiny_spec, monkeypatch):
    spec = load_spec(str(tiny_spec))
    made = []
    real = registry.make_config

    def counting(name, **overrides):
        made.append(name)
        return real(name, **overrides)

    monkeypatch.setattr(registry, "make_config", counting)
    monkeypatch.setattr("ugvbench.experiment.runner.make_config", counting)
    runs = plan_runs(spec, "smoke")  # 2 methods x 2 seeds: one config per method
    assert sorted(made) == sorted(set(spec.algorithms)) and len(runs) == 4
    for r in runs:
        assert asdict(r.method_config) == asdict(real(r.algorithm, **r.config.algo_overrides))
        assert r.method_config is not r.method_config  # a copy: a learner may change its own
    assert len(made) == 2  # the run's own reading of it made none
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
            r"variants\[small-world\]\.env\.n_obstacle \(line 13\): unknown field",
        ),
        (
            ("num_envs = 8\n\n[scales.smoke]", "num_env = 8\n\n[scales.smoke]"),
            r"scales\.small\.num_env \(line \d+\): unknown field",
        ),
        (
            ("learning_starts = 50", "learning_start = 50"),
            r"algo_overrides\.learning_start \(line \d+\): not a config field",
        ),
        (('name = "tiny"', "name = tiny"), r"not valid TOML"),
        # strict types: no coercion (issue 14)
        (
            ("[scales.small]\nepisodes = 16", '[scales.small]\nepisodes = "8"'),
            _at("small.episodes", 20),
        ),
        (
            (
                "[scales.small]\nepisodes = 16\nseeds = 2",
                "[scales.small]\nepisodes = 16\nseeds = true",
            ),
            _at("small.seeds", 21),
        ),
        (
            ("n_obstacles = 1", 'n_obstacles = 1\nmobile_bs = "yes"'),
            r"env\.mobile_bs \(line 14\): Input should be a valid boolean, got 'yes'",
        ),
        # non-finite values
        (
            ("n_obstacles = 1", "n_obstacles = 1\nw_comm = nan"),
            r"env\.w_comm \(line 14\): Input should be a finite number",
        ),
        (
            ("n_obstacles = 1", "n_obstacles = 1\ntx_power_dbm = inf"),
            r"env\.tx_power_dbm \(line 14\): .*finite",
        ),
        (
            ("n_obstacles = 1", "n_obstacles = 1\noutage_db = nan"),
            r"env\.outage_db \(line 14\): .*finite",
        ),
        # bad overrides name the scale, the method and the field, at the right line
        (
            ("batch_size = 16", "batch_size = 0"),
            _override("batch_size", 31, "must be at least 1, got 0"),
        ),
        (
            ("batch_size = 16", "batch_size = 16.5"),
            _override("batch_size", 31, "should be a valid integer, got 16.5"),
        ),
        (
            ("batch_size = 16", 'batch_size = "big"'),
            _override("batch_size", 31, "should be a valid integer, got 'big'"),
        ),
        (
            ("batch_size = 16", "batch_size = 9223372036854775807"),
            _override("batch_size", 31, "must be at most 65,536"),
        ),
        (
            ("batch_size = 16", "batch_size = 1e20"),
            _override("batch_size", 31, "should be a valid integer"),
        ),
        (
            ("update_every = 5", "update_every = 5\nhidden = 100000000000"),
            _override("hidden", 34, "must be at most 1,024"),
        ),
        (
            ("update_every = 5", "update_every = 5\nactor_lr = -1e-3"),
            _override("actor_lr", 34, "must be positive"),
        ),
        (
            ("update_every = 5", "update_every = 5\nactor_lr = nan"),
            _override("actor_lr", 34, "should be a finite number"),
        ),
        (
            ("update_every = 5", "update_every = 5\nactor_lr = inf"),
            _override("actor_lr", 34, "should be a finite number"),
        ),
        # names are slugs: a name never leaves the results folder
        (
            ('name = "tiny"', 'name = "../../escaped"'),
            r"name \(line 2\): '\.\./\.\./escaped' is not a name",
        ),
        (('name = "tiny"', 'name = "/tmp/abs"'), r"name \(line 2\): '/tmp/abs' is not a name"),
        (('name = "tiny"', 'name = "."'), r"name \(line 2\): '\.' is not a name"),
        (
            ('name = "small-world"', 'name = "a/../b"'),
            r"variants\.0\.name \(line 7\): 'a/\.\./b' is not a name",
        ),
        # bounded counts
        (
            (
                "[scales.paper]\nepisodes = 100\nseeds = 1",
                "[scales.paper]\nepisodes = 100\nseeds = 1000000000",
            ),
            _at("paper.seeds", 17, "Input should be less than or equal to 1000"),
        ),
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


def test_an_error_in_the_small_scale_points_at_its_own_line_not_the_papers(tmp_path):
    text = SPEC.replace("[scales.small]\nepisodes = 16", "[scales.small]\nepisodes = 0")
    with pytest.raises(SpecError, match=r"scales\.small\.episodes \(line 20\)"):
        load_spec(str(_write(tmp_path, text)))
    lines = text.splitlines()
    assert lines[19] == "episodes = 0" and lines[15] == "episodes = 100"  # the paper's line


def test_method_override_errors_name_the_method_and_its_table(tmp_path):
    text = SPEC + "[scales.small.method_overrides.maddpg]\nbatch_size = 16.5\n"
    with pytest.raises(
        SpecError,
        match=r"scales\.small\.method_overrides\.maddpg\.batch_size \(line 35\), for maddpg",
    ):
        load_spec(str(_write(tmp_path, text)))


def test_variants_must_differ_in_name_and_in_what_they_resolve_to(tmp_path):
    twin = '[[variants]]\nname = "small-world"\nscenario = "main"\n\n[scales.paper]'
    with pytest.raises(SpecError, match=r"variant name\(s\) \['small-world'\] given twice"):
        load_spec(str(_write(tmp_path, SPEC.replace("[scales.paper]", twin))))
    env = "[variants.env]\nn_ugvs = 1\nn_bs = 1\nn_targets = 1\nn_obstacles = 1\n"
    same = f'[[variants]]\nname = "other"\nscenario = "main"\n{env}\n[scales.paper]'
    with pytest.raises(SpecError, match=r"'small-world' and 'other' resolve to the same"):
        load_spec(str(_write(tmp_path, SPEC.replace("[scales.paper]", same))))
    differs = same.replace("n_targets = 1", "n_targets = 2")
    spec = load_spec(str(_write(tmp_path, SPEC.replace("[scales.paper]", differs))))
    runs = plan_runs(spec, "smoke")
    assert len({r.run_id for r in runs}) == len(runs) == 8


def test_a_binary_file_is_no_spec(tmp_path):
    path = tmp_path / "binary.toml"
    path.write_bytes(bytes(range(256)) * 4)
    with pytest.raises(SpecError, match=r"binary\.toml: not a text file"):
        load_spec(str(path))


def test_the_run_matrix_is_bounded_before_it_is_built(tmp_path, monkeypatch):
    spec = load_spec(str(_write(tmp_path, SPEC)))
    with pytest.raises(SpecError, match=r"--seeds: must lie in \[1, 1,000\], got 1,000,000,000"):
        plan_runs(spec, "smoke", seeds=10**9)
    with pytest.raises(SpecError, match=r"--episodes: must lie in \[1, 10,000,000\]"):
        plan_runs(spec, "smoke", episodes=10**12)
    many = spec.model_copy(update={"algorithms": list(registry.ALGORITHMS)})
    monkeypatch.setattr("ugvbench.experiment.spec.RunConfig", None)  # nothing may be built
    total = f"{len(registry.ALGORITHMS) * 1_000:,}"
    with pytest.raises(SpecError, match=rf"{total} runs .* more than 10,000"):
        plan_runs(many, "smoke", seeds=1_000)


ABLATION = """
name = "ablation"
algorithms = ["ga-maddpg", "maddpg"]

[[variants]]
name = "update-fitness"
scenario = "main"

[[variants]]
name = "return-fitness"
scenario = "main"
algo = { fitness = "return" }

[scales.paper]
episodes = 100
seeds = 1

[scales.small]
episodes = 16
seeds = 1

[scales.smoke]
episodes = 16
seeds = 2
[scales.smoke.algo_overrides]
learning_starts = 50
[scales.smoke.method_overrides.ga-maddpg]
fitness = "random"
"""


def test_a_variant_sets_method_fields_after_the_scale_for_the_methods_that_have_them(tmp_path):
    spec = load_spec(
        str(_write(tmp_path, ABLATION.replace('"ga-maddpg", "maddpg"', '"ga-maddpg"')))
    )
    runs = plan_runs(spec, "smoke")
    assert len({r.run_id for r in runs}) == len(runs) == 4
    # the scale's method override, then the variant's own setting, which wins
    assert {(r.variant, r.seed): r.config.algo_overrides["fitness"] for r in runs} == {
        ("update-fitness", 0): "random",
        ("update-fitness", 1): "random",
        ("return-fitness", 0): "return",
        ("return-fitness", 1): "return",
    }
    # a method none of the variants' settings applies to would run the same runs twice
    with pytest.raises(SpecError, match=r"maddpg would run the same runs in variants"):
        load_spec(str(_write(tmp_path, ABLATION)))


def test_variant_settings_are_checked_naming_the_variant_and_line(tmp_path):
    ablation = ABLATION.replace('"ga-maddpg", "maddpg"', '"ga-maddpg"')
    typo = ablation.replace('algo = { fitness = "return" }', 'algo = { fitnes = "return" }')
    with pytest.raises(
        SpecError, match=r"variants\[return-fitness\]\.algo\.fitnes \(line 12\): not a config"
    ):
        load_spec(str(_write(tmp_path, typo)))
    bad = ablation.replace('algo = { fitness = "return" }', 'algo = { fitness = "reward" }')
    with pytest.raises(
        SpecError, match=r"variants\[return-fitness\]\.algo\.fitness \(line 12\), for ga-maddpg"
    ):
        load_spec(str(_write(tmp_path, bad)))
    twin = ablation.replace('algo = { fitness = "return" }', "")
    with pytest.raises(SpecError, match="resolve to the same environment and settings"):
        load_spec(str(_write(tmp_path, twin)))


def test_make_reproduce_small_runs_every_experiment():
    from pathlib import Path

    makefile = (Path(__file__).parents[2] / "Makefile").read_text()
    line = next(x for x in makefile.splitlines() if x.startswith("EXPERIMENTS :="))
    assert sorted(line.split(":=")[1].split()) == experiment_names()


def test_a_scale_whose_runs_would_train_nothing_is_an_error_naming_it(tmp_path):
    spec = load_spec(
        str(_write(tmp_path, ABLATION.replace('"ga-maddpg", "maddpg"', '"ga-maddpg"')))
    )
    with pytest.raises(SpecError) as err:
        plan_runs(spec, "small")  # 16 episodes: 400 transitions of 12,800
    said = str(err.value)
    assert "the small scale's update-fitness runs: ga-maddpg would take no gradient step" in said
    assert "give at least 512 episodes" in said and "(scales.small.episodes" in said
    only_zero = (
        ABLATION.replace('"ga-maddpg", "maddpg"', '"zero"')
        .replace('algo = { fitness = "return" }', "env = { n_obstacles = 2 }")
        .replace('[scales.smoke.method_overrides.ga-maddpg]\nfitness = "random"\n', "")
    )
    spec = load_spec(str(_write(tmp_path, only_zero)))
    assert len(plan_runs(spec, "small")) == 2  # a reference policy trains nothing by design


def test_a_spec_defines_only_the_scales_it_uses(tmp_path):
    """A spec without the paper scale loads and plans its own; asked for another it names the
    scales it has; a spec without any scale is refused."""

    p = tmp_path / "mine.toml"
    p.write_text(SPEC.replace("[scales.paper]\nepisodes = 100\nseeds = 1\n", ""))
    spec = load_spec(str(p))
    assert sorted(spec.scales) == ["small", "smoke"] and len(plan_runs(spec, "smoke")) == 4
    with pytest.raises(SpecError, match=r"tiny: defines the scale\(s\) \['small', 'smoke'\], not"):
        plan_runs(spec, "paper")
    with pytest.raises(SpecError, match="unknown scale 'huge'"):
        plan_runs(spec, "huge")
    cut = SPEC.index("[scales.paper]")
    p.write_text(SPEC[:cut] + "[scales]\n")
    with pytest.raises(SpecError, match="no scale; a spec defines at least one of"):
        load_spec(str(p))
