"""Strict config values: each field's declared type without coercion, finite numbers only, and
sanity bounds, with errors that name the field.

Specs (TOML) and the command line (``--set`` / ``--env``, read as JSON) hand values over as
data. Python dataclasses would take ``"8"``, ``true`` or ``16.5`` for an integer field and
``inf`` or ``nan`` for a rate, and the run would then crash inside a worker, or finish with NaN
returns marked complete. :func:`check_dataclass_values` validates such values against the
dataclass's type hints with pydantic in strict mode (an integer is accepted where a float is
declared; a list where a tuple is, since neither TOML nor JSON has tuples), refuses non-finite
numbers, and bounds the fields that size memory (:data:`SIZE_LIMITS`), every other integer
(:data:`INT_LIMIT`), rates (:data:`RATE_LIMIT`) and every other float (:data:`FLOAT_LIMIT`).
The algorithm registry applies it to every method's config; the environment's pydantic config
is strict by itself (:mod:`ugvbench.env.config`).
"""

from __future__ import annotations

import functools
import math
import typing
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from pydantic import ConfigDict, TypeAdapter, ValidationError

__all__ = [
    "FLOAT_LIMIT",
    "INT_LIMIT",
    "PETTINGZOO_INT_LIMIT",
    "PETTINGZOO_LIMITS",
    "PETTINGZOO_RANGES",
    "RATE_LIMIT",
    "SIZE_LIMITS",
    "FieldError",
    "as_tuples",
    "check_dataclass_values",
    "check_pettingzoo_args",
]

#: Upper bounds of the fields that size arrays or networks: far above any published setting
#: (the paper: batch 512, buffer 1e6, 2 x 64 units), low enough that a typo (``1e20``,
#: ``2**63 - 1``) is named here rather than failing as "array is too big" inside a worker.
SIZE_LIMITS: dict[str, int] = {
    "batch_size": 65_536,
    "buffer_size": 10_000_000,
    "hidden": 1_024,
    "layers": 8,
    "hypernet_embed": 1_024,
    "mixing_embed": 1_024,
    "n_atoms": 1_001,
    "n_step": 1_000,
    "ppo_epoch": 1_000,
    "num_mini_batch": 1_024,
    "data_chunk_length": 1_000,
}
#: The bound of every other integer field (steps, cadences, counts).
INT_LIMIT = 1_000_000_000
#: Rates and mixing coefficients: a learning rate above 1 (``1e3`` for ``1e-3``) or a Polyak
#: ``tau`` above 1 is a typo.
RATE_LIMIT = 1.0
#: The bound of every other float field's magnitude.
FLOAT_LIMIT = 1e9


def _float_limit(name: str) -> float:
    return RATE_LIMIT if name == "tau" or name == "lr" or name.endswith("_lr") else FLOAT_LIMIT


_STRICT = ConfigDict(strict=True, allow_inf_nan=False)


class FieldError(ValueError):
    """A config value that its field does not admit; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


@functools.cache
def _adapter(hint: Any) -> TypeAdapter[Any]:
    return TypeAdapter(hint, config=_STRICT)


def as_tuples(value: Any) -> Any:
    """Lists (TOML's and JSON's arrays) as the tuples a config declares, nested."""
    return tuple(as_tuples(v) for v in value) if isinstance(value, list) else value


def _describe(err: ValidationError) -> str:
    e = err.errors()[0]
    where = "".join(f"[{i}]" for i in e["loc"])
    return f"{e['msg'].replace('Input should', 'should')}{f' at {where}' if where else ''}"


def check_dataclass_values(cls: type, values: Mapping[str, Any], owner: str) -> dict[str, Any]:
    """``values`` (field -> value) checked against the fields of dataclass ``cls``: the values
    as the fields declare them (ints where floats are declared become floats, lists tuples).

    Raises :class:`FieldError` for an unknown field (naming the allowed ones, with ``owner``,
    e.g. "maddpg config"), a value of the wrong type, a non-finite number or a size past its
    bound."""
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - allowed)
    if unknown:
        raise FieldError(unknown[0], f"not a field of the {owner}; allowed: {sorted(allowed)}")
    hints = _hints(cls)
    out = {}
    for name, value in values.items():
        try:
            checked = _adapter(hints[name]).validate_python(as_tuples(value))
        except ValidationError as err:
            raise FieldError(name, f"{_describe(err)}, got {value!r}") from None
        if isinstance(checked, int) and not isinstance(checked, bool):
            limit = SIZE_LIMITS.get(name, INT_LIMIT)
            if abs(checked) > limit:
                raise FieldError(name, f"must be at most {limit:,} in size, got {checked:,}")
        for x in _floats(checked):
            if abs(x) > _float_limit(name):
                raise FieldError(name, f"must be at most {_float_limit(name):g} in size, got {x:g}")
        out[name] = checked
    return out


def _floats(value: Any) -> list[float]:
    if isinstance(value, float):
        return [value]
    if isinstance(value, tuple):
        return [x for v in value for x in _floats(v)]
    return []


#: Bounds of a PettingZoo environment's integer arguments (its own types are checked when it
#: is built): mpe2's agent count and episode length, and any other integer.
PETTINGZOO_LIMITS: dict[str, int] = {"N": 64, "max_cycles": 10_000}
PETTINGZOO_INT_LIMIT = 1_000_000
#: The ranges of mpe2's numeric arguments, checked before the environment is built (mpe2's own
#: checks are assertions, and a count of 0 fails deep inside its world): the agent count, the
#: episode length, simple_spread's share of local reward, the other scenarios' entity counts.
PETTINGZOO_RANGES: dict[str, tuple[float, float]] = {
    "N": (1, PETTINGZOO_LIMITS["N"]),
    "max_cycles": (1, PETTINGZOO_LIMITS["max_cycles"]),
    "local_ratio": (0.0, 1.0),
    "num_good": (1, 64),
    "num_adversaries": (1, 64),
    "num_obstacles": (0, 64),
    "num_food": (0, 64),
    "num_forests": (0, 64),
}


def check_pettingzoo_args(values: Mapping[str, Any]) -> None:
    """A PettingZoo environment's arguments (its own types are checked when it is built):
    refuse a non-finite number (``--env`` parsed as JSON reads ``Infinity`` and ``NaN``), a
    number outside :data:`PETTINGZOO_RANGES` (``N=0``, ``local_ratio=5``) or an integer past
    :data:`PETTINGZOO_INT_LIMIT`, naming the field."""
    for name, value in values.items():
        if _non_finite(value):
            raise FieldError(name, "values must be finite numbers")
        limit = PETTINGZOO_LIMITS.get(name, PETTINGZOO_INT_LIMIT)
        if isinstance(value, int) and not isinstance(value, bool) and abs(value) > limit:
            raise FieldError(name, f"must be at most {limit:,} in size, got {value:,}")
        number = isinstance(value, int | float) and not isinstance(value, bool)
        if name in PETTINGZOO_RANGES and number:
            low, high = PETTINGZOO_RANGES[name]
            if not low <= value <= high:
                raise FieldError(name, f"must lie in [{low:g}, {high:g}], got {value:g}")


def _non_finite(value: Any) -> bool:
    if isinstance(value, float):
        return not math.isfinite(value)
    if isinstance(value, list | tuple):
        return any(_non_finite(v) for v in value)
    if isinstance(value, dict):
        return any(_non_finite(v) for v in value.values())
    return False
