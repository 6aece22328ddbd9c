"""Soft updates, per-agent clipping, lr changes, exploration, replay, the masked mean and the
min over twin critics."""

import math

import numpy as np
import pytest
import torch

from ugvbench.algos.core import (
    ReplayBuffer,
    StackedMLP,
    adam,
    clip_grad_norm_per_net,
    gaussian_explore,
    masked_mean,
    set_lr,
    soft_update,
    twin_min,
)


def test_soft_update_is_polyak_averaging():
    a, b = StackedMLP(2, 3, 1), StackedMLP(2, 3, 1)
    before = [p.clone() for p in a.parameters()]
    soft_update(a, b, 0.1)
    for pa, p0, pb in zip(a.parameters(), before, b.parameters(), strict=True):
        torch.testing.assert_close(pa, 0.9 * p0 + 0.1 * pb)


def test_per_net_clipping_equals_clipping_each_agent_alone():
    torch.manual_seed(0)
    net = StackedMLP(3, 4, 2)
    (net(torch.randn(3, 16, 4)) * torch.tensor([100.0, 0.01, 5.0]).view(3, 1, 1)).sum().backward()
    grads = [p.grad.clone() for p in net.parameters()]
    norms = clip_grad_norm_per_net(net.parameters(), 0.5)
    for i in range(3):
        own = torch.cat([g[i].flatten() for g in grads])
        assert norms[i] == pytest.approx(own.norm().item(), rel=1e-5)
        clipped = torch.cat([p.grad[i].flatten() for p in net.parameters()])
        expected = own * min(1.0, 0.5 / (own.norm().item() + 1e-6))
        torch.testing.assert_close(clipped, expected)


def test_set_lr_keeps_adam_state():
    net = StackedMLP(1, 2, 1)
    opt = torch.optim.Adam(net.parameters(), lr=1e-3)
    net(torch.randn(1, 4, 2)).sum().backward()
    opt.step()
    state = {k: v["exp_avg"].clone() for k, v in enumerate(opt.state.values())}
    set_lr(opt, 5e-4)
    assert opt.param_groups[0]["lr"] == 5e-4
    for k, v in enumerate(opt.state.values()):
        torch.testing.assert_close(v["exp_avg"], state[k])


def test_gaussian_exploration_is_seeded_and_clipped():
    a = np.zeros((1000, 2, 2))
    x = gaussian_explore(a, 0.3, np.random.default_rng(0))
    y = gaussian_explore(a, 0.3, np.random.default_rng(0))
    np.testing.assert_array_equal(x, y)
    assert x.std() == pytest.approx(0.3, abs=0.02)
    assert np.abs(gaussian_explore(a, 10.0, np.random.default_rng(1))).max() <= 1.0


def test_replay_ring_buffer_overwrites_oldest_and_samples_stored_rows():
    buf = ReplayBuffer(5, obs_dim=2, n_agents=1, act_dim=2)
    for k in range(3):  # 3 batches of 3 transitions: 9 > capacity 5
        obs = np.full((3, 2), k * 3 + np.arange(3)[:, None], dtype=np.float32)
        buf.add(obs, np.zeros((3, 1, 2)), obs[:, 0], obs + 1, np.zeros(3))
    assert len(buf) == 5
    assert sorted(buf.obs[:, 0].tolist()) == [4.0, 5.0, 6.0, 7.0, 8.0]
    batch = buf.sample(64, np.random.default_rng(0))
    assert set(batch.obs[:, 0].tolist()) <= {4.0, 5.0, 6.0, 7.0, 8.0}
    torch.testing.assert_close(batch.next_obs, batch.obs + 1)
    torch.testing.assert_close(batch.rew[:, 0], batch.obs[:, 0])
    with pytest.raises(ValueError, match="buffer_size"):
        ReplayBuffer(0, 2, 1, 2)


def test_masked_mean_ignores_whatever_the_invalid_steps_hold() -> None:
    mask = torch.tensor([[1.0, 1.0], [1.0, 0.0]])
    x = torch.tensor([[[1.0, 2.0], [3.0, math.inf]], [[1.0, 1.0], [1.0, math.nan]]])
    torch.testing.assert_close(masked_mean(x, mask), torch.tensor([2.0, 1.0]))


def test_masked_mean_over_samples_and_without_a_mask() -> None:
    x = torch.tensor([[1.0, 5.0, 9.0], [2.0, 4.0, 6.0]])  # (A, N): agents' samples
    torch.testing.assert_close(
        masked_mean(x, torch.tensor([1.0, 1.0, 0.0])), torch.tensor([3.0, 3.0])
    )
    torch.testing.assert_close(masked_mean(x, None), torch.tensor([5.0, 4.0]))


def test_twin_min_pairs_each_agents_two_critics() -> None:
    q = torch.tensor([[1.0, 5.0], [2.0, 0.0], [3.0, 4.0], [0.5, 7.0]])  # Q1 of 2 agents, then Q2
    torch.testing.assert_close(twin_min(q), torch.tensor([[1.0, 4.0], [0.5, 0.0]]))


def test_the_fused_adam_steps_as_adam_does():
    torch.manual_seed(5)
    a = [torch.nn.Parameter(torch.randn(3, 4, 2)), torch.nn.Parameter(torch.randn(3, 1, 2))]
    b = [torch.nn.Parameter(p.detach().clone()) for p in a]
    fused, plain = adam(a, lr=1e-2), torch.optim.Adam(b, lr=1e-2)
    assert fused.defaults["fused"] and not plain.defaults["fused"]
    for _ in range(50):
        for pa, pb in zip(a, b, strict=True):
            g = torch.randn_like(pa)
            pa.grad, pb.grad = g.clone(), g.clone()
        fused.step()
        plain.step()
    for pa, pb in zip(a, b, strict=True):
        torch.testing.assert_close(pa, pb, rtol=1e-5, atol=1e-6)
