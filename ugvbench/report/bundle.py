"""The results bundle: what the report reads of a store, in a few files small enough for git.

A paper-scale store is about 4.4 MB a run (480 MB for the paper's 110 runs), nearly all of it
per-episode and per-update rows. ``ugvbench export`` writes what the report loads of it (the
runs it uses, one per seed, and those it lists as failed or superseded) with the training
tables at the report's resolution (:mod:`ugvbench.report.windows`), and ``ugvbench report
--results BUNDLE`` reads the bundle as it reads a store. Layout::

    <bundle>/bundle.json                  format, windows, ugvbench version and commit; per
                                          experiment its scale and each file's sha256, bytes
                                          and rows; the digest of this file itself
    <bundle>/<experiment>/manifests.json  the runs' manifests, whole (their own digests and
                                          the sha256 of every full-resolution file intact),
                                          and those of failed and superseded runs
    <bundle>/<experiment>/episodes.parquet     one row per window of 1/500 of the episodes
    <bundle>/<experiment>/updates.parquet      one row per window of gradient steps and agent
    <bundle>/<experiment>/evals.parquet        whole: every evaluation episode
    <bundle>/<experiment>/trajectories.parquet whole: the final evaluation's paths (Fig. 8)

Reading checks what the store's reader checks: no symbolic links or special files, every
file's sha256 against ``bundle.json``, every manifest's digest, the tables' columns, and that
each row's labels are those of a manifest of the bundle; any mismatch is a
:class:`~ugvbench.experiment.store.StoreError` naming the file. Nothing is unpickled.
"""

from __future__ import annotations

import io
import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
import pyarrow as pa

from ugvbench import __version__
from ugvbench.experiment.run_files import (
    StoreError,
    atomic_write_bytes,
    check_writable,
    sha256_hex,
)
from ugvbench.experiment.spec import SCALES, valid_name
from ugvbench.experiment.store import (
    BUNDLE_FILE,
    RUN_OPTIONAL,
    TABLES,
    git_commit,
    is_bundle,
    manifest_digest,
    manifest_problem,
    mislabelled,
    read_regular,
)
from ugvbench.report.windows import EPISODE_SPREADS, EPISODE_WINDOWS, ROWS, UPDATE_WINDOWS

__all__ = [
    "BUNDLE_FILE",
    "FORMAT",
    "BundleExperiment",
    "bundle_columns",
    "bundled_run_ids",
    "experiment_files",
    "is_bundle",
    "read_bundle",
    "read_bundle_experiment",
    "write_bundle",
]

#: Bump when the layout or the columns change; a bundle of another format is refused.
FORMAT = 1
_MANIFESTS = "manifests.json"
#: The report's resolution the training tables were reduced to.
_WINDOWS = {"episodes": EPISODE_WINDOWS, "updates": UPDATE_WINDOWS}


def experiment_files(name: str) -> list[str]:
    """The files of an experiment in a bundle, relative to the bundle."""
    return [f"{name}/{_MANIFESTS}", *(f"{name}/{t}.parquet" for t in TABLES)]


def bundle_columns(table: str) -> list[str]:
    """A bundle table's columns: the store's, and for the windowed tables the rows behind
    each window (and the episodes' spreads)."""
    extra = {"episodes": [ROWS, *EPISODE_SPREADS], "updates": [ROWS]}.get(table, [])
    return [*TABLES[table], *extra]


@dataclass
class BundleExperiment:
    """One experiment as the report loaded it: its scale, tables (training ones windowed),
    the manifests of the runs used, and those of failed and superseded runs."""

    name: str
    scale: str | None
    tables: dict[str, pd.DataFrame]
    runs: list[dict[str, Any]]
    failed: list[dict[str, Any]] = field(default_factory=list)
    superseded: list[dict[str, Any]] = field(default_factory=list)
    other_scales: dict[str, int] = field(default_factory=dict)


def _json_bytes(data: object) -> bytes:
    return (json.dumps(data, indent=1, sort_keys=True) + "\n").encode()


def _parquet(df: pd.DataFrame) -> bytes:
    """A bundle table's bytes: zstd, floats split by byte (they compress better so), the
    other columns dictionary-encoded."""
    floats = [c for c in df.columns if df[c].dtype.kind == "f"]
    others = [c for c in df.columns if c not in floats]
    buf = io.BytesIO()
    options = {"use_byte_stream_split": floats, "use_dictionary": others}
    df.to_parquet(buf, index=False, compression="zstd", compression_level=19, **options)
    return buf.getvalue()


