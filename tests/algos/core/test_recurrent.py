"""The one recurrent module: torch.nn.GRU's equations for every stacked network, resets at
episode starts, stepping equal to the sequence pass, and each reference's initialisation."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from ugvbench.algos.core.recurrent import GRUSequence, StackedGRUNet

T = 5


def _torch_gru(net: StackedGRUNet, i: int) -> nn.GRU:
    """network i's GRU as a torch.nn.GRU (which stores weights as (out, in))."""
    gru = nn.GRU(net.hidden, net.hidden)
    with torch.no_grad():
        gru.weight_ih_l0.copy_(net.gru_in.weight[i].T)
        gru.weight_hh_l0.copy_(net.gru_h.weight[i].T)
        gru.bias_ih_l0.copy_(net.gru_in.bias[i, 0])
        gru.bias_hh_l0.copy_(net.gru_h.bias[i, 0])
    return gru


def _encode(net: StackedGRUNet, i: int, x: torch.Tensor) -> torch.Tensor:
    for layer in net.encoder:
        x = torch.relu(x @ layer.weight[i] + layer.bias[i])
    return x


@pytest.mark.parametrize("layers", [2, 3])
def test_every_network_is_a_torch_gru_between_its_layers(layers: int) -> None:
    torch.manual_seed(0)
    n, d_in, hidden, out = 3, 4, 8, 2
    net = StackedGRUNet(n, d_in, out, hidden=hidden, layers=layers)
    x = torch.randn(n, T, 7, d_in)
    y, last = net(x)
    assert y.shape == (n, T, 7, out) and last.shape == (n, 7, hidden)
    for i in range(n):
        hs, h_n = _torch_gru(net, i)(_encode(net, i, x[i]))
        torch.testing.assert_close(y[i], hs @ net.head.weight[i] + net.head.bias[i])
        torch.testing.assert_close(last[i], h_n[0])


def test_states_carry_in_and_reset_at_an_episode_start() -> None:
    torch.manual_seed(0)
    net = StackedGRUNet(3, 4, 2, hidden=5, gru_init="orthogonal")
    with torch.no_grad():
        net.gru_in.bias.normal_()
        net.gru_h.bias.normal_()
    x, h0 = torch.randn(3, 7, 6, 4), torch.randn(3, 6, 5)
    reset = torch.zeros(7, 6)
    reset[4, 2] = 1.0  # sequence 2 starts a new episode at step 4
    hs = net.hidden_states(x, h0, reset)
    for a in range(3):
        ref, e = _torch_gru(net, a), _encode(net, a, x[a])
        expected, _ = ref(e, h0[a].unsqueeze(0))
        keep = [s for s in range(6) if s != 2]
        torch.testing.assert_close(hs[a][:, keep], expected[:, keep])
        # sequence 2: steps 0-3 from h0, steps 4-6 from a zero state
        head, _ = ref(e[:4, 2:3], h0[a, 2:3].unsqueeze(0))
        tail, _ = ref(e[4:, 2:3], torch.zeros(1, 1, 5))
        torch.testing.assert_close(hs[a, :, 2:3], torch.cat([head, tail]))


def test_stepping_repeats_the_sequence_pass_and_gradients_reach_the_first_step() -> None:
    torch.manual_seed(1)
    net = StackedGRUNet(2, 4, 3, hidden=8)
    x = torch.randn(2, T, 5, 4, requires_grad=True)
    y, _ = net(x)
    h = torch.zeros(2, 5, 8)
    for t in range(T):
        out, h = net.step(x[:, t], h)
        torch.testing.assert_close(out, y[:, t])
    (grad,) = torch.autograd.grad(y[:, -1].sum(), x)  # backpropagation through time
    assert grad[:, 0].abs().sum() > 0
    shared = torch.randn(T, 5, 4)  # one input for every network = the input copied to each
    torch.testing.assert_close(net(shared)[0], net(shared.expand(2, -1, -1, -1))[0])
    part, _ = net(x[1:2], nets=slice(1, 2))  # a slice of the stack: only those networks
    torch.testing.assert_close(part[0], y[1])


def test_each_reference_initialisation() -> None:
    torch.manual_seed(2)
    hidden = 16
    uniform = StackedGRUNet(2, 4, 3, hidden=hidden)  # torch.nn.GRU's U(-1/sqrt(H), 1/sqrt(H))
    bound = hidden**-0.5
    for p in (uniform.gru_in.weight, uniform.gru_h.weight, uniform.gru_h.bias):
        assert p.abs().max() <= bound and p.abs().max() > 0.8 * bound
    ortho = StackedGRUNet(2, 4, 3, hidden=hidden, gru_init="orthogonal")
    for w in (*ortho.gru_in.weight, *ortho.gru_h.weight):  # (H, 3H): orthonormal rows
        torch.testing.assert_close(w @ w.T, torch.eye(hidden), atol=1e-5, rtol=0)
    assert not ortho.gru_in.bias.any() and not ortho.gru_h.bias.any()
    with pytest.raises(ValueError, match="gru_init"):
        StackedGRUNet(2, 4, 3, gru_init="xavier")
    with pytest.raises(ValueError, match="layers"):
        StackedGRUNet(2, 4, 3, layers=1)


