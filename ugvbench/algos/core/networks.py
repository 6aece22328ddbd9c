"""Networks evaluated for all agents at once: stacked weights, one batched matmul per layer.

Every agent keeps its own parameters (SPEC 7: separate networks per agent); they live in one
tensor of shape (n_nets, in, out) per layer, so that the forward pass of all agents is a single
``torch.baddbmm``. An agent whose input is shorter than the stack's (UGV and BS observations
differ) gets zero-padded inputs: the padded weights see zero inputs, receive zero gradients and
never change, so each agent computes exactly its own MLP. Initialisation uses each agent's true
fan-in, as ``torch.nn.Linear`` would.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["SplitInput", "StackedLinear", "StackedMLP", "per_network"]


def per_network(x: torch.Tensor, n: int, nets: slice | None = None) -> torch.Tensor:
    """Inputs (k, N, in) of the k networks evaluated (all ``n``, or the slice ``nets``); an
    input (N, in) shared by all of them is expanded (no copy) to that shape."""
    if x.dim() != 2:
        return x
    k = n if nets is None else len(range(n)[nets])
    return x.unsqueeze(0).expand(k, -1, -1)


class StackedLinear(nn.Module):
    """``n`` independent linear layers applied to inputs shaped (n, N, in). With ``init=False``
    the parameters start at zero and draw nothing from torch's generator (for a caller that
    initialises them its own way)."""

    def __init__(
        self,
        n: int,
        in_dim: int,
        out_dim: int,
        fan_in: Sequence[int] | None = None,
        init: bool = True,
    ):
        super().__init__()
        self.weight = nn.Parameter(torch.zeros(n, in_dim, out_dim))
        self.bias = nn.Parameter(torch.zeros(n, 1, out_dim))
        if not init:
            return
        fans = list(fan_in) if fan_in is not None else [in_dim] * n
        with torch.no_grad():
            for i, f in enumerate(fans):  # torch.nn.Linear's default init, per network
                bound = 1.0 / math.sqrt(f)
                self.weight[i].uniform_(-bound, bound)
                self.weight[i, f:].zero_()  # padded inputs
                self.bias[i].uniform_(-bound, bound)

    def forward(self, x: torch.Tensor, nets: slice | None = None) -> torch.Tensor:
        """(n, N, in) -> (n, N, out); with ``nets``, only those networks (x holds their inputs).

        A single output (a critic's value) is a multiply and a sum over the inputs: torch's
        batched matmul takes a slow path for one column, about three times slower forward and
        backward at a minibatch of 512.
        """
        w = self.weight if nets is None else self.weight[nets]
        b = self.bias if nets is None else self.bias[nets]
        if w.shape[-1] == 1:
            return (x * w.transpose(1, 2)).sum(dim=-1, keepdim=True) + b
        return torch.baddbmm(b, x, w)


#: An input given in two parts: (shared (N, s), own (k, N, in - s)); each network's input is
#: ``[shared, own[i]]`` along the features (:meth:`StackedMLP.forward`).
SplitInput = tuple[torch.Tensor, torch.Tensor]


class StackedMLP(nn.Module):
    """``n`` MLPs ``in -> hidden x layers -> out`` with ReLU, evaluated together (SPEC 7)."""

    def __init__(
        self,
        n: int,
        in_dim: int,
        out_dim: int,
        hidden: int = 64,
        layers: int = 2,
        fan_in: Sequence[int] | None = None,
    ):
        super().__init__()
        dims = [in_dim] + [hidden] * layers
        self.net = nn.ModuleList(
            [
                StackedLinear(n, dims[i], dims[i + 1], fan_in if i == 0 else None)
                for i in range(layers)
            ]
            + [StackedLinear(n, dims[-1], out_dim)]
        )
        self.n = n

    def forward(self, x: torch.Tensor | SplitInput, nets: slice | None = None) -> torch.Tensor:
        """(n, N, in) -> (n, N, out); an input (N, in) is shared by all the networks evaluated.

        ``nets`` evaluates only a slice of the stack (e.g. each agent's first twin critic).
        ``x`` may be a :data:`SplitInput` ``(shared, own)``: the first layer then multiplies the
        shared part once per network, without building the concatenated input, and no
        gradient is formed for it (a critic's observations in an actor loss, where only the
        own part, the actions, carries one).
        """
        first, rest = self.net[0], self.net[1:]
        if isinstance(x, tuple):
            shared, own = x
            s = shared.shape[-1]
            w = first.weight if nets is None else first.weight[nets]
            b = first.bias if nets is None else first.bias[nets]
            h = torch.baddbmm(b, per_network(shared, self.n, nets), w[:, :s])
            x = torch.baddbmm(h, own, w[:, s:])
        else:
            x = first(per_network(x, self.n, nets), nets)
        for layer in rest:
            # in place: a linear layer's backward needs its inputs, not its output
            x = layer(torch.relu_(x), nets)
        return x