def write_bundle(out: Path, experiments: list[BundleExperiment]) -> Path:
    """Write ``experiments`` as a bundle at ``out`` (files first, ``bundle.json`` last); the
    same inputs give the same bytes. Returns the path of ``bundle.json``."""
    out = Path(out)
    check_writable(out)
    before = set(read_bundle(out)["experiments"]) if is_bundle(out) else set()
    entries: dict[str, Any] = {}
    for exp in experiments:
        if not valid_name(exp.name):
            raise StoreError(f"{exp.name!r}: not an experiment name; refusing to build a path")
        folder = out / exp.name
        files: dict[str, Any] = {}
        for table in TABLES:
            df = exp.tables[table][bundle_columns(table)].reset_index(drop=True)
            data = _parquet(df)
            digest = atomic_write_bytes(folder / f"{table}.parquet", data)
            files[table] = {"sha256": digest, "bytes": len(data), "rows": len(df)}
        manifests = {
            "experiment": exp.name,
            "scale": exp.scale,
            "runs": sorted(exp.runs, key=lambda m: m["run_id"]),
            "failed": sorted(exp.failed, key=lambda m: m["run_id"]),
            "superseded": sorted(exp.superseded, key=lambda m: m["run_id"]),
            "other_scales": dict(sorted(exp.other_scales.items())),
        }
        data = _json_bytes(manifests)
        files["manifests"] = {"sha256": atomic_write_bytes(folder / _MANIFESTS, data)}
        files["manifests"]["bytes"] = len(data)
        entries[exp.name] = {"scale": exp.scale, "runs": len(exp.runs), "files": files}
    meta: dict[str, Any] = {
        "format": FORMAT,
        "windows": _WINDOWS,
        "ugvbench": __version__,
        "git_commit": git_commit(),
        "experiments": dict(sorted(entries.items())),
    }
    meta["digest"] = manifest_digest(meta)
    path = out / BUNDLE_FILE
    atomic_write_bytes(path, _json_bytes(meta))
    for name in sorted(before - set(entries)):  # an earlier bundle's experiments, not exported now
        for f in experiment_files(name):
            (out / f).unlink(missing_ok=True)
        if (out / name).is_dir() and not any((out / name).iterdir()):
            (out / name).rmdir()
    return path


def read_bundle(root: Path) -> dict[str, Any]:
    """``bundle.json``, checked: a JSON object of this format whose digest its content gives."""
    path = Path(root) / BUNDLE_FILE
    try:
        meta = json.loads(read_regular(path))
    except (OSError, ValueError) as err:
        raise StoreError(f"{path}: unreadable bundle file ({err})") from None
    if not isinstance(meta, dict) or not isinstance(meta.get("experiments"), dict):
        raise StoreError(f"{path}: not a ugvbench bundle file (no experiments object)")
    if meta.get("format") != FORMAT:
        raise StoreError(
            f"{path}: a bundle of format {meta.get('format')!r} (ugvbench "
            f"{meta.get('ugvbench')}), this is format {FORMAT}; export it again with this "
            "version (`ugvbench export`)"
        )
    if meta.get("windows") != _WINDOWS:
        raise StoreError(
            f"{path}: training tables in windows {meta.get('windows')}, this version reads them "
            f"in {_WINDOWS}; export the bundle again with this version"
        )
    if meta.get("digest") != manifest_digest(meta):
        raise StoreError(
            f"{path}: its content is not what `ugvbench export` wrote (the digest does not "
            "match: it was edited); export the bundle again"
        )
    for name in meta["experiments"]:
        if not valid_name(name):
            raise StoreError(f"{path}: {name!r} is not an experiment name")
    return meta


def _read_file(path: Path, entry: Mapping[str, Any]) -> bytes:
    try:
        data = read_regular(path)
    except FileNotFoundError:
        raise StoreError(f"{path}: missing from the bundle; export it again") from None
    except OSError as err:
        raise StoreError(f"{path}: unreadable ({err.strerror or err})") from None
    if sha256_hex(data) != entry.get("sha256"):
        raise StoreError(
            f"{path}: its content is not what `ugvbench export` wrote (sha256 mismatch with "
            f"{BUNDLE_FILE}): the file was changed or damaged; export the bundle again"
        )
    return data


