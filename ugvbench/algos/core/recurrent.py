"""Recurrent networks for all agents at once: one module for R-MADDPG, RMATD3 and RMAPPO.

:class:`StackedGRUNet` is ``n`` networks ``in -> (layers - 1) ReLU layers -> GRU(hidden) ->
linear out``, stacked like :class:`~ugvbench.algos.core.networks.StackedMLP` (one batched
matmul per layer for all networks; shorter inputs zero-padded, initialised with their true
fan-in). The GRU cell is ``torch.nn.GRU``'s (gates r, z, n), e_t the encoded input:

    r, z = sigmoid(W_ir,iz e_t + b_i + W_hr,hz h_{t-1} + b_h)
    n    = tanh(W_in e_t + b_in + r * (W_hn h_{t-1} + b_hn))
    h_t  = (1 - z) * n + z * h_{t-1}

written by hand on stacked layers and looped over the steps, with the input projections of all
steps computed at once. Each method keeps its reference's initialisation of the GRU weights:
``gru_init="uniform"`` is ``torch.nn.GRU``'s U(-1/sqrt(H), 1/sqrt(H)) for weights and biases
(marlbenchmark/off-policy, R-MADDPG and RMATD3); ``"orthogonal"`` gives each network's
weights orthogonal columns and zero biases (marlbenchmark/on-policy, RMAPPO). The ReLU and
output layers have PyTorch's default initialisation in both.

The sequence pass (:meth:`StackedGRUNet.hidden_states`) runs the recurrence in TorchScript,
and with gradients through :class:`GRUSequence`, whose backward through time is written out:
with g_t = dL/dh_t (from the outputs and from step t + 1),

    d n-pre = g_t (1 - z) (1 - n^2),   d z-pre = g_t (h_{t-1} - n) z (1 - z),
    d r-pre = d n-pre (W_hn h_{t-1} + b_hn) r (1 - r),   d (W_hn h_{t-1} + b_hn) = d n-pre r,
    g_{t-1} += g_t z + [d r-pre, d z-pre, d n-pre r] W_h^T,

and the gradients of W_h and b_h summed over all steps in one batched matmul. It agrees with
autograd through the cell to float rounding (``torch.addcmul`` rounds once where the cell
rounds twice): about 1e-7 relative, in outputs and gradients. The single-step
:meth:`StackedGRUNet.cell` is the same cell through autograd (acting, one-step lookups);
:meth:`StackedGRUNet.history` also returns the hidden projections W_h h + b_h that the
recurrence computes, so that a one-step lookup from a replayed history does not compute them
again (R-MADDPG's target and actor loss).

Timings, one thread of the shared 2-core test machine (thread CPU time, median of 7 rounds,
hidden 64, 4 networks), forward and backward of the recurrence: 25 steps of 16 episodes
(R-MADDPG's minibatch), 10.3 ms with autograd through the cell loop against 6.4 ms here (3.7
against 2.3 ms without gradients); RMAPPO's 10 steps of 160 chunks, 18.8 against 17.8 ms
(7.2 against 6.5), where the matmuls and the elementwise kernels themselves dominate.
TorchScript is most of the gain at 16 episodes: Python's per-operation overhead is of the
order of the kernels there, and the same backward written in Python was only 1.2 times as
fast as autograd. Batching the backward's elementwise work over all steps at once was slower
at RMAPPO's size (tensors beyond the L2 cache). Earlier measurements: one fused
``torch.nn.GRU`` per agent (a Python loop over agents) was twice as slow as the cell loop, one
block-diagonal ``torch.nn.GRU`` slower still, and ``torch.func.vmap`` over ``torch.nn.GRU``
fails (``aten::gru`` has no batching rule).
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Any

import torch
from torch import Tensor, nn

from ugvbench.algos.core.networks import StackedLinear, per_network

__all__ = ["GRU_INITS", "GRUSequence", "StackedGRUNet", "gru_sequence"]

#: The GRU weight initialisations of the references.
GRU_INITS = ("uniform", "orthogonal")


def _recurrence(
    gi: Tensor,
    h: Tensor,
    w_h: Tensor,
    b_h: Tensor,
    keep: Tensor | None,
    resets: list[bool],
    save: bool,
    project: bool,
) -> list[Tensor]:
    """The cell over steps t of input gates ``gi`` (k, T, N, 3H) from ``h`` (k, N, H): [h_t
    stacked (k, T, N, H)]; with ``project``, then W_h h + b_h of h_{-1} = ``h`` .. h_{T-1}
    (k, T + 1, N, 3H); with ``save``, then per step h_{t-1}, [r, z], n, W_hn h_{t-1} + b_hn.
    ``keep`` (T, N, 1) zeroes the state before the steps flagged in ``resets``."""
    hidden = h.shape[-1]
    hs: list[Tensor] = []
    ghs: list[Tensor] = []
    saved: list[Tensor] = []
    for step in range(gi.shape[1]):
        if resets[step] and keep is not None:
            h = h * keep[step]
        gi_t = gi[:, step]
        gh = torch.baddbmm(b_h, h, w_h)
        if project:
            ghs.append(gh)
        rz = torch.sigmoid(gi_t[..., : 2 * hidden] + gh[..., : 2 * hidden])
        r, z = rz[..., :hidden], rz[..., hidden:]
        gh_n = gh[..., 2 * hidden :]
        n = torch.tanh(torch.addcmul(gi_t[..., 2 * hidden :], r, gh_n))
        if save:
            saved += [h, rz, n, gh_n]
        h = torch.addcmul(n, z, h - n)  # (1 - z) n + z h
        hs.append(h)
    out = [torch.stack(hs, dim=1)]
    if project:
        ghs.append(torch.baddbmm(b_h, h, w_h))
        out.append(torch.stack(ghs, dim=1))
    return out + saved


def _backward_through_time(
    grad_hs: Tensor,
    saved: list[Tensor],
    w_h: Tensor,
    keep: Tensor | None,
    resets: list[bool],
    need_h0: bool,
) -> list[Tensor]:
    """The module docstring's backward, last step first: [dL/d gi (k, T, N, 3H),
    dL/d(W_hn h_{t-1} + b_hn) (k, T, N, H)], then dL/dh0 (k, N, H) with ``need_h0``."""
    t, hidden = grad_hs.shape[1], grad_hs.shape[-1]
    w_t = w_h.transpose(1, 2)
    g = grad_hs[:, t - 1]
    grad_gi: list[Tensor] = []
    grad_gh_n: list[Tensor] = []
    grad_h0: list[Tensor] = []
    for step in range(t - 1, -1, -1):
        h, rz, n, gh_n = (
            saved[4 * step],
            saved[4 * step + 1],
            saved[4 * step + 2],
            saved[4 * step + 3],
        )
        r, z = rz[..., :hidden], rz[..., hidden:]
        gz = g * z
        g_1mz = g - gz  # g (1 - z)
        d_n = torch.addcmul(g_1mz, g_1mz * n, n, value=-1.0)  # g (1 - z) (1 - n^2)
        d_gh_n = d_n * r
        d_r = d_gh_n * gh_n
        d_r = torch.addcmul(d_r, d_r, r, value=-1.0)  # d_n gh_n r (1 - r)
        d_z = gz * (h - n)
        d_z = torch.addcmul(d_z, d_z, z, value=-1.0)  # g (h - n) z (1 - z)
        grad_gi.append(torch.cat([d_r, d_z, d_n], dim=-1))
        grad_gh_n.append(d_gh_n)
        if step > 0 or need_h0:
            back = torch.baddbmm(gz, torch.cat([d_r, d_z, d_gh_n], dim=-1), w_t)
            if resets[step] and keep is not None:
                back = back * keep[step]
            if step > 0:
                g = grad_hs[:, step - 1] + back
            else:
                grad_h0.append(back)
    grad_gi.reverse()
    grad_gh_n.reverse()
    return [torch.stack(grad_gi, dim=1), torch.stack(grad_gh_n, dim=1)] + grad_h0  # noqa: RUF005


with warnings.catch_warnings():  # TorchScript is deprecated, but removes most of the loops'
    warnings.simplefilter("ignore", DeprecationWarning)  # Python overhead (module docstring)
    _recurrence = torch.jit.script(_recurrence)
    _backward_through_time = torch.jit.script(_backward_through_time)


class GRUSequence(torch.autograd.Function):
    """The GRU recurrence over whole sequences with the module docstring's backward through
    time: ``apply(gi, h0, w_h, b_h, keep, resets)`` -> h_t (k, T, N, H)."""

    @staticmethod
    def forward(  # type: ignore[override]
        ctx: Any,
        gi: Tensor,
        h0: Tensor,
        w_h: Tensor,
        b_h: Tensor,
        keep: Tensor | None,
        resets: list[bool],
    ) -> Tensor:
        hs, *saved = _recurrence(gi, h0, w_h, b_h, keep, resets, True, False)
        ctx.save_for_backward(w_h, keep, *saved)
        ctx.resets = resets
        return hs

    @staticmethod
    def backward(ctx: Any, grad_hs: Tensor) -> tuple[Tensor | None, ...]:  # type: ignore[override]
        w_h, keep, *saved = ctx.saved_tensors
        grad_gi, grad_gh_n, *grad_h0 = _backward_through_time(
            grad_hs.contiguous(), saved, w_h, keep, ctx.resets, ctx.needs_input_grad[1]
        )
        k, t, n, h3 = grad_gi.shape
        hidden = h3 // 3
        h_prev = torch.stack(saved[0::4], dim=1).view(k, t * n, hidden).transpose(1, 2)
        grad_rz = grad_gi.view(k, t * n, h3)[..., : 2 * hidden]  # = dL/d(W_h h + b_h) for r, z
        grad_gh_n = grad_gh_n.view(k, t * n, hidden)
        grad_w = torch.cat([torch.bmm(h_prev, grad_rz), torch.bmm(h_prev, grad_gh_n)], dim=-1)
        grad_b = torch.cat([grad_rz.sum(1), grad_gh_n.sum(1)], dim=-1).unsqueeze(1)
        return grad_gi, (grad_h0[0] if grad_h0 else None), grad_w, grad_b, None, None


def gru_sequence(
    gi: Tensor, h0: Tensor, w_h: Tensor, b_h: Tensor, reset: Tensor | None = None
) -> Tensor:
    """h_t (k, T, N, H) from input gates ``gi`` (k, T, N, 3H), states ``h0`` (k, N, H) and the
    hidden weights ``w_h`` (k, H, 3H), ``b_h`` (k, 1, 3H); ``reset`` (T, N) is 1 where the
    state is zeroed before the step. Through :class:`GRUSequence` when a gradient is needed."""
    keep = None if reset is None else (1.0 - reset).unsqueeze(-1)  # (T, N, 1)
    resets = [False] * gi.shape[1] if reset is None else (reset > 0).any(dim=1).tolist()
    inputs = (gi, h0, w_h, b_h)
    if torch.is_grad_enabled() and any(x.requires_grad for x in inputs):
        return GRUSequence.apply(*inputs, keep, resets)
    return _recurrence(*inputs, keep, resets, False, False)[0]


class StackedGRUNet(nn.Module):
    """``n`` recurrent networks evaluated together; see the module docstring.

    Inputs are (k, ..., in) for the k networks evaluated (all, or the slice ``nets``), or
    (..., in) shared by all of them. Sequences are time first: (k, T, N, in).
    """

    def __init__(
        self,
        n: int,
        in_dim: int,
        out_dim: int,
        hidden: int = 64,
        layers: int = 2,
        fan_in: Sequence[int] | None = None,
        gru_init: str = "uniform",
    ) -> None:
        super().__init__()
        if layers < 2:
            raise ValueError(f"layers: need at least 2 (ReLU layers, then the GRU), got {layers}")
        if gru_init not in GRU_INITS:
            raise ValueError(f"gru_init: one of {GRU_INITS}, got {gru_init!r}")
        dims = [in_dim] + [hidden] * (layers - 1)
        self.encoder = nn.ModuleList(
            [
                StackedLinear(n, dims[i], dims[i + 1], fan_in if i == 0 else None)
                for i in range(layers - 1)
            ]
        )
        uniform = gru_init == "uniform"
        self.gru_in = StackedLinear(n, hidden, 3 * hidden, init=uniform)  # W_i, b_i
        self.gru_h = StackedLinear(n, hidden, 3 * hidden, init=uniform)  # W_h, b_h
        if not uniform:
            with torch.no_grad():  # orthogonal weights per network; the biases stay zero
                for w in (*self.gru_in.weight, *self.gru_h.weight):
                    w.copy_(nn.init.orthogonal_(torch.empty(3 * hidden, w.shape[0])).T)
        self.head = StackedLinear(n, hidden, out_dim)
        self.n, self.hidden = n, hidden

    def input_gates(self, x: torch.Tensor, nets: slice | None = None) -> torch.Tensor:
        """W_i e + b_i for inputs (k, M, in) or shared (M, in): (k, M, 3 hidden)."""
        x = per_network(x, self.n, nets)
        for layer in self.encoder:
            x = torch.relu(layer(x, nets))
        return self.gru_in(x, nets)

    def cell(
        self,
        gi: torch.Tensor,
        h: torch.Tensor,
        nets: slice | None = None,
        gh: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """One GRU step from input gates ``gi`` (k, M, 3H) and hidden states ``h`` (k, M, H);
        ``gh`` is W_h h + b_h where it is known (:meth:`history`)."""
        gi_rz, gi_n = gi.split([2 * self.hidden, self.hidden], dim=-1)
        gh = self.gru_h(h, nets) if gh is None else gh
        gh_rz, gh_n = gh.split([2 * self.hidden, self.hidden], dim=-1)
        r, z = torch.sigmoid(gi_rz + gh_rz).chunk(2, dim=-1)
        n = torch.tanh(gi_n + r * gh_n)
        return n + z * (h - n)  # (1 - z) n + z h

    def step(
        self,
        x: torch.Tensor,
        h: torch.Tensor,
        nets: slice | None = None,
        gh: torch.Tensor | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """One step from hidden states ``h`` (k, M, H): outputs (k, M, out) and the new states;
        ``gh`` as :meth:`cell`'s."""
        h = self.cell(self.input_gates(x, nets), h, nets, gh)
        return self.head(h, nets), h

    def _hidden_weights(self, nets: slice | None) -> tuple[torch.Tensor, torch.Tensor]:
        """W_h, b_h of the networks evaluated."""
        w_h, b_h = self.gru_h.weight, self.gru_h.bias
        return (w_h, b_h) if nets is None else (w_h[nets], b_h[nets])

    def _sequence_gates(self, x: torch.Tensor, nets: slice | None) -> torch.Tensor:
        """Input gates (k, T, N, 3H) of sequences (k, T, N, in) or shared (T, N, in)."""
        t, n = x.shape[-3], x.shape[-2]
        gi = self.input_gates(x.reshape(*x.shape[:-3], t * n, x.shape[-1]), nets)
        return gi.view(gi.shape[0], t, n, -1)

    @torch.no_grad()
    def history(
        self, x: torch.Tensor, nets: slice | None = None
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Without gradients, from zero states: h_t after each step t (k, T, N, H), and the
        hidden projections W_h h + b_h of h_{-1} = 0, h_0, .., h_{T-1} (k, T + 1, N, 3H), which
        the recurrence computes anyway, for one-step lookups from these states (``gh``)."""
        gi = self._sequence_gates(x, nets)
        h = gi.new_zeros(gi.shape[0], gi.shape[2], self.hidden)
        hs, gh = _recurrence(
            gi, h, *self._hidden_weights(nets), None, [False] * gi.shape[1], False, True
        )
        return hs, gh

    def hidden_states(
        self,
        x: torch.Tensor,
        h: torch.Tensor | None = None,
        reset: torch.Tensor | None = None,
        nets: slice | None = None,
    ) -> torch.Tensor:
        """h_t after each step t, (k, T, N, H), over sequences (k, T, N, in) or shared
        (T, N, in), from states ``h`` (k, N, H) (default zero); ``reset`` (T, N) is 1 where the
        state is zeroed before the step (an episode's start inside the sequence)."""
        gi = self._sequence_gates(x, nets)
        if h is None:
            h = gi.new_zeros(gi.shape[0], gi.shape[2], self.hidden)
        return gru_sequence(gi, h, *self._hidden_weights(nets), reset)

    def forward(
        self,
        x: torch.Tensor,
        h: torch.Tensor | None = None,
        reset: torch.Tensor | None = None,
        nets: slice | None = None,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Outputs (k, T, N, out) over sequences, and the final states (k, N, H); the
        arguments are :meth:`hidden_states`'."""
        hs = self.hidden_states(x, h, reset, nets)
        k, t, n, _ = hs.shape
        return self.head(hs.flatten(1, 2), nets).view(k, t, n, -1), hs[:, -1]
