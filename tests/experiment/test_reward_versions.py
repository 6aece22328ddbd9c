"""Reward versions in the store (SPEC 5): a version-1 run is stored as it was before versions
existed (its id, its manifest as upgraded, its files' columns), a version-2 run records where
the BS went, and both read together."""

import pandas as pd

from ugvbench.env.metrics import BS_METRICS
from ugvbench.experiment.spec import load_spec, plan_runs, run_id
from ugvbench.experiment.store import ExperimentStore, reward_version, with_reward_version
from ugvbench.experiment.sweep import run_sweep

from .conftest import SPEC


def _spec(tmp_path, version):
    text = SPEC.replace("[variants.env]\n", f"[variants.env]\nreward_version = {version}\n")
    path = tmp_path / f"tiny-v{version}.toml"
    path.write_text(text.replace('algorithms = ["maddpg", "random"]', 'algorithms = ["random"]'))
    return load_spec(str(path))


def test_a_version_1_run_keeps_the_id_and_the_files_of_before_versions(tmp_path):
    v1, v2 = _spec(tmp_path, 1), _spec(tmp_path, 2)
    (a,), (b,) = plan_runs(v1, "smoke", seeds=1), plan_runs(v2, "smoke", seeds=1)
    assert a.run_id != b.run_id  # the versions are different runs ...
    payload = {"env": {"n_ugvs": 1, "reward_version": 1}, "seed": 0}
    # ... and a version-1 environment hashes as one recorded before versions existed
    assert run_id(payload) == run_id({"env": {"n_ugvs": 1}, "seed": 0})
    assert run_id({**payload, "env": {"n_ugvs": 1, "reward_version": 2}}) != run_id(payload)
    results = tmp_path / "results"
    report = run_sweep([a, b], results, workers=1)
    assert not report.failed and len(report.completed) == 2
    store = ExperimentStore(results, "tiny")
    both = store.read("evals", strict=True)
    v1_rows, v2_rows = both[both.run_id == a.run_id], both[both.run_id == b.run_id]
    assert v1_rows[list(BS_METRICS)].isna().all().all()  # read as missing ...
    assert v2_rows[list(BS_METRICS)].notna().all().all()
    # ... because the version-1 run's file has no such column: the bytes of before
    files = {p.name: pd.read_parquet(p) for p in (store.dir / "evals").glob("*.parquet")}
    assert not set(BS_METRICS) & set(files[f"{a.run_id}.parquet"].columns)
    assert set(BS_METRICS) <= set(files[f"{b.run_id}.parquet"].columns)
    assert len(pd.read_parquet(store.dir / "evals")) == len(both)  # the folder reads whole
    manifests = {m["run_id"]: m for m in store.manifests(strict=True)}
    assert reward_version(manifests[a.run_id]) == 1 and reward_version(manifests[b.run_id]) == 2


def test_a_manifest_from_before_versions_reads_as_version_1():
    old = {
        "resolved": {"env": {"n_ugvs": 3}, "run": {"env_overrides": {"mobile_bs": False}}},
        "run_config": {"env_overrides": {"mobile_bs": False}},
    }
    assert reward_version(old) == 1
    new = with_reward_version(old)
    assert new["resolved"]["env"]["reward_version"] == 1
    assert new["run_config"]["env_overrides"] == {"reward_version": 1, "mobile_bs": False}
    assert new["resolved"]["run"]["env_overrides"] == new["run_config"]["env_overrides"]
    assert old["resolved"]["env"] == {"n_ugvs": 3}  # not edited in place
    v2 = {"resolved": {"env": {"n_ugvs": 3, "reward_version": 2}}, "run_config": {}}
    assert with_reward_version(v2) is v2 and reward_version(v2) == 2
    assert reward_version({"resolved": {"env": {"N": 3}}}) is None  # mpe2: no reward version