def _manifest_list(path: Path, doc: Mapping[str, Any], key: str, name: str) -> list[dict]:
    items = doc.get(key)
    if not isinstance(items, list):
        raise StoreError(f"{path}: its {key!r} is not a list of run manifests")
    for m in items:
        why = manifest_problem(m) if isinstance(m, dict) else "not a JSON object"
        if not why and m.get("experiment") != name:
            why = f"a run of experiment {m.get('experiment')!r}, not {name!r}"
        if why:
            run = m.get("run_id") if isinstance(m, dict) else "?"
            raise StoreError(f"{path}: run {run!r} of {key!r}: {why}; export the bundle again")
    return items


def read_bundle_experiment(root: Path, name: str) -> BundleExperiment | None:
    """One experiment of the bundle at ``root`` (None if the bundle does not hold it)."""
    meta = read_bundle(root)
    entry = meta["experiments"].get(name)
    if entry is None:
        return None
    folder = Path(root) / name
    files = entry.get("files") if isinstance(entry, dict) else None
    if not isinstance(files, dict) or set(files) != {*TABLES, "manifests"}:
        raise StoreError(f"{Path(root) / BUNDLE_FILE}: {name}: not the bundle's files")
    mpath = folder / _MANIFESTS
    try:
        doc = json.loads(_read_file(mpath, files["manifests"]))
    except ValueError as err:
        raise StoreError(f"{mpath}: unreadable ({err})") from None
    if not isinstance(doc, dict) or doc.get("experiment") != name:
        raise StoreError(f"{mpath}: not the manifests of experiment {name}")
    scale = doc.get("scale")
    if scale is not None and scale not in SCALES:
        raise StoreError(f"{mpath}: unknown scale {scale!r}")
    runs = _manifest_list(mpath, doc, "runs", name)
    by_id = {m["run_id"]: m for m in runs}
    tables = {}
    for table in TABLES:
        path = folder / f"{table}.parquet"
        try:
            df = pd.read_parquet(io.BytesIO(_read_file(path, files[table])))
        except (OSError, pa.ArrowException) as err:
            raise StoreError(f"{path}: unreadable table ({err}); export it again") from None
        columns = bundle_columns(table)
        # a bundle exported before some metrics existed lacks their columns (RUN_OPTIONAL)
        present = [c for c in columns if c in df.columns or c not in RUN_OPTIONAL]
        if list(df.columns) != present or len(df) != files[table].get("rows"):
            raise StoreError(
                f"{path}: not the bundle's {table} table (columns or rows are not what "
                f"{BUNDLE_FILE} records); export the bundle again"
            )
        df = df.reindex(columns=columns) if len(present) < len(columns) else df
        _check_labels(path, df, by_id)
        tables[table] = df
    other = doc.get("other_scales")
    return BundleExperiment(
        name=name,
        scale=scale,
        tables=tables,
        runs=runs,
        failed=_manifest_list(mpath, doc, "failed", name),
        superseded=_manifest_list(mpath, doc, "superseded", name),
        other_scales={str(k): int(v) for k, v in other.items()} if isinstance(other, dict) else {},
    )


def bundled_run_ids(root: Path, name: str) -> set[str]:
    """The ids of the complete runs that the bundle at ``root`` holds of experiment ``name``
    (those it uses and those it lists as superseded; none if it does not hold the experiment):
    ``ugvbench run --skip-bundled`` does not make them again."""
    if not is_bundle(root):
        raise StoreError(
            f"--skip-bundled {root}: not a results bundle (no {BUNDLE_FILE}); give the folder "
            "that `ugvbench export` wrote"
        )
    part = read_bundle_experiment(root, name)
    return set() if part is None else {m["run_id"] for m in [*part.runs, *part.superseded]}


def _check_labels(path: Path, df: pd.DataFrame, runs: Mapping[str, dict[str, Any]]) -> None:
    """Every row's labels are those of its run's manifest."""
    bad = mislabelled(df, runs)
    if bad is not None:
        raise StoreError(
            f"{path}: rows labelled {bad[0]} are not those of a run of the bundle's "
            "manifests; export the bundle again"
        )
