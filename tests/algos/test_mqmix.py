"""MQMIX: the mixer by hand (its monotonicity: tests/algos/core/test_mixers.py), mellowmax
and its policy, double-mellowmax target by hand, epsilon schedule, greedy acting, hard target
copies, determinism, learning."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import torch
from torch import nn

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import Batch
from ugvbench.algos.core.mixers import QMixer
from ugvbench.algos.mqmix import (
    MQMIX,
    MQMIXConfig,
    double_mellowmax,
    mellowmax,
    mellowmax_policy,
)
from ugvbench.experiment.runner import RunConfig, run

from .learning import final_eval_return, random_return, short_run

SPEC = EnvSpec(obs_dims=(3, 5), discrete=True)  # two agents with different observation sizes
N = 64

FAST = {
    "batch_size": 128,
    "update_every": 4,
    "learning_starts": 1000,
    "lr": 1e-3,
    "epsilon_anneal": 5000,  # 1.0 -> 0.05 over the first 200 of the 400 episodes
    "target_update_every": 50,
}


def make(**overrides) -> MQMIX:
    return MQMIX(SPEC, MQMIXConfig(**overrides), seed=0)


def batch(seed: int = 0, n: int = N) -> Batch:
    g = torch.Generator().manual_seed(seed)
    a, d = SPEC.n_agents, SPEC.joint_obs_dim
    return Batch(
        obs=torch.randn(n, d, generator=g),
        act=torch.randint(0, SPEC.n_actions, (n, a, 1), generator=g).float(),
        rew=torch.randn(n, generator=g),
        next_obs=torch.randn(n, d, generator=g),
        done=(torch.rand(n, generator=g) < 0.3).float(),
    )


def set_utilities(net: nn.Module, values: list[list[float]]) -> None:
    """Make agent k's utility network output the constant vector values[k] (one per move)."""
    last = net.net[-1]
    with torch.no_grad():
        last.weight.zero_()
        last.bias.copy_(torch.tensor(values).unsqueeze(1))


def _last(module: nn.Module) -> nn.Linear:
    return module if isinstance(module, nn.Linear) else module[-1]


def set_mixer(mixer: QMixer, w1: list[list[float]], b1: list[float], w2: list[float], v: float):
    """Make the mixer's weights constant (independent of the state): W_1 = |w1| (A x E), ..."""
    with torch.no_grad():
        for head, value in [
            (mixer.hyper_w1, torch.tensor(w1).flatten()),
            (mixer.hyper_b1, torch.tensor(b1)),
            (mixer.hyper_w2, torch.tensor(w2)),
            (mixer.value, torch.tensor([v])),
        ]:
            _last(head).weight.zero_()
            _last(head).bias.copy_(value)


def mix_by_hand(q: list[float], w1: list[list[float]], b1: list[float], w2: list[float], v):
    def elu(x: float) -> float:
        return x if x > 0 else math.expm1(x)

    hidden = [elu(sum(q[i] * abs(w1[i][e]) for i in range(len(q))) + b1[e]) for e in range(len(b1))]
    return sum(h * abs(w) for h, w in zip(hidden, w2, strict=True)) + v


def params(module: nn.Module) -> list[torch.Tensor]:
    return [p.detach().clone() for p in module.parameters()]


def same(a: list[torch.Tensor], b: list[torch.Tensor]) -> bool:
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


# --- config ---------------------------------------------------------------------------------
def test_config_defaults_and_validation() -> None:
    c = MQMIXConfig()
    assert (c.lr, c.batch_size, c.gamma, c.update_every, c.learning_starts) == (
        1e-4,
        512,
        0.99,
        100,
        512 * 25,
    )  # [P Table 1]
    assert (c.epsilon_start, c.epsilon_finish, c.epsilon_anneal) == (1.0, 0.05, 50_000)
    assert (c.grad_clip, c.target_update_every, c.mixing_embed) == (10.0, 200, 32)
    assert c.omega == 10.0
    for field, value in [
        ("omega", 0.0),
        ("omega", -1.0),
        ("epsilon_finish", 1.5),
        ("epsilon_anneal", 0),
        ("target_update_every", 2.5),
        ("hypernet_layers", 3),
        ("batch_size", 0),
        ("gamma", 1.1),
        ("lr", 0.0),
    ]:
        with pytest.raises(ValueError, match=field):
            MQMIXConfig(**{field: value})
    MQMIXConfig(omega=math.inf)  # pymarl's double-Q target


