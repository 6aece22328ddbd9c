"""`status`'s numbers, computed without the command line: per experiment and method the
complete, failed and damaged runs of a store, what it skipped and why; a bundle's runs."""

import json
from pathlib import Path

from tests.report.conftest import write_store_and_bundle, write_synthetic
from ugvbench.evidence.bundle import BundleRow, bundle_status
from ugvbench.experiment.status import StatusRow, store_status
from ugvbench.experiment.store import ExperimentStore


def test_a_store_s_runs_per_method_with_what_was_skipped_and_what_changed(tmp_path: Path):
    root = tmp_path / "results"
    write_synthetic(root, "main-comparison", {"maddpg": 1.0, "random": 0.0}, seeds=2)
    store = ExperimentStore(root, "main-comparison")
    (root / "foreign").mkdir()
    (store.dir / "manifests" / "abc.json").write_text("[1, 2]")
    maddpg = sorted(m["run_id"] for m in store.manifests() if m["algorithm"] == "maddpg")
    evals = store.path("evals", maddpg[0])
    evals.write_bytes(evals.read_bytes()[:-1] + b"!")  # same size, other bytes

    found = store_status(root)
    assert [(r.algorithm, r.complete, r.failed, r.not_valid) for r in found.rows] == [
        ("maddpg", 1, 0, 1),
        ("random", 2, 0, 0),
    ]
    assert all(r.experiment == "main-comparison" and r.last_ended for r in found.rows)
    assert found.not_valid == 1
    assert any("foreign: not a results folder of ugvbench" in n for n in found.notes)
    assert any("abc.json: not a run manifest" in n for n in found.notes)
    assert any(n.startswith(f"main-comparison: changed: {evals}") for n in found.notes)

    quick = store_status(root, verify=False)  # sizes alone: the damage is not seen
    assert quick.not_valid == 0 and isinstance(quick.rows[0], StatusRow)


def test_an_unreadable_experiment_folder_is_a_note_not_a_failure(tmp_path: Path):
    root = tmp_path / "results"
    write_synthetic(root, "main-comparison", {"maddpg": 1.0}, seeds=1)
    (root / "main-comparison" / "store.json").write_text(json.dumps({"schema": 999}))
    found = store_status(root)
    assert found.rows == []
    assert len(found.notes) == 1 and found.notes[0].startswith("skipped ")


def test_a_bundle_s_runs_per_experiment_and_method(tmp_path: Path):
    write_store_and_bundle(tmp_path / "store", seeds=2)
    (row,) = bundle_status(tmp_path / "b")
    assert isinstance(row, BundleRow)
    assert (row.experiment, row.scale, row.algorithm, row.runs, row.failed) == (
        "main-comparison",
        "small",
        "maddpg",
        2,
        0,
    )
