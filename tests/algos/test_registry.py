"""The registry names all ten methods and the reference; unknown names are refused clearly."""

import pytest

from ugvbench.algos import registry
from ugvbench.algos.base import EnvSpec
from ugvbench.config_values import FieldError

PAPER_TEN = {
    "ga-maddpg",
    "maddpg",
    "r-maddpg",
    "mappo",
    "rmappo",
    "mqmix",
    "masac",
    "mad3pg",
    "matd3",
    "rmatd3",
}


def test_the_ten_methods_and_the_reference_policies_are_registered_under_their_names():
    refs = {"random", "zero", "scripted", "navigator-bs", "comm-seeker", "bs-away"}
    assert set(registry.ALGORITHMS) == PAPER_TEN | refs
    for name, entry in registry.ALGORITHMS.items():
        assert entry.learner.name == name and entry.reference


def test_unknown_methods_are_refused_with_the_choices():
    with pytest.raises(registry.UnknownAlgorithmError, match="choose one of"):
        registry.get("madpg")


@pytest.mark.parametrize("name", ["ga-maddpg", "maddpg", "masac", "mad3pg", "matd3"])
def test_paper_table_1_defaults_and_a_working_learner(name):
    cfg = registry.make_config(name)
    assert cfg.batch_size == 512 and cfg.gamma == 0.99 and cfg.hidden == 64 and cfg.layers == 2
    assert cfg.actor_lr == 1e-4 and cfg.buffer_size == 1_000_000 and cfg.update_every == 100
    # the deterministic-actor family's critics learn at DDPG's tenfold rate (docs/algorithms.md)
    assert cfg.critic_lr == (1e-4 if name == "masac" else 1e-3)
    learner = registry.make_learner(name, EnvSpec(obs_dims=(27, 27, 27, 23)), seed=0)
    assert learner.name == name


def test_misspelt_config_fields_are_named():
    with pytest.raises(FieldError, match=r"^lr: not a field of the maddpg config; allowed: "):
        registry.make_config("maddpg", lr=1e-3)


@pytest.mark.parametrize(
    ("name", "field", "value", "message"),
    [
        ("maddpg", "batch_size", 16.5, "should be a valid integer, got 16.5"),
        ("maddpg", "batch_size", True, "should be a valid integer, got True"),
        ("maddpg", "batch_size", "big", "should be a valid integer, got 'big'"),
        ("maddpg", "batch_size", 0, "must be at least 1, got 0"),
        ("maddpg", "batch_size", 2**63 - 1, "must be at most 65,536"),
        ("maddpg", "batch_size", 1e20, "should be a valid integer"),
        ("maddpg", "hidden", 10**11, "must be at most 1,024"),
        ("maddpg", "actor_lr", float("inf"), "should be a finite number"),
        ("maddpg", "actor_lr", float("nan"), "should be a finite number"),
        ("maddpg", "actor_lr", -1e-3, "must be positive, got -0.001"),
        ("ga-maddpg", "population", [[1e-4, 1e-4, 0.01, "x", 512]], r"at \[0\]\[3\]"),
        ("mqmix", "hypernet_layers", 3, "must be 1 or 2, got 3"),
        ("mappo", "discrete_actions", "yes", "should be a valid boolean"),
    ],
)
def test_bad_config_values_are_refused_naming_the_field(name, field, value, message):
    with pytest.raises(FieldError, match=message) as err:
        registry.make_config(name, **{field: value})
    assert err.value.field == field and str(err.value).startswith(f"{field}: ")


def test_config_values_keep_their_declared_types():
    cfg = registry.make_config(
        "ga-maddpg", tau=1, tau_bounds=[1e-3, 1], actor_lr_bounds=[1e-5, 1e-2]
    )
    assert cfg.tau == 1.0 and isinstance(cfg.tau, float)  # an int where a float is declared
    assert cfg.tau_bounds == (1e-3, 1.0) and isinstance(cfg.tau_bounds[1], float)
    assert cfg.actor_lr_bounds == (1e-5, 1e-2)  # a TOML / JSON array where a tuple is


