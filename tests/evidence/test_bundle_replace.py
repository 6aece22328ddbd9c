"""An export over a bundle replaces it in one step: killed at any write, the folder reads as
the bundle before or the new one; and a bundle is replaced only when asked to."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from tests.report.conftest import write_synthetic
from ugvbench.cli import app
from ugvbench.evidence.bundle import read_bundle, read_bundle_experiment
from ugvbench.evidence.export import export_bundle
from ugvbench.experiment.store import StoreError

from ..killing import write_killed_at

NAME = "mobile-vs-fixed-bs"


@pytest.fixture(scope="module")
def stores(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """Two stores of one experiment: one seed, and two."""
    root = tmp_path_factory.mktemp("stores")
    write_synthetic(root / "one", NAME, {"ga-maddpg": 5.0}, seeds=1)
    write_synthetic(root / "two", NAME, {"ga-maddpg": 5.0}, seeds=2)
    return root / "one", root / "two"


def _runs(bundle: Path) -> int:
    part = read_bundle_experiment(bundle, NAME)
    assert part is not None
    return len(part.runs)


@pytest.mark.slow
def test_an_export_killed_at_every_write_leaves_the_bundle_before_or_the_new(stores, tmp_path):
    one, two = stores
    out = tmp_path / "bundle"
    export_bundle(one, out)
    (out / "report").mkdir()
    (out / "report" / "report.md").write_text("the bundle's report\n")  # not a bundle file
    old, new = _runs(out), 2 * _runs(out)
    seen, kill_at = [], 0
    while True:
        finished = write_killed_at(kill_at, lambda: export_bundle(two, out, replace=True))
        runs = _runs(out)  # reads, finishing a committed replace
        assert runs in (old, new), kill_at
        seen.append(runs == new)
        if finished:
            break
        export_bundle(one, out, replace=True)  # the bundle before, for the next kill
        kill_at += 1
    assert kill_at >= 6 and seen[0] is False and seen[-1] is True
    assert (out / "report" / "report.md").read_text() == "the bundle's report\n"
    leftovers = [p.name for p in out.rglob(".*")]
    assert leftovers == [], leftovers


def test_a_bundle_is_replaced_only_when_asked(stores, tmp_path):
    one, two = stores
    out = tmp_path / "paper"
    export_bundle(one, out)
    old = _runs(out)
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    with pytest.raises(StoreError, match=r"a results bundle already; --add adds .* --replace"):
        export_bundle(two, out)
    runner = CliRunner()
    r = runner.invoke(app, ["export", "--results", str(two), "--out", str(out)])
    assert r.exit_code == 2 and "a results bundle already" in r.output, r.output
    r = runner.invoke(app, ["export", "--results", str(two)])  # no --out: no default bundle
    assert r.exit_code == 2 and "--out" in r.output, r.output
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before
    r = runner.invoke(app, ["export", "--results", str(two), "--out", str(out), "--replace"])
    assert r.exit_code == 0, r.output
    assert _runs(out) == 2 * old and sorted(read_bundle(out)["experiments"]) == [NAME]


def test_a_folder_left_by_a_first_export_killed_before_its_commit_is_exported_into(
    stores, tmp_path
):
    one, _ = stores
    out = tmp_path / "fresh"
    assert not write_killed_at(2, lambda: export_bundle(one, out))  # during the staging
    assert any(out.rglob(".*"))
    export_bundle(one, out)  # leftovers only: the folder counts as empty
    assert _runs(out) >= 1 and not list(out.rglob(".*"))
