"""Stacked networks equal separate per-agent MLPs, padding included."""

import torch
from torch import nn

from ugvbench.algos.core import StackedMLP


def _separate(stacked: StackedMLP, i: int, in_dim: int) -> nn.Sequential:
    """Agent i's MLP as ordinary nn.Linear layers with the stacked weights."""
    layers = [m for m in stacked.net if hasattr(m, "weight")]
    mods: list[nn.Module] = []
    for k, layer in enumerate(layers):
        w = layer.weight[i]
        if k == 0:
            w = w[:in_dim]
        lin = nn.Linear(w.shape[0], w.shape[1])
        with torch.no_grad():
            lin.weight.copy_(w.T)
            lin.bias.copy_(layer.bias[i, 0])
        mods += [lin, nn.ReLU()]
    return nn.Sequential(*mods[:-1])


def test_stacked_forward_equals_separate_mlps_with_padding():
    torch.manual_seed(0)
    dims = [27, 23]
    net = StackedMLP(2, 27, 2, hidden=64, layers=2, fan_in=dims)
    x1, x2 = torch.randn(5, 27), torch.randn(5, 23)
    stacked_in = torch.zeros(2, 5, 27)
    stacked_in[0], stacked_in[1, :, :23] = x1, x2
    out = net(stacked_in)
    torch.testing.assert_close(out[0], _separate(net, 0, 27)(x1))
    torch.testing.assert_close(out[1], _separate(net, 1, 23)(x2))


def test_padded_inputs_get_no_gradient_and_stay_zero():
    net = StackedMLP(2, 27, 2, fan_in=[27, 23])
    first = net.net[0]
    assert torch.all(first.weight[1, 23:] == 0)
    x = torch.zeros(2, 8, 27)
    x[:, :, :23] = torch.randn(2, 8, 23)
    x[0, :, 23:] = torch.randn(8, 4)
    net(x).sum().backward()
    assert torch.all(first.weight.grad[1, 23:] == 0)
    assert torch.any(first.weight.grad[0, 23:] != 0)


def test_init_uses_each_agents_fan_in():
    torch.manual_seed(1)
    net = StackedMLP(2, 400, 1, fan_in=[400, 4])
    w = net.net[0].weight
    assert w[0].abs().max() <= 1 / 400**0.5 + 1e-7
    assert w[1, :4].abs().max() > 1 / 400**0.5  # bound 1/sqrt(4) = 0.5


def test_shared_input_is_broadcast_to_every_network():
    net = StackedMLP(3, 6, 1)
    x = torch.randn(4, 6)
    torch.testing.assert_close(net(x), net(x.unsqueeze(0).expand(3, -1, -1)))


def test_a_single_output_equals_separate_mlps_forward_and_backward():
    """A one-output layer (a critic's value) is a multiply and a sum, not a matmul: the same
    values and the same gradients as nn.Linear, inputs included."""
    torch.manual_seed(2)
    net = StackedMLP(2, 7, 1, hidden=16, layers=2)
    x = torch.randn(2, 9, 7, requires_grad=True)
    net(x).sum().backward()
    for i in range(2):
        xi = x[i].detach().clone().requires_grad_(True)
        ref = _separate(net, i, 7)
        torch.testing.assert_close(net(x)[i], ref(xi))
        ref(xi).sum().backward()
        torch.testing.assert_close(x.grad[i], xi.grad)
        last = [m for m in ref if isinstance(m, nn.Linear)][-1]
        torch.testing.assert_close(net.net[-1].weight.grad[i, :, 0], last.weight.grad[0])
        torch.testing.assert_close(net.net[-1].bias.grad[i, 0], last.bias.grad)


def test_a_split_input_equals_its_concatenation_and_forms_no_gradient_for_the_shared_part():
    torch.manual_seed(3)
    net = StackedMLP(3, 10, 1, hidden=8, layers=2)
    shared, own = torch.randn(5, 6), torch.randn(3, 5, 4, requires_grad=True)
    whole = torch.cat([shared.unsqueeze(0).expand(3, -1, -1), own], dim=-1)
    torch.testing.assert_close(net((shared, own)), net(whole))
    (g_split,) = torch.autograd.grad(net((shared, own)).sum(), own)
    (g_whole,) = torch.autograd.grad(net(whole).sum(), own)
    torch.testing.assert_close(g_split, g_whole)
    first = slice(0, 2)  # a slice of the stack (each agent's first twin critic)
    torch.testing.assert_close(net((shared, own[first]), nets=first), net(whole[first], first))


def test_in_place_relus_keep_every_gradient_exact():
    torch.manual_seed(4)
    net = StackedMLP(2, 5, 3, hidden=6, layers=3).double()
    x = torch.randn(2, 4, 5, dtype=torch.float64, requires_grad=True)
    params = (x, *net.parameters())
    assert torch.autograd.gradcheck(lambda x, *p: net(x), params)
