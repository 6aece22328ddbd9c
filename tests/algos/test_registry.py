"""The registry names all ten methods and the reference; unknown names are refused clearly."""

import pytest

from ugvbench.algos import registry
from ugvbench.algos.base import EnvSpec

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
    assert set(registry.ALGORITHMS) == PAPER_TEN | {"random", "zero", "scripted"}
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
    with pytest.raises(ValueError, match=r"unknown field\(s\) \['lr'\]"):
        registry.make_config("maddpg", lr=1e-3)
