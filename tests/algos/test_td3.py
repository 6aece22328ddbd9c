"""TD3's pieces (ugvbench.algos.td3), checked once for every method that takes them: target
policy smoothing, smoothed target actions, delayed actor and target updates, and the update
records that mark the actor steps."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import torch

from ugvbench.experiment.runner import RunConfig, run

from . import test_matd3, test_rmatd3

#: method -> (its test module's learner maker, minibatch maker, short run).
METHODS: dict[str, tuple[Callable[..., Any], Callable[[int], Any], Callable[[], RunConfig]]] = {
    "matd3": (test_matd3.make, test_matd3.batch, test_matd3._short_run),
    "rmatd3": (test_rmatd3.make, test_rmatd3.batch, test_rmatd3._short_run),
}
pytestmark = pytest.mark.parametrize("method", sorted(METHODS))


def params(module: torch.nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_smoothing_noise_is_clipped_and_the_action_stays_in_the_box(method: str) -> None:
    make, _, _ = METHODS[method]
    learner = make(policy_noise=1e3, noise_clip=0.3)
    action = torch.zeros(2, 5, 2000, 2)
    perturbation = learner.smooth(action) - action
    assert perturbation.abs().max() <= 0.3 + 1e-6
    assert (perturbation.abs() > 0.3 - 1e-6).float().mean() > 0.99  # the noise did saturate
    smoothed = learner.smooth(torch.full((2, 5, 2000, 2), 0.9))
    assert smoothed.max() == 1.0 and smoothed.min() >= 0.6 - 1e-6


def test_smoothing_noise_has_the_configured_scale(method: str) -> None:
    make, _, _ = METHODS[method]
    std = make().smooth(torch.zeros(2, 50_000, 2)).std().item()
    # N(0, 0.2^2) clipped at +-0.5 (2.5 sigma) has std ~0.197
    assert 0.19 < std < 0.205


def test_td_target_uses_smoothed_actions(method: str) -> None:
    make, batch, _ = METHODS[method]
    b = batch(0)
    noiseless = make(policy_noise=0.0)
    torch.testing.assert_close(noiseless.td_target(b), noiseless.td_target(b))
    noisy = make()
    assert not torch.equal(noisy.td_target(b), noisy.td_target(b))


def test_actor_and_targets_update_only_every_second_step(method: str) -> None:
    make, batch, _ = METHODS[method]
    learner = make()
    for step in range(1, 7):
        actor, critic = params(learner.actor), params(learner.critic)
        targets = params(learner.actor_target) + params(learner.critic_target)
        out = learner.update(batch(step))
        delayed = step % 2 == 0
        assert not same(critic, params(learner.critic))  # critics: every step
        assert same(actor, params(learner.actor)) != delayed
        after = params(learner.actor_target) + params(learner.critic_target)
        assert same(targets, after) != delayed
        assert bool(torch.isnan(out["actor_loss"]).all()) != delayed
        assert bool(torch.isfinite(out["actor_loss"]).all()) == delayed


def test_runs_are_deterministic_and_records_mark_actor_steps(method: str) -> None:
    _, _, short_run = METHODS[method]
    first, second = run(short_run()), run(short_run())
    np.testing.assert_array_equal(first.episodes["return"], second.episodes["return"])
    np.testing.assert_array_equal(first.evals["return"], second.evals["return"])
    updates = first.updates
    assert len(updates) > 0
    has_actor_step = updates["update"] % 2 == 0
    assert updates.loc[has_actor_step, "actor_loss"].notna().all()
    assert updates.loc[~has_actor_step, "actor_loss"].isna().all()
    assert updates["critic_loss"].notna().all()
    other = run(dataclasses.replace(short_run(), seed=4))  # the check above can fail
    assert not np.array_equal(first.episodes["return"], other.episodes["return"])
