"""Every registered method's config, declared once (ugvbench/fields.py): each kind of bad value
refused naming the field, every field bounded, the defaults within their bounds, and the docs'
table of defaults current."""

from __future__ import annotations

import math
from dataclasses import asdict, fields
from pathlib import Path
from typing import Any

import pytest

from ugvbench import docs_tables
from ugvbench.algos import registry
from ugvbench.fields import FieldError, bounds_of, config_fields

ROOT = Path(__file__).parents[2]
METHODS = sorted(registry.BUILT_IN)
#: Fields with no upper bound by design: mellowmax's omega may be inf (pymarl's max).
UNBOUNDED = {("mqmix", "omega")}


def _first(name: str, kind: type) -> str | None:
    """The first declared field of ``name``'s config whose default is a ``kind``."""
    for f in fields(registry.get(name).config):
        value = getattr(registry.make_config(name), f.name)
        if type(value) is kind and (name, f.name) not in UNBOUNDED:
            return f.name
    return None


def _refused(name: str, field: str, value: Any) -> FieldError:
    with pytest.raises(FieldError) as err:
        registry.make_config(name, **{field: value})
    assert err.value.field == field, str(err.value)
    assert str(err.value).startswith(f"{field}: ")
    return err.value


@pytest.mark.parametrize("name", METHODS)
def test_a_string_for_an_integer_is_refused_naming_the_field(name):
    field = _first(name, int)
    if field is None:
        pytest.skip(f"{name} has no integer setting")
    assert "should be a valid integer, got '8'" in _refused(name, field, "8").message
    assert "should be a valid integer" in _refused(name, field, 8.5).message


@pytest.mark.parametrize("name", METHODS)
def test_a_non_finite_number_is_refused_naming_the_field(name):
    field = _first(name, float)
    if field is None:
        pytest.skip(f"{name} has no real setting")
    for value in (math.inf, -math.inf, math.nan):
        assert "finite" in _refused(name, field, value).message


@pytest.mark.parametrize("name", METHODS)
def test_a_value_out_of_bounds_is_refused_naming_the_field_and_its_bounds(name):
    declared = config_fields(registry.get(name).config)
    numeric = [(f, bounds_of(i)) for f, i in declared.items() if bounds_of(i)]
    if not numeric:
        pytest.skip(f"{name} has no numeric setting")
    for field, bounds in numeric:
        high = bounds.get("le", bounds.get("lt"))
        low = bounds.get("ge", bounds.get("gt"))
        default = getattr(registry.make_config(name), field)
        kind, step = (int, 1) if isinstance(default, int) else (float, 0.5)
        if high is not None:
            message = _refused(name, field, kind(high + step)).message
            assert "must be at most" in message or "must be below" in message or "or" in message
        if low is not None:
            message = _refused(name, field, kind(low - step)).message
            assert message.startswith("must ") and ", got " in message


@pytest.mark.parametrize("name", METHODS)
def test_an_unknown_field_is_refused_with_the_allowed_ones(name):
    err = _refused(name, "no_such_field", 1)
    allowed = sorted(f.name for f in fields(registry.get(name).config))
    assert err.message == f"not a field of the {name} config; allowed: {allowed}"


@pytest.mark.parametrize("name", METHODS)
def test_every_setting_is_declared_bounded_and_its_default_lies_within(name):
    cls = registry.get(name).config
    declared = config_fields(cls)
    assert set(declared) == {f.name for f in fields(cls)}
    default = registry.make_config(name)
    for field, info in declared.items():
        value = getattr(default, field)
        numeric = isinstance(value, int | float) and not isinstance(value, bool)
        if numeric and (name, field) not in UNBOUNDED:
            b = bounds_of(info)
            assert {"ge", "gt"} & set(b) and {"le", "lt"} & set(b), f"{name}.{field}: {b}"
    # every default, given explicitly, is a value the config admits, and the same config
    assert asdict(cls(**asdict(default))) == asdict(default)


def test_the_docs_tables_of_defaults_are_current():
    stale = docs_tables.stale(ROOT)
    assert not stale, f"{stale}: out of date; run `make docs-tables`"
    text = (ROOT / "docs" / "algorithms.md").read_text()
    for name in METHODS:  # every method has its table
        assert f"### `{name}`: `{registry.get(name).config.__name__}`" in text


def test_a_stale_table_is_found_and_rewritten(tmp_path):
    for name in docs_tables.DOCS:
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text((ROOT / name).read_text())
    doc = tmp_path / "docs" / "algorithms.md"
    doc.write_text(doc.read_text().replace("| `gamma` | `0.99` |", "| `gamma` | `0.9` |", 1))
    assert docs_tables.stale(tmp_path) == ["docs/algorithms.md"]
    assert docs_tables.update(tmp_path) == ["docs/algorithms.md"]
    assert docs_tables.stale(tmp_path) == []
    assert doc.read_text() == (ROOT / "docs" / "algorithms.md").read_text()
