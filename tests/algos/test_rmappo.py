"""RMAPPO: the stacked GRU, carried and reset states, chunks from stored states, learning."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core.rollout import Rollout
from ugvbench.algos.mappo import Minibatch, gaussian_log_prob
from ugvbench.algos.rmappo import RMAPPO, RMAPPOConfig
from ugvbench.experiment.runner import RunConfig, run

from .learning import beats_random, short_run

SPEC = EnvSpec(obs_dims=(3, 5))
B = 4


def make(**overrides) -> RMAPPO:
    return RMAPPO(SPEC, RMAPPOConfig(**overrides), seed=0)


def observations(rng: np.random.Generator, b: int = B) -> list[np.ndarray]:
    return [rng.standard_normal((b, d)).astype(np.float32) for d in SPEC.obs_dims]


def params(ps: list[torch.Tensor]) -> list[torch.Tensor]:
    return [p.detach().clone() for p in ps]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


def test_config_defaults_and_validation() -> None:
    c = RMAPPOConfig()
    assert c.data_chunk_length == 10 and c.ppo_epoch == 10 and c.layers == 2
    with pytest.raises(ValueError, match="data_chunk_length"):
        RMAPPOConfig(data_chunk_length=0)
    with pytest.raises(ValueError, match="layers"):
        RMAPPOConfig(layers=1)
    with pytest.raises(ValueError, match="clip_param"):  # MAPPO's checks still run
        RMAPPOConfig(clip_param=1.5)


def test_states_are_carried_and_reset_at_episode_starts() -> None:
    learner = make()
    obs = observations(np.random.default_rng(0))
    with pytest.raises(RuntimeError, match="begin_episodes"):
        learner.act(obs, explore=False)
    learner.begin_episodes(B, explore=False)
    first = learner.act(obs, explore=False)
    critic_state = learner.h_critic
    second = learner.act(obs, explore=False)
    assert not np.array_equal(first, second)  # the same observation, a different state
    assert learner.h_critic is critic_state  # evaluation does not run the critics
    learner.begin_episodes(B, explore=True)
    learner.act(obs, explore=True)
    assert learner.h_critic is not critic_state  # exploring runs the critics too
    learner.begin_episodes(B, explore=False)
    assert learner.h_actor is not None and not learner.h_actor.any()
    np.testing.assert_array_equal(learner.act(obs, explore=False), first)
    with pytest.raises(ValueError, match="environments"):
        learner.act(observations(np.random.default_rng(0), b=B + 1), explore=False)


def hand_built_rollout(steps: int, b: int) -> Rollout:
    """obs[t, e] = (e, t); the actor state entering step t of env e is 100 e + t + 1."""
    a = SPEC.n_agents
    t = torch.arange(steps, dtype=torch.float32).view(steps, 1).expand(steps, b)
    e = torch.arange(b, dtype=torch.float32).view(1, b).expand(steps, b)
    obs = torch.stack([e, t], dim=-1)  # (T, B, 2)
    state = (100 * e + t + 1).view(steps, 1, b, 1).expand(steps, a, b, 3)
    return Rollout(
        obs=obs,
        act=torch.zeros(steps, a, b, 2),
        logp=(100 * e + t).view(steps, 1, b).expand(steps, a, b),
        value=torch.zeros(steps, a, b),
        reward=torch.zeros(steps, b),
        done=torch.zeros(steps, b),
        next_obs=torch.zeros(b, 2),
        hidden={"actor": state, "critic": -state},
    )


def test_chunks_start_from_the_stored_states() -> None:
    learner = make()
    data = hand_built_rollout(steps=25, b=2)  # 50 steps: 5 chunks of 10
    zeros = torch.zeros(SPEC.n_agents, 25, 2)
    (mb,) = learner.minibatches(data, zeros, zeros)
    assert mb.hidden is not None and mb.episode_start is not None and mb.mask is not None
    n, length = 5, 10
    obs = mb.obs.view(length, n, 2)  # time first within a chunk
    starts = {(int(obs[0, c, 0]), int(obs[0, c, 1])): c for c in range(n)}
    # env 0 from t = 0, 10, 20 (running into env 1's t = 0..4), env 1 from t = 5 and 15
    assert sorted(starts) == [(0, 0), (0, 10), (0, 20), (1, 5), (1, 15)]
    for (env, t0), c in starts.items():
        for key, sign in (("actor", 1.0), ("critic", -1.0)):
            expected = torch.full((SPEC.n_agents, 3), sign * (100 * env + t0 + 1))
            torch.testing.assert_close(mb.hidden[key][:, c], expected)
    # the chunk from env 0, t = 20 runs into env 1's episode: the state resets at its step 5
    reset = mb.episode_start.view(length, n)
    c = starts[(0, 20)]
    assert reset[:, c].tolist() == [0.0] * 5 + [1.0] + [0.0] * 4
    assert obs[5, c].tolist() == [1.0, 0.0]
    assert reset[0, starts[(0, 0)]] == 1.0 and reset[:, starts[(1, 5)]].sum() == 0.0
    torch.testing.assert_close(mb.logp[0].view(length, n), 100 * obs[..., 0] + obs[..., 1])
    assert bool((mb.mask == 1.0).all())


def test_the_last_chunk_is_padded_and_masked() -> None:
    learner = make()
    data = hand_built_rollout(steps=25, b=1)  # 3 chunks: 10, 10, 5 real steps
    zeros = torch.zeros(SPEC.n_agents, 25, 1)
    (mb,) = learner.minibatches(data, zeros, zeros)
    mask = mb.mask.view(10, 3)
    first = mb.obs.view(10, 3, 2)[0, :, 1]
    c = int((first == 20).nonzero())
    assert mask[:, c].tolist() == [1.0] * 5 + [0.0] * 5
    assert mask.sum() == 25


def filled(learner: RMAPPO, steps: int) -> Rollout:
    """Act and observe ``steps`` (< 25, so no update runs) steps of B environments."""
    rng = np.random.default_rng(1)
    learner.begin_episodes(B, explore=True)
    for _ in range(steps):
        obs = observations(rng)
        learner.observe(
            obs, learner.act(obs, True), rng.standard_normal(B), obs, np.zeros(B, np.float32)
        )
    return learner.rollout.get()


def replay_errors(learner: RMAPPO, mb: Minibatch) -> tuple[float, float]:
    with torch.no_grad():
        mean, value = learner.evaluate(mb)
        logp = gaussian_log_prob(mb.act, mean, learner.log_std.unsqueeze(1))
    real = mb.mask > 0
    return (
        float((logp - mb.logp)[:, real].abs().max()),
        float((value - mb.value)[:, real].abs().max()),
    )


def test_chunks_replay_the_rollout_from_their_stored_states() -> None:
    learner = make()
    with torch.no_grad():  # larger action means, so that log-probs depend on the state
        learner.actor.head.weight.mul_(100.0)
    data = filled(learner, steps=24)  # 96 steps: 10 chunks, crossing episodes, last padded
    zeros = torch.zeros(SPEC.n_agents, 24, B)
    (mb,) = learner.minibatches(data, zeros, zeros)
    logp_err, value_err = replay_errors(learner, mb)
    assert logp_err < 1e-4 and value_err < 1e-5
    # the test can fail: from zero states, or without the resets, the replay is wrong
    assert mb.hidden is not None and mb.episode_start is not None
    zero_states = {k: torch.zeros_like(h) for k, h in mb.hidden.items()}
    for broken in (
        Minibatch(**{**mb.__dict__, "hidden": zero_states}),
        Minibatch(**{**mb.__dict__, "episode_start": torch.zeros_like(mb.episode_start)}),
    ):
        logp_err, value_err = replay_errors(learner, broken)
        assert logp_err > 1e-3 and value_err > 1e-3


def test_zero_advantage_update_without_entropy_leaves_the_policy_unchanged() -> None:
    learner = make(entropy_coef=0.0)
    data = filled(learner, steps=20)
    zeros = torch.zeros(SPEC.n_agents, 20, B)
    ret = torch.randn(SPEC.n_agents, 20, B)
    (mb,) = learner.minibatches(data, zeros, ret)
    actor, critic = params(learner.actor_params), params(learner.critic_params)
    learner.ppo_update(mb)
    assert same(actor, params(learner.actor_params))
    assert not same(critic, params(learner.critic_params))
    (mb,) = learner.minibatches(data, torch.ones_like(zeros), ret)
    learner.ppo_update(mb)
    assert not same(actor, params(learner.actor_params))


def test_one_update_per_batch_of_episodes() -> None:
    learner = make(ppo_epoch=2)
    rng = np.random.default_rng(0)
    learner.begin_episodes(B, explore=True)
    for t in range(SPEC.max_steps):
        obs = observations(rng)
        records = learner.observe(
            obs, learner.act(obs, True), rng.standard_normal(B), obs, np.zeros(B, np.float32)
        )
        assert records == [] and len(learner.rollout) == t + 1
    records = learner.end_episodes(B, np.zeros(B))
    assert len(records) == 2 * SPEC.n_agents
    assert records[0]["approx_kl"] == pytest.approx(0.0, abs=1e-6)  # the replay is exact
    assert len(learner.rollout) == 0


def _short_run(seed: int = 3) -> RunConfig:
    return short_run("rmappo", seed, episodes=32, ppo_epoch=3)


def test_runs_are_deterministic() -> None:
    first, second = run(_short_run()), run(_short_run())
    np.testing.assert_array_equal(first.episodes["return"], second.episodes["return"])
    np.testing.assert_array_equal(first.evals["return"], second.evals["return"])
    pd_cols = ["critic_loss", "actor_loss", "entropy", "approx_kl"]
    np.testing.assert_array_equal(first.updates[pd_cols], second.updates[pd_cols])
    assert len(first.updates) == 2 * 3  # 2 batches, 3 epochs, 1 agent
    other = run(_short_run(seed=4))
    assert not np.array_equal(first.episodes["return"], other.episodes["return"])


@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    # The default config, 800 episodes in batches of 16 (50 PPO updates of 10 epochs on chunks
    # of 10 steps). Measured (final return, random -19.7): seeds 0-5: +4.2, +8.3, +8.5, +6.3,
    # +7.4, +5.9, in about 5 s each; the margin asserted is 15 (the worst seed clears it by 9).
    beats_random("rmappo", episodes=800, num_envs=16, margin=15.0)
