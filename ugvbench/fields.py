"""One declaration for every config field: its default, its source, a one-line doc and its
bounds, in the environment's config (:mod:`ugvbench.env.config`) and in every method's
(``ugvbench/algos``).

A field is declared with :func:`sourced` (``_f`` where it is used): ``sourced(default, source,
doc, ge=..., le=...)``. The source is one of the tags of :data:`SOURCES`, e.g. ``[P Table 1]``
or ``[R openai/maddpg]``; the docs' tables of defaults are generated from the declarations
(:func:`fields_markdown`), so the tables, the values and the checks never drift apart.

A method's config is a :func:`config_dataclass`: a pydantic dataclass in strict mode, so a
value of the wrong type is refused rather than coerced (``"8"`` or ``True`` for an integer,
``16.5`` for an integer); an integer is accepted where a float is declared, and becomes one;
numbers must be finite; each field's bounds are checked; a check across fields lives in the
config's ``__post_init__`` and raises :class:`FieldError` naming the field. Every error of a
config is a :class:`FieldError` whose message names the field and what it allows.
:func:`build_config` builds one from data (specs' TOML, the command line's JSON): it also
names a misspelt field with the allowed ones and reads arrays as the tuples a config declares.
"""

from __future__ import annotations

import functools
import math
import typing
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from typing import Any, TypeVar

from pydantic import ConfigDict, Field, TypeAdapter, ValidationError
from pydantic.dataclasses import dataclass as pydantic_dataclass
from pydantic.fields import FieldInfo

__all__ = [
    "INT_MAX",
    "REAL_MAX",
    "SOURCES",
    "STRICT",
    "FieldError",
    "as_tuples",
    "bounds_of",
    "bounds_text",
    "build_config",
    "config_dataclass",
    "config_fields",
    "field_error",
    "fields_markdown",
    "legend_markdown",
    "sourced",
]

#: The source tags of a field's default, for the environment and the methods alike. A tag may
#: carry where in the source, e.g. ``[P Table 1]``, ``[3] TR 36.814``, ``[R openai/maddpg]``;
#: a default from several sources names each, ``[P Table 1, R marlbenchmark/on-policy]``.
SOURCES: dict[str, str] = {
    "P": "the GA-MADDPG paper (its section, equation or table)",
    "M": "MPE / PettingZoo `mpe2`",
    "S": "the SNARM radio-map code of Zeng et al.",
    "3": "3GPP (TR 36.814, TR 38.901)",
    "R": "a method's reference: the paper or code named in the tag (openai/maddpg, "
    "marlbenchmark/on-policy and off-policy, oxwhirl/pymarl, haarnoja/sac, deepmind/acme, "
    "JohannesAck/MATD3implementation, DDPG, SAC, D4PG), as the registry entry names it",
    "C": "our own choice, documented in docs/environment.md or docs/algorithms.md",
}

#: Upper bounds of the fields with no natural one (steps, cadences, counts; magnitudes): far
#: above any setting, low enough that a typo (``1e20``, ``2**63 - 1``) is named, not run.
INT_MAX = 1_000_000_000
REAL_MAX = 1e9

#: Strict validation: no coercion, finite numbers only, no unknown field.
STRICT = ConfigDict(strict=True, allow_inf_nan=False, extra="forbid")


