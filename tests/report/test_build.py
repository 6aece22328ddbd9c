"""`ugvbench report`: every figure and both documents from stored results, repeatably."""

import re
from pathlib import Path

import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.experiment.spec import experiment_names, load_spec, plan_runs
from ugvbench.experiment.sweep import run_sweep
from ugvbench.lockfile import lock_provenance
from ugvbench.report.build import ALL_FIGURES, make_report

from .conftest import ALL_TEN, FIVE, REFERENCES, SPREAD, write_synthetic

STEMS = ["fig02-radio-map", "fig04-site-layout", *(f.stem for f in ALL_FIGURES)]


@pytest.fixture(scope="module")
def full_results(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("full") / "results"
    write_synthetic(root, "main-comparison", {**ALL_TEN, **REFERENCES}, seeds=3)
    write_synthetic(root, "generalisation-1", {**FIVE, **REFERENCES}, seeds=3)
    write_synthetic(root, "generalisation-2", {**FIVE, **REFERENCES}, seeds=3)
    write_synthetic(root, "mobile-vs-fixed-bs", {"ga-maddpg": 5.0}, seeds=3)
    write_synthetic(root, "validation-spread", SPREAD, seeds=3)
    ablation = {"update-fitness": 10.0, "return-fitness": 0.0, "random-search": -5.0}
    write_synthetic(root, "ga-ablation", {"ga-maddpg": 5.0}, seeds=3, variant_levels=ablation)
    four = {m: ALL_TEN[m] for m in load_spec("reward-sensitivity").algorithms}
    write_synthetic(root, "reward-sensitivity", four, seeds=3)
    write_synthetic(root, "ugv-scaling", {"ga-maddpg": 20.0, "maddpg": 10.0}, seeds=3)
    return root


def _check_outputs(out: Path, made) -> str:
    for stem in STEMS:
        for fmt in ("png", "pdf"):
            p = out / f"{stem}.{fmt}"
            assert p.is_file() and p.stat().st_size > 1000, p
    md = (out / "report.md").read_text()
    for stem in STEMS:
        assert "![" in md and f"({stem}.png)" in md and f"({stem}.pdf)" in md
    page = (out / "report.html").read_text()
    assert page.count("data:image/png;base64,") == len(STEMS)
    assert len(made.claims) == 8
    return md


@pytest.mark.slow
def test_every_figure_and_the_claims_from_synthetic_results(full_results, tmp_path):
    out = tmp_path / "report"
    made = make_report(full_results, out)
    md = _check_outputs(out, made)
    assert made.missing == [] and made.missing_figures == {}
    assert "Nothing is missing." in md and "Verdict rule." in md
    paper = md.split("## The paper's claims")[1].split("## ")[0]
    rows = [line for line in paper.splitlines() if re.match(r"\| [1-8] \| ", line)]
    assert len(rows) == 8
    verdicts = {int(r.split("|")[1]): r.split("|")[5].strip() for r in rows}
    # GA-MADDPG is best everywhere; with the rivals' time constant but a higher asymptote it
    # also reaches their common level first (claim 2)
    assert verdicts == {n: "supported" for n in range(1, 9)}, verdicts
    # provenance: what it was made from
    assert "| main-comparison | small | 48 |" in md and "ugvbench: 0.1.0" in md
    lock = lock_provenance()  # the runs were written in this process, under this lock
    assert f"locked environments: requirements.lock sha256 {lock['sha256'][:12]}" in md
    assert md.count("(225 runs)") == 1
    runs = md.split("## Runs used")[1]
    assert runs.count("| main-comparison | main |") == 48 and runs.count("| small") == 0
    assert (
        sum(line.startswith("| ") for line in runs.splitlines())
        == 2 + 12 + 48 + 33 + 33 + 6 + 48 + 12 + 33
    )  # header, rule, runs
    # beyond the paper: the ablation's claims, the update fitness above the others
    beyond = md.split("## Beyond the paper")[1].split("## ")[0]
    assert re.search(r"\| 9 \| ga-ablation \|.*\| supported \|", beyond), beyond
    assert re.search(r"\| 10 \| ga-ablation \|.*\| supported \|", beyond), beyond
    assert re.search(r"\| 11 \| ugv-scaling \|.*\| supported \|", beyond), beyond
    assert [c.number for c in made.beyond] == [9, 10, 11]
    # claims 1-3 keep their verdicts under every reward setting (the same levels in each)
    table = md.split("### Claims 1-3 under other reward weights")[1].split("\n## ")[0]
    header = r"| claim | SPEC 5's weights | w\_comm 0.25 | w\_comm 1 | w\_dist 0.5 | w\_dist 2 |"
    assert header in table  # (Markdown's metacharacters escaped: w\_comm shows as w_comm)
    assert table.count("kept: supported in every setting") == 3, table
    assert "flips" not in made.summary()
    # the reference policies: context of the claims (never rivals: scripted is above all)
    refs = md.split("Reference policies, which never train")[1].split("## ")[0]
    items = [line for line in refs.splitlines() if line.startswith("- ")]
    assert [i.split(":")[0] for i in items] == [
        "- generalisation-1",
        "- generalisation-2",
        "- main-comparison",
    ]  # (the experiments in name order)
    pattern = re.compile(r"zero action -?0\.\d+ \\\[.*scripted (29|30)\.\d \\\[")
    assert all(pattern.search(i) for i in items), items
    # the validation section: our numbers converted, beside the published ones
    validation = md.split("## Validation on a public benchmark")[1].split("## Figures")[0]
    assert "| MADDPG | 3 | 2,500 |" in validation and "EPyMARL MADDPG" in validation
    assert validation.count("| above |") == 9 and validation.count("| below |") == 1
    # the same results give the same documents, drawn in one process or in two
    again = tmp_path / "again"
    make_report(full_results, again, jobs=1 if made.jobs > 1 else 2)
    assert (again / "report.md").read_text() == md
    for stem in STEMS:
        png = f"{stem}.png"
        assert (again / png).read_bytes() == (out / png).read_bytes(), png


@pytest.mark.slow
def test_missing_experiments_are_reported_and_the_rest_is_drawn(tmp_path):
    root = write_synthetic(tmp_path / "results", "main-comparison", {"ga-maddpg": 1.0}, seeds=2)
    with pytest.raises(ValueError, match="jobs: must be at least 1"):
        make_report(root, tmp_path / "out", jobs=0)
    made = make_report(root, tmp_path / "out")
    assert set(made.missing_figures) == {
        "fig09-generalisation-1",
        "fig10-generalisation-2",
        "fig11-mobile-vs-fixed-bs",
        "extra-ga-ablation",
        "extra-reward-sensitivity",
        "extra-ugv-scaling",
        "extra-validation-spread",
    }
    assert (tmp_path / "out" / "fig06-return-all-methods.png").is_file()
    md = (tmp_path / "out" / "report.md").read_text()
    assert "generalisation-1: no complete run stored" in md
    assert "main-comparison (main): no complete run of maddpg" in md
    assert "Not drawn: experiment generalisation-1 has no complete run." in md


@pytest.mark.slow
def test_cli_report_prints_the_verdicts_and_names_bad_input(full_results, tmp_path):
    runner = CliRunner()
    out = tmp_path / "cli"
    r = runner.invoke(
        app, ["report", "main-comparison", "--results", str(full_results), "--out", str(out)]
    )
    assert r.exit_code == 0, r.output
    assert "the paper's claims" in r.output and "supported" in r.output
    assert "missing:" not in r.output  # only main-comparison was asked for
    assert (out / "report.html").is_file()
    r = runner.invoke(app, ["report", "main-comparisn", "--results", str(full_results)])
    assert r.exit_code == 2 and "no such experiment" in r.output
    r = runner.invoke(app, ["report", "--results", str(full_results), "--format", "bmpx"])
    assert r.exit_code == 2 and "bmpx" in r.output


@pytest.mark.slow
def test_report_on_smoke_results_of_every_experiment(tmp_path):
    results = tmp_path / "results"
    for name in experiment_names():
        assert run_sweep(plan_runs(load_spec(name), "smoke"), results, workers=2).failed == []
    made = make_report(results, tmp_path / "report")
    _check_outputs(tmp_path / "report", made)
    assert made.missing == [] and made.missing_figures == {}
    # one seed per method at smoke scale: every claim is inconclusive and says why
    assert {str(c.verdict) for c in made.claims} == {"inconclusive"}
    assert all("too few seeds: 1" in c.reason for c in made.claims)


@pytest.mark.slow
def test_cli_report_writes_the_readme_claims_block(full_results, tmp_path):
    from ugvbench.report.readme import readme_markers

    readme = tmp_path / "README.md"
    README_BEGIN, README_END = readme_markers(str(full_results))
    other = "\n".join(readme_markers("results/other"))  # another bundle's block stays as it is
    readme.write_text(
        f"# title\n\nbefore\n\n{README_BEGIN}\nold text\n{README_END}\n\n{other}\nafter\n"
    )
    runner = CliRunner()
    args = ["report", "main-comparison", "--results", str(full_results), "--format", "png"]
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "r"), "--readme", str(readme)])
    assert r.exit_code == 0, r.output
    text = readme.read_text()
    assert text.startswith("# title\n\nbefore\n\n") and text.endswith(f"\n\n{other}\nafter\n")
    assert README_END in text and "(reward version 2)" in text
    assert "old text" not in text and "| 1 | main-comparison |" in text
    assert "**supported**" in text and "![Fig. 6 analogue" in text
    assert "Claims supported: 1, 2, 3, 4, 8; not supported: none; inconclusive: 5, 6, 7." in text
    assert "(r/fig06-return-all-methods.png)" in text  # relative to the README
    assert "experiment generalisation-1 is missing" in text  # not asked for: its claims say so
    again = text
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "r"), "--readme", str(readme)])
    assert readme.read_text() == again  # the same results write the same block
    readme.write_text("no block here\n")
    r = runner.invoke(app, [*args, "--out", str(tmp_path / "r"), "--readme", str(readme)])
    assert r.exit_code == 2 and "no claims block to replace" in r.output
