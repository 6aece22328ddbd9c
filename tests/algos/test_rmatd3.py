"""RMATD3: twin recurrent critics, the min-of-twins target over the replayed histories, masked
twin losses, learning (the smoothing and delayed updates it shares with MATD3: test_td3.py)."""

from __future__ import annotations

import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core.episode_replay import EpisodeBatch
from ugvbench.algos.rmatd3 import RMATD3, RMATD3Config
from ugvbench.experiment.runner import RunConfig

from .learning import beats_random, short_run

T = 5
SPEC = EnvSpec(obs_dims=(3, 5), max_steps=T)  # two agents with different observation sizes
N = 8
A, K, D = SPEC.n_agents, SPEC.act_dim, SPEC.joint_obs_dim


def make(**overrides) -> RMATD3:
    return RMATD3(SPEC, RMATD3Config(**overrides), seed=0)


def batch(seed: int = 0, lengths: tuple[int, ...] = (T, 3, T, T, 1, T, T, 2)) -> EpisodeBatch:
    g = torch.Generator().manual_seed(seed)
    return EpisodeBatch(
        obs=torch.randn(T, N, D, generator=g),
        act=torch.rand(T, N, A, K, generator=g) * 2 - 1,
        rew=torch.randn(T, N, generator=g),
        next_obs=torch.randn(T, N, D, generator=g),
        done=(torch.rand(T, N, generator=g) < 0.2).float(),
        mask=(torch.arange(T).unsqueeze(1) < torch.tensor(lengths)).float(),
    )


def set_constant(critic: torch.nn.Module, values: list[float]) -> None:
    """Make network k of a stacked recurrent critic output the constant values[k]."""
    with torch.no_grad():
        critic.head.weight.zero_()
        critic.head.bias.copy_(torch.tensor(values).view(-1, 1, 1))


def test_config_defaults_and_validation() -> None:
    c = RMATD3Config()
    assert (c.policy_noise, c.noise_clip, c.policy_delay) == (0.2, 0.5, 2)  # MATD3's
    assert (c.batch_size, c.buffer_size, c.learning_starts) == (16, 40_000, 12_800)  # episodes
    assert (c.actor_lr, c.gamma, c.hidden, c.layers) == (1e-4, 0.99, 64, 2)
    for field, value in [("policy_noise", -0.1), ("policy_delay", 0), ("layers", 1)]:
        with pytest.raises(ValueError, match=field):
            RMATD3Config(**{field: value})


def test_twin_recurrent_critics_are_stacked() -> None:
    learner = make()
    assert learner.critic.n == learner.critic_target.n == 2 * A
    assert learner.actor.n == A


def test_td_target_takes_the_smaller_twin() -> None:
    learner = make()
    # agent 0: Q'1 = 5, Q'2 = -2 (Q'2 smaller); agent 1: Q'1 = -3, Q'2 = 7 (Q'1 smaller)
    set_constant(learner.critic_target, [5.0, -3.0, -2.0, 7.0])
    b = batch()
    y = learner.td_target(b)
    assert y.shape == (A, T, N)
    bootstrap = 0.99 * (1.0 - b.done)
    torch.testing.assert_close(y[0], b.rew + bootstrap * -2.0)
    torch.testing.assert_close(y[1], b.rew + bootstrap * -3.0)


def test_critic_loss_is_per_critic_masked_and_records_average_the_twins() -> None:
    learner = make()
    set_constant(learner.critic_target, [0.0] * 4)  # y = r
    set_constant(learner.critic, [1.0, 2.0, 3.0, 4.0])  # Q1 = (1, 2), Q2 = (3, 4)
    b = batch()
    loss = learner.critic_loss(b, learner.td_target(b))
    valid = b.mask.bool()

    def mse(q: float) -> float:
        return (q - b.rew[valid]).pow(2).mean().item()  # over the valid steps only

    expected = torch.tensor([[mse(1.0), mse(3.0)], [mse(2.0), mse(4.0)]])  # [agent, twin]
    torch.testing.assert_close(loss, expected)
    records = learner.records(learner.update(b))
    assert [r["agent"] for r in records] == [0, 1]
    for r, e in zip(records, expected.mean(dim=1).tolist(), strict=True):
        assert r["critic_loss"] == pytest.approx(e, rel=1e-6)


def test_actor_maximises_the_first_critic() -> None:
    learner = make(actor_reg=0.0)
    set_constant(learner.critic, [1.5, -2.5, 100.0, -100.0])  # Q1 = (1.5, -2.5)
    torch.testing.assert_close(learner.actor_loss(batch()), torch.tensor([-1.5, 2.5]))


def _short_run(seed: int = 3) -> RunConfig:
    return short_run("rmatd3", seed, batch_size=4, update_every=8, learning_starts=200)


@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    # R-MADDPG's test settings (8 episodes per minibatch, a critic step every 6 transitions,
    # learning from 500 transitions, lrs 1e-3) with 400 episodes, as the actors step half as
    # often. Measured (final return, random -19.7): seeds 0-3 -1.6, -0.5, -2.4, -7.3 (300
    # episodes: -8.5, -0.4, -15.0, -6.2); 20-27 s on a loaded machine.
    overrides = {
        "batch_size": 8,
        "update_every": 6,
        "learning_starts": 500,
        "actor_lr": 1e-3,
        "critic_lr": 1e-3,
    }
    beats_random("rmatd3", episodes=400, algo_overrides=overrides)