class FieldError(ValueError):
    """A config value that its field does not admit; ``field`` names it."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


def sourced(default: Any, source: str, doc: str, **bounds: Any) -> Any:
    """A config field: its ``default``, its ``source`` (tags of :data:`SOURCES`), a one-line
    ``doc`` and its bounds and constraints (``ge``, ``gt``, ``le``, ``lt``, or any other
    argument of :func:`pydantic.Field`)."""
    return Field(default, description=doc, json_schema_extra={"source": source}, **bounds)


def as_tuples(value: Any) -> Any:
    """Lists (TOML's and JSON's arrays) as the tuples a config declares, nested."""
    return tuple(as_tuples(v) for v in value) if isinstance(value, list) else value


# --- method configs ------------------------------------------------------------------------
_Config = TypeVar("_Config", bound=type)


def config_dataclass(cls: _Config) -> _Config:
    """``cls`` as a strict pydantic dataclass (:data:`STRICT`) whose every error on
    construction (``cls(...)``, :func:`dataclasses.replace`) is a :class:`FieldError`. Defaults
    are kept as written, not validated (an ``int`` default of a float field stays an int: a
    run's id hashes the config as it is)."""
    out = pydantic_dataclass(cls, config=STRICT)
    init = out.__init__

    @functools.wraps(init)
    def __init__(self: Any, *args: Any, **kwargs: Any) -> None:
        try:
            init(self, *args, **kwargs)
        except ValidationError as err:
            raise field_error(err, type(self)) from None

    out.__init__ = __init__  # type: ignore[method-assign]
    return out  # type: ignore[return-value]


def config_fields(cls: type) -> dict[str, FieldInfo]:
    """The declared fields of a pydantic model or dataclass (``{}`` for a plain dataclass)."""
    found = getattr(cls, "__pydantic_fields__", None)
    return dict(found) if isinstance(found, dict) else {}


def bounds_of(info: FieldInfo) -> dict[str, float]:
    """A field's declared bounds, ``{"ge": 1, "le": 65536}`` and the like."""
    out = {}
    for m in info.metadata:
        for key in ("ge", "gt", "le", "lt"):
            value = getattr(m, key, None)
            if value is not None:
                out[key] = value
    return out


def _num(x: float) -> str:
    """A bound as people write it: 65,536, 0.5, 1e9 (a power of ten from a million up)."""
    if x and abs(x) >= 1e6 and math.log10(abs(x)).is_integer():
        return f"{'-' if x < 0 else ''}1e{round(math.log10(abs(x)))}"
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e16:
        x = int(x)
    return f"{x:,}" if isinstance(x, int) else f"{x:g}"


def bounds_text(bounds: Mapping[str, float]) -> str:
    """``[1, 65,536]``, ``(0, 1)``, ``>= 0``: the values ``bounds`` admit; "" if unbounded."""
    low = ("[", bounds["ge"]) if "ge" in bounds else ("(", bounds["gt"]) if "gt" in bounds else None
    high = (
        ("]", bounds["le"]) if "le" in bounds else (")", bounds["lt"]) if "lt" in bounds else None
    )
    if low and high:
        return f"{low[0]}{_num(low[1])}, {_num(high[1])}{high[0]}"
    if low:
        return f"{'>=' if low[0] == '[' else '>'} {_num(low[1])}"
    if high:
        return f"{'<=' if high[0] == ']' else '<'} {_num(high[1])}"
    return ""


def _bound_message(kind: str, bounds: Mapping[str, float], value: Any) -> str:
    """What a value ``value`` that broke bound ``kind`` (a pydantic error type) must be."""
    if isinstance(value, int) and "ge" in bounds and "le" in bounds:
        choices = range(int(bounds["ge"]), int(bounds["le"]) + 1)
        if len(choices) <= 3:  # a handful of integers: name them
            names = [str(c) for c in choices]
            listed = " or ".join([", ".join(names[:-1]), names[-1]] if len(names) > 1 else names)
            return f"must be {listed}, got {value}"
    phrases = {
        "greater_than_equal": ("ge", "must be at least {}", "must not be negative"),
        "greater_than": ("gt", "must be above {}", "must be positive"),
        "less_than_equal": ("le", "must be at most {}", "must not be positive"),
        "less_than": ("lt", "must be below {}", "must be negative"),
    }
    key, phrase, at_zero = phrases[kind]
    bound = bounds[key]
    said = at_zero if bound == 0 else phrase.format(_num(bound))
    both = ("ge" in bounds or "gt" in bounds) and ("le" in bounds or "lt" in bounds)
    allowed = f" (allowed: {bounds_text(bounds)})" if both else ""
    got = f"{value:,}" if isinstance(value, int) else f"{value:g}"
    return f"{said}, got {got}{allowed}"


_BOUND_ERRORS = frozenset({"greater_than_equal", "greater_than", "less_than_equal", "less_than"})


def field_error(err: ValidationError, cls: type, owner: str | None = None) -> FieldError:
    """The first error of ``err`` (validating config class ``cls``) as a :class:`FieldError`
    naming the field: its bounds where it broke them, its type where the value is not of it,
    the allowed fields where it is not one (``owner`` names the config, e.g. "maddpg
    config"); a check across fields raises its own :class:`FieldError`, passed on as it is."""
    e = err.errors()[0]
    raised = (e.get("ctx") or {}).get("error")
    if isinstance(raised, FieldError):
        return raised
    loc = e["loc"]
    if not loc:  # a check across fields that raised a plain ValueError
        return FieldError("config", str(raised) if raised else e["msg"])
    name, where = str(loc[0]), "".join(f"[{i}]" for i in loc[1:])
    declared = config_fields(cls)
    if e["type"] in ("unexpected_keyword_argument", "extra_forbidden"):
        return _unknown(name, cls, owner)
    if e["type"] in _BOUND_ERRORS and not where and name in declared:
        return FieldError(name, _bound_message(e["type"], bounds_of(declared[name]), e["input"]))
    msg = e["msg"].replace("Input should", "should")
    if e["type"] == "literal_error":
        msg = msg.replace("should be", "must be")
    return FieldError(name, f"{msg}{f' at {where}' if where else ''}, got {e['input']!r}")


def _unknown(name: str, cls: type, owner: str | None) -> FieldError:
    allowed = sorted(f.name for f in fields(cls))
    return FieldError(
        name, f"not a field of {f'the {owner}' if owner else cls.__name__}; allowed: {allowed}"
    )


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


@functools.cache
def _adapter(hint: Any) -> TypeAdapter[Any]:
    return TypeAdapter(hint, config=STRICT)


def build_config(cls: type, values: Mapping[str, Any], owner: str) -> Any:
    """The config ``cls(**values)``, from data: arrays read as tuples, a misspelt field named
    with the allowed ones (``owner`` names the config, e.g. "maddpg config"), every error a
    :class:`FieldError` naming the field.

    ``cls`` is a :func:`config_dataclass`, or a plain dataclass (a plugin's), whose values are
    checked against its type hints just as strictly (no bounds: it declares none) before it is
    built; an error of its own ``__post_init__`` that is not a :class:`FieldError` is one of
    the field ``config``."""
    if not is_dataclass(cls):  # pragma: no cover - the registry admits dataclasses only
        raise TypeError(f"{owner}: {cls!r} is not a dataclass")
    unknown = sorted(set(values) - {f.name for f in fields(cls)})
    if unknown:
        raise _unknown(unknown[0], cls, owner)
    data = {k: as_tuples(v) for k, v in values.items()}
    if not config_fields(cls):
        data = {k: _checked(cls, k, v) for k, v in data.items()}
        try:
            return cls(**data)
        except FieldError:
            raise
        except (ValueError, TypeError) as err:
            raise FieldError("config", str(err)) from None
    return cls(**data)


def _checked(cls: type, name: str, value: Any) -> Any:
    """A plain dataclass's value as its type hint declares it, strictly, finite."""
    try:
        return _adapter(_hints(cls)[name]).validate_python(value)
    except ValidationError as err:
        e = err.errors()[0]
        where = "".join(f"[{i}]" for i in e["loc"])
        msg = e["msg"].replace("Input should", "should")
        raise FieldError(name, f"{msg}{f' at {where}' if where else ''}, got {value!r}") from None


# --- docs ----------------------------------------------------------------------------------
def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def fields_markdown(cls: type) -> str:
    """A Markdown table of the declared fields of ``cls`` (a pydantic model or dataclass):
    name, default, bounds, source and meaning (for the docs)."""
    rows = [
        "| field | default | bounds | source | meaning |",
        "| --- | --- | --- | --- | --- |",
    ]
    for name, info in config_fields(cls).items():
        source = (info.json_schema_extra or {}).get("source", "")  # type: ignore[union-attr]
        bounds = bounds_text(bounds_of(info))
        if typing.get_origin(info.annotation) is typing.Literal:
            bounds = ", ".join(repr(v) for v in typing.get_args(info.annotation))
        rows.append(
            f"| `{name}` | `{info.default!r}` | {_cell(bounds)} | {source} | "
            f"{_cell(info.description or '')} |"
        )
    return "\n".join(rows)


def legend_markdown() -> str:
    """The source tags (:data:`SOURCES`) as one line of Markdown, for every table's legend."""
    return "Sources: " + "; ".join(f"[{tag}] {what}" for tag, what in SOURCES.items()) + "."
