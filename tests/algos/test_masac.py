"""MASAC: squashed-Gaussian log-probabilities, twin soft targets, entropy tuning, learning."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch.distributions import Normal, TransformedDistribution
from torch.distributions.transforms import TanhTransform

from ugvbench.algos import registry
from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import Batch
from ugvbench.algos.masac import (
    LOG_STD_MAX,
    LOG_STD_MIN,
    MASAC,
    MASACConfig,
    tanh_gaussian_log_prob,
)
from ugvbench.experiment.runner import RunConfig, run

from .learning import FAST as LEARNING_FAST
from .learning import REDUCED, beats_random, random_batch, set_constant

SPEC = EnvSpec(obs_dims=(3, 5))  # two agents with different observation sizes
N = 64

FAST = {**LEARNING_FAST, "alpha_lr": 1e-3}


def make(**overrides) -> MASAC:
    return MASAC(SPEC, MASACConfig(**overrides), seed=0)


def batch(seed: int = 0) -> Batch:
    return random_batch(SPEC, N, seed, done_rate=0.3)


def set_policy(learner: MASAC, mean: float, log_std: float) -> None:
    """Make every actor output the constant (mean, log_std) in every action dimension."""
    last, d = learner.actor.net[-1], SPEC.act_dim
    with torch.no_grad():
        last.weight.zero_()
        last.bias[..., :d] = mean
        last.bias[..., d:] = log_std


# --- config -------------------------------------------------------------------------------
def test_config_defaults_and_validation() -> None:
    c = MASACConfig()
    assert (c.actor_lr, c.critic_lr, c.batch_size, c.gamma, c.hidden) == (1e-4, 1e-4, 512, 0.99, 64)
    assert (c.init_alpha, c.target_entropy, c.autotune, c.tau) == (1.0, None, True, 0.005)
    for field, value in [
        ("alpha_lr", 0.0),
        ("init_alpha", -1.0),
        ("tau", 0.0),
        ("batch_size", 0),
        ("gamma", 1.5),
        ("learning_starts", -1),
        ("target_entropy", math.inf),
    ]:
        with pytest.raises(ValueError, match=field):
            MASACConfig(**{field: value})
    with pytest.raises(ValueError, match="noise_std"):  # MADDPG's exploration noise: not here
        registry.make_config("masac", noise_std=0.1)


# --- the squashed Gaussian ----------------------------------------------------------------
def test_log_prob_matches_torch_tanh_transformed_normal() -> None:
    g = torch.Generator().manual_seed(1)
    mean = torch.randn(1000, 2, generator=g, dtype=torch.float64)
    log_std = torch.rand(1000, 2, generator=g, dtype=torch.float64) * 3 - 2
    u = mean + log_std.exp() * torch.randn(1000, 2, generator=g, dtype=torch.float64)
    u = u.clamp(-4, 4)  # keep atanh(tanh(u)) accurate for torch's inverse
    reference = TransformedDistribution(Normal(mean, log_std.exp()), [TanhTransform()])
    expected = reference.log_prob(torch.tanh(u)).sum(-1)
    torch.testing.assert_close(tanh_gaussian_log_prob(u, mean, log_std), expected)


def test_log_prob_is_a_density_on_the_action_interval() -> None:
    """Change of variables: exp(log pi(a)) integrates to 1 over a in (-1, 1)."""
    a = torch.linspace(-1 + 1e-12, 1 - 1e-12, 400_001, dtype=torch.float64)
    u = torch.atanh(a).unsqueeze(-1)
    for mean, log_std in [(0.0, 0.0), (0.7, -0.5), (-1.5, 0.3)]:
        m, s = torch.full_like(u, mean), torch.full_like(u, log_std)
        density = tanh_gaussian_log_prob(u, m, s).exp()
        assert torch.trapezoid(density, a).item() == pytest.approx(1.0, abs=1e-4)
        # without the tanh correction it is the Gaussian's density of u: not a density in a
        gaussian = Normal(m, s.exp()).log_prob(u).squeeze(-1).exp()
        assert abs(torch.trapezoid(gaussian, a).item() - 1.0) > 0.05


def test_log_prob_is_stable_for_saturated_actions() -> None:
    u = torch.tensor([[30.0, -30.0]])
    zero = torch.zeros_like(u)
    naive = Normal(zero, 1.0).log_prob(u) - torch.log(1 - torch.tanh(u).pow(2))
    assert torch.isinf(naive).all()  # float32 tanh(30) == 1: the naive form breaks
    stable = tanh_gaussian_log_prob(u, zero, zero)
    expected = (Normal(zero.double(), 1.0).log_prob(u.double()) - 2 * (math.log(2) - 30)).sum()
    assert stable.item() == pytest.approx(expected.item(), rel=1e-6)


def test_policy_samples_and_their_log_probs() -> None:
    learner = make()
    obs = batch().obs
    state = learner.sample_gen.get_state()
    action, logp = learner.sample(obs)
    assert action.shape == (SPEC.n_agents, N, SPEC.act_dim) and logp.shape == (SPEC.n_agents, N)
    # reproduce the sample from the network's raw outputs and the same noise
    out = learner.actor(learner.actor_inputs(obs)).double()
    mean, log_std = out[..., :2], out[..., 2:].clamp(LOG_STD_MIN, LOG_STD_MAX)
    eps = torch.randn(mean.shape, generator=torch.Generator().set_state(state)).double()
    u = mean + log_std.exp() * eps
    torch.testing.assert_close(action.double(), torch.tanh(u), rtol=1e-5, atol=1e-6)
    naive = Normal(mean, log_std.exp()).log_prob(u) - torch.log(1 - torch.tanh(u).pow(2))
    torch.testing.assert_close(logp.double(), naive.sum(-1), rtol=1e-4, atol=1e-4)
    # a = tanh(u) lies strictly inside the box and differs between draws
    assert action.abs().max() < 1.0
    assert not torch.equal(action, learner.sample(obs)[0])
    # the deterministic policy, MADDPG's meaning: tanh of the mean and the mean
    greedy, pre = learner.policy(obs)
    torch.testing.assert_close(pre.double(), mean)
    torch.testing.assert_close(greedy, torch.tanh(pre))


def test_log_std_is_clamped() -> None:
    learner = make()
    obs = batch().obs
    for value, expected in [(50.0, LOG_STD_MAX), (-50.0, LOG_STD_MIN), (0.5, 0.5)]:
        set_policy(learner, 0.0, value)
        _, log_std = learner.dist_params(obs)
        torch.testing.assert_close(log_std, torch.full_like(log_std, expected))


def test_deterministic_action_is_tanh_of_the_mean() -> None:
    learner = make()
    b = batch()
    obs = [b.obs[:, :3].numpy(), b.obs[:, 3:].numpy()]
    action = learner.act(obs, explore=False)
    assert action.shape == (N, SPEC.n_agents, SPEC.act_dim) and action.dtype == np.float64
    mean = learner.actor(learner.actor_inputs(b.obs))[..., : SPEC.act_dim]  # raw network output
    np.testing.assert_allclose(action, torch.tanh(mean).transpose(0, 1).detach().numpy())
    np.testing.assert_array_equal(action, learner.act(obs, explore=False))  # no noise
    explored = learner.act(obs, explore=True)
    assert np.abs(explored).max() < 1.0 and np.abs(explored - action).mean() > 0.1


# --- losses -------------------------------------------------------------------------------
def test_twin_critics_are_stacked_and_there_is_no_target_policy() -> None:
    learner = make()
    assert learner.critic.n == learner.critic_target.n == 2 * SPEC.n_agents
    assert learner.actor_target is learner.actor  # a' ~ pi(o'), the current policies
    assert learner.actor.net[-1].weight.shape[-1] == 2 * SPEC.act_dim  # mean and log-std


def test_td_target_is_the_soft_value_of_the_smaller_twin() -> None:
    learner = make(init_alpha=0.5)
    # agent 0: Q'1 = 5, Q'2 = -2 (Q'2 smaller); agent 1: Q'1 = -3, Q'2 = 7 (Q'1 smaller)
    set_constant(learner.critic_target, [5.0, -3.0, -2.0, 7.0])
    b = batch()
    state = learner.sample_gen.get_state()
    y = learner.td_target(b)
    learner.sample_gen.set_state(state)
    _, next_logp = learner.sample(b.next_obs)  # the same sample of a'
    assert y.shape == (SPEC.n_agents, N)
    bootstrap = 0.99 * (1.0 - b.done)
    torch.testing.assert_close(y[0], b.rew + bootstrap * (-2.0 - 0.5 * next_logp[0]))
    torch.testing.assert_close(y[1], b.rew + bootstrap * (-3.0 - 0.5 * next_logp[1]))


def test_critic_loss_sums_both_twins() -> None:
    learner = make()
    set_constant(learner.critic, [1.0, 2.0, 3.0, 4.0])  # Q1 = (1, 2), Q2 = (3, 4)
    b = batch()
    y = torch.randn(SPEC.n_agents, N)
    loss = learner.critic_loss(b, y)
    expected = torch.stack(
        [(1.0 - y[0]).pow(2).mean() + (3.0 - y[0]).pow(2).mean(),
         (2.0 - y[1]).pow(2).mean() + (4.0 - y[1]).pow(2).mean()]
    )  # fmt: skip
    torch.testing.assert_close(loss, expected)


def test_actor_loss_is_alpha_log_pi_minus_the_smaller_twin() -> None:
    learner = make(init_alpha=0.3)
    set_constant(learner.critic, [1.5, -2.5, 100.0, -7.0])  # min: agent 0 1.5, agent 1 -7
    b = batch()
    state = learner.sample_gen.get_state()
    loss = learner.actor_loss(b)
    learner.sample_gen.set_state(state)
    _, logp = learner.sample(b.obs)
    expected = torch.stack([(0.3 * logp[0] - 1.5).mean(), (0.3 * logp[1] + 7.0).mean()])
    torch.testing.assert_close(loss, expected)


def test_actor_loss_of_an_agent_reads_only_its_own_critics() -> None:
    learner = make()
    b = batch()
    state = learner.sample_gen.get_state()
    before = learner.actor_loss(b).detach()
    with torch.no_grad():  # perturb both twins of agent 1 (networks 1 and A + 1)
        for layer in learner.critic.net:
            layer.weight[[1, SPEC.n_agents + 1]] += 0.5
    learner.sample_gen.set_state(state)
    after = learner.actor_loss(b).detach()
    assert after[0] == before[0] and after[1] != before[1]


def test_actor_gradient_flows_through_the_own_sample_only() -> None:
    """Agent 0's loss must not depend on agent 1's actor (its action comes from the replay)."""
    learner = make()
    learner.actor_loss(batch())[0].backward()
    first = learner.actor.net[0].weight.grad
    assert first[0].abs().sum() > 0 and first[1].abs().sum() == 0


# --- entropy tuning -----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("log_std", "direction"),
    [(0.0, -1), (-5.0, +1)],  # entropy about +1.3 (above -2) and about -7.2 (below)
)
def test_alpha_moves_towards_the_target_entropy(log_std: float, direction: int) -> None:
    learner = make(alpha_lr=1e-2)
    set_policy(learner, 0.0, log_std)
    b = batch()
    entropy = -learner.sample(b.obs)[1].mean(dim=1)
    assert bool(((entropy > learner.target_entropy) == (direction < 0)).all())
    before = learner.alpha.clone()
    learner.alpha_step(b)
    change = learner.alpha - before
    assert bool((torch.sign(change) == direction).all())
    # one Adam step moves log_alpha by about its learning rate
    torch.testing.assert_close(learner.log_alpha.detach(), before.log() + direction * 1e-2)


def test_update_tunes_alpha_only_with_autotune_and_records_it() -> None:
    tuned, fixed = make(init_alpha=0.2), make(init_alpha=0.2, autotune=False)
    for step in range(3):
        out_tuned, out_fixed = tuned.update(batch(step)), fixed.update(batch(step))
    torch.testing.assert_close(out_fixed["alpha"], torch.full((SPEC.n_agents,), 0.2))
    torch.testing.assert_close(fixed.alpha, torch.full((SPEC.n_agents,), 0.2))
    assert not torch.allclose(tuned.alpha, torch.full((SPEC.n_agents,), 0.2))
    records = tuned.records(out_tuned)
    assert [r["agent"] for r in records] == [0, 1]
    assert {"critic_loss", "actor_loss", "alpha"} <= set(records[0])
    assert records[1]["alpha"] == pytest.approx(out_tuned["alpha"][1].item())


def test_set_hyperparameters_changes_the_alpha_learning_rate() -> None:
    learner = make()
    assert "noise_std" not in learner.hyperparameters()
    learner.set_hyperparameters({"alpha_lr": 5e-3, "actor_lr": 2e-3})
    assert learner.alpha_opt.param_groups[0]["lr"] == 5e-3
    assert learner.actor_opt.param_groups[0]["lr"] == 2e-3
    with pytest.raises(ValueError, match="noise_std"):
        learner.set_hyperparameters({"noise_std": 0.1})


# --- training runs ------------------------------------------------------------------------
def _short_run(**overrides) -> RunConfig:
    cfg = {
        "algorithm": "masac",
        "seed": 3,
        "episodes": 48,
        "num_envs": 16,
        "eval_every": 48,
        "eval_episodes": 4,
        "env_overrides": REDUCED,
        "algo_overrides": {**FAST, "batch_size": 32, "learning_starts": 200},
    }
    return RunConfig(**{**cfg, **overrides})


def test_runs_are_deterministic() -> None:
    first, second = run(_short_run()), run(_short_run())
    np.testing.assert_array_equal(first.episodes["return"], second.episodes["return"])
    np.testing.assert_array_equal(first.evals["return"], second.evals["return"])
    np.testing.assert_array_equal(first.updates["alpha"], second.updates["alpha"])
    assert len(first.updates) > 0
    # a different seed gives different returns (the check above can fail)
    other = run(_short_run(seed=4))
    assert not np.array_equal(first.episodes["return"], other.episodes["return"])


def test_trains_on_the_full_scenario() -> None:
    """All agents of the main scenario (UGVs and a mobile BS, different observation sizes)."""
    result = run(_short_run(env_overrides={}, episodes=16, eval_every=16))
    updates = result.updates
    n_agents = updates["agent"].nunique()
    assert n_agents > 1 and len(updates) % n_agents == 0
    assert updates[["critic_loss", "actor_loss", "alpha"]].notna().all().all()
    assert (updates.groupby("agent")["alpha"].last() < 1.0).all()  # entropy above -2: alpha falls


@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    beats_random("masac", episodes=400, algo_overrides=FAST)
