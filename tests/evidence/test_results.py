"""Loading stored results for the report: complete runs of one scale, clear errors."""

import json
import re

import pytest

from tests.report.conftest import FIVE
from ugvbench.evidence.results import load_results
from ugvbench.experiment.spec import SpecError
from ugvbench.experiment.store import SCHEMA_VERSION, StoreError


def test_complete_runs_of_the_largest_scale_and_what_is_missing(write_results):
    root = write_results("generalisation-1", {"ga-maddpg": 1.0, "maddpg": 0.0}, seeds=2)
    write_results("generalisation-1", {"ga-maddpg": 1.0}, seeds=1, scale="smoke")
    res = load_results(root, ["generalisation-1", "generalisation-2"])
    g1 = res.get("generalisation-1")
    assert g1 is not None and g1.scale == "small" and g1.other_scales == {"smoke": 1}
    assert g1.seeds() == {("generalisation-1", "ga-maddpg"): 2, ("generalisation-1", "maddpg"): 2}
    assert set(g1.episodes.run_id) == {m["run_id"] for m in g1.manifests}
    assert res.get("generalisation-2") is None
    missing = res.missing()
    assert any("no complete run of masac, mad3pg, r-maddpg" in m for m in missing)
    assert any("generalisation-2: no complete run stored" in m for m in missing)
    smoke = load_results(root, ["generalisation-1"], scale="smoke").get("generalisation-1")
    assert smoke.scale == "smoke" and len(smoke.manifests) == 1
    assert g1.env_config(g1.manifests[0]["run_id"]).n_ugvs == 4


def test_corrupt_or_foreign_files_are_errors_that_name_the_file(write_results):
    root = write_results("generalisation-2", FIVE, seeds=1)
    exp = root / "generalisation-2"
    victim = sorted((exp / "evals").glob("*.parquet"))[0]
    victim.write_bytes(b"not parquet")
    with pytest.raises(StoreError, match=re.escape(victim.name)):
        load_results(root, ["generalisation-2"])
    victim.unlink()
    with pytest.raises(StoreError, match=re.escape(victim.name)):
        load_results(root, ["generalisation-2"])  # a complete run's table is gone


def test_unreadable_manifest_and_other_schema_are_named(write_results):
    root = write_results("generalisation-2", FIVE, seeds=1)
    exp = root / "generalisation-2"
    manifest = sorted((exp / "manifests").glob("*.json"))[0]
    manifest.write_text("{ truncated")
    with pytest.raises(StoreError, match=re.escape(manifest.name)):
        load_results(root, ["generalisation-2"])
    (exp / "store.json").write_text(json.dumps({"schema": SCHEMA_VERSION - 1}))
    with pytest.raises(StoreError, match=r"store\.json"):
        load_results(root, ["generalisation-2"])


def test_unknown_experiment_and_scale(tmp_path):
    with pytest.raises(SpecError, match="main-comparisn: no such experiment"):
        load_results(tmp_path, ["main-comparisn"])
    with pytest.raises(SpecError, match="--scale"):
        load_results(tmp_path, ["main-comparison"], scale="huge")


def test_one_run_per_seed_and_seeds_short_of_the_scale_are_reported(write_results):
    root = write_results("generalisation-2", {"ga-maddpg": 1.0}, seeds=3)
    # the same seeds again with a larger budget (another --episodes): these win, once each
    write_results("generalisation-2", {"ga-maddpg": 1.0}, seeds=3, budget=200, tag="-long")
    g2 = load_results(root, ["generalisation-2"]).get("generalisation-2")
    assert g2.seeds() == {("generalisation-2", "ga-maddpg"): 3}
    assert all(m["run_id"].endswith("-long") for m in g2.manifests)
    assert set(g2.episodes.run_id) == {m["run_id"] for m in g2.manifests}
    missing = "\n".join(g2.missing())
    assert "ga-maddpg seed 0 has several complete runs" in missing
    assert "fewer seeds than the small scale's 3" not in missing
    short = load_results(write_results("generalisation-1", FIVE, seeds=1), ["generalisation-1"])
    assert any("fewer seeds than the small scale's 3: ga-maddpg (1)" in m for m in short.missing())


