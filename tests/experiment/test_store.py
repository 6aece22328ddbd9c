"""The store's schema comes from what the learners declare; files written before a learner
declared a column still read, foreign columns never do."""

from __future__ import annotations

import re
from pathlib import Path
from typing import ClassVar

import pandas as pd
import pytest

from ugvbench.algos import registry
from ugvbench.algos.base import RECORD_COLUMNS
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.experiment import store
from ugvbench.experiment.store import TABLES, ExperimentStore, StoreError, _check_columns, conform

LABELS = {"experiment": "x", "scenario": "main", "algorithm": "maddpg", "seed": 0, "run_id": "r"}


def test_the_update_and_episode_columns_are_the_registrys_declarations():
    updates, episodes = TABLES["updates"], TABLES["episodes"]
    for entry in registry.ALGORITHMS.values():
        assert set(RECORD_COLUMNS) | set(entry.learner.record_columns) <= set(updates)
        hp = {f"hp_{k}" for k in entry.learner.hyperparameter_names}
        assert hp <= set(updates) and hp <= set(episodes)
    assert {"contribution", "alpha", "entropy", "approx_kl", "epsilon", "utility"} <= set(updates)
    assert store.RECORD_EXTRAS["epsilon"] == "float64"


def test_a_new_learners_columns_join_the_schema_without_editing_the_store(monkeypatch):
    class Novel(MADDPG):
        name = "novel"
        hyperparameter_names = ("actor_lr", "novel_lr")
        record_columns: ClassVar[dict[str, str]] = {"novelty": "float64"}

    entry = registry.AlgorithmEntry("novel", "a test method", Novel, MADDPGConfig)
    monkeypatch.setitem(registry.ALGORITHMS, "novel", entry)
    records = list(store._declared("record_columns"))
    assert "novelty" in records and records == sorted(records)  # sorted: nothing reorders
    assert [c for c in records if c != "novelty"] == list(store.RECORD_EXTRAS)
    assert "hp_novel_lr" in store._declared("hyperparameter_names")


@pytest.mark.parametrize(
    "columns", [{"steps": "int64"}, {"critic_loss": "float64"}, {"hp_lr": "float64"}]
)
def test_a_declared_column_that_cannot_join_the_table_is_refused(monkeypatch, columns):
    class Bad(MADDPG):
        name = "bad"
        record_columns: ClassVar[dict[str, str]] = columns

    monkeypatch.setitem(
        registry.ALGORITHMS, "bad", registry.AlgorithmEntry("bad", "-", Bad, MADDPGConfig)
    )
    with pytest.raises(TypeError, match=r"Bad\.record_columns"):
        store._declared("record_columns")


def test_conform_orders_fills_and_refuses_undeclared_columns():
    df = pd.DataFrame({"update": [1], "agent": [0], "critic_loss": [0.5], "transitions": [9]})
    out = conform(df, "updates", LABELS)
    assert list(out.columns) == TABLES["updates"]
    assert out["actor_loss"].isna().all() and out["update"].dtype == "int64"
    with pytest.raises(StoreError, match=r"\['mystery'\].*record_columns"):
        conform(df.assign(mystery=1.0), "updates", LABELS)


def test_a_file_without_a_later_learners_columns_reads_with_them_missing(tmp_path: Path):
    full = conform(
        pd.DataFrame({"update": [1], "agent": [0], "transitions": [5]}), "updates", LABELS
    )
    older = full.drop(columns=["utility", "epsilon"])  # written before MQMIX declared them
    read = _check_columns(tmp_path / "f.parquet", "updates", older)
    assert list(read.columns) == TABLES["updates"] and read["utility"].isna().all()
    assert read["utility"].dtype == "float64"
    ga = full.assign(algorithm="ga-maddpg").drop(columns=["contribution"])  # its own column
    for bad in (full.drop(columns=["critic_loss"]), full[full.columns[::-1]], ga):
        with pytest.raises(StoreError, match=r"f\.parquet: columns"):
            _check_columns(tmp_path / "f.parquet", "updates", bad)


# --- integrity and safety (issue 14) ------------------------------------------------------------
def _stored(tiny_spec: Path, tmp_path: Path, **kw):
    from ugvbench.experiment.spec import load_spec, plan_runs
    from ugvbench.experiment.sweep import run_sweep

    runs = plan_runs(load_spec(str(tiny_spec)), "smoke", **kw)
    run_sweep(runs, tmp_path, workers=2)
    return runs, ExperimentStore(tmp_path, "tiny")


def _flip_one_bit(path: Path, offset: int) -> None:
    data = bytearray(path.read_bytes())
    data[offset] ^= 0x10
    path.write_bytes(bytes(data))


