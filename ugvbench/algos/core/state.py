"""A learner's whole training state as a tree of tensors and plain values, and back.

Checkpoints (:mod:`ugvbench.experiment.checkpoint`) need everything a learner's next step
depends on: networks and their targets, optimisers, the replay, every random generator,
counters, a genetic controller's population, running statistics, a rollout in progress. Rather
than each method listing its state (and a forgotten field silently breaking a resumed run), the
state is read from the object's attributes, recursively:

- ``nn.Module`` and ``torch.optim.Optimizer``: their own ``state_dict``;
- tensors, NumPy arrays (as tensors, their dtype kept), NumPy and torch generators (their
  state), NumPy scalars (with their dtype), Python scalars and strings, dataclasses (a config
  that a controller changes), lists, tuples, deques, dicts and sets of these;
- any other object with a ``__dict__``: its attributes, recursively (a replay, a controller).
  A replay declares ``filled_arrays`` (attribute names) and ``filled_rows()``: only the rows in
  use are kept, so a checkpoint costs the replay's contents, not its capacity.

Anything else is a :class:`TypeError` naming the attribute, so a method that holds a new kind
of state fails its checkpoint test instead of resuming wrongly. The tree loads with
``torch.load(..., weights_only=True)``: it holds only tensors, containers and plain values.

:func:`restore` writes a tree back into a learner built the same way (same spec, config and
seed), in place wherever it can: modules, optimisers, tensors and arrays keep their identity,
so the parameters an optimiser holds and lists that alias a module's parameters stay valid.

A captured tree shares memory with the object (no copy of a replay's hundreds of megabytes):
write it (``torch.save``) before the object changes again.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Iterable
from typing import Any

import numpy as np
import torch
from torch import nn

__all__ = ["capture", "restore"]

_PLAIN = (bool, int, float, str, type(None))
_TAG = "__kind__"


def capture(obj: Any, exclude: Iterable[str] = ()) -> dict[str, Any]:
    """The attributes of ``obj`` (but ``exclude``) as a tree of tensors and plain values."""
    skip, filled = set(exclude), set(getattr(obj, "filled_arrays", ()))
    tree: dict[str, Any] = {}
    for name, value in vars(obj).items():
        if name in skip:
            continue
        if name in filled:  # a replay's arrays: the rows in use
            rows = np.ascontiguousarray(value[: obj.filled_rows()])  # a view: no copy
            tree[name] = {_TAG: "filled", "rows": torch.from_numpy(rows)}
        else:
            tree[name] = _capture(value, name)
    return tree


def restore(obj: Any, tree: dict[str, Any]) -> None:
    """Write a :func:`capture` tree back into ``obj``'s attributes (in place where it can)."""
    filled = set(getattr(obj, "filled_arrays", ()))
    for name, saved in tree.items():
        current = getattr(obj, name, None)
        if name in filled:
            rows = saved["rows"].numpy()
            current[: len(rows)] = rows
            continue
        setattr(obj, name, _restore(current, saved, name))


_SEQUENCES = {list: "list", tuple: "tuple", deque: "deque"}
_SEQUENCE_TYPES = {"list": list, "tuple": tuple, "deque": deque}


def _capture(value: Any, path: str) -> Any:
    if isinstance(value, np.generic):  # before the plain types: np.float64 is a float
        return {_TAG: "npscalar", "dtype": value.dtype.str, "value": value.item()}
    if isinstance(value, _PLAIN):
        return value
    if isinstance(value, nn.Module):
        return {_TAG: "module", "state": value.state_dict()}
    if isinstance(value, torch.optim.Optimizer):
        return {_TAG: "optimizer", "state": value.state_dict()}
    if isinstance(value, torch.Tensor):
        return value.detach()
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise TypeError(f"{path}: an array of Python objects cannot be checkpointed")
        return {_TAG: "ndarray", "data": torch.from_numpy(np.ascontiguousarray(value))}
    if isinstance(value, np.random.Generator):
        return {_TAG: "generator", "state": value.bit_generator.state}
    if isinstance(value, torch.Generator):
        return {_TAG: "torch_generator", "state": value.get_state()}
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        names = [f.name for f in dataclasses.fields(value)]
        fields = {n: _capture(getattr(value, n), f"{path}.{n}") for n in names}
        return {_TAG: "dataclass", "fields": fields}
    if type(value) in _SEQUENCES:
        items = [_capture(v, f"{path}[{i}]") for i, v in enumerate(value)]
        return {_TAG: _SEQUENCES[type(value)], "items": items}
    if isinstance(value, frozenset | set):
        return {_TAG: type(value).__name__, "items": sorted(value)}
    if isinstance(value, dict):
        if not all(isinstance(k, str | int) for k in value):
            raise TypeError(f"{path}: a dict with keys other than str and int")
        return {_TAG: "dict", "items": {k: _capture(v, f"{path}[{k!r}]") for k, v in value.items()}}
    if hasattr(value, "__dict__") and not callable(value):
        return {_TAG: "object", "attributes": capture(value)}
    raise TypeError(f"{path}: a {type(value).__name__} cannot be checkpointed")


def _restore(current: Any, saved: Any, path: str) -> Any:
    if isinstance(saved, torch.Tensor):
        if (
            isinstance(current, torch.Tensor)
            and current.shape == saved.shape
            and current.dtype == saved.dtype
        ):
            with torch.no_grad():
                current.copy_(saved)
            return current
        return saved.clone()
    if not isinstance(saved, dict) or _TAG not in saved:
        return saved
    kind = saved[_TAG]
    if kind in ("module", "optimizer"):
        if current is None:
            raise TypeError(f"{path}: the learner has no {kind} to load the checkpoint into")
        current.load_state_dict(saved["state"])
        return current
    if kind == "ndarray":
        data = saved["data"].numpy()
        same = isinstance(current, np.ndarray) and current.shape == data.shape
        if same and current.dtype == data.dtype:
            current[...] = data
            return current
        return data.copy()
    if kind == "npscalar":
        return np.dtype(saved["dtype"]).type(saved["value"])
    if kind == "generator":
        if not isinstance(current, np.random.Generator):
            raise TypeError(f"{path}: the learner has no generator to restore")
        current.bit_generator.state = saved["state"]
        return current
    if kind == "torch_generator":
        current.set_state(saved["state"])
        return current
    if kind == "dataclass":
        values = {
            name: _restore(getattr(current, name), value, f"{path}.{name}")
            for name, value in saved["fields"].items()
        }
        if current.__dataclass_params__.frozen:  # a constant: a new one of the saved values
            return dataclasses.replace(current, **values)
        for name, value in values.items():
            setattr(current, name, value)
        return current
    if kind in ("list", "tuple", "deque"):
        items = saved["items"]
        now = list(current) if isinstance(current, list | tuple | deque) else []
        if len(now) != len(items):
            now = [None] * len(items)
        out = [
            _restore(c, s, f"{path}[{i}]") for i, (c, s) in enumerate(zip(now, items, strict=True))
        ]
        return _SEQUENCE_TYPES[kind](out)
    if kind in ("set", "frozenset"):
        return {"set": set, "frozenset": frozenset}[kind](saved["items"])
    if kind == "dict":
        now = current if isinstance(current, dict) else {}
        return {k: _restore(now.get(k), v, f"{path}[{k!r}]") for k, v in saved["items"].items()}
    if kind == "object":
        if current is None:
            raise TypeError(f"{path}: the learner has no object to load the checkpoint into")
        restore(current, saved["attributes"])
        return current
    raise TypeError(f"{path}: unknown checkpoint entry {kind!r}")
