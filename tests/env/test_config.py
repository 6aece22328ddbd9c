"""Config validation: every constant is a field with a source; bad values name the field."""

import pytest

from ugvbench.env import SCENARIOS, CommNavConfig, ConfigError, scenario_config


def test_every_field_has_a_source_and_a_description():
    for name, field in CommNavConfig.model_fields.items():
        extra = field.json_schema_extra or {}
        assert extra.get("source", "").startswith("["), f"{name} has no [source]"
        assert field.description, f"{name} has no description"


@pytest.mark.parametrize(
    ("scenario", "counts"),
    [
        ("main", (3, 1, 3, 5)),
        ("generalisation-1", (4, 1, 4, 7)),
        ("generalisation-2", (2, 1, 2, 3)),
    ],
)
def test_scenarios_have_the_paper_counts(scenario, counts):
    c = scenario_config(scenario)
    assert (c.n_ugvs, c.n_bs, c.n_targets, c.n_obstacles) == counts
    assert c.n_cells == 21
    assert c.scenario == scenario


def test_defaults_match_the_spec():
    c = scenario_config("main")
    assert (c.dt, c.damping, c.contact_force, c.contact_margin, c.sensitivity) == (
        0.1,
        0.25,
        100.0,
        1e-3,
        5.0,
    )
    assert (c.tx_power_dbm, c.pathloss_db_at_1km, c.pathloss_exponent) == (20.0, 128.1, 3.76)
    assert c.max_steps == 25 and c.fading == "rayleigh" and c.bs_start == ((0.0, 0.0),)


def test_unknown_scenario_names_the_field_and_the_choices():
    with pytest.raises(ConfigError, match=r"scenario: unknown scenario 'mian'.*generalisation-1"):
        scenario_config("mian")


def test_negative_count_names_the_field():
    with pytest.raises(ConfigError, match="n_obstacles"):
        scenario_config("main", n_obstacles=-1)
    with pytest.raises(ConfigError, match="n_ugvs"):
        scenario_config("main", n_ugvs=0)


def test_misspelt_field_is_refused():
    with pytest.raises(ConfigError, match="n_ugv: unknown field"):
        scenario_config("main", n_ugv=3)


def test_radii_that_cannot_fit_are_refused():
    with pytest.raises(ConfigError, match="obstacle_radius"):
        scenario_config("main", obstacle_radius=0.95)
    with pytest.raises(ConfigError, match="cover"):
        scenario_config("main", n_obstacles=20, obstacle_radius=0.3)


def test_bad_values_name_their_field():
    with pytest.raises(ConfigError, match="fading"):
        scenario_config("main", fading="rician")
    with pytest.raises(ConfigError, match="bs_start"):
        scenario_config("main", bs_start=((0.0, 0.0), (0.1, 0.1)))
    with pytest.raises(ConfigError, match="spawn_half"):
        scenario_config("main", spawn_half=1.5)


def test_more_mobile_bs_get_distinct_start_positions():
    c = scenario_config("main", n_bs=3)
    assert len(set(c.bs_start)) == 3 and c.n_cells == 27


def test_config_is_frozen():
    c = scenario_config("main")
    with pytest.raises(ValueError):
        c.n_ugvs = 5  # type: ignore[misc]
    assert set(SCENARIOS) == {"main", "generalisation-1", "generalisation-2"}


def test_docs_list_every_field():
    from pathlib import Path

    from ugvbench.env.config import fields_markdown

    docs = (Path(__file__).parents[2] / "docs" / "environment.md").read_text()
    assert fields_markdown() in docs, "docs/environment.md is out of date: run `make docs-tables`"