def test_every_file_is_hashed_in_the_manifest_and_a_flipped_bit_is_found(tiny_spec, tmp_path):
    import hashlib

    runs, st = _stored(tiny_spec, tmp_path, seeds=1, algorithms=["maddpg"])
    run_id = runs[0].run_id
    m = st.manifest(run_id)
    assert set(m["files"]) == {"episodes", "updates", "evals", "trajectories", "policies"}
    for kind, entry in m["files"].items():
        data = st.path(kind, run_id).read_bytes()
        assert entry == {"sha256": hashlib.sha256(data).hexdigest(), "bytes": len(data)}
    assert st.check(run_id).status == "complete"
    table = st.path("evals", run_id)
    original = table.read_bytes()
    # one bit flipped mid-file
    offset = original.index(b"PAR1", 4) // 2
    _flip_one_bit(table, offset)
    state = st.check(run_id)
    assert state.status == "changed" and table.name in state.reason
    assert st.check(run_id, verify=False).status == "complete"  # sizes alone cannot tell
    with pytest.raises(StoreError, match=table.name + r": its content is not what the run"):
        st.read("evals", strict=True)
    table.write_bytes(original)
    assert st.check(run_id).status == "complete"


def test_a_table_rewritten_with_the_same_rows_is_found(tiny_spec, tmp_path):
    runs, st = _stored(tiny_spec, tmp_path, seeds=1, algorithms=["maddpg"])
    path = st.path("evals", runs[0].run_id)
    df = pd.read_parquet(path)
    df.assign(**{"return": 174.0}).to_parquet(path, index=False)  # same row count
    assert st.status(runs[0].run_id) == "changed"
    with pytest.raises(StoreError, match="sha256 mismatch"):
        st.read("evals", strict=True)
    with pytest.raises(StoreError, match="bytes, its manifest records"):  # --no-verify
        st.read("evals", strict=True, verify=False)


def test_the_manifest_must_agree_with_its_folder_file_and_tables(tiny_spec, tmp_path):
    import json

    from ugvbench.experiment.store import manifest_digest

    runs, st = _stored(tiny_spec, tmp_path, algorithms=["maddpg"])
    path = st.path("manifests", runs[0].run_id)
    good = json.loads(path.read_text())
    assert good["digest"] == manifest_digest(good)

    def forged(m: dict) -> dict:  # an edit whose digest was recomputed too
        return {**m, "digest": manifest_digest(m)}

    edited = "the digest of the manifest does not match: it was edited after the run"
    edits = {
        "algorithm": ({**good, "algorithm": "ga-maddpg"}, edited),
        "scale": ({**good, "scale": "paper"}, edited),
        "budget": ({**good, "run_config": {**good["run_config"], "episodes": 100}}, edited),
        "forged algorithm": (
            forged({**good, "algorithm": "ga-maddpg"}),
            "its algorithm 'ga-maddpg' is not its run config's",
        ),
        "forged seed": (forged({**good, "seed": 1}), "its seed 1 is not its run config's"),
        "scenario type": (forged({**good, "scenario": ["small-world"]}), "is not a str"),
        "run_id": ({**good, "run_id": runs[1].run_id}, "is not its file name's"),
        "experiment": ({**good, "experiment": "other"}, "a run of experiment 'other'"),
        "list": ([good], "a JSON list, not an object"),
        "no run_id": ({k: v for k, v in good.items() if k != "run_id"}, "run_id None"),
        "files": (forged({**good, "files": {"episodes": 5}}), "its files are not"),
    }
    for what, (changed, message) in edits.items():
        path.write_text(json.dumps(changed))
        with pytest.raises(StoreError, match=re.escape(message)):
            st.read("episodes", strict=True)
        kept = st.manifests()  # the lenient reader (status, run) passes it over, and says why
        assert message in st.skipped[path] and len(kept) == 1, what
        assert st.status(runs[0].run_id) == "partial"  # `ugvbench run` redoes that run
    # manifest and run config both relabelled, digest recomputed: the tables' columns tell
    relabelled = {**good, "algorithm": "masac", "run_config": {**good["run_config"]}}
    relabelled["run_config"]["algorithm"] = "masac"
    path.write_text(json.dumps(forged(relabelled)))
    with pytest.raises(StoreError, match=r"its algorithm column holds 'maddpg'"):
        st.read("episodes", strict=True, verify=False)


def test_another_experiments_run_under_this_folder_is_refused(tiny_spec, tmp_path):
    import shutil

    runs, st = _stored(tiny_spec, tmp_path, seeds=1, algorithms=["random"])
    other = ExperimentStore(tmp_path, "main-comparison")
    other.check_schema(create=True)
    for kind in ("episodes", "updates", "evals", "trajectories", "policies", "manifests"):
        src = st.path(kind, runs[0].run_id)
        other.path(kind, runs[0].run_id).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, other.path(kind, runs[0].run_id))
    with pytest.raises(StoreError, match="a run of experiment 'tiny', not of this folder's"):
        other.read("episodes", strict=True)
    assert other.status(runs[0].run_id) == "partial"


