"""Checks of the values handed over as data that no config declares: a PettingZoo
environment's arguments (``--env`` / a spec's ``env`` on an mpe2 scenario), whose own checks
are assertions deep inside its world.

Config fields are declared, with their bounds, in one way for the environment and every method
(:mod:`ugvbench.fields`, which also holds :class:`FieldError` and :func:`as_tuples`, re-exported
here).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from ugvbench.fields import FieldError, as_tuples

__all__ = [
    "PETTINGZOO_INT_LIMIT",
    "PETTINGZOO_LIMITS",
    "PETTINGZOO_RANGES",
    "FieldError",
    "as_tuples",
    "check_pettingzoo_args",
]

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
