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


def test_the_bundle_is_committed_and_small():
    meta = read_bundle(BUNDLE)  # a bundle of this format, unedited
    assert set(meta["experiments"]) <= {
        "main-comparison",
        "generalisation-1",
        "generalisation-2",
        "mobile-vs-fixed-bs",
    }
    assert all(e["scale"] == "paper" for e in meta["experiments"].values())
    # what git holds of it: the bundle's files, the report's markdown and PNGs
    files = [
        BUNDLE / BUNDLE_FILE,
        *(BUNDLE / f for n in meta["experiments"] for f in experiment_files(n)),
    ]
    files += [*(BUNDLE / "report").glob("*.png"), BUNDLE / "report" / "report.md"]
    size = sum(p.stat().st_size for p in files)
    assert size < 30e6, f"results/paper holds {size / 1e6:.1f} MB"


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
