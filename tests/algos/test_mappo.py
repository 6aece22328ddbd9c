"""MAPPO: the bootstrap at the episode end, the PPO losses, the rollout schedule, determinism,
learning (GAE and the value normaliser: tests/algos/core/)."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core.rollout import Rollout, RolloutBuffer
from ugvbench.algos.mappo import (
    MAPPO,
    MAPPOConfig,
    Minibatch,
    clipped_surrogate,
    gaussian_log_prob,
)
from ugvbench.experiment.runner import RunConfig, run

from .learning import beats_random, short_run

SPEC = EnvSpec(obs_dims=(3, 5))  # two agents with different observation sizes
B = 8


def make(**overrides) -> MAPPO:
    return MAPPO(SPEC, MAPPOConfig(**overrides), seed=0)


def observations(rng: np.random.Generator, b: int = B) -> list[np.ndarray]:
    return [rng.standard_normal((b, d)).astype(np.float32) for d in SPEC.obs_dims]


def params(module: torch.nn.Module | list[torch.Tensor]) -> list[torch.Tensor]:
    ps = module.parameters() if isinstance(module, torch.nn.Module) else module
    return [p.detach().clone() for p in ps]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


# --- config -------------------------------------------------------------------------------
def test_config_defaults_and_validation() -> None:
    c = MAPPOConfig()
    assert (c.actor_lr, c.critic_lr, c.ppo_epoch, c.num_mini_batch) == (7e-4, 7e-4, 10, 1)
    assert (c.clip_param, c.entropy_coef, c.huber_delta, c.max_grad_norm) == (0.2, 0.01, 10, 10)
    assert (c.gamma, c.gae_lambda, c.value_norm_beta) == (0.99, 0.95, 0.99999)
    for field, value in [
        ("ppo_epoch", 0),
        ("num_mini_batch", 1.5),
        ("actor_lr", 0.0),
        ("gae_lambda", 1.5),
        ("clip_param", 0.0),
        ("entropy_coef", -0.1),
        ("huber_delta", 0.0),
        ("value_norm_beta", 1.0),
    ]:
        with pytest.raises(ValueError, match=field):
            MAPPOConfig(**{field: value})


def test_discrete_actions_are_refused() -> None:
    with pytest.raises(ValueError, match="continuous"):
        MAPPO(EnvSpec(obs_dims=(3,), discrete=True), MAPPOConfig(), seed=0)


# --- GAE ----------------------------------------------------------------------------------
def test_learner_bootstraps_the_episode_end_with_the_last_next_observation() -> None:
    learner = make()
    last = learner.critic.net[-1]
    with torch.no_grad():  # V = 2 everywhere, in normalised units
        last.weight.zero_()
        last.bias.fill_(2.0)
    buffer = RolloutBuffer()
    a = SPEC.n_agents
    for t in range(2):
        buffer.add(
            obs=torch.zeros(B, SPEC.joint_obs_dim),
            act=torch.zeros(a, B, 2),
            logp=torch.zeros(a, B),
            value=torch.full((a, B), 2.0),
            reward=torch.full((B,), float(t + 1)),  # r = 1, 2
            done=torch.zeros(B),  # the truncation is not a termination
            next_obs=torch.zeros(B, SPEC.joint_obs_dim),
        )
    adv, ret = learner.advantages_and_returns(buffer.get())
    v = learner.value_norm.denormalize(torch.full((a, 1), 2.0))[:, 0]  # 0.2: no statistics yet
    torch.testing.assert_close(v, torch.full((a,), 0.2))
    g, lam = 0.99, 0.95
    d1 = 2.0 + g * v - v  # bootstrapped by V(x_T), not 2.0 - v
    d0 = 1.0 + g * v - v
    torch.testing.assert_close(adv[:, 1, 0], d1)
    torch.testing.assert_close(adv[:, 0, 0], d0 + g * lam * d1)
    torch.testing.assert_close(ret, adv + v.view(-1, 1, 1))


# --- value normaliser ---------------------------------------------------------------------
# --- losses -------------------------------------------------------------------------------
def test_clipped_surrogate_gradient_vanishes_outside_the_clip_range() -> None:
    old = torch.zeros(6)
    ratio = torch.tensor([1.3, 0.7, 0.7, 1.3, 1.1, 0.9])
    adv = torch.tensor([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
    logp = ratio.log().requires_grad_(True)
    clipped_surrogate((logp - old).exp(), adv, 0.2).sum().backward()
    grad = logp.grad
    assert grad is not None
    # clipped direction (A > 0 and rho > 1.2, A < 0 and rho < 0.8): no gradient
    assert grad[0] == 0.0 and grad[1] == 0.0
    # the other direction and inside the range: -A rho
    torch.testing.assert_close(grad[2:], -adv[2:] * ratio[2:])


def test_value_loss_takes_the_larger_of_clipped_and_unclipped_huber() -> None:
    learner = make()
    old, target = torch.zeros(1, 3), torch.tensor([[1.0, -1.0, 20.0]])
    value = torch.tensor([[0.5, 0.1, 0.0]])
    loss = learner.value_loss(value, old, target)
    # 0: clipped value 0.2 is further from 1 than 0.5: 0.5 * 0.8^2;  1: |0.1| < 0.2: unclipped
    # 2: error 20 > delta 10: 10 (20 - 5) = 150
    torch.testing.assert_close(loss, torch.tensor([[0.32, 0.605, 150.0]]))
    unclipped = make(clip_value_loss=False).value_loss(value, old, target)
    torch.testing.assert_close(unclipped, torch.tensor([[0.125, 0.605, 150.0]]))


def fixed_batch(learner: MAPPO, adv: torch.Tensor | None = None) -> Minibatch:
    g = torch.Generator().manual_seed(1)
    a, n = SPEC.n_agents, 64
    obs = torch.randn(n, SPEC.joint_obs_dim, generator=g)
    with torch.no_grad():
        mean, value = learner.evaluate(Minibatch(obs, *[torch.zeros(0)] * 5))
    act = mean + torch.randn(mean.shape, generator=g)
    return Minibatch(
        obs=obs,
        act=act,
        logp=gaussian_log_prob(act, mean, learner.log_std.detach().unsqueeze(1)) - 0.1,
        value=value,
        ret=torch.randn(a, n, generator=g) * 3,
        adv=torch.zeros(a, n) if adv is None else adv,
    )


def test_zero_advantage_update_without_entropy_leaves_the_policy_unchanged() -> None:
    learner = make(entropy_coef=0.0)
    mb = fixed_batch(learner)
    actor, critic = params(learner.actor_params), params(learner.critic)
    for _ in range(3):
        out = learner.ppo_update(mb)
    assert same(actor, params(learner.actor_params))
    assert not same(critic, params(learner.critic))  # the critic still learned
    assert torch.equal(out["actor_loss"], torch.zeros(SPEC.n_agents))
    # the test can fail: an advantage signal, or the entropy bonus, moves the policy
    moved = make(entropy_coef=0.0)
    moved.ppo_update(fixed_batch(moved, adv=torch.ones(SPEC.n_agents, 64)))
    assert not same(actor, params(moved.actor_params))
    bonus = make(entropy_coef=0.01)
    bonus.ppo_update(fixed_batch(bonus))
    assert not torch.equal(bonus.log_std.detach(), actor[-1])


def test_update_reports_kl_and_entropy() -> None:
    learner = make()
    out = learner.ppo_update(fixed_batch(learner))
    assert set(out) == {"critic_loss", "actor_loss", "entropy", "approx_kl"}
    for v in out.values():
        assert v.shape == (SPEC.n_agents,)
    # stored log-probs 0.1 below the current ones: rho = e^0.1 everywhere
    torch.testing.assert_close(out["approx_kl"], torch.full((2,), math.exp(0.1) - 1.1))
    torch.testing.assert_close(out["entropy"], torch.full((2,), 1.0 + math.log(2 * math.pi)))


# --- acting and the rollout schedule --------------------------------------------------------
def test_act_samples_and_records_the_unclipped_log_prob() -> None:
    learner = make(init_log_std=1.0)  # sigma = e: many samples leave [-1, 1]
    obs = observations(np.random.default_rng(0))
    actions = learner.act(obs, explore=True)
    u, logp, value, _ = learner._pending
    assert actions.shape == (B, SPEC.n_agents, 2)
    assert np.abs(actions).max() <= 1.0 and u.abs().max() > 1.0
    np.testing.assert_array_equal(actions, u.clamp(-1, 1).transpose(0, 1).numpy())
    x = torch.from_numpy(learner.joint(obs))
    mean = learner.actor(learner.actor_inputs(x))
    normal = torch.distributions.Normal(mean, torch.e)
    torch.testing.assert_close(logp, normal.log_prob(u).sum(-1))
    torch.testing.assert_close(value, learner.critic(x).squeeze(-1))
    # deterministic: the clipped mean, nothing recorded
    learner._pending = None
    greedy = learner.act(obs, explore=False)
    np.testing.assert_array_equal(greedy, mean.clamp(-1, 1).transpose(0, 1).detach().numpy())
    assert learner._pending is None


def test_initial_action_means_are_small() -> None:
    learner = make()
    greedy = learner.act(observations(np.random.default_rng(0)), explore=False)
    assert np.abs(greedy).max() < 0.05  # the reference's gain 0.01 on the mean layer


def test_one_ppo_update_per_batch_of_episodes() -> None:
    learner = make(ppo_epoch=3, num_mini_batch=2)
    spec_steps = SPEC.max_steps
    rng = np.random.default_rng(0)
    learner.begin_episodes(B, explore=True)
    obs = observations(rng)
    before = params(learner.actor_params)
    for t in range(spec_steps):
        records = learner.observe(
            obs, learner.act(obs, True), rng.standard_normal(B), obs, np.zeros(B, np.float32)
        )
        assert records == [] and same(before, params(learner.actor_params))
        assert len(learner.rollout) == t + 1
    records = learner.end_episodes(B, np.zeros(B))  # the batch of episodes ends: train
    assert not same(before, params(learner.actor_params))
    assert len(records) == 3 * 2 * SPEC.n_agents  # one per epoch, minibatch and agent
    assert [r["update"] for r in records] == [u for u in range(1, 7) for _ in range(2)]
    assert [r["agent"] for r in records[:2]] == [0, 1]
    assert set(records[0]) == {"update", "agent", "critic_loss", "actor_loss", "entropy",
                               "approx_kl"}  # fmt: skip
    assert len(learner.rollout) == 0 and learner.transitions == spec_steps * B
    # the first step sees the rollout policy itself: rho = 1, no KL
    assert records[0]["approx_kl"] == pytest.approx(0.0, abs=1e-6)
    assert records[-1]["approx_kl"] > 0.0


def test_minibatches_split_every_sample_once() -> None:
    learner = make(num_mini_batch=3)
    t, a = 5, SPEC.n_agents
    data = Rollout(
        obs=torch.arange(t * B, dtype=torch.float32).view(t, B, 1).expand(-1, -1, 8),
        act=torch.zeros(t, a, B, 2),
        logp=torch.arange(t * B, dtype=torch.float32).view(t, 1, B).expand(-1, a, -1),
        value=torch.zeros(t, a, B),
        reward=torch.zeros(t, B),
        done=torch.zeros(t, B),
        next_obs=torch.zeros(B, 8),
    )
    zeros = torch.zeros(a, t, B)
    batches = list(learner.minibatches(data, zeros, zeros))
    assert len(batches) == 3
    seen = torch.cat([mb.obs[:, 0] for mb in batches])
    assert sorted(seen.tolist()) == list(range(t * B))
    for mb in batches:  # each sample's fields stay together
        torch.testing.assert_close(mb.logp[0], mb.obs[:, 0])


def test_observe_needs_a_preceding_exploring_act() -> None:
    learner = make()
    obs = observations(np.random.default_rng(0))
    learner.act(obs, explore=False)
    with pytest.raises(RuntimeError, match="act"):
        learner.observe(obs, np.zeros((B, 2, 2)), np.zeros(B), obs, np.zeros(B))


# --- runs ---------------------------------------------------------------------------------
def _short_run(seed: int = 3) -> RunConfig:
    return short_run("mappo", seed, ppo_epoch=4)


def test_runs_are_deterministic_and_log_one_row_per_step_and_agent() -> None:
    first, second = run(_short_run()), run(_short_run())
    np.testing.assert_array_equal(first.episodes["return"], second.episodes["return"])
    np.testing.assert_array_equal(first.evals["return"], second.evals["return"])
    updates = first.updates
    assert len(updates) == 3 * 4 * 1  # 3 batches of 16 episodes, 4 epochs, 1 agent
    assert updates["transitions"].tolist() == [16 * 25 * (1 + i // 4) for i in range(12)]
    assert updates[["critic_loss", "actor_loss", "entropy", "approx_kl"]].notna().all().all()
    other = run(_short_run(seed=4))
    assert not np.array_equal(first.episodes["return"], other.episodes["return"])


@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    # The default (reference) config, 800 episodes in batches of 16 (50 PPO updates of 10
    # epochs). Measured (final return, random -19.7): seeds 0-5: +8.6, +5.2, +6.9, +9.8, +10.0,
    # +8.8, in about 2-5 s each; the margin asserted is 15 (the worst seed clears it by 10).
    beats_random("mappo", episodes=800, num_envs=16, margin=15.0)


# --- discrete actions ---------------------------------------------------------------------
DISCRETE = EnvSpec(obs_dims=(3, 5), discrete=True, n_actions=5)


def test_discrete_policy_samples_moves_and_their_log_probs() -> None:
    learner = MAPPO(DISCRETE, MAPPOConfig(discrete_actions=True), seed=0)
    assert MAPPO.uses_discrete_actions(learner.config) and not MAPPO.uses_discrete_actions(
        make().config
    )
    assert learner.actor_params == list(learner.actor.parameters())  # no log-std to learn
    rng = np.random.default_rng(0)
    obs = observations(rng, 400)
    moves = learner.act(obs, explore=True)
    assert (
        moves.shape == (400, 2) and moves.dtype == np.int64 and set(moves.ravel()) <= set(range(5))
    )
    assert len(set(moves[:, 0])) == 5  # near-uniform initial logits: every move is drawn
    u, logp, _, _ = learner._pending
    logits = learner.actor(learner.actor_inputs(torch.from_numpy(learner.joint(obs))))
    expected = logits.log_softmax(-1).gather(-1, u.long()).squeeze(-1)
    torch.testing.assert_close(logp, expected)
    greedy = learner.act(obs, explore=False)
    np.testing.assert_array_equal(greedy, logits.argmax(-1).T.numpy())
    flat = torch.zeros(2, 3, 5)  # uniform logits: the entropy is log 5
    torch.testing.assert_close(learner.entropy(flat, None), torch.full((2,), math.log(5)))
    with pytest.raises(ValueError, match="needs discrete actions"):
        MAPPO(SPEC, MAPPOConfig(discrete_actions=True), seed=0)


def test_discrete_ppo_update_trains_the_logits() -> None:
    learner = MAPPO(DISCRETE, MAPPOConfig(discrete_actions=True, ppo_epoch=2), seed=0)
    rng = np.random.default_rng(1)
    learner.begin_episodes(B, explore=True)
    before = params(learner.actor)
    for _ in range(DISCRETE.max_steps):
        obs = observations(rng)
        learner.observe(obs, learner.act(obs, True), rng.standard_normal(B), obs, np.zeros(B))
    records = learner.end_episodes(B, np.zeros(B))
    assert len(records) == 2 * DISCRETE.n_agents and not same(before, params(learner.actor))
    assert records[0]["approx_kl"] == pytest.approx(0.0, abs=1e-6)  # the rollout's own policy
    assert 0 < records[0]["entropy"] <= math.log(5) + 1e-6
    assert "log_std" not in learner.policy_state_dict()


@pytest.mark.slow
def test_learns_the_reduced_task_with_discrete_moves() -> None:
    # As the continuous test, over the 5 moves. Measured (final return, random -19.7): seeds
    # 0, 1: +10.2, +7.8, in 3-6 s.
    beats_random(
        "mappo", episodes=800, num_envs=16, algo_overrides={"discrete_actions": True}, margin=15.0
    )
