"""The committed paper-scale bundles (``results/paper-v1``, reward version 1, and
``results/paper``, version 2, once its runs are made): the report rebuilds from each without
training, each stays under 30 MB, and the README's claims block of each is what its report
gives."""

from pathlib import Path

import pytest

from ugvbench.evidence.bundle import (
    BUNDLE_FILE,
    experiment_files,
    read_bundle,
    read_bundle_experiment,
)
from ugvbench.report.build import ALL_FIGURES, make_report
from ugvbench.report.readme import FIG6, readme_block

ROOT = Path(__file__).resolve().parents[2]
#: the bundles, by the folder the README names; version 1 must be there, version 2 is made
#: across sessions (the README says how far it is)
BUNDLES = {"results/paper-v1": 1, "results/paper": 2}
PRESENT = [name for name in BUNDLES if (ROOT / name / BUNDLE_FILE).is_file()]


def test_the_version_1_bundle_is_committed():
    assert "results/paper-v1" in PRESENT


#: the version-1 bundle's report (25 s) in the slow tier; the current bundle's in the fast one
REPORTS = [
    pytest.param(n, marks=pytest.mark.slow) if n == "results/paper-v1" else n for n in PRESENT
]


@pytest.fixture(scope="module", params=REPORTS)
def made(request: pytest.FixtureRequest, tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("paper-report")
    return request.param, make_report(ROOT / request.param, out, formats=("png",), jobs=1)


PAPER = {"main-comparison", "generalisation-1", "generalisation-2", "mobile-vs-fixed-bs"}
#: issue 17's experiments beyond the paper, in the same bundle
BEYOND = {"ga-ablation", "reward-sensitivity", "ugv-scaling"}


@pytest.mark.parametrize("name", PRESENT)
def test_the_bundle_is_committed_and_small(name):
    bundle = ROOT / name
    meta = read_bundle(bundle)  # a bundle of this format, unedited
    assert set(meta["experiments"]) <= PAPER | BEYOND
    assert all(e["scale"] == "paper" for e in meta["experiments"].values())

    # what git holds of it: the bundle's files, the report's markdown and PNGs
    def size(names: set[str]) -> float:
        return sum((bundle / f).stat().st_size for n in names for f in experiment_files(n)) / 1e6

    report = [*(bundle / "report").glob("*.png"), bundle / "report" / "report.md"]
    extra = ((bundle / BUNDLE_FILE).stat().st_size + sum(p.stat().st_size for p in report)) / 1e6
    stored = set(meta["experiments"])
    paper = size(stored & PAPER) + extra
    assert paper < 30, f"{name} holds {paper:.1f} MB of the paper's experiments"
    # beyond the paper: about 0.1 MB a run, as the paper's (at most 0.3 MB a run)
    runs = sum(int(meta["experiments"][n]["runs"]) for n in stored & BEYOND)
    beyond = size(stored & BEYOND)
    assert beyond <= 0.3 * runs, f"{beyond:.1f} MB for {runs} runs beyond the paper"


def test_the_report_rebuilds_from_the_bundle(made):
    name, made = made
    assert len(made.claims) == 8
    assert made.reward_versions == str(BUNDLES[name])
    assert not any("drawing failed" in why for why in made.missing_figures.values())
    stored = set(read_bundle(ROOT / name)["experiments"])
    drawn = {f.stem for f in ALL_FIGURES} - set(made.missing_figures)
    assert "main-comparison" not in stored or FIG6 in drawn
    # Fig. 8 draws GA-MADDPG's paths: wherever the bundle holds its runs
    main = read_bundle_experiment(ROOT / name, "main-comparison")
    ga = main is not None and any(m["algorithm"] == "ga-maddpg" for m in main.runs)
    assert not ga or "fig08-ugv-paths" in drawn
    assert "mobile-vs-fixed-bs" not in stored or "fig11-mobile-vs-fixed-bs" in drawn


def test_the_readme_block_is_the_bundle_s_report(made):
    name, made = made
    block = readme_block(made, name, f"{name}/report/{FIG6}.png")
    readme = (ROOT / "README.md").read_text()
    assert block.strip() in readme, (
        f"README.md's claims block is not the report of {name}; run "
        f"`ugvbench report --results {name} --readme README.md`"
    )
    if FIG6 in made.figures:
        assert (ROOT / name / "report" / f"{FIG6}.png").is_file()
