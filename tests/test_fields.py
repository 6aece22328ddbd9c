"""The one declaration of config fields (ugvbench/fields.py): strict values, bounds, errors
naming the field, one legend of sources, the docs' tables."""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass, fields, replace

import pytest

from ugvbench.algos.registry import ALGORITHMS, BUILT_IN
from ugvbench.env.config import CommNavConfig
from ugvbench.fields import (
    SOURCES,
    FieldError,
    bounds_text,
    build_config,
    config_dataclass,
    config_fields,
    fields_markdown,
    legend_markdown,
    sourced,
)


@config_dataclass
class Toy:
    """A config of every kind of field."""

    rate: float = sourced(0.5, "[C]", "A rate.", gt=0, le=1)
    count: int = sourced(4, "[P Table 1]", "A count.", ge=1, le=65_536)
    pair: tuple[float, float] = sourced((1, 2), "[C]", "A pair.")
    flag: bool = sourced(False, "[C]", "A flag.")
    small: int = sourced(1, "[C]", "One of two.", ge=1, le=2)

    def __post_init__(self) -> None:
        if self.pair[0] > self.pair[1]:
            raise FieldError("pair", f"needs low <= high, got {self.pair}")


@pytest.mark.parametrize(
    ("values", "field", "message"),
    [
        ({"count": "8"}, "count", "should be a valid integer, got '8'"),
        ({"count": 8.0}, "count", "should be a valid integer, got 8.0"),
        ({"count": True}, "count", "should be a valid integer, got True"),
        ({"count": 0}, "count", r"must be at least 1, got 0 \(allowed: \[1, 65,536\]\)"),
        ({"count": 10**20}, "count", "must be at most 65,536, got 100,000,000,000,000,000,000"),
        ({"rate": math.inf}, "rate", "should be a finite number"),
        ({"rate": math.nan}, "rate", "should be a finite number"),
        ({"rate": 0.0}, "rate", r"must be positive, got 0 \(allowed: \(0, 1\]\)"),
        ({"flag": "yes"}, "flag", "should be a valid boolean, got 'yes'"),
        ({"pair": (1, "x")}, "pair", r"should be a valid number at \[1\], got 'x'"),
        ({"pair": (3, 2)}, "pair", r"needs low <= high, got \(3.0, 2.0\)"),
        ({"small": 3}, "small", "must be 1 or 2, got 3"),
        ({"sizes": 1}, "sizes", r"not a field of the toy config; allowed: \['count', 'flag'"),
    ],
)
def test_a_bad_value_is_a_field_error_naming_the_field_and_what_it_allows(values, field, message):
    with pytest.raises(FieldError, match=message) as err:
        build_config(Toy, values, "toy config")
    assert err.value.field == field and str(err.value) == f"{field}: {err.value.message}"
    with pytest.raises(FieldError) as direct:  # built directly, the same field is named
        Toy(**values)
    assert direct.value.field == field


def test_values_are_kept_as_declared():
    toy = build_config(Toy, {"rate": 1, "pair": [0, 3]}, "toy config")
    assert toy.rate == 1.0 and isinstance(toy.rate, float)  # an int where a float is declared
    assert toy.pair == (0.0, 3.0)  # a TOML / JSON array where a tuple is
    # defaults are kept as written (a run id hashes them): the int default stays an int
    assert asdict(Toy()) == {"rate": 0.5, "count": 4, "pair": (1, 2), "flag": False, "small": 1}
    assert isinstance(Toy().pair[0], int)
    with pytest.raises(FieldError, match="count: must be at least 1"):
        replace(Toy(), count=0)  # dataclasses.replace validates too


def test_a_plain_dataclass_is_checked_as_strictly_without_bounds():
    @dataclass
    class Plain:
        scale: float = 0.5
        steps: int = 3

        def __post_init__(self) -> None:
            if self.steps == 7:
                raise ValueError("seven is unlucky")

    assert build_config(Plain, {"scale": 2, "steps": 10**12}, "plain config").scale == 2.0
    for values, field in [({"scale": "x"}, "scale"), ({"scale": math.inf}, "scale")]:
        with pytest.raises(FieldError) as err:
            build_config(Plain, values, "plain config")
        assert err.value.field == field
    with pytest.raises(FieldError, match=r"^config: seven is unlucky$"):
        build_config(Plain, {"steps": 7}, "plain config")
    with pytest.raises(FieldError, match=r"^x: not a field of the plain config"):
        build_config(Plain, {"x": 1}, "plain config")


def test_bounds_read_as_intervals():
    assert bounds_text({"ge": 1, "le": 65_536}) == "[1, 65,536]"
    assert bounds_text({"gt": 0, "lt": 1}) == "(0, 1)"
    assert bounds_text({"ge": -1e9, "le": 1e9}) == "[-1e9, 1e9]"
    assert bounds_text({"gt": 0}) == "> 0" and bounds_text({}) == ""


def _declared() -> dict[str, type]:
    """The environment's config and every built-in method's."""
    out = {"environment": CommNavConfig}
    out.update({name: ALGORITHMS[name].config for name in sorted(BUILT_IN)})
    return out


@pytest.mark.parametrize(("owner", "cls"), list(_declared().items()))
def test_every_field_declares_a_source_of_the_one_legend_and_a_doc(owner, cls):
    declared = config_fields(cls)
    if owner != "environment":  # a method's: every field is declared
        assert set(declared) == {f.name for f in fields(cls)}
    for name, info in declared.items():
        source = (info.json_schema_extra or {}).get("source", "")
        inside = re.match(r"^\[([^\]]+)\]", source)
        assert inside, f"{owner}.{name}: source {source!r} is not a tag"
        for tag in inside.group(1).split(", "):
            assert tag.split(" ")[0] in SOURCES, f"{owner}.{name}: tag {tag!r} not in SOURCES"
        assert info.description and info.description.endswith((".", ")")), f"{owner}.{name}"


def test_the_tables_show_each_field_with_its_bounds_and_the_legend_names_every_tag():
    table = fields_markdown(Toy)
    assert "| `count` | `4` | [1, 65,536] | [P Table 1] | A count. |" in table
    assert all(f"[{tag}]" in legend_markdown() for tag in SOURCES)
