"""R-MADDPG: carried hidden states, masked BPTT losses against marlbenchmark's step-by-step
formulation, cadence, determinism, learning (the GRU and the episode replay: tests/algos/core/)."""

from __future__ import annotations

import io
import math

import numpy as np
import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import masked_mean
from ugvbench.algos.core.episode_replay import EpisodeBatch
from ugvbench.algos.r_maddpg import RMADDPG, RMADDPGConfig
from ugvbench.experiment.runner import RunConfig, run

from .learning import beats_random, short_run

T = 5  # episode length of the hand-built tests
SPEC = EnvSpec(obs_dims=(3, 5), max_steps=T)  # two agents with different observation sizes
N = 6  # episodes per hand-built batch
A, K, D = SPEC.n_agents, SPEC.act_dim, SPEC.joint_obs_dim


def make(**overrides) -> RMADDPG:
    return RMADDPG(SPEC, RMADDPGConfig(**overrides), seed=0)


def episodes(seed: int = 0, lengths: tuple[int, ...] = (T, T, 3, T, 1, T)) -> EpisodeBatch:
    """Random episodes, time first; episode n has ``lengths[n]`` valid steps."""
    g = torch.Generator().manual_seed(seed)
    mask = (torch.arange(T).unsqueeze(1) < torch.tensor(lengths)).float()  # (T, N)
    return EpisodeBatch(
        obs=torch.randn(T, N, D, generator=g),
        act=torch.rand(T, N, A, K, generator=g) * 2 - 1,
        rew=torch.randn(T, N, generator=g),
        next_obs=torch.randn(T, N, D, generator=g),
        done=torch.zeros(T, N),
        mask=mask,
    )


def past_the_mask_changed(b: EpisodeBatch, seed: int = 99) -> EpisodeBatch:
    """The same episodes with every step past the mask overwritten by other values."""
    g = torch.Generator().manual_seed(seed)
    out = {}
    for name in ("obs", "act", "rew", "next_obs", "done"):
        x = getattr(b, name)
        noise = torch.randn(x.shape, generator=g) * 5.0
        invalid = (b.mask == 0).view(T, N, *([1] * (x.dim() - 2)))
        out[name] = torch.where(invalid, noise, x)
    return EpisodeBatch(**out, mask=b.mask)


# --- config -----------------------------------------------------------------------------------
def test_config_defaults_and_validation() -> None:
    c = RMADDPGConfig()
    assert (c.actor_lr, c.critic_lr, c.gamma, c.hidden, c.layers) == (1e-4, 1e-3, 0.99, 64, 2)
    assert c.batch_size == 16  # episodes (400 transitions)
    assert c.buffer_size == 40_000  # episodes: 1e6 transitions / 25 steps
    assert (c.update_every, c.learning_starts) == (100, 512 * 25)  # transitions, as MADDPG
    for field, value in [("layers", 1), ("learning_starts", 0), ("batch_size", 0)]:
        with pytest.raises(ValueError, match=field):
            RMADDPGConfig(**{field: value})


# --- the episode replay -----------------------------------------------------------------------
# --- acting -----------------------------------------------------------------------------------
def test_hidden_state_is_carried_within_and_zeroed_between_episodes() -> None:
    m = make()
    obs = [np.ones((4, 3), dtype=np.float32), np.full((4, 5), 0.5, dtype=np.float32)]
    m.begin_episodes(4, explore=False)
    assert m.hidden is not None and not m.hidden.any()
    first = m.act(obs, explore=False)
    second = m.act(obs, explore=False)
    assert first.shape == (4, A, K)
    assert not np.allclose(first, second)  # same observation, changed hidden state
    m.begin_episodes(4, explore=False)
    np.testing.assert_array_equal(m.act(obs, explore=False), first)
    # acting step by step is the training-time sequence pass of the same actors
    seq = torch.randn(T, 4, D)
    m.begin_episodes(4, explore=False)
    stepped = [m.act([seq[t, :, :3].numpy(), seq[t, :, 3:].numpy()], False) for t in range(T)]
    mu = m.policy(seq)[0].detach().permute(1, 2, 0, 3)  # (T, N, A, K)
    np.testing.assert_allclose(np.stack(stepped), mu.numpy(), atol=1e-6)


