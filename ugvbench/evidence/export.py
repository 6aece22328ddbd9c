"""``ugvbench export``: a store's results as a bundle (:mod:`ugvbench.evidence.bundle`).

The bundle holds exactly what the report loads of the store: :func:`export_bundle` loads each
experiment with the report's own loader (every table hashed against its manifest, one run per
seed, the training tables in windows) and writes it, so that the report of the bundle is the
report of the store; and the weights of each run it uses, byte for byte (hashed against the
run's manifest), so that ``ugvbench eval RUN_ID --results BUNDLE`` evaluates them again.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from ugvbench.evidence.bundle import (
    BUNDLE_FILE,
    BundleExperiment,
    experiment_files,
    is_bundle,
    is_leftover,
    read_bundle,
    read_bundle_experiment,
    read_bundle_policy,
    write_bundle,
)
from ugvbench.evidence.results import check_results_root, load_results, one_per_seed
from ugvbench.evidence.verify import differences
from ugvbench.experiment.run_files import StoreError, sha256_hex
from ugvbench.experiment.spec import experiment_names
from ugvbench.experiment.store import ExperimentStore, read_regular

__all__ = ["ExportSummary", "add_runs", "bundle_policies", "export_bundle", "store_policies"]


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote: per experiment its scale and runs, and the bundle's bytes;
    with ``add``, per experiment the runs the store added to the bundle; per experiment the
    runs whose weights the bundle holds."""

    path: Path
    experiments: dict[str, tuple[str | None, int]]
    bytes: int
    added: dict[str, int] = field(default_factory=dict)
    weights: dict[str, int] = field(default_factory=dict)


def export_bundle(
    results: Path,
    out: Path,
    experiments: Sequence[str] | None = None,
    scale: str | None = None,
    add: bool = False,
    replace: bool = False,
) -> ExportSummary:
    """Write the bundle of the store at ``results`` into ``out``: the ``experiments`` (default:
    every spec that has complete runs there) at ``scale`` (default: the largest stored per
    experiment). ``out`` may be a bundle already only with ``add`` (it keeps all it holds and
    the store's runs are added to it: :func:`add_runs`) or ``replace`` (it is replaced whole,
    the experiments it held that are not exported now removed); either way in one step
    (:func:`~ugvbench.evidence.bundle.write_bundle`). It may not be a store or another folder."""
    results, out = Path(results), Path(out)
    if is_bundle(results):
        raise StoreError(f"{results}: a bundle already; export reads a store of `ugvbench run`")
    check_results_root(results)
    if out.resolve() == results.resolve():
        raise StoreError(f"--out {out}: the store itself; give the bundle its own folder")
    if add and replace:
        raise StoreError("--add and --replace: choose one (grow the bundle, or replace it)")
    if out.exists() and (not out.is_dir() or not (is_bundle(out) or is_leftover(out))):
        raise StoreError(
            f"{out}: a folder that is not a bundle (no {BUNDLE_FILE}); export into a new or "
            "empty folder, or into an earlier bundle with --add or --replace"
        )
    if is_bundle(out) and not (add or replace):
        raise StoreError(
            f"{out}: a results bundle already; --add adds the store's runs to it, --replace "
            "replaces it whole (nothing was written)"
        )
    loaded = load_results(results, list(experiments) if experiments else experiment_names(), scale)
    parts = {
        r.name: BundleExperiment(
            name=r.name,
            scale=r.scale,
            tables=r.tables,
            runs=r.manifests,
            failed=r.failed,
            superseded=r.superseded,
            other_scales=r.other_scales,
            policies=store_policies(results, r.name, r.manifests),
        )
        for r in loaded.experiments.values()
        if r.available
    }
    if not parts:
        raise StoreError(f"{results}: no complete run of {sorted(loaded.experiments)} to export")
    added = {name: len(p.runs) for name, p in parts.items()}
    if add and is_bundle(out):
        for name in read_bundle(out)["experiments"]:
            bundled = read_bundle_experiment(out, name)
            assert bundled is not None  # an experiment that read_bundle lists
            bundled.policies = bundle_policies(out, bundled)
            if name in parts:
                parts[name], added[name] = add_runs(bundled, parts[name])
            else:
                parts[name] = bundled
    path = write_bundle(out, list(parts.values()))
    entries = read_bundle(out)["experiments"]
    files = [path, *(out / f for n, e in entries.items() for f in experiment_files(n, e))]
    return ExportSummary(
        path=path,
        experiments={p.name: (p.scale, len(p.runs)) for p in parts.values()},
        bytes=sum(f.stat().st_size for f in files),
        added=added,
        weights={p.name: len(p.policies) for p in parts.values()},
    )