def test_needs_discrete_actions() -> None:
    assert MQMIX.discrete_actions
    with pytest.raises(ValueError, match="discrete"):
        MQMIX(EnvSpec(obs_dims=(3, 5)), MQMIXConfig(), seed=0)


# --- mixer ----------------------------------------------------------------------------------
def test_mixer_by_hand() -> None:
    mixer = QMixer(n_agents=2, state_dim=3, embed_dim=2)
    w1, b1, w2, v = [[1.0, -2.0], [0.5, 3.0]], [-1.0, 0.5], [-2.0, 1.5], 0.25
    set_mixer(mixer, w1, b1, w2, v)
    q = [0.3, -0.8]
    out = mixer(torch.tensor([q]), torch.randn(1, 3))
    assert out.item() == pytest.approx(mix_by_hand(q, w1, b1, w2, v), rel=1e-6)


# --- mellowmax ------------------------------------------------------------------------------
def test_mellowmax_tends_to_max_and_to_mean() -> None:
    x = torch.randn(100, 5, generator=torch.Generator().manual_seed(0)) * 3
    mx, mean = x.max(-1).values, x.mean(-1)
    torch.testing.assert_close(mellowmax(x, 1e4), mx, atol=2e-4, rtol=0)
    torch.testing.assert_close(mellowmax(x, 1e-7), mean, atol=1e-5, rtol=0)
    torch.testing.assert_close(mellowmax(x, math.inf), mx)
    # in between, increasing in omega (strictly, for these distinct values)
    values = torch.stack([mellowmax(x, w) for w in [1e-3, 0.1, 1.0, 10.0, 100.0]])
    assert (values.diff(dim=0) > 0).all()
    assert (values >= mean - 1e-5).all() and (values <= mx + 1e-5).all()
    # the definition, in float64 where the naive form is safe
    xd = x.double()
    naive = torch.log(torch.exp(2.0 * xd).mean(-1)) / 2.0
    torch.testing.assert_close(mellowmax(xd, 2.0), naive)
    # no overflow where exp(omega x) alone would overflow
    assert torch.isfinite(mellowmax(torch.tensor([1e3, 0.0]), 100.0))


def test_mellowmax_policy_is_the_maximum_entropy_one() -> None:
    x = torch.randn(3, 50, 5, generator=torch.Generator().manual_seed(1)) * 2
    for omega in [0.5, 5.0, 50.0]:
        pi = mellowmax_policy(x, omega)
        torch.testing.assert_close(pi.sum(-1), torch.ones(3, 50))
        # its expectation is the mellowmax ...
        torch.testing.assert_close((pi * x).sum(-1), mellowmax(x, omega), atol=1e-5, rtol=0)
        # ... and it is a Boltzmann policy: log pi - beta x is constant over the actions
        beta = (pi.log()[..., 0] - pi.log()[..., 1]) / (x[..., 0] - x[..., 1])
        assert (beta >= 0).all() and (beta <= omega + 1e-4).all()
        rest = pi.log() - beta.unsqueeze(-1) * x
        assert (rest.max(-1).values - rest.min(-1).values).abs().max() < 1e-3
    # two actions (0, d): E_pi[x] = pi_2 d = mm, so pi_2 = mm / d
    d, omega = 1.5, 2.0
    mm = math.log((1.0 + math.exp(omega * d)) / 2.0) / omega
    pi = mellowmax_policy(torch.tensor([0.0, d]), omega)
    assert pi[1].item() == pytest.approx(mm / d, abs=1e-5)
    one_hot = mellowmax_policy(torch.tensor([0.1, 0.7, -2.0]), math.inf)
    torch.testing.assert_close(one_hot, torch.tensor([0.0, 1.0, 0.0]))


def test_double_mellowmax_limits() -> None:
    g = torch.Generator().manual_seed(2)
    online, target = torch.randn(2, 40, 5, generator=g), torch.randn(2, 40, 5, generator=g)
    # the networks agree: exactly mellowmax
    torch.testing.assert_close(double_mellowmax(target, target, 3.0), mellowmax(target, 3.0))
    # omega large: the target's value at the online argmax (double Q); small: the target's mean.
    # The policy's beta grows only like log(omega), so near-ties need a very large omega.
    best = target.gather(-1, online.argmax(-1, keepdim=True)).squeeze(-1)
    errors = [(double_mellowmax(online, target, w) - best).abs().max() for w in [1e2, 1e4, 1e6]]
    assert errors[0] > errors[1] > errors[2] and errors[2] < 2e-4
    torch.testing.assert_close(double_mellowmax(online, target, math.inf), best)
    torch.testing.assert_close(double_mellowmax(online, target, 1e-5), target.mean(-1))
    assert not torch.allclose(double_mellowmax(online, target, 3.0), mellowmax(target, 3.0))