def _cell_loop(
    net: StackedGRUNet, x: torch.Tensor, h: torch.Tensor, reset: torch.Tensor | None
) -> torch.Tensor:
    """The straightforward sequence pass: net.cell step by step, through autograd."""
    gi = net.input_gates(x.flatten(1, 2)).view(x.shape[0], x.shape[1], x.shape[2], -1)
    hs = []
    for t in range(x.shape[1]):
        if reset is not None:
            h = h * (1.0 - reset[t]).unsqueeze(-1)
        h = net.cell(gi[:, t], h)
        hs.append(h)
    return torch.stack(hs, dim=1)


def test_the_written_out_backward_through_time_passes_gradcheck() -> None:
    torch.manual_seed(3)
    k, t, n, hidden = 2, 4, 3, 5
    reset = torch.zeros(t, n, dtype=torch.float64)
    reset[2, 1] = 1.0  # a state zeroed inside the sequence
    keep = (1.0 - reset).unsqueeze(-1)
    resets = (reset > 0).any(dim=1).tolist()

    def run(gi: torch.Tensor, h0: torch.Tensor, w: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        return GRUSequence.apply(gi, h0, w, b, keep, resets)

    inputs = (
        torch.randn(k, t, n, 3 * hidden, dtype=torch.float64),
        torch.randn(k, n, hidden, dtype=torch.float64),
        torch.randn(k, hidden, 3 * hidden, dtype=torch.float64),
        torch.randn(k, 1, 3 * hidden, dtype=torch.float64),
    )
    assert torch.autograd.gradcheck(run, [x.requires_grad_() for x in inputs])


@pytest.mark.parametrize("with_resets", [False, True])
def test_the_sequence_pass_and_its_gradients_equal_the_cell_loop(with_resets: bool) -> None:
    torch.manual_seed(4)
    k, t, n = 4, 25, 16  # R-MADDPG's critics on a minibatch
    net = StackedGRUNet(k, 12, 1, hidden=64)
    x = torch.randn(k, t, n, 12)
    h0 = torch.randn(k, n, 64).requires_grad_()
    reset = (torch.rand(t, n) < 0.1).float() if with_resets else None
    out = torch.randn(k, t, n, 64)  # a loss that weighs every state

    params = [h0, *net.encoder.parameters(), *net.gru_in.parameters(), *net.gru_h.parameters()]

    def grads(hs: torch.Tensor) -> list[torch.Tensor]:
        return list(torch.autograd.grad((hs * out).sum(), params))

    hs = net.hidden_states(x, h0, reset)
    expected = _cell_loop(net, x, h0, reset)
    torch.testing.assert_close(hs, expected, rtol=1e-5, atol=1e-6)
    for got, want in zip(grads(hs), grads(expected), strict=True):
        torch.testing.assert_close(got, want, rtol=1e-5, atol=1e-5)
    with torch.no_grad():  # the pass without gradients is the same recurrence
        torch.testing.assert_close(net.hidden_states(x, h0, reset), hs.detach(), rtol=0, atol=0)
    part = net.hidden_states(x[1:3], h0[1:3], reset, nets=slice(1, 3))  # a slice of the stack
    torch.testing.assert_close(part, hs[1:3], rtol=0, atol=0)


def test_history_returns_the_hidden_projections_that_a_lookup_would_recompute() -> None:
    torch.manual_seed(5)
    net = StackedGRUNet(3, 4, 2, hidden=8)
    x = torch.randn(3, T, 6, 4)
    hs, gh = net.history(x[:2], nets=slice(0, 2))
    torch.testing.assert_close(hs, net.hidden_states(x[:2], nets=slice(0, 2)))
    h_before = torch.cat([torch.zeros(2, 1, 6, 8), hs], dim=1)  # h_{-1} = 0, h_0 .. h_{T-1}
    expected = net.gru_h(h_before.flatten(1, 2), slice(0, 2)).view(2, T + 1, 6, -1)
    torch.testing.assert_close(gh, expected)
    step_x = torch.randn(2, T * 6, 4)  # a one-step lookup from every state of the history
    flat_h = hs.flatten(1, 2)
    given = net.step(step_x, flat_h, nets=slice(0, 2), gh=gh[:, 1:].flatten(1, 2))
    torch.testing.assert_close(given, net.step(step_x, flat_h, nets=slice(0, 2)))
