"""A learner's state by its attributes: what is kept, restored in place, and refused."""

import dataclasses
import io
from collections import deque

import numpy as np
import pytest
import torch
from torch import nn

from ugvbench.algos.core.replay import ReplayBuffer
from ugvbench.algos.core.state import capture, restore


@dataclasses.dataclass
class Hyper:
    lr: float = 1e-3
    batch: int = 32


@dataclasses.dataclass(frozen=True)
class Constant:
    width: float = 2.0


class Holder:
    def __init__(self, seed: int) -> None:
        self.net = nn.Linear(3, 2)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=0.1)
        self.params = list(self.net.parameters())  # aliases the module's parameters
        self.rng = np.random.default_rng(seed)
        self.counts = np.zeros(4, dtype=np.int64)
        self.scale = np.float32(0.5)
        self.steps = 0
        self.hyper = Hyper()
        self.constant = Constant()
        self.window: deque = deque()
        self.names = frozenset({"a", "b"})
        self.pending = None
        self.replay = ReplayBuffer(1000, 3, 2, 2)


def _train(h: Holder, n: int) -> None:
    for _ in range(n):
        x = torch.from_numpy(h.rng.normal(size=(5, 3)).astype(np.float32))
        h.opt.zero_grad()
        h.net(x).pow(2).sum().backward()
        h.opt.step()
        h.counts[h.steps % 4] += 1
        h.steps += 1
        h.window.append(np.full(2, h.steps, dtype=np.float32))
        h.replay.add(x[:2].numpy(), np.ones((2, 2, 2)), np.ones(2), x[:2].numpy(), np.zeros(2))
    h.hyper.lr *= 0.5
    h.scale = np.float32(h.scale * 3)
    h.pending = torch.ones(2)


def _round_trip(tree: dict) -> dict:
    buf = io.BytesIO()
    torch.save(tree, buf)
    buf.seek(0)
    return torch.load(buf, weights_only=True)  # only tensors and plain values


def test_a_restored_object_continues_exactly_as_the_original():
    a = Holder(0)
    _train(a, 7)
    tree = _round_trip(capture(a))
    b = Holder(99)  # another seed: everything that matters must come from the tree
    params_before = b.params[0]
    restore(b, tree)
    assert b.params[0] is params_before and b.params[0] is next(b.net.parameters())
    assert b.steps == 7 and b.hyper == a.hyper and isinstance(b.scale, np.float32)
    assert b.names == a.names and len(b.window) == 7 and b.replay.size == 14
    _train(a, 5)
    _train(b, 5)
    for p, q in zip(a.net.parameters(), b.net.parameters(), strict=True):
        assert torch.equal(p, q)
    assert np.array_equal(a.counts, b.counts) and a.rng.random() == b.rng.random()
    assert np.array_equal(a.replay.obs, b.replay.obs) and a.scale == b.scale


def test_a_replay_keeps_only_its_rows_in_use():
    h = Holder(0)
    _train(h, 3)
    tree = capture(h)
    assert tree["replay"]["attributes"]["obs"]["rows"].shape == (6, 3)  # of 1,000 rows


def test_state_that_cannot_be_kept_is_named():
    h = Holder(0)
    h.callback = lambda: None
    with pytest.raises(TypeError, match="callback: a function cannot be checkpointed"):
        capture(h)
    h.callback = np.array([object()])
    with pytest.raises(TypeError, match="callback: an array of Python objects"):
        capture(h)


def test_a_frozen_dataclass_is_replaced_not_mutated():
    a, b = Holder(0), Holder(0)
    a.constant = Constant(width=5.0)
    restore(b, _round_trip(capture(a)))
    assert b.constant == Constant(width=5.0)
