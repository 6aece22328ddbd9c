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