def _forge(manifest, table) -> None:
    """Rewrite a manifest to vouch for ``table`` as it now is (hash, size, digest)."""
    import hashlib

    from ugvbench.experiment.store import manifest_digest

    data = json.loads(manifest.read_text())
    blob = table.read_bytes()
    entry = {"sha256": hashlib.sha256(blob).hexdigest(), "bytes": len(blob)}
    data["files"][table.parent.name] = entry
    data["digest"] = manifest_digest(data)
    manifest.write_text(json.dumps(data))


def test_row_counts_columns_and_manifest_fields_are_checked(write_results):
    import pandas as pd

    root = write_results("generalisation-2", FIVE, seeds=1)
    exp = root / "generalisation-2"
    table = sorted((exp / "episodes").glob("*.parquet"))[0]
    df = pd.read_parquet(table)
    original = table.read_bytes()
    manifest = exp / "manifests" / f"{table.stem}.json"
    df.iloc[:-1].to_parquet(table, index=False)
    with pytest.raises(StoreError, match=re.escape(table.name) + ": its content is not what"):
        load_results(root, ["generalisation-2"])
    with pytest.raises(StoreError, match="bytes, its manifest records"):  # without the hashes
        load_results(root, ["generalisation-2"], verify=False)
    _forge(manifest, table)  # a manifest rewritten to vouch for the file: the rows still tell
    with pytest.raises(StoreError, match="rows, its manifest records"):
        load_results(root, ["generalisation-2"])
    df.rename(columns={"return": "reward"}).to_parquet(table, index=False)
    _forge(manifest, table)
    with pytest.raises(StoreError, match="not the episodes schema"):
        load_results(root, ["generalisation-2"])
    table.write_bytes(original)
    _forge(manifest, table)
    load_results(root, ["generalisation-2"])  # the original, vouched for again
    data = json.loads(manifest.read_text())
    del data["resolved"]
    manifest.write_text(json.dumps(data))
    with pytest.raises(StoreError, match=r"lacks \['resolved'\]"):
        load_results(root, ["generalisation-2"])


def test_a_run_of_another_spec_of_the_same_name_is_refused_and_named(write_results, tmp_path):
    """A user's copy of main-comparison with other reward weights stores its runs under the
    same name: the report of the project's spec does not use them, and says which fields
    differ (issue 31)."""
    from ugvbench.experiment.spec import load_spec

    spec = load_spec("main-comparison")
    variant = spec.variants[0].model_copy(update={"env": {"w_comm": 50.0, "w_dist": 0.0}})
    other = spec.model_copy(update={"variants": [variant]})
    root = write_results("main-comparison", {"zero": 2306.7}, seeds=1, spec=other, tag="-x")
    res = load_results(root, ["main-comparison"]).experiments["main-comparison"]
    assert not res.available and len(res.foreign) == 1
    lines = res.missing()
    assert lines[0] == "main-comparison: no complete run stored at scale small"
    assert "is not a run of this spec: made with env." in lines[1]
    assert "env_overrides {'w_comm': 50.0, 'w_dist': 0.0} (the spec's {})" in lines[1]
    assert "env.w_comm 50.0 (the spec's 0.5)" in lines[1] and lines[1].endswith("not used")
    write_results("main-comparison", {"zero": 0.0}, seeds=1)  # the spec's own run
    res = load_results(root, ["main-comparison"]).experiments["main-comparison"]
    assert [m["algorithm"] for m in res.manifests] == ["zero"] and len(res.foreign) == 1
    assert res.evals["return"].abs().max() < 100  # not the other spec's 2306.7
