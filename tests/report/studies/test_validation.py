"""validation-spread: mpe2 simple_spread's returns in the references' convention (checked
against the two conventions computed step by step from the same positions), the conversion of
stored runs, the scores beside the references, the figure and the section's findings."""

import inspect
import json

import numpy as np
import pytest

from ugvbench.env.mpe2_compat import simple_spread
from ugvbench.env.pz_batch import load_scenario_module
from ugvbench.evidence.results import load_experiment, load_results
from ugvbench.report.studies.validation import (
    EXPERIMENT,
    REFERENCES,
    SPREAD_DEFAULTS,
    blocks,
    converted_evals,
    extra_validation_spread,
    findings,
    reference_team_return,
    validation_rows,
)

from ..conftest import SPREAD, write_synthetic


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


def test_the_findings_hold_the_rows_or_why_the_runs_are_not_compared(spread, tmp_path):
    found = findings(load_results(spread, [EXPERIMENT]))
    assert found is not None and found.error is None
    assert [r.method for r in found.rows] == [
        r.method for r in validation_rows(load_experiment(spread, EXPERIMENT))
    ]
    assert found.config == {"N": 3, "local_ratio": 0.5, "max_cycles": 25}
    assert findings(load_results(tmp_path, [EXPERIMENT])) is None  # no run: no section
    _set_env(spread, "local_ratio", 0.25)
    refused = findings(load_results(spread, [EXPERIMENT]))
    assert refused.rows == [] and "local_ratio 0.25" in refused.error
    (block,) = blocks(refused)  # the section says why, in one paragraph
    assert refused.error in block.text


# --- mpe2 returns in the references' convention ------------------------------------------------
def _episode(local_ratio: float, seed: int, crowd: bool):
    """One mpe2 episode under random actions: the mean per-agent return, the sum of K_i,t, and
    the original MPE team return sum_t (-N D_t - N - sum_i K_i,t) computed from the world."""
    env = simple_spread().parallel_env(N=3, local_ratio=local_ratio, continuous_actions=True)
    env.reset(seed=seed)
    world = env.unwrapped.world
    if crowd:  # start agents 0 and 1 overlapping, so that collisions happen
        world.agents[0].state.p_pos = world.agents[1].state.p_pos + 0.02
    rng = np.random.default_rng(seed)
    mine, k_sum, ref = 0.0, 0.0, 0.0
    for _ in range(25):
        act = {a: rng.uniform(0, 1, 5).astype(np.float32) for a in env.agents}
        _, rew, *_ = env.step(act)
        agents, landmarks = world.agents, world.landmarks
        d = sum(
            min(np.linalg.norm(a.state.p_pos - lm.state.p_pos) for a in agents) for lm in landmarks
        )
        k = [
            sum(
                np.linalg.norm(a.state.p_pos - b.state.p_pos) < a.size + b.size
                for b in agents
                if b is not a
            )
            for a in agents
        ]
        mine += np.mean(list(rew.values()))
        k_sum += sum(k)
        ref += -3 * d - 3 - sum(k)
    return mine, k_sum, ref


@pytest.mark.parametrize(("local_ratio", "crowd"), [(0.5, True), (0.5, False), (0.2, True)])
def test_the_conversion_gives_the_original_convention(local_ratio, crowd):
    mine, k_sum, ref = _episode(local_ratio, seed=3, crowd=crowd)
    if crowd:
        assert k_sum > 0  # the collision terms were exercised
    collisions = None if local_ratio == 0.5 else k_sum
    got = reference_team_return(mine, local_ratio=local_ratio, collisions=collisions)
    assert got == pytest.approx(ref, rel=1e-9, abs=1e-6)


def test_the_closed_form_at_the_default_ratio_and_bad_input():
    assert reference_team_return(-7.5) == pytest.approx(-120.0)  # 6 G - 75
    np.testing.assert_allclose(reference_team_return(np.array([0.0, -10.0])), [-75.0, -135.0])
    with pytest.raises(ValueError, match="collisions"):
        reference_team_return(-10.0, local_ratio=0.3)
    with pytest.raises(ValueError, match="local_ratio"):
        reference_team_return(-10.0, local_ratio=1.0)
