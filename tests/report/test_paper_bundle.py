"""The committed paper-scale bundle (``results/paper``): the report rebuilds from it without
training, it stays under 30 MB, and the README's claims block is what its report gives."""

from pathlib import Path

import pytest

from ugvbench.report.build import ALL_FIGURES, FIG6, make_report, readme_block
from ugvbench.report.bundle import BUNDLE_FILE, experiment_files, read_bundle

ROOT = Path(__file__).resolve().parents[2]
BUNDLE = ROOT / "results" / "paper"


@pytest.fixture(scope="module")
def made(tmp_path_factory: pytest.TempPathFactory):
    out = tmp_path_factory.mktemp("paper-report")
    return make_report(BUNDLE, out, formats=("png",), jobs=1)


PAPER = {"main-comparison", "generalisation-1", "generalisation-2", "mobile-vs-fixed-bs"}
#: issue 17's experiments beyond the paper, in the same bundle
BEYOND = {"ga-ablation", "reward-sensitivity", "ugv-scaling"}


def test_the_bundle_is_committed_and_small():
    meta = read_bundle(BUNDLE)  # a bundle of this format, unedited
    assert set(meta["experiments"]) <= PAPER | BEYOND
    assert all(e["scale"] == "paper" for e in meta["experiments"].values())

    # what git holds of it: the bundle's files, the report's markdown and PNGs
    def size(names: set[str]) -> float:
        return sum((BUNDLE / f).stat().st_size for n in names for f in experiment_files(n)) / 1e6

    report = [*(BUNDLE / "report").glob("*.png"), BUNDLE / "report" / "report.md"]
    extra = ((BUNDLE / BUNDLE_FILE).stat().st_size + sum(p.stat().st_size for p in report)) / 1e6
    stored = set(meta["experiments"])
    paper = size(stored & PAPER) + extra
    assert paper < 30, f"results/paper holds {paper:.1f} MB of the paper's experiments"
    # beyond the paper: about 0.1 MB a run, as the paper's (at most 0.3 MB a run)
    runs = sum(int(meta["experiments"][n]["runs"]) for n in stored & BEYOND)
    beyond = size(stored & BEYOND)
    assert beyond <= 0.3 * runs, f"{beyond:.1f} MB for {runs} runs beyond the paper"


def test_the_report_rebuilds_from_the_bundle(made):
    assert len(made.claims) == 8
    assert not any("drawing failed" in why for why in made.missing_figures.values())
    stored = set(read_bundle(BUNDLE)["experiments"])
    drawn = {f.stem for f in ALL_FIGURES} - set(made.missing_figures)
    assert "main-comparison" not in stored or {FIG6, "fig08-ugv-paths"} <= drawn
    assert "mobile-vs-fixed-bs" not in stored or "fig11-mobile-vs-fixed-bs" in drawn


def test_the_readme_block_is_the_bundle_s_report(made):
    block = readme_block(made, "results/paper", f"results/paper/report/{FIG6}.png")
    readme = (ROOT / "README.md").read_text()
    assert block.strip() in readme, (
        "README.md's claims block is not the report of results/paper; run "
        "`ugvbench report --results results/paper --readme README.md`"
    )
    if FIG6 in made.figures:
        assert (BUNDLE / "report" / f"{FIG6}.png").is_file()