PLUGIN = '''"""A method kept outside ugvbench: random actions scaled down."""

from dataclasses import dataclass
from typing import ClassVar

from ugvbench.algos.random_policy import RandomPolicy
from ugvbench.algos.registry import AlgorithmEntry


@dataclass
class HalfRandomConfig:
    scale: float = 0.5


class HalfRandom(RandomPolicy):
    name: ClassVar[str] = "half-random"

    def act(self, obs, explore):
        return super().act(obs, explore) * self.config.scale


ENTRY = AlgorithmEntry("half-random", "a test plugin", HalfRandom, HalfRandomConfig)
'''


def _plugin(folder, entry_points: str, module: str = PLUGIN):
    """An installed package ``half_random`` (its dist-info on ``folder``) declaring
    ``entry_points``, the documented way (docs/algorithms.md, "Adding a method")."""
    folder.mkdir(exist_ok=True)
    (folder / "half_random.py").write_text(module)
    info = folder / "half_random-0.1.dist-info"
    info.mkdir(exist_ok=True)
    (info / "METADATA").write_text("Metadata-Version: 2.1\nName: half-random\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text(entry_points)
    return folder


@pytest.mark.slow
def test_a_method_outside_the_package_registers_by_its_entry_point(tmp_path, monkeypatch):
    """A package declaring the entry point: its method is registered, trains and is swept (in
    the sweep's worker processes too) and reported, and nothing in ugvbench was edited."""
    import subprocess
    import sys

    folder = _plugin(tmp_path / "site", "[ugvbench.algorithms]\nhalf-random = half_random:ENTRY\n")
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setattr(registry, "ALGORITHMS", dict(registry.ALGORITHMS))
    assert registry.load_plugins() == ["half-random"] and registry.load_plugins() == []
    assert registry.make_config("half-random", scale=0.25).scale == 0.25
    spec = tmp_path / "mine.toml"
    spec.write_text(
        'name = "mine"\nalgorithms = ["half-random", "random"]\n[[variants]]\nname = "main"\n'
        'scenario = "main"\n[scales.smoke]\nepisodes = 8\nseeds = 2\nnum_envs = 4\n'
        "eval_every = 4\neval_episodes = 2\n"
    )
    env = {**__import__("os").environ, "PYTHONPATH": str(folder)}
    cli = [sys.executable, "-c", "from ugvbench.cli import app; app()"]
    res = tmp_path / "results"
    done = subprocess.run(
        [*cli, "run", str(spec), "--scale", "smoke", "--results", str(res), "--workers", "2"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert "done: 4 completed" in done.stdout
    report = subprocess.run(
        [*cli, "report", str(spec), "--results", str(res), "--format", "png"],
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert report.returncode == 0, report.stdout + report.stderr
    md = (res / "report" / "report.md").read_text()
    assert "| half-random (reference) |" in md  # it trains nothing: a reference policy


@pytest.mark.parametrize(
    ("declared", "module", "why"),
    [
        ("maddpg = half_random:ENTRY", PLUGIN, "its entry is named 'half-random'"),
        ("half-random = half_random:HalfRandom", PLUGIN, "names the class HalfRandom, not an"),
        ("half-random = half_random:ENTRY", "raise ImportError('no torch')", "cannot be loaded"),
        (
            "half-random = half_random:ENTRY",
            PLUGIN.replace('ClassVar[str] = "half-random"', 'ClassVar[str] = "other"'),
            "its learner's name is 'other'",
        ),
    ],
)
def test_a_plugin_that_cannot_be_registered_is_named(tmp_path, monkeypatch, declared, module, why):
    folder = _plugin(tmp_path / "site", f"[ugvbench.algorithms]\n{declared}\n", module)
    monkeypatch.syspath_prepend(str(folder))
    monkeypatch.setattr(registry, "ALGORITHMS", dict(registry.ALGORITHMS))
    monkeypatch.delitem(__import__("sys").modules, "half_random", raising=False)
    with pytest.raises(registry.PluginError, match=why) as err:
        registry.load_plugins()
    assert "of group ugvbench.algorithms" in str(err.value)
