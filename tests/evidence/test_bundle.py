"""The results bundle: exported from a store, read by the report as the store, and refused when
it is damaged."""

import json
import os
import re
from pathlib import Path

import pandas as pd
import pytest
from typer.testing import CliRunner

from tests.report.conftest import ALL_TEN, FIVE, REFERENCES, write_synthetic
from ugvbench.cli import app
from ugvbench.evidence.bundle import BUNDLE_FILE, read_bundle, read_bundle_experiment
from ugvbench.evidence.export import export_bundle
from ugvbench.evidence.results import load_results
from ugvbench.experiment.store import ExperimentStore, StoreError
from ugvbench.report.build import make_report
from ugvbench.report.scores import final_scores
from ugvbench.report.studies import check_claims

EXPERIMENTS = ["main-comparison", "generalisation-1", "mobile-vs-fixed-bs"]
#: Runs per seed of the synthetic store's main-comparison and generalisation-1.
MAIN, GEN1 = len(ALL_TEN) + len(REFERENCES), len(FIVE) + len(REFERENCES)


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Runs long enough to be windowed: 1,500 episodes (windows of 3), 600 gradient steps."""
    root = tmp_path_factory.mktemp("store") / "results"
    long = {"budget": 1_500, "n_updates": 600, "taus": dict.fromkeys(ALL_TEN, 300.0)}
    write_synthetic(root, "main-comparison", {**ALL_TEN, **REFERENCES}, seeds=3, **long)
    write_synthetic(root, "generalisation-1", {**FIVE, **REFERENCES}, seeds=3, **long)
    write_synthetic(root, "mobile-vs-fixed-bs", {"ga-maddpg": 5.0}, seeds=3, **long)
    # a second run of one seed, of a smaller budget: superseded, and listed so
    write_synthetic(root, "generalisation-1", {"maddpg": 1.0}, seeds=1, budget=200, tag="-old")
    return root


@pytest.fixture(scope="module")
def bundle(store: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("bundle") / "paper"
    export_bundle(store, out)
    return out


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.rglob("*") if p.is_file())


def test_the_bundle_reads_as_the_store(store, bundle):
    assert _size(bundle) < _size(store) / 4
    a, b = load_results(store, EXPERIMENTS), load_results(bundle, EXPERIMENTS)
    for name in EXPERIMENTS:
        ra, rb = a.experiments[name], b.experiments[name]
        assert ra.manifests == rb.manifests and ra.scale == rb.scale == "small"
        assert ra.superseded == rb.superseded and ra.other_scales == rb.other_scales
        for table in ra.tables:
            pd.testing.assert_frame_equal(
                ra.tables[table].reset_index(drop=True), rb.tables[table].reset_index(drop=True)
            )
        assert len(rb.episodes) == len(ra.manifests) * 500  # windows, not episodes
    assert a.missing() == b.missing() and any("several complete runs" in m for m in a.missing())
    ev = final_scores(a.experiments["main-comparison"].evals)
    assert ev.equals(final_scores(b.experiments["main-comparison"].evals))
    claims = [(c.number, str(c.verdict), c.result, c.reason) for c in check_claims(a)]
    assert claims == [(c.number, str(c.verdict), c.result, c.reason) for c in check_claims(b)]
    assert {c[1] for c in claims} >= {"supported"}  # the claims are decided, not all missing


@pytest.mark.slow
def test_the_report_of_the_bundle_is_the_report_of_the_store(store, bundle, tmp_path):
    pages = []
    for root in (store, bundle):
        make_report(root, tmp_path / root.name, EXPERIMENTS, formats=("png",), jobs=1)
        text = (tmp_path / root.name / "report.md").read_text()
        pages.append(re.sub(r"Results folder: \S+", "", text))
    assert pages[0] == pages[1]
    assert "trailing mean over 30 episodes" in pages[1]  # 10 windows of 3 episodes


@pytest.mark.slow
def test_export_is_repeatable_and_drops_what_is_no_longer_exported(store, bundle, tmp_path):
    again = tmp_path / "again"
    export_bundle(store, again)
    for p in sorted(bundle.rglob("*")):
        if p.is_file():
            assert (again / p.relative_to(bundle)).read_bytes() == p.read_bytes(), p
    with pytest.raises(StoreError, match="a results bundle already; --add adds"):
        export_bundle(store, again, ["main-comparison"])
    export_bundle(store, again, ["main-comparison"], replace=True)
    assert sorted(read_bundle(again)["experiments"]) == ["main-comparison"]
    assert not (again / "generalisation-1").exists()
    assert load_results(again, ["generalisation-1"]).get("generalisation-1") is None


def test_a_bundle_of_another_scale_reads_as_having_none_of_that_scale(bundle):
    paper = load_results(bundle, ["main-comparison"], scale="paper").experiments["main-comparison"]
    assert not paper.available and paper.other_scales == {"small": 3 * MAIN}


def _copy(bundle: Path, to: Path) -> Path:
    for p in bundle.rglob("*"):
        if p.is_file():
            (to / p.relative_to(bundle)).parent.mkdir(parents=True, exist_ok=True)
            (to / p.relative_to(bundle)).write_bytes(p.read_bytes())
    return to


def test_a_damaged_bundle_is_refused_naming_the_file(bundle, tmp_path):
    copy = _copy(bundle, tmp_path / "b")
    table = copy / "main-comparison" / "evals.parquet"
    data = bytearray(table.read_bytes())
    data[len(data) // 2] ^= 0xFF
    table.write_bytes(bytes(data))
    with pytest.raises(StoreError, match=r"evals.parquet: its content is not what"):
        load_results(copy, ["main-comparison"])
    table.unlink()
    with pytest.raises(StoreError, match=r"evals\.parquet: missing from the bundle"):
        load_results(copy, ["main-comparison"])
    os.symlink(bundle / "main-comparison" / "evals.parquet", table)
    with pytest.raises(StoreError, match="a symbolic link"):
        load_results(copy, ["main-comparison"])


def test_an_edited_bundle_file_or_manifest_is_refused(bundle, tmp_path):
    copy = _copy(bundle, tmp_path / "b")
    meta = json.loads((copy / BUNDLE_FILE).read_text())
    meta["experiments"]["main-comparison"]["scale"] = "paper"
    (copy / BUNDLE_FILE).write_text(json.dumps(meta))
    with pytest.raises(StoreError, match="the digest does not match"):
        read_bundle(copy)
    (copy / BUNDLE_FILE).write_text(json.dumps({**meta, "format": 99}))
    with pytest.raises(StoreError, match="format 99"):
        read_bundle(copy)
    (copy / BUNDLE_FILE).write_text("[1, 2")
    with pytest.raises(StoreError, match="unreadable bundle file"):
        load_results(copy, ["main-comparison"])
    # a manifest edited, the bundle re-hashed to vouch for it: the manifest's own digest fails
    copy = _copy(bundle, tmp_path / "c")
    path = copy / "generalisation-1" / "manifests.json"
    doc = json.loads(path.read_text())
    doc["runs"][0]["seed"] = 7
    path.write_text(json.dumps(doc))
    _rehash(copy, "generalisation-1", path)
    with pytest.raises(StoreError, match=r"manifests\.json: run .* of 'runs'"):
        read_bundle_experiment(copy, "generalisation-1")


def _rehash(root: Path, name: str, path: Path) -> None:
    import hashlib

    from ugvbench.experiment.store import manifest_digest

    meta = json.loads((root / BUNDLE_FILE).read_text())
    data = path.read_bytes()
    meta["experiments"][name]["files"]["manifests"] = {
        "sha256": hashlib.sha256(data).hexdigest(),
        "bytes": len(data),
    }
    meta["digest"] = manifest_digest(meta)
    (root / BUNDLE_FILE).write_text(json.dumps(meta))


def test_export_and_run_keep_bundles_and_stores_apart(store, bundle, tmp_path):
    with pytest.raises(StoreError, match="a bundle already"):
        export_bundle(bundle, tmp_path / "x")
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "notes.txt").write_text("mine")
    with pytest.raises(StoreError, match="not a bundle"):
        export_bundle(store, tmp_path / "other")
    with pytest.raises(StoreError, match="the store itself"):
        export_bundle(store, store)
    with pytest.raises(StoreError, match="a results bundle"):
        ExperimentStore(bundle, "main-comparison").check_schema(create=True)
    with pytest.raises(StoreError, match="no complete run"):
        export_bundle(store, tmp_path / "y", ["validation-spread"])


def test_cli_export_and_report_of_the_bundle(store, tmp_path):
    runner = CliRunner()
    out = tmp_path / "paper"
    r = runner.invoke(app, ["export", "--results", str(store), "--out", str(out)])
    assert r.exit_code == 0, r.output
    assert f"main-comparison: {3 * MAIN} runs at the small scale" in r.output and "MB)" in r.output
    r = runner.invoke(app, ["export", "--results", str(tmp_path / "none"), "--out", str(out)])
    assert r.exit_code == 2 and "no such results folder" in r.output
    r = runner.invoke(app, ["run", "main-comparison", "--scale", "smoke", "--results", str(out)])
    assert r.exit_code == 2 and "a results bundle" in r.output
    r = runner.invoke(app, ["status", "--results", str(out)])
    assert r.exit_code == 0 and "results bundle" in r.output
    assert re.search(r"generalisation-1 .*small .*maddpg .*3 ", r.output), r.output
    r = runner.invoke(app, ["status", "--results", str(tmp_path)])  # the bundle's parent
    assert r.exit_code == 0 and re.search(r"paper: a results\s+bundle", r.output), r.output
    (out / "main-comparison" / "updates.parquet").write_bytes(b"PAR1")
    r = runner.invoke(app, ["status", "--results", str(out)])
    assert r.exit_code == 2 and "updates.parquet: its content is not what" in r.output


@pytest.mark.slow
def test_windows_change_no_verdict_of_the_per_episode_tables(store):
    """The claims of the windowed tables (the report's) against those of every episode and
    gradient step: the same verdicts; a time to a level differs by less than a window."""
    import dataclasses

    windowed = load_results(store, EXPERIMENTS)
    raw = load_results(store, EXPERIMENTS)
    for name, res in raw.experiments.items():
        s = ExperimentStore(store, name)
        ids = {m["run_id"] for m in res.manifests}
        tables = {t: s.read(t, run_ids=ids) for t in ("episodes", "updates")}
        raw.experiments[name] = dataclasses.replace(res, tables={**res.tables, **tables})
    assert len(raw.experiments["main-comparison"].episodes) == 3 * MAIN * 1_500
    a, b = check_claims(windowed), check_claims(raw)
    assert [str(c.verdict) for c in a] == [str(c.verdict) for c in b]
    hits = [re.findall(r"GA-MADDPG (\d+) \[", c.result) for c in (a[1], b[1])]
    assert hits[0] and abs(int(hits[0][0]) - int(hits[1][0])) < 3, (a[1].result, b[1].result)


def _part(store: Path, to: Path, drop: dict[str, set[int] | None]) -> Path:
    """A copy of ``store`` without the runs of ``drop``: experiment -> its seeds (None: all)."""
    _copy(store, to)
    for name, seeds in drop.items():
        for p in (to / name / "manifests").glob("*.json"):
            if seeds is None or json.loads(p.read_text())["seed"] in seeds:
                p.unlink()
    return to


@pytest.mark.slow
def test_export_add_grows_a_bundle_into_the_export_of_both_stores(store, bundle, tmp_path):
    """Two sessions' stores, overlapping in seed 1: the first exported, the second added,
    make the bundle of one store holding both, byte for byte."""
    first = _part(store, tmp_path / "a", {"main-comparison": {2}, "generalisation-1": None})
    second = _part(store, tmp_path / "b", {"main-comparison": {0}, "mobile-vs-fixed-bs": None})
    out = tmp_path / "grown"
    export_bundle(first, out)
    made = export_bundle(second, out, add=True)
    # seed 2 of main-comparison; all of generalisation-1
    assert made.added == {"main-comparison": MAIN, "generalisation-1": 3 * GEN1}
    for p in sorted(bundle.rglob("*")):
        if p.is_file():
            assert (out / p.relative_to(bundle)).read_bytes() == p.read_bytes(), p
    again = export_bundle(second, out, add=True)  # nothing new: the same bundle
    assert set(again.added.values()) == {0} and again.bytes == made.bytes
    replaced = export_bundle(second, out, replace=True)  # only the second store
    assert replaced.experiments["main-comparison"] == ("small", 2 * MAIN)
    assert "mobile-vs-fixed-bs" not in replaced.experiments


def test_export_add_refuses_other_results_of_a_run_or_another_scale(store, tmp_path):
    out = tmp_path / "paper"
    export_bundle(store, out, ["mobile-vs-fixed-bs"])
    before = {p: p.read_bytes() for p in out.rglob("*") if p.is_file()}
    other = tmp_path / "other"  # the same run ids, other numbers: not the same runs
    write_synthetic(other, "mobile-vs-fixed-bs", {"ga-maddpg": -5.0}, seeds=1, budget=1_500)
    with pytest.raises(
        StoreError,
        match=r"seed 0\) is in the bundle and in the store with another updates, evals: the same",
    ):
        export_bundle(other, out, add=True)
    smoke = tmp_path / "smoke"
    write_synthetic(smoke, "mobile-vs-fixed-bs", {"ga-maddpg": 5.0}, seeds=1, scale="smoke")
    with pytest.raises(StoreError, match=r"its small scale, .* smoke scale; pass --scale small"):
        export_bundle(smoke, out, add=True)
    assert {p: p.read_bytes() for p in out.rglob("*") if p.is_file()} == before  # untouched


def test_a_sweep_skips_the_runs_a_bundle_holds(tmp_path):
    runner = CliRunner()
    first, second, out = tmp_path / "first", tmp_path / "second", tmp_path / "paper"
    smoke = ["main-comparison", "--scale", "smoke", "-a", "zero", "--seeds", "2"]
    assert runner.invoke(app, ["run", *smoke[:-1], "1", "--results", str(first)]).exit_code == 0
    assert runner.invoke(app, ["export", "--results", str(first), "--out", str(out)]).exit_code == 0
    r = runner.invoke(app, ["run", *smoke, "--results", str(second), "--skip-bundled", str(out)])
    assert r.exit_code == 0 and "1 of 2 run(s) held by the bundle" in r.output, r.output
    assert [m["seed"] for m in ExperimentStore(second, "main-comparison").manifests()] == [1]
    r = runner.invoke(app, ["export", "--results", str(second), "--out", str(out), "--add"])
    assert r.exit_code == 0 and "2 runs at the smoke scale (1 added)" in r.output, r.output
    r = runner.invoke(app, ["run", *smoke, "--results", str(second), "--skip-bundled", str(first)])
    assert r.exit_code == 2 and "not a results bundle" in r.output, r.output


def test_the_bundle_keeps_the_weights_of_the_runs_it_uses_and_no_other(store, bundle, tmp_path):
    from ugvbench.evidence.bundle import read_bundle_policy

    part = read_bundle_experiment(bundle, "generalisation-1")
    assert part.held_policies == {m["run_id"] for m in part.runs}  # not the superseded run's
    files = sorted((bundle / "generalisation-1" / "policies").iterdir())
    assert [p.stem for p in files] == sorted(part.held_policies)
    for m in part.runs:
        data = read_bundle_policy(bundle, part, m["run_id"])
        assert (
            data
            == ExperimentStore(store, "generalisation-1").path("policies", m["run_id"]).read_bytes()
        )
    # replaced by a bundle using fewer runs: the others' weights go with them
    out = _copy(bundle, tmp_path / "b")
    fewer = _part(store, tmp_path / "s", {"generalisation-1": {2}})
    export_bundle(fewer, out, replace=True)
    left = {p.stem for p in (out / "generalisation-1" / "policies").iterdir()}
    assert left == read_bundle_experiment(out, "generalisation-1").held_policies
    assert len(left) == 2 * GEN1 < len(part.held_policies)
    # a bundle.json that vouches for weights of a run it does not use is refused
    meta = json.loads((out / BUNDLE_FILE).read_text())
    entry = meta["experiments"]["generalisation-1"]["policies"]
    entry["0123456789abcdef"] = next(iter(entry.values()))
    from ugvbench.experiment.store import manifest_digest

    meta["digest"] = manifest_digest(meta)
    (out / BUNDLE_FILE).write_text(json.dumps(meta))
    with pytest.raises(StoreError, match="weights of '0123456789abcdef', not a run the bundle"):
        read_bundle_experiment(out, "generalisation-1")
