"""The learner interface: the off-policy cadence, the stacked actor inputs, what learners
declare (hyperparameters, record columns) and the planned gradient steps."""

from types import SimpleNamespace

import numpy as np
import pytest
import torch

from ugvbench.algos import registry
from ugvbench.algos.base import RECORD_COLUMNS, CommNavLayout, EnvSpec
from ugvbench.env import scenario_config

from .learning import CadenceProbe


def _probe(update_every=100, learning_starts=12_800):
    return CadenceProbe(update_every, learning_starts)


def test_one_gradient_step_every_100_transitions_whatever_the_batch():
    for b in (1, 7, 64, 1000):
        learner, total, size = _probe(), 0, 0
        for _ in range(60_000 // b):
            size += b
            total += learner.updates_due(b, size)
        transitions = (60_000 // b) * b
        # openai/maddpg: ticks at multiples of 100 once the buffer holds 12,800 transitions
        assert total == (transitions - 12_800) // 100 + 1, (b, total)


def test_no_updates_before_learning_starts():
    learner = _probe(update_every=10, learning_starts=100)
    assert learner.updates_due(50, 50) == 0
    assert learner.updates_due(50, 100) == 1  # the tick at 100 transitions
    assert learner.updates_due(50, 150) == 5


def test_actor_inputs_gather_and_pad_each_agents_observation():
    learner = _probe()
    joint = torch.tensor([[1.0, 2.0, 3.0, 4.0, 5.0]])
    x = learner.actor_inputs(joint)
    assert x.shape == (2, 1, 3)
    torch.testing.assert_close(x[0, 0], torch.tensor([1.0, 2.0, 3.0]))
    torch.testing.assert_close(x[1, 0], torch.tensor([4.0, 5.0, 0.0]))
    np.testing.assert_array_equal(learner.joint([np.ones((2, 3)), np.zeros((2, 2))]).shape, (2, 5))


# --- the declared interface ----------------------------------------------------------------
@pytest.mark.parametrize("name", sorted(registry.ALGORITHMS))
def test_every_learner_reports_its_declared_hyperparameters(name):
    entry = registry.ALGORITHMS[name]
    # (the CommNav-only policies read it, and the reward's probes its constants)
    config = scenario_config("main", n_ugvs=1, n_targets=0, n_obstacles=0)
    layout = CommNavLayout(n_ugvs=1, n_bs=1, n_targets=0, n_obstacles=0, config=config)
    spec = EnvSpec(obs_dims=(7, 7), discrete=entry.learner.discrete_actions, layout=layout)
    learner = registry.make_learner(name, spec, seed=0)
    assert list(learner.hyperparameters()) == list(entry.learner.hyperparameter_names)
    assert all(isinstance(v, float) for v in learner.hyperparameters().values())
    assert learner.end_episodes(0, np.zeros(1)) == []  # nothing to train on yet
    assert set(entry.learner.record_columns).isdisjoint(RECORD_COLUMNS)


def test_records_average_twin_values_and_refuse_undeclared_columns():
    learner = _probe()
    learner.updates = 7
    records = learner.records(
        {"critic_loss": torch.tensor([[1.0, 3.0], [5.0, 7.0]]), "actor_loss": torch.ones(2)}
    )
    assert records == [
        {"update": 7, "agent": 0, "critic_loss": 2.0, "actor_loss": 1.0},
        {"update": 7, "agent": 1, "critic_loss": 6.0, "actor_loss": 1.0},
    ]
    with pytest.raises(ValueError, match="'entropy' is not in record_columns"):
        learner.records({"entropy": torch.ones(2)})
    with pytest.raises(ValueError, match="agents must come first"):
        learner.records({"critic_loss": torch.ones(3)})


@pytest.mark.parametrize(("update_every", "learning_starts", "b"), [(100, 12_800, 64), (7, 50, 3)])
def test_planned_updates_replay_the_cadence(update_every, learning_starts, b):
    """The closed count equals the steps updates_due gives over a run (transition replay)."""
    cadence = SimpleNamespace(
        update_every=update_every, learning_starts=learning_starts, buffer_size=10**6
    )
    episodes, steps = 2_000, 25
    learner, total = _probe(update_every, learning_starts), 0
    for first in range(0, episodes, b):
        for t in range(1, steps + 1):
            n = min(b, episodes - first)
            total += learner.updates_due(n, first * steps + t * n)
    assert CadenceProbe.planned_updates(cadence, episodes, b, steps) == total
    first_tick = -(-learning_starts // update_every)  # openai/maddpg's closed form
    assert total == (episodes * steps) // update_every - first_tick + 1


def test_planned_updates_count_no_step_when_the_replay_never_holds_learning_starts():
    small = SimpleNamespace(update_every=5, learning_starts=200, buffer_size=100)
    assert CadenceProbe.planned_updates(small, 100, 4, 25) == 0
    enough = SimpleNamespace(update_every=5, learning_starts=200, buffer_size=200)
    assert CadenceProbe.planned_updates(enough, 100, 4, 25) == 2500 // 5 - 40 + 1