def store_policies(results: Path, name: str, runs: Sequence[dict]) -> dict[str, bytes]:
    """The weights' file bytes of ``runs`` of experiment ``name`` in the store at ``results``,
    each of the sha256 its manifest records."""
    store = ExperimentStore(results, name)
    policies = {}
    for m in runs:
        path = store.path("policies", m["run_id"])
        try:
            data = read_regular(path)
        except OSError as err:
            raise StoreError(f"{path}: unreadable ({err.strerror or err})") from None
        if sha256_hex(data) != m["files"]["policies"]["sha256"]:
            raise StoreError(
                f"{path}: not the weights its manifest records (sha256 mismatch): changed "
                "after the run; `ugvbench run` makes the run again"
            )
        policies[m["run_id"]] = data
    return policies


def bundle_policies(root: Path, part: BundleExperiment) -> dict[str, bytes]:
    """The weights that the bundle at ``root`` holds of ``part``'s runs, checked."""
    return {run_id: read_bundle_policy(root, part, run_id) for run_id in sorted(part.held_policies)}


def add_runs(bundled: BundleExperiment, new: BundleExperiment) -> tuple[BundleExperiment, int]:
    """A bundle's experiment with a store's runs added (``ugvbench export --add``), and how many
    were added: a bundle grows over sessions whose stores do not last.

    Both must be of one scale. A run that both hold (one run id) must be the same run: its
    config and every file but the wall-clock episodes the same (:func:`differences`); the
    bundle's copy is kept. Of the rest, one run per (variant, method, seed) by the report's rule
    (:func:`one_per_seed`), the others listed as superseded; failures are listed unless their
    run is complete in either. The result is the export of a store holding both's runs."""
    if bundled.scale != new.scale:
        raise StoreError(
            f"{new.name}: the bundle holds its {bundled.scale} scale, the store's runs to add "
            f"are of the {new.scale} scale; pass --scale {bundled.scale} to add to it, or export "
            "without --add to replace it"
        )
    theirs = {m["run_id"]: m for m in [*bundled.runs, *bundled.superseded]}
    for m in new.runs:
        differ = differences(m, theirs[m["run_id"]]) if m["run_id"] in theirs else []
        if differ:
            raise StoreError(
                f"{new.name}: run {m['run_id']} ({m['algorithm']} {m['scenario']} seed "
                f"{m['seed']}) is in the bundle and in the store with another "
                f"{', '.join(differ)}: the same config made other results (`ugvbench verify` "
                "says where); export without --add to replace the bundle's runs"
            )
    fresh = [m for m in new.runs if m["run_id"] not in theirs]
    keep, lost = one_per_seed([*bundled.runs, *fresh])
    kept = {m["run_id"] for m in keep}
    complete = kept | {m["run_id"] for m in [*lost, *bundled.superseded, *new.superseded]}
    tables = {}
    for table, old in bundled.tables.items():
        df = new.tables[table]
        rows = [old[old["run_id"].isin(kept)], df[df["run_id"].isin(kept - set(theirs))]]
        rows = [r for r in rows if not r.empty] or rows[:1]  # empty frames untype the others
        merged = pd.concat(rows, ignore_index=True)
        tables[table] = merged.sort_values("run_id", kind="stable", ignore_index=True)
    runs = {
        m["run_id"]: m
        for m in [*bundled.superseded, *new.superseded, *lost, *bundled.failed, *new.failed]
    }
    # the weights of each run kept, the bundle's or, where it has none (exported before bundles
    # kept weights), the store's copy of that same run (same sha256: checked above)
    weights = {**new.policies, **bundled.policies}
    return BundleExperiment(
        name=new.name,
        scale=new.scale,
        tables=tables,
        runs=keep,
        failed=[m for i, m in runs.items() if i not in complete and m.get("status") == "failed"],
        superseded=[m for i, m in runs.items() if i not in kept and m.get("status") != "failed"],
        other_scales={**bundled.other_scales, **new.other_scales},
        policies={i: weights[i] for i in sorted(kept) if i in weights},
    ), len(kept - set(theirs))
