"""MAD3PG: the C51 projection, the categorical critic's losses, learning (the n-step replay:
tests/algos/core/test_nstep.py)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core.nstep import NStepBatch
from ugvbench.algos.mad3pg import MAD3PG, MAD3PGConfig, categorical_projection
from ugvbench.experiment.runner import RunConfig, run

from .learning import FAST, beats_random

SPEC = EnvSpec(obs_dims=(3, 5), max_steps=4)  # two agents with different observation sizes
N = 64


def make(**overrides) -> MAD3PG:
    return MAD3PG(SPEC, MAD3PGConfig(**overrides), seed=0)


def nstep_batch(seed: int = 0) -> NStepBatch:
    g = torch.Generator().manual_seed(seed)
    a, d = SPEC.n_agents, SPEC.joint_obs_dim
    return NStepBatch(
        obs=torch.randn(N, d, generator=g),
        act=torch.rand(N, a, SPEC.act_dim, generator=g) * 2 - 1,
        rew=torch.randn(N, generator=g) * 20,
        next_obs=torch.randn(N, d, generator=g),
        done=(torch.rand(N, generator=g) < 0.3).float(),
        discount=0.99 ** torch.randint(1, 6, (N,), generator=g).float(),
    )


# --- config ------------------------------------------------------------------------------------
def test_config_defaults_and_validation() -> None:
    c = MAD3PGConfig()
    assert (c.v_min, c.v_max, c.n_atoms, c.n_step) == (-300.0, 300.0, 51, 5)
    assert (c.actor_lr, c.batch_size, c.gamma) == (1e-4, 512, 0.99)  # MADDPG's Table 1
    for field, kwargs in [
        ("v_min", {"v_min": 10.0, "v_max": 10.0}),
        ("n_atoms", {"n_atoms": 1}),
        ("n_step", {"n_step": 0}),
        ("batch_size", {"batch_size": 0}),  # the parent's checks still run
    ]:
        with pytest.raises(ValueError, match=field):
            MAD3PGConfig(**kwargs)


# --- the projection ----------------------------------------------------------------------------
Z5 = torch.tensor([-2.0, -1.0, 0.0, 1.0, 2.0])  # dz = 1


def project(probs: list[float], reward: float, discount: float) -> list[float]:
    p = torch.tensor([probs], dtype=torch.float32)
    out = categorical_projection(p, torch.tensor([reward]), torch.tensor([discount]), Z5)
    return out[0].tolist()


def test_projection_hand_computed() -> None:
    # mass 1/2 on -1 and on +1; 0.25 + 0.5 z moves them to -0.25 and 0.75, each split between
    # its two neighbours in proportion to closeness: -0.25 -> 3/4 on 0, 1/4 on -1; 0.75 -> 3/4
    # on 1, 1/4 on 0
    got = project([0, 0.5, 0, 0.5, 0], reward=0.25, discount=0.5)
    assert got == pytest.approx([0.0, 0.125, 0.5, 0.375, 0.0], abs=1e-6)


def test_projection_atom_landing_on_a_support_point_keeps_its_mass() -> None:
    # 0.5 + 0.5 z maps -1 -> 0 and 1 -> 1 exactly: no mass leaks to the neighbours
    got = project([0, 0.5, 0, 0.5, 0], reward=0.5, discount=0.5)
    assert got == pytest.approx([0.0, 0.0, 0.5, 0.5, 0.0], abs=1e-6)
    # the two end atoms map onto themselves
    assert project([0.3, 0, 0, 0, 0.7], 0.0, 1.0) == pytest.approx([0.3, 0, 0, 0, 0.7], abs=1e-6)


def test_projection_clips_atoms_outside_the_support_to_the_ends() -> None:
    probs = [0.1, 0.2, 0.3, 0.25, 0.15]
    assert project(probs, reward=4.0, discount=1.0) == pytest.approx([0, 0, 0, 0, 1], abs=1e-6)
    assert project(probs, reward=-10.0, discount=0.5) == pytest.approx([1, 0, 0, 0, 0], abs=1e-6)
    # partly outside: 1.5 + z sends -1 -> 0.5 (half on 0, half on 1) and 1 -> 2.5 -> clipped to 2
    got = project([0, 0.5, 0, 0.5, 0], reward=1.5, discount=1.0)
    assert got == pytest.approx([0.0, 0.0, 0.25, 0.25, 0.5], abs=1e-6)


def test_projection_of_a_terminal_step_is_the_reward_alone() -> None:
    # discount 0 (d = 1): whatever the next distribution, all mass sits on r = 0.3
    for probs in ([0.2] * 5, [1, 0, 0, 0, 0]):
        assert project(probs, 0.3, 0.0) == pytest.approx([0, 0, 0.7, 0.3, 0], abs=1e-6)


def reference_projection(p: torch.Tensor, r: torch.Tensor, g: torch.Tensor, z: torch.Tensor):
    """Bellemare et al. 2017 eq. 7, written as the (K, K) triangle kernel."""
    dz = float(z[1] - z[0])
    shifted = (r[:, None] + g[:, None] * z).clamp(float(z[0]), float(z[-1]))
    weight = (1 - (shifted[..., None] - z).abs() / dz).clamp(min=0)
    return (p[..., None, :] @ weight).squeeze(-2)


def test_projection_conserves_mass_and_matches_eq7_on_random_inputs() -> None:
    g = torch.Generator().manual_seed(1)
    z = torch.linspace(-300.0, 300.0, 51)
    probs = torch.randn(3, 256, 51, generator=g).mul(3).softmax(-1)  # (agents, N, K)
    rewards = torch.randn(256, generator=g) * 200  # many atoms land outside the support
    discounts = torch.rand(256, generator=g)
    got = categorical_projection(probs, rewards, discounts, z)
    assert got.shape == (3, 256, 51)
    assert (got >= 0).all()
    torch.testing.assert_close(got.sum(-1), torch.ones(3, 256))
    torch.testing.assert_close(got, reference_projection(probs, rewards, discounts, z))
    # inside the support the projection keeps the mean: E = r + gamma E[Z]
    small = torch.randn(256, generator=g)
    inside = categorical_projection(probs, small, discounts * 0.5, z)
    torch.testing.assert_close(inside @ z, small + discounts * 0.5 * (probs @ z), atol=1e-3, rtol=0)


# --- n-step transitions ------------------------------------------------------------------------
# --- the learner ---------------------------------------------------------------------------
def test_critic_outputs_one_logit_per_atom_and_actor_sees_the_expectation() -> None:
    m = make(n_atoms=11, v_min=-5.0, v_max=5.0)
    b = nstep_batch()
    x = m.critic_input(b.obs, b.act.reshape(N, -1))
    logits = m.critic(x)
    assert logits.shape == (SPEC.n_agents, N, 11)
    expected = (logits.softmax(-1) * torch.linspace(-5, 5, 11)).sum(-1)
    torch.testing.assert_close(m.q_for_actor(x.expand(SPEC.n_agents, -1, -1)), expected)


def test_td_target_projects_the_target_critic_with_the_stored_discount() -> None:
    m = make()
    b = nstep_batch()
    y = m.td_target(b)
    assert y.shape == (SPEC.n_agents, N, 51)
    torch.testing.assert_close(y.sum(-1), torch.ones(SPEC.n_agents, N))
    with torch.no_grad():
        next_act, _ = m.policy(b.next_obs, target=True)
        probs = m.critic_target(m.critic_input(b.next_obs, m.joint_actions(next_act))).softmax(-1)
    want = reference_projection(probs, b.rew, b.discount * (1 - b.done), m.support)
    torch.testing.assert_close(y, want)
    # a terminal transition's target is its return alone, whatever the critic says
    t = int(torch.nonzero(b.done)[0])
    value = y[:, t] @ m.support
    torch.testing.assert_close(value, b.rew[t].expand(SPEC.n_agents), atol=1e-3, rtol=0)


def test_critic_loss_is_cross_entropy_and_training_fits_a_fixed_target() -> None:
    m = make(critic_lr=1e-2)
    b = nstep_batch()
    target = torch.zeros(SPEC.n_agents, N, 51)
    target[..., 40] = 1.0  # all mass on atom 40 (value 180)
    logits = m.critic(m.critic_input(b.obs, b.act.reshape(N, -1)))
    want = -logits.log_softmax(-1)[..., 40].mean(-1)
    loss = m.critic_loss(b, target)
    torch.testing.assert_close(loss, want)
    for _ in range(200):
        m.critic_opt.zero_grad()
        m.critic_loss(b, target).sum().backward()
        m.critic_opt.step()
    assert (m.critic_loss(b, target) < 0.1 * loss.detach()).all()
    x = m.critic_input(b.obs, b.act.reshape(N, -1)).expand(SPEC.n_agents, -1, -1)
    assert (m.q_for_actor(x).mean(-1) > 150).all()


def test_observe_stores_n_step_transitions_and_takes_updates() -> None:
    m = make(n_step=3, batch_size=8, learning_starts=8, update_every=1)
    rng = np.random.default_rng(0)
    b = 2
    obs = [rng.standard_normal((b, d)).astype(np.float32) for d in SPEC.obs_dims]
    records = []
    for step in range(SPEC.max_steps):  # one episode: 4 steps, windows of 3
        act = m.act(obs, explore=True)
        nxt = [rng.standard_normal((b, d)).astype(np.float32) for d in SPEC.obs_dims]
        records += m.observe(obs, act, np.full(b, 1.0), nxt, np.zeros(b, np.float32))
        obs = nxt
        assert len(m.buffer) == [0, 0, 2, 8][step]  # tails stored after max_steps
    assert sorted(np.round(m.buffer.rew[:8, 0], 4).tolist()) == pytest.approx(
        sorted([1 + 0.99 + 0.99**2] * 4 + [1 + 0.99] * 2 + [1.0] * 2)
    )
    assert m.updates >= 1  # learning starts at the last step, once the buffer holds 8
    assert len(records) == m.updates * SPEC.n_agents
    assert {"critic_loss", "actor_loss"} <= set(records[0])
    m.end_episodes(2, np.zeros(b))  # nothing left to flush
    assert len(m.buffer) == 8


def test_actor_step_raises_the_expected_value_of_its_own_action() -> None:
    m = make(actor_lr=1e-2, actor_reg=0.0)
    b = nstep_batch()
    own = torch.eye(SPEC.n_agents).repeat_interleave(SPEC.act_dim, dim=1).unsqueeze(1)

    def expected_value() -> torch.Tensor:
        """E[Z_i] = sum_k p_k z_k with agent i's action from its policy, the others replayed."""
        with torch.no_grad():
            mu, _ = m.policy(b.obs)
            mine = m.joint_actions(mu).unsqueeze(0)
            joint = b.act.reshape(1, N, -1) * (1 - own) + mine * own
            x = torch.cat([b.obs.expand(SPEC.n_agents, -1, -1), joint], dim=-1)
            return (m.critic(x).softmax(-1) * m.support).sum(-1).mean(-1)

    critic = [p.detach().clone() for p in m.critic.parameters()]
    before = expected_value()
    for _ in range(30):
        m.actor_step(b)
    assert (expected_value() > before + 0.5).all(), (before, expected_value())
    assert all(torch.equal(p, q) for p, q in zip(critic, m.critic.parameters(), strict=True))


# --- the training loop -------------------------------------------------------------------------
@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    """n_step 5 (the default); MADDPG reaches about +1.4 with the same settings."""
    beats_random("mad3pg", 400, FAST)


def test_same_config_and_seed_give_identical_runs() -> None:
    def once():
        cfg = RunConfig(
            algorithm="mad3pg",
            episodes=48,
            num_envs=16,
            eval_every=48,
            eval_episodes=4,
            env_overrides={"n_ugvs": 1, "n_bs": 0, "n_targets": 1, "n_obstacles": 0},
            algo_overrides={"batch_size": 32, "update_every": 8, "learning_starts": 200},
            seed=3,
        )
        return run(cfg)

    a, b = once(), once()
    assert len(a.updates) > 0
    np.testing.assert_array_equal(a.episodes["return"], b.episodes["return"])
    np.testing.assert_array_equal(a.updates["critic_loss"], b.updates["critic_loss"])
    np.testing.assert_array_equal(a.evals["return"], b.evals["return"])