@pytest.mark.parametrize("name", ["../../escaped", "/tmp/abs", ".", "", "a/b", "UPPER", "x" * 65])
def test_paths_are_built_only_from_slugs(tmp_path, name):
    with pytest.raises(StoreError, match="not an experiment name"):
        ExperimentStore(tmp_path, name)
    st = ExperimentStore(tmp_path, "tiny")
    with pytest.raises(StoreError, match="not a run id"):
        st.path("episodes", name if name != "x" * 65 else "../" + name)


def test_the_lock_never_follows_a_symbolic_link(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    st = ExperimentStore(tmp_path / "results", "tiny")
    st.dir.mkdir(parents=True)
    (st.dir / ".lock").symlink_to(victim)
    with pytest.raises(StoreError, match=r"\.lock: a symbolic link"), st.lock():
        pass
    assert victim.read_text() == "precious"
    (st.dir / ".lock").unlink()
    (st.dir / ".lock").mkdir()
    with pytest.raises(StoreError, match=r"\.lock"), st.lock():
        pass


def test_the_lock_refuses_a_hard_link_or_another_users_file(tmp_path, monkeypatch):
    import os

    victim = tmp_path / "victim.txt"
    victim.write_text("precious")
    st = ExperimentStore(tmp_path / "results", "tiny")
    st.dir.mkdir(parents=True)
    os.link(victim, st.dir / ".lock")  # O_NOFOLLOW does not stop a hard link
    hard_link = r"\.lock: a hard link \(2 names for one file\)"
    with pytest.raises(StoreError, match=hard_link), st.lock():
        pass
    assert victim.read_text() == "precious"  # nothing was written into it
    (st.dir / ".lock").unlink()
    with st.lock():  # its own lock is fine, and written
        pass
    assert (st.dir / ".lock").read_text().startswith(f"{os.getpid()} ")
    (st.dir / ".lock").write_text("theirs\n")
    monkeypatch.setattr(os, "geteuid", lambda: os.stat(st.dir / ".lock").st_uid + 1)
    with pytest.raises(StoreError, match=r"\.lock: owned by another user .*remove it"), st.lock():
        pass
    assert (st.dir / ".lock").read_text() == "theirs\n"


def test_symbolic_links_inside_the_store_are_refused(tiny_spec, tmp_path):
    runs, st = _stored(tiny_spec, tmp_path / "results", seeds=1, algorithms=["random"])
    outside = tmp_path / "outside"
    outside.mkdir()
    table = st.path("evals", runs[0].run_id)
    table.rename(outside / table.name)
    table.symlink_to(outside / table.name)  # the same bytes, through a link
    assert st.check(runs[0].run_id).status == "partial"
    with pytest.raises(StoreError, match="a symbolic link"):
        st.read("evals", strict=True)
    table.unlink()
    (outside / table.name).rename(table)
    manifests = st.dir / "manifests"
    manifests.rename(outside / "manifests")
    manifests.symlink_to(outside / "manifests")
    with pytest.raises(StoreError, match="manifests: not a folder of the store"):
        st.manifests()
    marker = st.dir / "store.json"
    manifests.unlink()
    marker.rename(outside / "store.json")
    marker.symlink_to(outside / "store.json")
    with pytest.raises(StoreError, match=r"store\.json: a symbolic link"):
        st.check_schema()


def test_results_that_are_a_file_are_refused(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(StoreError, match="not a folder; --results names a folder"):
        ExperimentStore(tmp_path / "file", "tiny").check_schema()


def test_a_fifo_in_the_store_is_refused_without_blocking(tiny_spec, tmp_path):
    import os

    runs, st = _stored(tiny_spec, tmp_path, seeds=1, algorithms=["random"])
    table = st.path("episodes", runs[0].run_id)
    table.unlink()
    os.mkfifo(table)  # a reader that opened it blocking would wait for a writer forever
    assert st.check(runs[0].run_id).status == "partial"
    with pytest.raises(StoreError, match="not a regular file"):
        st.read("episodes", strict=True)


def test_mislabelled_finds_missing_and_foreign_labels():
    import pandas as pd

    from ugvbench.experiment.store import mislabelled

    m = {"experiment": "e", "scenario": "v", "algorithm": "maddpg", "seed": 0, "run_id": "r"}
    good = pd.DataFrame([m, m]).astype({"algorithm": "string"})
    assert mislabelled(good, {"r": m}) is None
    gap = good.copy()
    gap.loc[1, "algorithm"] = pd.NA  # a missing label is a mismatch, never a TypeError
    assert mislabelled(gap, {"r": m}) == ({**m, "algorithm": pd.NA}, m)
    other = good.assign(run_id="s")
    assert mislabelled(other, {"r": m}) == ({**m, "run_id": "s"}, None)
