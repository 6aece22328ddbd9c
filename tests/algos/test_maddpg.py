"""MADDPG: losses on hand-built batches, the paper's defaults, learning."""

import numpy as np
import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import Batch
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.algos.registry import make_learner
from ugvbench.experiment.runner import RunConfig, run

from .learning import FAST, final_eval_return, random_return

SPEC = EnvSpec(obs_dims=(5, 4))


def _batch(n=32, spec=SPEC):
    g = torch.Generator().manual_seed(0)
    return Batch(
        obs=torch.randn(n, spec.joint_obs_dim, generator=g),
        act=torch.rand(n, spec.n_agents, 2, generator=g) * 2 - 1,
        rew=torch.randn(n, generator=g),
        next_obs=torch.randn(n, spec.joint_obs_dim, generator=g),
        done=torch.zeros(n),
    )


def test_defaults_are_table_1_with_ddpgs_critic_rate():
    c = MADDPGConfig()
    assert (c.actor_lr, c.critic_lr, c.batch_size, c.gamma, c.hidden, c.layers) == (
        1e-4,
        1e-3,  # DDPG's tenfold critic rate (docs/algorithms.md, "The critic's rate")
        512,
        0.99,
        64,
        2,
    )
    assert (c.buffer_size, c.update_every, c.learning_starts) == (1_000_000, 100, 512 * 25)
    with pytest.raises(ValueError, match="batch_size"):
        MADDPGConfig(batch_size=0)
    with pytest.raises(ValueError, match="gamma"):
        MADDPGConfig(gamma=1.5)


def test_td_target_is_reward_plus_discounted_target_q():
    spec = EnvSpec(obs_dims=(5, 4))
    m = MADDPG(spec, MADDPGConfig(gamma=0.5), seed=0)
    b = _batch()
    y = m.td_target(b)
    a2 = torch.tanh(m.actor_target(m.actor_inputs(b.next_obs)))
    q2 = m.critic_target(torch.cat([b.next_obs, a2.transpose(0, 1).reshape(32, -1)], -1))
    torch.testing.assert_close(y, b.rew + 0.5 * q2.squeeze(-1))
    b.done[:] = 1.0
    torch.testing.assert_close(m.td_target(b), b.rew.expand(2, -1))


def test_actor_loss_uses_own_policy_action_and_replay_actions_of_others():
    spec = EnvSpec(obs_dims=(5, 4))
    m = MADDPG(spec, MADDPGConfig(actor_reg=0.0), seed=0)
    b = _batch()
    mu = torch.tanh(m.actor(m.actor_inputs(b.obs)))  # (A, N, 2)
    for i in range(2):
        joint = b.act.clone()
        joint[:, i] = mu[i]
        q = m.critic(torch.cat([b.obs, joint.reshape(32, -1)], -1))[i].squeeze(-1)
        assert m.actor_loss(b)[i].item() == pytest.approx(-q.mean().item(), rel=1e-5)


def test_update_changes_only_what_it_should_and_soft_updates_targets():
    spec = EnvSpec(obs_dims=(5, 4))
    m = MADDPG(spec, MADDPGConfig(tau=0.5), seed=0)
    t0 = [p.clone() for p in m.critic_target.parameters()]
    c0 = [p.clone() for p in m.critic.parameters()]
    out = m.update(_batch())
    assert out["critic_loss"].shape == (2,) and out["actor_loss"].shape == (2,)
    for t, old, new in zip(m.critic_target.parameters(), t0, m.critic.parameters(), strict=True):
        torch.testing.assert_close(t, 0.5 * old + 0.5 * new)
    assert any(not torch.equal(a, b) for a, b in zip(c0, m.critic.parameters(), strict=True))
    assert all(p.requires_grad for p in m.critic.parameters())


def test_exploration_is_seeded_and_bounded():
    spec = EnvSpec(obs_dims=(5, 4))
    obs = [np.random.default_rng(0).normal(size=(8, 5)), np.zeros((8, 4))]
    a = make_learner("maddpg", spec, seed=3).act(obs, explore=True)
    b = make_learner("maddpg", spec, seed=3).act(obs, explore=True)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (8, 2, 2) and np.abs(a).max() <= 1.0
    greedy = make_learner("maddpg", spec, seed=3).act(obs, explore=False)
    assert not np.array_equal(a, greedy)


def test_policy_weights_load_with_weights_only(tmp_path):
    m = make_learner("maddpg", EnvSpec(obs_dims=(5, 4)), seed=0)
    torch.save(m.policy_state_dict(), tmp_path / "p.pt")
    state = torch.load(tmp_path / "p.pt", weights_only=True)
    assert state["obs_dims"].tolist() == [5, 4]
    assert any(k.startswith("actor.") for k in state)


@pytest.mark.slow
def test_maddpg_beats_random_on_the_reduced_task():
    trained = final_eval_return("maddpg", episodes=400, algo_overrides=FAST)
    baseline = random_return()
    assert trained > baseline + 10.0, (trained, baseline)


@pytest.mark.slow
def test_maddpg_improves_on_the_main_scenario():
    """Main scenario, a few thousand episodes at a test-friendly cadence, three seeds: the
    training curve rises (last fifth of the episodes against the first) and the final policy
    beats random, in the median over the seeds. One seed alone is a lottery at this budget:
    measured on seeds 0, 1 and 2, the final return was -23, -30 and -52 (before the fused
    optimiser of issue 15) and -49, -14 and -21 (after), against -43 for random."""
    episodes = 1500
    firsts, lasts, finals = [], [], []
    for seed in (0, 1, 2):
        cfg = RunConfig(
            algorithm="maddpg",
            episodes=episodes,
            num_envs=32,
            seed=seed,
            eval_every=episodes,
            eval_episodes=32,
            algo_overrides={**FAST, "batch_size": 256, "update_every": 10, "learning_starts": 2000},
        )
        result = run(cfg)
        returns = result.episodes.sort_values("episode")["return"].to_numpy()
        fifth = episodes // 5
        firsts.append(returns[:fifth].mean())
        lasts.append(returns[-fifth:].mean())
        last_round = result.evals.eval_round == result.evals.eval_round.max()
        finals.append(result.evals[last_round]["return"].mean())
    rand = run(RunConfig(algorithm="random", episodes=1, eval_episodes=32)).evals["return"].mean()
    first, last, final = np.median(firsts), np.median(lasts), np.median(finals)
    assert last > first + 50.0, (firsts, lasts)
    assert final > rand + 10.0, (finals, rand)
