"""``ugvbench verify``: a bundle's runs made again give its numbers, and a run that does not is
named with the column that differs."""

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from tests.report.conftest import write_synthetic
from ugvbench.cli import app
from ugvbench.evidence.bundle import read_bundle_experiment, write_bundle
from ugvbench.evidence.export import export_bundle
from ugvbench.evidence.verify import verify_bundle
from ugvbench.evidence.windows import compensated_window_means
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore
from ugvbench.experiment.sweep import run_sweep


@pytest.mark.slow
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
    kinds = {"store", "config", "episodes", "updates", "evals", "trajectories", "policies"}
    assert set(details) == kinds
    for kind in ("updates", "evals", "trajectories", "policies"):
        assert details[kind].startswith("identical to the original run's"), details
    for kind in ("updates", "evals", "trajectories"):
        assert "equal at the bundle's resolution" in details[kind], details
    assert "wall_s aside" in details["episodes"]
    assert details["policies"].endswith("the bundle's copy is identical"), details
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


def _rehash(store: ExperimentStore, run_id: str, kind: str, data: bytes) -> None:
    """Write ``data`` as a run's file and make its manifest vouch for it: the sha256, the
    size and the manifest's own digest recomputed, as a forger would."""
    import json

    from ugvbench.experiment.run_files import sha256_hex
    from ugvbench.experiment.store import manifest_digest

    store.path(kind, run_id).write_bytes(data)
    path = store.path("manifests", run_id)
    m = json.loads(path.read_text())
    m["files"][kind] = {"sha256": sha256_hex(data), "bytes": len(data)}
    m["digest"] = manifest_digest(m)
    path.write_text(json.dumps(m))


def _damage(store_root: Path, how: str) -> str:
    """Damage one run of the store; its run id."""
    import io

    import pandas as pd

    from ugvbench.experiment.run_files import parquet_bytes

    store = ExperimentStore(store_root, "generalisation-2")
    run_id = sorted(m["run_id"] for m in store.manifests())[0]
    if how in ("flip-evals", "flip-policies"):
        path = store.path(how.split("-")[1], run_id)
        data = bytearray(path.read_bytes())
        data[len(data) // 2] ^= 0x01
        path.write_bytes(bytes(data))
    elif how == "delete-trajectories":
        store.path("trajectories", run_id).unlink()
    elif how.startswith("rewrite-evals"):
        df = pd.read_parquet(io.BytesIO(store.path("evals", run_id).read_bytes()))
        df.loc[0, "return"] += 187.0
        if how.endswith("rehashed"):
            _rehash(store, run_id, "evals", parquet_bytes(df))
        else:
            store.path("evals", run_id).write_bytes(parquet_bytes(df))
    return run_id


@pytest.mark.parametrize(
    ("how", "failing", "says"),
    [
        ("flip-evals", "store", "its content is not what the run stored"),
        ("flip-policies", "store", "its content is not what the run stored"),
        ("delete-trajectories", "store", "trajectories"),
        ("rewrite-evals", "store", "its content is not what the run stored"),
        ("rewrite-evals-rehashed", "evals", "sha256 differs from the original's"),
    ],
)
def test_a_damaged_store_run_does_not_reproduce_the_bundle(pair, how, failing, says):
    bundle, same, _ = pair
    run_id = _damage(same, how)
    checked = verify_bundle(bundle, same)
    assert not checked.equal
    bad = {r.run_id: r for r in checked.runs if not r.equal}
    assert list(bad) == [run_id]
    failed = {c.table: c.detail for c in bad[run_id].checks if not c.equal}
    assert list(failed) == [failing] and says in failed[failing], failed


def test_a_bundle_rewritten_with_its_hashes_recomputed_does_not_verify(pair):
    """A bundle's value changed and every sha256 and digest recomputed: the rows compared
    with the store's run say so."""
    import json

    from ugvbench.evidence.bundle import BUNDLE_FILE, _parquet
    from ugvbench.experiment.run_files import sha256_hex
    from ugvbench.experiment.store import manifest_digest

    bundle, same, _ = pair
    part = read_bundle_experiment(bundle, "generalisation-2")
    evals = part.tables["evals"].copy()
    evals.loc[0, "return"] += 187.0
    data = _parquet(evals)
    (bundle / "generalisation-2" / "evals.parquet").write_bytes(data)
    meta = json.loads((bundle / BUNDLE_FILE).read_text())
    meta["experiments"]["generalisation-2"]["files"]["evals"]["sha256"] = sha256_hex(data)
    meta["experiments"]["generalisation-2"]["files"]["evals"]["bytes"] = len(data)
    meta["digest"] = manifest_digest(meta)
    (bundle / BUNDLE_FILE).write_text(json.dumps(meta))
    checked = verify_bundle(bundle, same)
    bad = [r for r in checked.runs if not r.equal]
    assert [r.run_id for r in bad] == [evals.loc[0, "run_id"]]
    detail = next(c.detail for c in bad[0].checks if not c.equal)
    assert "identical to the original run's file" in detail and "differs: return (1 rows" in detail


def test_verify_says_what_made_the_bundle_and_what_it_cannot_check(pair):
    bundle, same, _ = pair
    notes = verify_bundle(bundle, same).notes
    assert any(n.startswith("the bundle was written by ugvbench") and "lock" in n for n in notes)
    assert any(n.startswith("not checked: the episodes' wall-clock") for n in notes)
