"""``ugvbench verify``: a bundle's runs made again give its numbers, and a run that does not is
named with the column that differs."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore
from ugvbench.experiment.sweep import run_sweep
from ugvbench.report.bundle import read_bundle_experiment, write_bundle
from ugvbench.report.export import export_bundle
from ugvbench.report.verify import verify_bundle
from ugvbench.report.windows import compensated_window_means

from .conftest import write_synthetic


def test_a_real_run_made_again_reproduces_the_bundle_to_the_bit(tmp_path):
    """A smoke-scale GA-MADDPG run, trained twice in separate sweeps: its bundle is verified,
    weights, updates, evaluations and paths identical to the file."""
    runs = plan_runs(load_spec("mobile-vs-fixed-bs"), "smoke", seeds=1)
    first, second = tmp_path / "first", tmp_path / "second"
    assert run_sweep(runs[:1], first, workers=1).failed == []
    export_bundle(first, tmp_path / "bundle")
    assert run_sweep(runs, second, workers=1).failed == []  # both variants, one in the bundle
    checked = verify_bundle(tmp_path / "bundle", second)
    assert len(checked.runs) == 1 and checked.equal
    details = {c.table: c.detail for c in checked.runs[0].checks}
    assert set(details) == {"config", "episodes", "updates", "evals", "trajectories", "policies"}
    for kind in ("updates", "evals", "trajectories", "policies"):
        assert details[kind].startswith("identical to the original run's file"), details
    assert "wall_s aside" in details["episodes"]
    assert any("not a run of the bundle" in n for n in checked.notes)


@pytest.fixture
def pair(tmp_path: Path) -> tuple[Path, Path, Path]:
    """A bundle of synthetic runs, the same runs stored again, and a store where they differ."""
    original, same, other = (tmp_path / n for n in ("original", "same", "other"))
    levels = {"ga-maddpg": 5.0, "maddpg": 2.0}
    for root in (original, same):
        write_synthetic(root, "generalisation-2", levels, seeds=2, budget=1_000)
    with pytest.MonkeyPatch.context() as mp:  # made where numpy took its AVX-512 paths
        mp.setattr("ugvbench.experiment.store.numpy_dispatch", lambda: ["X86_V3", "X86_V4"])
        write_synthetic(other, "generalisation-2", {**levels, "maddpg": 2.5}, seeds=2, budget=1_000)
    export_bundle(original, tmp_path / "bundle")
    return tmp_path / "bundle", same, other


def test_a_run_that_differs_is_named_with_its_columns(pair):
    bundle, same, other = pair
    assert verify_bundle(bundle, same).equal
    checked = verify_bundle(bundle, other)
    assert not checked.equal and len(checked.runs) == 4
    bad = [r for r in checked.runs if not r.equal]
    assert {r.algorithm for r in bad} == {"maddpg"}
    details = {c.table: c.detail for c in bad[0].checks if not c.equal}
    assert details["episodes"].startswith("differs: return (")
    assert "max |diff|" in details["episodes"] and "comm_return" not in details["episodes"]
    assert details["evals"].startswith("sha256 differs from the original's; differs: return")
    differing = {r.run_id for r in bad}
    gaps = [n for n in checked.notes if n.split()[0] in differing]
    assert len(gaps) == 2 and all(
        "numpy_simd ['X86_V3', 'X86_V4'], the bundle's" in n for n in gaps
    )


def test_a_bundle_reduced_with_other_runs_is_verified_by_its_compensated_sums(tmp_path):
    """The first paper runs were windowed in tables where another run's column held a NaN, so
    pandas summed their columns by compensated summation: those equal, exactly, and say so."""
    bundle, same = tmp_path / "bundle", tmp_path / "same"
    levels = {"ga-maddpg": 5.0, "maddpg": 2.0}
    write_synthetic(same, "generalisation-2", levels, seeds=1, budget=12_000)  # windows of 24
    export_bundle(same, bundle)
    part = read_bundle_experiment(bundle, "generalisation-2")
    episodes = part.tables["episodes"].copy()
    run_id = sorted(episodes.run_id.unique())[0]
    raw = ExperimentStore(same, "generalisation-2").read("episodes", run_ids={run_id})
    rows = episodes.run_id == run_id
    episodes.loc[rows, "return"] = compensated_window_means(raw, "return")
    assert not episodes["return"].equals(part.tables["episodes"]["return"])  # other last bits
    write_bundle(bundle, [replace(part, tables={**part.tables, "episodes": episodes})])
    checked = verify_bundle(bundle, same)
    assert checked.equal
    detail = {r.run_id: {c.table: c.detail for c in r.checks} for r in checked.runs}
    assert "return equal as compensated sums" in detail[run_id]["episodes"]
    others = [d["episodes"] for r, d in detail.items() if r != run_id]
    assert others and not any("compensated" in d for d in others)
    # a value off by one in its last bit is neither sum: it differs
    episodes.loc[rows, "return"] = np.nextafter(episodes.loc[rows, "return"], np.inf)
    write_bundle(bundle, [replace(part, tables={**part.tables, "episodes": episodes})])
    bad = [r for r in verify_bundle(bundle, same).runs if not r.equal]
    assert [r.run_id for r in bad] == [run_id]


def test_cli_verify_exit_status_and_advice(pair, tmp_path):
    bundle, same, other = pair
    runner = CliRunner()
    r = runner.invoke(app, ["verify", str(bundle), "--results", str(same)])
    assert r.exit_code == 0, r.output
    assert "4 run(s) reproduce the bundle's numbers" in r.output
    r = runner.invoke(app, ["verify", str(bundle), "--results", str(other)])
    assert r.exit_code == 1 and "not reproduced" in r.output
    (tmp_path / "empty" / "generalisation-2").mkdir(parents=True)
    r = runner.invoke(app, ["verify", str(bundle), "--results", str(tmp_path / "nothing")])
    assert r.exit_code == 2 and "holds no run of the bundle" in r.output
    r = runner.invoke(app, ["verify", str(bundle), "-e", "main-comparison", "--results", str(same)])
    assert r.exit_code == 2 and "not an experiment of the bundle" in r.output
    r = runner.invoke(app, ["verify", str(same), "--results", str(same)])
    assert r.exit_code == 2 and "unreadable bundle file" in r.output