def test_exploration_adds_noise_and_stays_in_the_box() -> None:
    m = make(noise_std=0.5)
    obs = [np.zeros((256, 3), dtype=np.float32), np.zeros((256, 5), dtype=np.float32)]
    m.begin_episodes(256, explore=True)
    greedy = m.act(obs, explore=False)
    m.begin_episodes(256, explore=True)
    noisy = m.act(obs, explore=True)
    assert np.abs(noisy).max() <= 1.0
    assert 0.3 < np.std(noisy - greedy) < 0.6


# --- losses -------------------------------------------------------------------------------------
def reference_td_target(m: RMADDPG, b: EpisodeBatch) -> torch.Tensor:
    """marlbenchmark's loop: step the target critic through the replayed sequence and, from
    its state after step t, evaluate the next observation with the target actors' action."""
    with torch.no_grad():
        obs_seq = torch.cat([b.obs[:1], b.next_obs])
        h = torch.zeros(A, N, m.config.hidden)
        acts = []
        for t in range(T + 1):
            pre, h = m.actor_target.step(m.actor_inputs(obs_seq[t]), h)
            acts.append(torch.tanh(pre).transpose(0, 1).reshape(N, -1))
        hc = torch.zeros(m.n_critics, N, m.config.hidden)
        ys = []
        for t in range(T):
            _, hc = m.critic_target.step(torch.cat([b.obs[t], b.act[t].flatten(1)], -1), hc)
            q, _ = m.critic_target.step(torch.cat([b.next_obs[t], acts[t + 1]], -1), hc)
            ys.append(b.rew[t] + m.config.gamma * (1 - b.done[t]) * q.squeeze(-1))
        return torch.stack(ys, dim=1)


def test_td_target_follows_the_replayed_history() -> None:
    m = make(gamma=0.9)
    b = episodes()
    y = m.td_target(b)
    assert y.shape == (A, T, N)
    valid = b.mask.bool()
    torch.testing.assert_close(y[:, valid], reference_td_target(m, b)[:, valid])
    b.done[:] = 1.0  # terminated steps do not bootstrap
    torch.testing.assert_close(m.td_target(b), b.rew.expand(A, -1, -1))


def test_critic_loss_is_the_mean_over_valid_steps_of_each_episode_on_its_own() -> None:
    m = make()
    b = episodes()
    y = torch.randn(A, T, N)
    loss = m.critic_loss(b, y)
    total, count = torch.zeros(A), 0
    for n, length in enumerate(b.mask.sum(0).int().tolist()):  # each episode, truncated
        x = torch.cat([b.obs[:length, n], b.act[:length, n].flatten(1)], -1)
        q = m.critic(x.unsqueeze(1))[0].squeeze(-1)[..., 0]  # (A, length)
        total += (q - y[:, :length, n]).pow(2).sum(-1)
        count += length
    torch.testing.assert_close(loss, total / count)


def test_losses_ignore_the_steps_past_the_mask() -> None:
    m = make()
    b = episodes()
    changed = past_the_mask_changed(b)
    y, y_changed = m.td_target(b), m.td_target(changed)
    valid = b.mask.bool()
    torch.testing.assert_close(y[:, valid], y_changed[:, valid])
    torch.testing.assert_close(m.critic_loss(b, y), m.critic_loss(changed, y_changed))
    torch.testing.assert_close(m.actor_loss(b), m.actor_loss(changed))
    # and the gradients are the same
    grads = []
    for batch in (b, changed):
        m.critic.zero_grad()
        m.critic_loss(batch, m.td_target(batch)).sum().backward()
        grads.append([p.grad.clone() for p in m.critic.parameters()])
    for g0, g1 in zip(*grads, strict=True):
        torch.testing.assert_close(g0, g1)
    # the check can fail: a change inside the mask does change the losses
    inside = episodes()
    inside.rew[0, 0] += 1.0
    inside.obs[1, 0] += 1.0
    assert not torch.allclose(m.critic_loss(inside, m.td_target(inside)), m.critic_loss(b, y))
    assert not torch.allclose(m.actor_loss(inside), m.actor_loss(b))


