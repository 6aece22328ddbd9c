"""MATD3: twin critics, the min-of-twins target, the actor on the first critic, learning (the
smoothing and delayed updates it shares with RMATD3: test_td3.py)."""

from __future__ import annotations

import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import Batch
from ugvbench.algos.matd3 import MATD3, MATD3Config
from ugvbench.experiment.runner import RunConfig

from .learning import FAST, beats_random, random_batch, set_constant, short_run

SPEC = EnvSpec(obs_dims=(3, 5))  # two agents with different observation sizes
N = 64


def make(**overrides) -> MATD3:
    return MATD3(SPEC, MATD3Config(**overrides), seed=0)


def batch(seed: int = 0) -> Batch:
    return random_batch(SPEC, N, seed, done_rate=0.3)


def test_config_defaults_and_validation() -> None:
    c = MATD3Config()
    assert (c.policy_noise, c.noise_clip, c.policy_delay) == (0.2, 0.5, 2)
    assert (c.actor_lr, c.batch_size, c.gamma) == (1e-4, 512, 0.99)  # MADDPG's Table 1
    for field, value in [("policy_noise", -0.1), ("noise_clip", -1.0), ("policy_delay", 0)]:
        with pytest.raises(ValueError, match=field):
            MATD3Config(**{field: value})
    with pytest.raises(ValueError, match="policy_delay"):
        MATD3Config(policy_delay=1.5)
    with pytest.raises(ValueError, match="batch_size"):  # the parent's checks still run
        MATD3Config(batch_size=0)


def test_twin_critics_are_stacked() -> None:
    learner = make()
    assert learner.critic.n == learner.critic_target.n == 2 * SPEC.n_agents


def test_td_target_takes_the_smaller_twin() -> None:
    learner = make()
    # agent 0: Q'1 = 5, Q'2 = -2 (Q'2 smaller); agent 1: Q'1 = -3, Q'2 = 7 (Q'1 smaller)
    set_constant(learner.critic_target, [5.0, -3.0, -2.0, 7.0])
    b = batch()
    y = learner.td_target(b)
    assert y.shape == (SPEC.n_agents, N)
    bootstrap = 0.99 * (1.0 - b.done)
    torch.testing.assert_close(y[0], b.rew + bootstrap * -2.0)
    torch.testing.assert_close(y[1], b.rew + bootstrap * -3.0)


def test_critic_loss_is_per_critic_and_records_average_the_twins() -> None:
    learner = make()
    set_constant(learner.critic_target, [0.0, 0.0, 0.0, 0.0])  # y = r
    set_constant(learner.critic, [1.0, 2.0, 3.0, 4.0])  # Q1 = (1, 2), Q2 = (3, 4)
    b = batch()
    loss = learner.critic_loss(b, learner.td_target(b))

    def mse(q: float) -> float:
        return (q - b.rew).pow(2).mean().item()

    expected = torch.tensor([[mse(1.0), mse(3.0)], [mse(2.0), mse(4.0)]])  # [agent, twin]
    torch.testing.assert_close(loss, expected)
    records = learner.records(learner.update(b))
    assert [r["agent"] for r in records] == [0, 1]
    for r, e in zip(records, expected.mean(dim=1).tolist(), strict=True):
        assert r["critic_loss"] == pytest.approx(e, rel=1e-6)


def test_actor_maximises_the_first_critic() -> None:
    learner = make()
    set_constant(learner.critic, [1.5, -2.5, 100.0, -100.0])  # Q1 = (1.5, -2.5)
    x = torch.randn(SPEC.n_agents, N, learner.critic.net[0].weight.shape[1])
    q = learner.q_for_actor(x)
    assert q.shape == (SPEC.n_agents, N)
    torch.testing.assert_close(q, torch.tensor([[1.5], [-2.5]]).expand(-1, N))


def test_smoothing_noise_has_the_configured_scale() -> None:
    std = make().smooth(torch.zeros(2, 50_000, 2)).std().item()
    # N(0, 0.2^2) clipped at +-0.5 (2.5 sigma) has std ~0.197
    assert 0.19 < std < 0.205


def _short_run() -> RunConfig:
    return short_run("matd3", **{**FAST, "batch_size": 32, "learning_starts": 200})


@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    # FAST with update_every 2, so that with policy_delay 2 the actors take as many steps as
    # MADDPG's at update_every 4, and 600 episodes. Measured (final return, random -19.7):
    # seed 0 +11.1, seeds 1, 2, 3, 5: +6.2, +2.5, -1.3, +5.7; about 17 s. With FAST as is and
    # 400 episodes MATD3 reached only -2.5 to -11.7 over seeds 0-3.
    beats_random("matd3", episodes=600, algo_overrides={**FAST, "update_every": 2})
