"""The generic study: an experiment of one's own (two learners and references, one variant,
one scale) gets learning curves, final-performance intervals, probability of improvement and
performance profiles, and its findings say which learner is ahead."""

from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.evidence.results import load_results
from ugvbench.experiment.spec import load_spec
from ugvbench.report.build import make_report
from ugvbench.report.studies import generic

from ..conftest import write_synthetic

SPEC = """
name = "my-exp"
algorithms = [{methods}]

[[variants]]
name = "reduced"
scenario = "main"
[variants.env]
n_ugvs = 2
n_targets = 2

[scales.small]
episodes = 100
seeds = 5
num_envs = 4
eval_every = 20
eval_episodes = 4
[scales.small.algo_overrides]
learning_starts = 500
"""


def _spec(tmp_path: Path, methods: list[str]) -> Path:
    path = tmp_path / "my-exp.toml"
    path.write_text(SPEC.format(methods=", ".join(f'"{m}"' for m in methods)))
    return path


@pytest.fixture
def mine(tmp_path: Path) -> tuple[Path, Path]:
    """A user's spec (MATD3 well above MADDPG, random and scripted as references) and a
    synthetic store of its runs: five seeds each."""
    path = _spec(tmp_path, ["maddpg", "matd3", "random", "scripted"])
    levels = {"maddpg": -10.0, "matd3": 10.0, "random": -35.0, "scripted": 30.0}
    root = write_synthetic(tmp_path / "results", "my-exp", levels, spec=load_spec(str(path)))
    return path, root


def test_the_findings_rank_the_learners_and_name_the_references(mine):
    path, root = mine
    res = load_results(root, ["my-exp"], specs={"my-exp": load_spec(str(path))}).get("my-exp")
    found = generic.findings(res)
    assert found.variants == ["reduced"] and found.best("reduced") == "matd3"
    top, second = found.ranked("reduced")
    assert top.runs == second.runs == 5 and top.iqm.low > second.iqm.high
    assert 5 < top.iqm.estimate < 15 and -15 < second.iqm.estimate < -5
    (pair,) = found.pairs
    assert (pair.better, pair.worse) == ("matd3", "maddpg") and pair.clear
    assert pair.probability.estimate == 1.0
    assert set(found.references) == {("reduced", "random"), ("reduced", "scripted")}
    assert found.references["reduced", "scripted"] > top.iqm.estimate
    (sentence,) = generic.summary(found)
    assert "MATD3 ranks first" in sentence and "better beyond the seeds' noise" in sentence


def test_a_performance_profile_falls_from_one_to_zero_with_bands():
    scores = np.array([1.0, 2.0, 3.0, 4.0])
    taus = np.array([0.0, 1.5, 2.5, 3.5, 5.0])
    est, low, high = generic.performance_profile(scores, taus)
    np.testing.assert_allclose(est, [1.0, 0.75, 0.5, 0.25, 0.0])
    assert (low <= est).all() and (est <= high).all() and (np.diff(est) <= 0).all()
    assert high[2] > low[2]  # a band where the runs disagree, none where all agree
    assert low[0] == high[0] == 1.0 and low[-1] == high[-1] == 0.0


def test_report_of_a_spec_file_draws_the_generic_study_and_no_paper_section(mine, tmp_path):
    path, root = mine
    out = tmp_path / "r"
    args = ["report", str(path), "--results", str(root), "--out", str(out), "--format", "png"]
    r = CliRunner().invoke(app, args)
    assert r.exit_code == 0, r.output
    stems = [f"my-exp-{s}" for s, _, _ in generic.FIGURES]
    for stem in stems:
        assert (tmp_path / "r" / f"{stem}.png").stat().st_size > 10_000
        assert f"drew {stem}" in r.output
    said = " ".join(r.output.split())
    assert "my-exp: reduced: MATD3 ranks first" in said and "paper's claims" not in said
    md = (tmp_path / "r" / "report.md").read_text()
    assert md.startswith("# ugvbench report: my-exp") and "## Experiment my-exp" in md
    assert "The paper's claims" not in md and "fig06" not in md and "fig02" not in md
    assert "| MATD3 | 5 |" in md and "| random (reference) |" in md
    r = CliRunner().invoke(
        app, ["report", str(path), "--results", str(root), "--readme", str(tmp_path / "R.md")]
    )
    assert r.exit_code == 2 and "report a paper experiment" in r.output


def test_one_learner_gets_its_curves_and_says_why_there_is_no_comparison(tmp_path):
    path = _spec(tmp_path, ["maddpg", "random"])
    root = write_synthetic(
        tmp_path / "results", "my-exp", {"maddpg": 1.0, "random": -35.0}, spec=load_spec(str(path))
    )
    made = make_report(root, tmp_path / "r", [str(path)], formats=("png",), jobs=1)
    assert "my-exp-learning-curves" in made.figures
    assert "fewer than two learners" in made.missing_figures["my-exp-improvement"]
    (sentence,) = generic.summary(made.studies["my-exp"])
    assert "it is the only learner" in sentence


def test_a_report_computes_the_findings_once_and_draws_every_figure_from_them(
    mine, tmp_path, monkeypatch
):
    path, root = mine
    calls = []
    compute = generic.findings

    def counted(res, seed=0):
        calls.append(res.name)
        return compute(res, seed)

    monkeypatch.setattr(generic, "findings", counted)
    made = make_report(root, tmp_path / "r", [str(path)], formats=("png",), jobs=1)
    assert calls == ["my-exp"]  # once for the section and the four figures
    assert {f"my-exp-{s}" for s, _, _ in generic.FIGURES} <= set(made.figures)