def test_actor_loss_replaces_only_the_own_action_at_each_step() -> None:
    m = make(actor_reg=0.0)
    b = episodes(lengths=(T,) * N)
    base = m.actor_loss(b)
    # agent 0's replayed action at the last step: not an input of its own loss (replaced by
    # its policy's, and no later step's history sees it), but an input of agent 1's critic
    last = episodes(lengths=(T,) * N)
    last.act[-1, :, 0] = torch.rand(N, K) * 2 - 1
    changed = m.actor_loss(last)
    torch.testing.assert_close(changed[0], base[0])
    assert not torch.isclose(changed[1], base[1])
    # at an earlier step it enters agent 0's loss through the critic's replayed history
    early = episodes(lengths=(T,) * N)
    early.act[0, :, 0] = torch.rand(N, K) * 2 - 1
    assert not torch.isclose(m.actor_loss(early)[0], base[0])


def test_actor_loss_matches_a_step_by_step_evaluation() -> None:
    m = make(actor_reg=0.0)
    b = episodes()
    mu, _ = m.policy(b.obs)  # (A, T, N, K)
    with torch.no_grad():
        expected = torch.zeros(A)
        for i in range(A):
            h = torch.zeros(m.n_critics, N, m.config.hidden)
            qs = []
            for t in range(T):
                joint = b.act[t].clone()
                joint[:, i] = mu[i, t]
                q, _ = m.critic.step(torch.cat([b.obs[t], joint.flatten(1)], -1), h)
                qs.append(q[i, :, 0])
                _, h = m.critic.step(torch.cat([b.obs[t], b.act[t].flatten(1)], -1), h)
            expected[i] = -masked_mean(torch.stack(qs), b.mask)
    torch.testing.assert_close(m.actor_loss(b).detach(), expected)


# --- updates, cadence, determinism ----------------------------------------------------------
def test_update_changes_networks_and_soft_updates_targets() -> None:
    m = make(tau=0.5)
    b = episodes()
    before = {k: v.clone() for k, v in m.critic_target.state_dict().items()}
    actor = [p.clone() for p in m.actor.parameters()]
    records = m.records(m.update(b))
    assert [r["agent"] for r in records] == [0, 1] and m.updates == 1
    assert all(math.isfinite(r["critic_loss"]) and math.isfinite(r["actor_loss"]) for r in records)
    assert not all(torch.equal(p, q) for p, q in zip(actor, m.actor.parameters(), strict=True))
    for k, v in m.critic_target.state_dict().items():
        torch.testing.assert_close(v, 0.5 * before[k] + 0.5 * m.critic.state_dict()[k])
    state = m.policy_state_dict()
    buf = io.BytesIO()
    torch.save(state, buf)
    buf.seek(0)
    loaded = torch.load(buf, weights_only=True)
    assert set(loaded) == set(state) and "actor.gru_h.weight" in loaded


def _short_run(seed: int = 3) -> RunConfig:
    return short_run("r-maddpg", seed, batch_size=4, update_every=8, learning_starts=200)


def test_cadence_counts_transitions_of_complete_episodes() -> None:
    result = run(_short_run())
    # the first 16 episodes (400 transitions) are stored at transition 400; the steps that fell
    # due before (the replay held no complete episode) are skipped, as those before
    # learning_starts are; from then on one every 8 transitions, the 16 of that last step
    # included: (48 * 25 - 400 + 16) / 8
    assert result.updates["update"].nunique() == (48 * 25 - 400 + 16) // 8
    assert result.updates["transitions"].min() == 400


def test_runs_are_deterministic() -> None:
    first, second = run(_short_run()), run(_short_run())
    np.testing.assert_array_equal(first.episodes["return"], second.episodes["return"])
    np.testing.assert_array_equal(first.evals["return"], second.evals["return"])
    np.testing.assert_array_equal(first.updates["critic_loss"], second.updates["critic_loss"])
    other = run(_short_run(seed=4))  # the check can fail
    assert not np.array_equal(first.episodes["return"], other.episodes["return"])


# --- learning -----------------------------------------------------------------------------------
@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    # The recipe's FAST settings with whole episodes: 8 episodes (200 transitions) per
    # minibatch, one gradient step every 6 transitions (a recurrent step costs several MADDPG
    # ones), learning from 500 transitions, lrs 1e-3, 300 episodes. Measured (final return,
    # random -19.7): seeds 0-3 -0.4, -2.8, -6.0, -5.7 (400 episodes: -1.5, -5.2, -6.7, -3.1);
    # 17-26 s on a loaded machine.
    overrides = {
        "batch_size": 8,
        "update_every": 6,
        "learning_starts": 500,
        "actor_lr": 1e-3,
        "critic_lr": 1e-3,
    }
    beats_random("r-maddpg", episodes=300, algo_overrides=overrides)
