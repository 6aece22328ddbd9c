"""ga-ablation: the GA-MADDPG fitness ablation's figure, claims 9 and 10, and the frozen-genome
check (a typed finding)."""

import dataclasses
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.evidence.results import Results, load_results
from ugvbench.report.studies import check_claims
from ugvbench.report.studies.ga_ablation import (
    FrozenGenome,
    extra_ga_ablation,
    frozen_genome_check,
    frozen_sentence,
)

from ..conftest import REFERENCES


def test_the_ablation_claims_compare_the_controllers_final_returns(write_results):
    # the update fitness far above the return fitness and the frozen genome
    levels = {"update-fitness": 20.0, "return-fitness": -10.0, "frozen-genome": 0.0}
    root = write_results("ga-ablation", {"ga-maddpg": 0.0}, seeds=3, variant_levels=levels)
    write_results("main-comparison", REFERENCES, seeds=3)
    results = load_results(root, ["ga-ablation", "main-comparison"])
    nine, ten, _ = check_claims(results, "beyond")
    assert (nine.number, str(nine.verdict)) == (9, "supported"), nine
    assert "update fitness (the paper's)" in nine.result and "return fitness" in nine.result
    assert (ten.number, str(ten.verdict)) == (10, "supported"), ten
    drawing = extra_ga_ablation(results)
    labels = [t.get_text() for t in drawing.figure.legends[0].get_texts()]
    assert labels[:4] == [
        "update fitness (the paper's)",
        "return fitness (PBT-style)",
        "frozen genome (MADDPG)",
        "random search",
    ]
    assert "scripted (reference)" in labels  # main-comparison's reference policies
    assert "main-comparison's policies" in drawing.caption


def test_a_missing_controller_or_experiment_is_inconclusive_and_said(write_results):
    root = write_results("mobile-vs-fixed-bs", {"ga-maddpg": 1.0}, seeds=3)
    nine, *_ = check_claims(load_results(root, ["ga-ablation"]), "beyond")
    assert str(nine.verdict) == "inconclusive" and "ga-ablation is missing" in nine.reason
    root = write_results("ga-ablation", {"ga-maddpg": 1.0}, seeds=2)
    nine, *_ = check_claims(load_results(root, ["ga-ablation"]), "beyond")
    assert str(nine.verdict) == "inconclusive" and "too few seeds: 2" in nine.reason


@pytest.mark.slow
def test_the_report_checks_the_frozen_genome_against_maddpg_bit_for_bit(tmp_path: Path):
    # the smoke scale: its specs widen GA-MADDPG's batch_size_bounds to hold its minibatch
    store = str(tmp_path / "store")
    for args in (["ga-ablation"], ["main-comparison", "-a", "maddpg", "-a", "zero"]):
        cmd = ["run", *args, "--scale", "smoke", "--results", store]
        r = CliRunner().invoke(app, cmd)
        assert r.exit_code == 0, r.output
    results = load_results(Path(store), ["ga-ablation", "main-comparison"])
    found = frozen_genome_check(results)
    assert found is not None and found.equal and found.seeds == (0,) and found.differ == ()
    # one evaluation return changed in the last bit: said, as a defect
    main = results.get("main-comparison")
    evals = main.evals.copy()
    row = evals.index[evals.algorithm == "maddpg"][0]
    evals.loc[row, "return"] = float(evals.loc[row, "return"]) * (1 + 2**-52)
    tampered = dataclasses.replace(main, tables={**main.tables, "evals": evals})
    tampered_results = Results(results.root, {**results.experiments, "main-comparison": tampered})
    found = frozen_genome_check(tampered_results)
    assert found is not None and not found.equal and found.differ == (0,)
    # main-comparison alone (no ablation): nothing to say
    assert frozen_genome_check(load_results(Path(store), ["main-comparison"])) is None


def test_the_frozen_genome_sentence_is_written_from_the_finding():
    same = frozen_sentence(FrozenGenome((0, 1), ()))
    assert same.startswith("The frozen genome is MADDPG: its runs at seeds 0, 1 equal")
    differs = frozen_sentence(FrozenGenome((0, 1, 2), (1,)))
    assert differs.startswith("The frozen genome differs from MADDPG at seeds 1 (of seeds 0, 1, 2")
    assert "a defect to report" in differs