# --- the target and the loss ----------------------------------------------------------------
W1, B1, W2, V = [[1.0, -2.0], [0.5, 3.0]], [-1.0, 0.5], [-2.0, 1.5], 0.25
ONLINE = [[0.0, 1.0, 0.5, -1.0, 0.2], [2.0, -1.0, 0.0, 0.0, 1.0]]
TARGET = [[0.3, -0.2, 1.2, 0.0, 0.1], [-0.5, 0.4, 0.0, 1.0, 0.9]]


def _by_hand_learner(omega: float) -> MQMIX:
    learner = make(omega=omega, mixing_embed=2, gamma=0.9)
    set_utilities(learner.agent, ONLINE)
    set_utilities(learner.agent_target, TARGET)
    set_mixer(learner.mixer_target, W1, B1, W2, V)
    set_mixer(learner.mixer, [[9.0, 9.0], [9.0, 9.0]], [0.0, 0.0], [9.0, 9.0], -5.0)
    return learner


def test_td_target_by_hand_double_q() -> None:
    # omega = inf: agent 0's online argmax is move 1 (target 1: -0.2), agent 1's is move 0 (-0.5)
    learner = _by_hand_learner(math.inf)
    b = batch(n=4)
    y = learner.td_target(b)
    q_next = mix_by_hand([-0.2, -0.5], W1, B1, W2, V)
    torch.testing.assert_close(y, b.rew + 0.9 * (1.0 - b.done) * q_next)


def test_td_target_by_hand_mellowmax() -> None:
    # online = target: each agent's value is mm_omega of its target utilities
    omega = 2.0
    learner = _by_hand_learner(omega)
    set_utilities(learner.agent, TARGET)
    b = batch(n=4)

    def mm(xs: list[float]) -> float:
        return math.log(sum(math.exp(omega * x) for x in xs) / len(xs)) / omega

    q_next = mix_by_hand([mm(TARGET[0]), mm(TARGET[1])], W1, B1, W2, V)
    torch.testing.assert_close(learner.td_target(b), b.rew + 0.9 * (1.0 - b.done) * q_next)


def test_q_tot_takes_the_replayed_moves() -> None:
    learner = _by_hand_learner(math.inf)
    set_mixer(learner.mixer, W1, B1, W2, V)
    b = batch(n=8)
    moves = b.act[..., 0].tolist()
    chosen = learner.chosen_utilities(b)
    torch.testing.assert_close(
        chosen, torch.tensor([[ONLINE[i][int(m[i])] for m in moves] for i in range(2)])
    )
    expected = [
        mix_by_hand([ONLINE[0][int(m[0])], ONLINE[1][int(m[1])]], W1, B1, W2, V) for m in moves
    ]
    torch.testing.assert_close(learner.mixer(chosen.T, b.obs), torch.tensor(expected))


def test_update_trains_everything_and_copies_targets_every_n_steps() -> None:
    learner = make(target_update_every=3)
    targets = params(learner.agent_target) + params(learner.mixer_target)
    for step in range(1, 7):
        online = params(learner.agent) + params(learner.mixer)
        out = learner.update(batch(step))
        after = params(learner.agent) + params(learner.mixer)
        assert not same(online, after)
        now = params(learner.agent_target) + params(learner.mixer_target)
        if step % 3 == 0:
            assert same(now, after)  # a hard copy
        else:
            assert same(now, targets)
        targets = now
        assert out["critic_loss"].shape == (SPEC.n_agents,)
        assert torch.isfinite(out["critic_loss"]).all()
        assert out["critic_loss"][0] == out["critic_loss"][1]  # one team loss
        assert torch.isnan(out["actor_loss"]).all()
    # both the utilities (of both agents) and the mixer received gradients
    assert not same(params(make().agent), params(learner.agent))
    assert not same(params(make().mixer), params(learner.mixer))


def test_update_reduces_the_loss_on_a_fixed_batch() -> None:
    learner = make(lr=1e-3, target_update_every=10_000)
    b = batch(5)
    first = learner.update(b)["critic_loss"][0].item()
    for _ in range(200):
        last = learner.update(b)["critic_loss"][0].item()
    assert last < 0.5 * first


