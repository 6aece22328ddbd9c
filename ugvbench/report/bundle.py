"""The results bundle: what the report reads of a store, in a few files small enough for git.

A paper-scale store is about 4.4 MB a run (480 MB for the paper's 110 runs), nearly all of it
per-episode and per-update rows. ``ugvbench export`` writes what the report loads of it (the
runs it uses, one per seed, and those it lists as failed or superseded) with the training
tables at the report's resolution (:mod:`ugvbench.report.windows`), and ``ugvbench report
--results BUNDLE`` reads the bundle as it reads a store. Layout::

    <bundle>/bundle.json                  format, windows, ugvbench version, commit and lock
                                          (:func:`~ugvbench.lockfile.lock_provenance`); per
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
import os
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
from ugvbench.inputs import load_json
from ugvbench.lockfile import lock_provenance
from ugvbench.report.windows import EPISODE_SPREADS, EPISODE_WINDOWS, ROWS, UPDATE_WINDOWS

__all__ = [
    "BUNDLE_FILE",
    "FORMAT",
    "BundleExperiment",
    "bundle_columns",
    "bundled_run_ids",
    "experiment_files",
    "is_bundle",
    "is_leftover",
    "read_bundle",
    "read_bundle_experiment",
    "recover_bundle",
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


_COMMIT = f".{BUNDLE_FILE}.commit"
_STAGED = ".staged"


def _staged(path: Path) -> Path:
    return path.with_name(f".{path.name}{_STAGED}")


def write_bundle(out: Path, experiments: list[BundleExperiment]) -> Path:
    """Write ``experiments`` as the bundle at ``out``, replacing what it held in one step; the
    same inputs give the same bytes. Returns the path of ``bundle.json``.

    Every file is written beside its final name first (``.NAME.staged``; the bundle there
    before is untouched, and an error removes them), then the new ``bundle.json`` as
    ``.bundle.json.commit`` (one rename: the commit), then the staged files are renamed into
    place, an earlier bundle's experiments not written now are removed, and ``bundle.json``
    is renamed last (:func:`recover_bundle`, which a reader that finds a commit runs first).
    So a kill, a signal or a full disk at any moment leaves the bundle before or the new
    one, never neither. Other files of the folder (its ``report/``, ``experiments/``) stay."""
    out = Path(out)
    check_writable(out)
    recover_bundle(out)
    _clear_leftovers(out)
    entries: dict[str, Any] = {}
    staged: list[Path] = []
    try:
        for exp in experiments:
            if not valid_name(exp.name):
                raise StoreError(f"{exp.name!r}: not an experiment name; refusing to build a path")
            folder = out / exp.name
            files: dict[str, Any] = {}
            for table in TABLES:
                df = exp.tables[table][bundle_columns(table)].reset_index(drop=True)
                data = _parquet(df)
                staged.append(_staged(folder / f"{table}.parquet"))
                digest = atomic_write_bytes(staged[-1], data)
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
            staged.append(_staged(folder / _MANIFESTS))
            files["manifests"] = {"sha256": atomic_write_bytes(staged[-1], data)}
            files["manifests"]["bytes"] = len(data)
            entries[exp.name] = {"scale": exp.scale, "runs": len(exp.runs), "files": files}
        meta: dict[str, Any] = {
            "format": FORMAT,
            "windows": _WINDOWS,
            "ugvbench": __version__,
            "git_commit": git_commit(),
            "lock": lock_provenance(),
            "experiments": dict(sorted(entries.items())),
        }
        meta["digest"] = manifest_digest(meta)
        atomic_write_bytes(out / _COMMIT, _json_bytes(meta))  # the commit
    except BaseException:
        if not (out / _COMMIT).exists():
            for path in staged:
                path.unlink(missing_ok=True)
        raise
    recover_bundle(out)
    return out / BUNDLE_FILE


def _clear_leftovers(root: Path) -> None:
    """Remove what a write stopped before its commit left in the bundle's folder and its
    experiments' folders (staged and temporary files: hidden names, never read)."""
    for folder in (root, *(d for d in root.iterdir() if d.is_dir() and not d.is_symlink())):
        for p in folder.iterdir():
            if p.is_file() and not p.is_symlink() and is_leftover(p) and p.name != _COMMIT:
                p.unlink()


def recover_bundle(root: Path) -> bool:
    """Finish a committed replace of the bundle at ``root`` (:func:`write_bundle`): its staged
    files into place, the earlier bundle's experiments that the new one lacks removed, its
    ``bundle.json`` last. Idempotent; False if there was nothing to finish."""
    root = Path(root)
    commit = root / _COMMIT
    if not commit.exists():
        return False
    try:
        meta = load_json(read_regular(commit))
        names = [n for n in meta["experiments"] if valid_name(n)]
    except (OSError, ValueError, KeyError, TypeError, StoreError) as err:
        raise StoreError(
            f"{commit}: a replace of this bundle was stopped and its record is unreadable "
            f"({err}); export the bundle again"
        ) from None
    try:
        for name in names:
            for f in experiment_files(name):
                if _staged(root / f).exists():
                    os.replace(_staged(root / f), root / f)
        before = (root / BUNDLE_FILE).exists()
        old = read_bundle(root, recover=False)["experiments"] if before else {}
        for name in sorted(set(old) - set(names)):  # an earlier bundle's, not exported now
            for f in experiment_files(name):
                (root / f).unlink(missing_ok=True)
            if (root / name).is_dir() and not any((root / name).iterdir()):
                (root / name).rmdir()
        os.replace(commit, root / BUNDLE_FILE)
    except OSError as err:
        raise StoreError(
            f"{root}: a replace of this bundle was stopped, and its new files cannot be moved "
            f"into place here ({err.strerror or err}); run `ugvbench status --results {root}` "
            "where the folder is writable"
        ) from None
    return True


def is_leftover(path: Path) -> bool:
    """Whether ``path`` is what a stopped :func:`write_bundle` leaves (a staged, temporary or
    commit file, or a folder of them): a folder holding only such things is empty for it."""
    if path.is_dir() and not path.is_symlink():
        return all(is_leftover(p) for p in path.iterdir())
    name = path.name
    return name.startswith(".") and (name.endswith((_STAGED, ".tmp")) or name == _COMMIT)


def read_bundle(root: Path, recover: bool = True) -> dict[str, Any]:
    """``bundle.json``, checked: a JSON object of this format whose digest its content gives;
    a replace that was stopped after its commit is finished first (:func:`recover_bundle`)."""
    if recover:
        recover_bundle(root)
    path = Path(root) / BUNDLE_FILE
    try:
        meta = load_json(read_regular(path))  # nesting bounded (ugvbench.inputs)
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
        doc = load_json(_read_file(mpath, files["manifests"]))  # nesting bounded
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
