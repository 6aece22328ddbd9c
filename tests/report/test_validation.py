"""The validation on simple_spread: conversion of stored runs, scores beside the references."""

import inspect
import json

import numpy as np
import pytest

from ugvbench.env.pz_batch import load_scenario_module
from ugvbench.evidence.results import load_experiment, load_results
from ugvbench.report.figures import extra_validation_spread
from ugvbench.report.validation import (
    EXPERIMENT,
    REFERENCES,
    SPREAD_DEFAULTS,
    converted_evals,
    validation_rows,
)

from .conftest import SPREAD, write_synthetic


@pytest.fixture
def spread(tmp_path):
    return write_synthetic(tmp_path / "results", EXPERIMENT, SPREAD, seeds=3)


def test_the_defaults_the_conversion_assumes_are_mpe2s():
    module = load_scenario_module("mpe2.simple_spread_v3")
    params = inspect.signature(module.raw_env).parameters  # parallel_env takes **kwargs
    for name, value in SPREAD_DEFAULTS.items():
        assert params[name].default == value, name


def test_evaluations_are_converted_to_the_reference_team_return(spread):
    res = load_experiment(spread, EXPERIMENT)
    ev = converted_evals(res)
    np.testing.assert_allclose(ev["team_return"], 6.0 * ev["return_per_agent"] - 75.0)
    np.testing.assert_array_equal(ev["steps"], ev["after_episodes"] * 25)


def test_rows_compare_each_method_with_random_and_its_reference(spread):
    rows = {r.method: r for r in validation_rows(load_experiment(spread, EXPERIMENT))}
    assert list(rows) == [
        "maddpg",
        "matd3",
        "mappo",
        "mqmix",
        "random",
        "masac",
        "mad3pg",
        "ga-maddpg",
        "rmappo",
        "r-maddpg",
        "rmatd3",
    ]  # the spec's order
    versus = {m: r.versus_random for m, r in rows.items()}
    assert versus.pop("mqmix") == "below" and versus.pop("random") == "-"
    assert set(versus.values()) == {"above"}
    m = rows["mappo"]
    assert m.runs == 3 and m.steps == 100 * 25
    assert m.reference is REFERENCES[0] and m.reference.team_return == -120.0
    assert abs(m.native.estimate - SPREAD["mappo"]) < 1.0
    assert m.final.estimate == pytest.approx(6 * m.native.estimate - 75, rel=1e-9)
    assert m.gap == pytest.approx((m.final.estimate + 120.0) / 120.0)
    assert m.best.estimate >= m.final.estimate
    assert rows["mqmix"].reference.label.startswith("EPyMARL QMIX")
    assert rows["matd3"].reference.label.startswith("EPyMARL MADDPG")
    assert rows["random"].reference is None and rows["random"].gap is None


def _set_env(root, key, value, only_first=False):
    """Runs of other environment arguments, as if stored so (the manifest's digest too)."""
    from ugvbench.experiment.store import manifest_digest

    for path in sorted((root / EXPERIMENT / "manifests").glob("*.json")):
        m = json.loads(path.read_text())
        m["resolved"]["env"][key] = value
        m["digest"] = manifest_digest(m)
        path.write_text(json.dumps(m))
        if only_first:
            return


def test_other_local_ratios_and_mixed_arguments_are_refused_by_name(spread):
    _set_env(spread, "local_ratio", 0.25)
    with pytest.raises(ValueError, match=r"local_ratio 0\.25.*need 0\.5"):
        validation_rows(load_experiment(spread, EXPERIMENT))
    _set_env(spread, "local_ratio", 0.5)
    _set_env(spread, "N", 4, only_first=True)
    # a run of other arguments than the spec's is not one of its runs: refused, and named
    res = load_experiment(spread, EXPERIMENT)
    assert len(res.foreign) == 1 and "env.N 4 (the spec's 3)" in res.foreign[0][1]
    converted_evals(res)  # the spec's runs alone: one set of arguments


def test_the_figure_draws_both_panels_with_the_references(spread):
    drawn = extra_validation_spread(load_results(spread, [EXPERIMENT]))
    fig, caption = drawn.figure, drawn.caption
    left, right = fig.axes[:2]
    assert {t.get_text() for t in left.get_legend().get_texts()} >= {
        "MADDPG",
        "MATD3",
        "random policy (ours)",
        "EPyMARL MADDPG: -141.7 at 2M steps",
    }
    labels = {t.get_text() for t in right.get_legend().get_texts()}
    assert {"MAPPO", "MQMIX"} <= labels and "MADDPG" not in labels
    assert sum("at 20M steps" in t for t in labels) == 2  # on-policy's and EPyMARL's MAPPO
    assert "G_ref = 2 N G_bar - N T" in caption and "3 seeds" in caption