# --- acting ---------------------------------------------------------------------------------
def test_epsilon_schedule_counts_transitions_and_moves_are_stored() -> None:
    learner = make()  # 1.0 -> 0.05 over 50,000 transitions, then flat
    for t, eps in [(0, 1.0), (10_000, 0.81), (25_000, 0.525), (50_000, 0.05), (10**6, 0.05)]:
        learner.transitions = t
        assert learner.epsilon == pytest.approx(eps)
    learner = make(epsilon_anneal=100, learning_starts=10**6)
    obs = [np.zeros((10, 3), np.float32), np.zeros((10, 5), np.float32)]
    moves = np.random.default_rng(0).integers(0, 5, size=(10, 2))
    learner.observe(obs, moves, np.zeros(10), obs, np.zeros(10))
    assert learner.transitions == 10  # a batched step of 10 environments counts 10
    np.testing.assert_array_equal(learner.buffer.act[:10, :, 0], moves)  # ints, stored exactly
    assert learner.epsilon == pytest.approx(1.0 - 0.95 * 0.1)


def test_greedy_and_epsilon_greedy_actions() -> None:
    learner = make()
    set_utilities(learner.agent, [[0.0, 0.0, 3.0, 1.0, 0.0], [5.0, 0.0, 0.0, 0.0, 4.9]])
    g = np.random.default_rng(0)
    obs = [g.normal(size=(1000, 3)).astype(np.float32), g.normal(size=(1000, 5)).astype(np.float32)]
    greedy = learner.act(obs, explore=False)
    assert greedy.shape == (1000, 2) and np.issubdtype(greedy.dtype, np.integer)
    assert (greedy[:, 0] == 2).all() and (greedy[:, 1] == 0).all()
    learner.transitions = 0  # epsilon 1: uniform over the 5 moves
    explored = learner.act(obs, explore=True)
    for i in range(2):
        counts = np.bincount(explored[:, i], minlength=5) / 1000
        assert np.abs(counts - 0.2).max() < 0.05
    learner.transitions = 10**6  # epsilon 0.05: about 96% greedy (0.95 + 0.05 / 5)
    share = (learner.act(obs, explore=True) == greedy).mean()
    assert 0.94 < share < 0.98


def test_greedy_policy_follows_a_learnt_change() -> None:
    learner = make()
    obs = [np.ones((4, 3), np.float32), np.ones((4, 5), np.float32)]
    set_utilities(learner.agent, [[0.0, 1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0, 0.0]])
    np.testing.assert_array_equal(learner.act(obs, explore=False), [[1, 3]] * 4)
    set_utilities(learner.agent, [[0.0, 0.0, 0.0, 0.0, 1.0], [1.0, 0.0, 0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(learner.act(obs, explore=False), [[4, 0]] * 4)


# --- runs -----------------------------------------------------------------------------------
def _short_run(seed: int = 3) -> RunConfig:
    return short_run("mqmix", seed, **{**FAST, "batch_size": 32, "learning_starts": 200})


def test_runs_are_deterministic_on_discrete_moves() -> None:
    first, second = run(_short_run()), run(_short_run())
    assert first.config["env"]["continuous_actions"] is False
    np.testing.assert_array_equal(first.episodes["return"], second.episodes["return"])
    np.testing.assert_array_equal(first.evals["return"], second.evals["return"])
    updates = first.updates
    assert len(updates) > 0
    assert updates["critic_loss"].notna().all() and updates["actor_loss"].isna().all()
    other = run(_short_run(seed=4))
    assert not np.array_equal(first.episodes["return"], other.episodes["return"])


@pytest.mark.slow
def test_learns_the_reduced_task() -> None:
    # FAST, 400 episodes (10,000 transitions, 2,250 gradient steps). Measured (final return;
    # the random policy on the 5 moves: -19.6): seeds 0-5 +6.1, +4.5, +9.5, -0.4, -3.7, +4.7, in
    # 14-24 s each on a loaded two-core machine (about 10 s when quieter). For comparison, seeds
    # 0-3: omega = inf (pymarl's double-Q target) +3.8, -1.0, +7.8, +1.9; target_update_every
    # 200 (the default) -2.3, -4.2, -0.9, -1.5.
    start = time.perf_counter()
    learned = final_eval_return("mqmix", episodes=400, algo_overrides=FAST)
    seconds = time.perf_counter() - start
    baseline = random_return({"continuous_actions": False})
    print(f"mqmix {learned:.2f} vs random {baseline:.2f} in {seconds:.1f}s")
    assert not math.isnan(learned)
    assert learned >= baseline + 10.0
