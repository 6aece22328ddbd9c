"""The results bundle: what the report reads of a store, in a few files small enough for git.

A paper-scale store is about 4.4 MB a run (480 MB for the paper's 110 runs), nearly all of it
per-episode and per-update rows. ``ugvbench export`` writes what the report loads of it (the
runs it uses, one per seed, and those it lists as failed or superseded) with the training
tables at the report's resolution (:mod:`ugvbench.evidence.windows`), and ``ugvbench report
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
    <bundle>/<experiment>/policies/<run_id>.pt the final weights of each run used, the store's
                                          file byte for byte (its sha256 is the one the
                                          run's manifest records), so ``ugvbench eval RUN_ID
                                          --results BUNDLE`` evaluates it again; a bundle
                                          exported before bundles kept weights has none

Reading checks what the store's reader checks: no symbolic links or special files, every
file's sha256 against ``bundle.json``, every manifest's digest, the tables' columns, that
each row's labels are those of a manifest of the bundle, and that each policy recorded is of a
run used, of the sha256 that run's manifest records (its bytes are hashed when read:
:func:`read_bundle_policy`); any mismatch is a :class:`~ugvbench.experiment.store.StoreError`
naming the file. Nothing is unpickled; weights are read with ``weights_only=True``.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import pandas as pd
import pyarrow as pa

from ugvbench import __version__
from ugvbench.evidence.windows import EPISODE_SPREADS, EPISODE_WINDOWS, ROWS, UPDATE_WINDOWS
from ugvbench.experiment.run_files import (
    StoreError,
    atomic_write_bytes,
    check_writable,
    sha256_hex,
)
from ugvbench.experiment.spec import SCALES, valid_name
from ugvbench.experiment.status import last_ended
from ugvbench.experiment.store import (
    BUNDLE_FILE,
    RUN_OPTIONAL,
    TABLES,
    check_run_id,
    git_commit,
    is_bundle,
    manifest_digest,
    manifest_problem,
    mislabelled,
    read_regular,
)
from ugvbench.inputs import load_json
from ugvbench.lockfile import lock_provenance

if TYPE_CHECKING:
    from ugvbench.experiment.policy import LoadedPolicy

__all__ = [
    "BUNDLE_FILE",
    "FORMAT",
    "BundleExperiment",
    "BundleRow",
    "bundle_columns",
    "bundle_status",
    "bundled_policy",
    "bundled_run_ids",
    "experiment_files",
    "is_bundle",
    "is_leftover",
    "policy_file",
    "read_bundle",
    "read_bundle_experiment",
    "read_bundle_policy",
    "recover_bundle",
    "write_bundle",
]

#: Bump when the layout or the columns change; a bundle of another format is refused.
FORMAT = 1
_MANIFESTS = "manifests.json"
_POLICIES = "policies"
#: The report's resolution the training tables were reduced to.
_WINDOWS = {"episodes": EPISODE_WINDOWS, "updates": UPDATE_WINDOWS}


def policy_file(name: str, run_id: str) -> str:
    """Where a run's weights lie in a bundle, relative to it (``run_id`` must be a slug)."""
    return f"{name}/{_POLICIES}/{check_run_id(run_id)}.pt"


def experiment_files(name: str, entry: Mapping[str, Any] | None = None) -> list[str]:
    """The files of an experiment in a bundle, relative to the bundle: its tables and
    manifests, and the policies that its ``bundle.json`` ``entry`` (where given) records."""
    policies = entry.get(_POLICIES) if isinstance(entry, Mapping) else None
    held = sorted(policies) if isinstance(policies, Mapping) else []
    return [
        f"{name}/{_MANIFESTS}",
        *(f"{name}/{t}.parquet" for t in TABLES),
        *(policy_file(name, run_id) for run_id in held),
    ]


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
    #: the weights' file bytes of runs used, by run id (what an export writes; reading a
    #: bundle leaves it empty: :func:`read_bundle_policy` reads one when asked)
    policies: dict[str, bytes] = field(default_factory=dict)
    #: the weights the bundle read holds: run id -> its ``bundle.json`` record (sha256, bytes)
    policy_records: dict[str, Mapping[str, Any]] = field(default_factory=dict)

    @property
    def held_policies(self) -> frozenset[str]:
        """The run ids whose weights the bundle read holds."""
        return frozenset(self.policy_records)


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
            policies = {}
            for run_id, data in sorted(_checked_policies(exp).items()):
                staged.append(_staged(out / policy_file(exp.name, run_id)))
                staged[-1].parent.mkdir(parents=True, exist_ok=True)
                policies[run_id] = {"sha256": atomic_write_bytes(staged[-1], data)}
                policies[run_id]["bytes"] = len(data)
            entries[exp.name] = {"scale": exp.scale, "runs": len(exp.runs), "files": files}
            if policies:
                entries[exp.name][_POLICIES] = policies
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


def _checked_policies(exp: BundleExperiment) -> dict[str, bytes]:
    """``exp``'s weights to write: each of a run it uses, of the sha256 its manifest records."""
    runs = {m["run_id"]: m for m in exp.runs}
    for run_id, data in exp.policies.items():
        if run_id not in runs:
            raise StoreError(f"{exp.name}: weights of run {run_id!r}, which is not a run it uses")
        if sha256_hex(data) != runs[run_id]["files"]["policies"]["sha256"]:
            raise StoreError(
                f"{exp.name}: the weights given for run {run_id} are not the ones its manifest "
                "records (sha256 mismatch); export them from the run's store"
            )
    return dict(exp.policies)


def _folders(root: Path) -> list[Path]:
    """The bundle's folder, its experiments' folders and their policies' folders (no links)."""
    found, todo = [], [root]
    while todo:
        folder = todo.pop()
        found.append(folder)
        if folder == root or folder.parent == root:
            todo.extend(d for d in folder.iterdir() if d.is_dir() and not d.is_symlink())
    return found


def _clear_leftovers(root: Path) -> None:
    """Remove what a write stopped before its commit left in the bundle's folder, its
    experiments' folders and their policies' (staged and temporary files: hidden names, never
    read)."""
    for folder in _folders(root):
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
        entries = {n: e for n, e in meta["experiments"].items() if valid_name(n)}
        new_files = {f for n, e in entries.items() for f in experiment_files(n, e)}
    except (OSError, ValueError, KeyError, TypeError, AttributeError, StoreError) as err:
        raise StoreError(
            f"{commit}: a replace of this bundle was stopped and its record is unreadable "
            f"({err}); export the bundle again"
        ) from None
    try:
        for f in sorted(new_files):
            if _staged(root / f).exists():
                os.replace(_staged(root / f), root / f)
        before = (root / BUNDLE_FILE).exists()
        old = read_bundle(root, recover=False)["experiments"] if before else {}
        # an earlier bundle's files that the new one lacks (its experiments not exported now,
        # the weights of runs it no longer uses)
        old_files = {f for n, e in old.items() for f in experiment_files(n, e)}
        for f in sorted(old_files - new_files):
            (root / f).unlink(missing_ok=True)
        for name in sorted(old):
            for folder in (root / name / _POLICIES, root / name):
                if folder.is_dir() and not folder.is_symlink() and not any(folder.iterdir()):
                    folder.rmdir()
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


def read_bundle_experiment(
    root: Path, name: str, tables: Sequence[str] = tuple(TABLES)
) -> BundleExperiment | None:
    """One experiment of the bundle at ``root`` (None if the bundle does not hold it), with
    the ``tables`` asked for (default: all; the manifests are always read and checked)."""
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
    read = {}
    for table in tables:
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
        read[table] = df
    other = doc.get("other_scales")
    return BundleExperiment(
        name=name,
        scale=scale,
        tables=read,
        runs=runs,
        failed=_manifest_list(mpath, doc, "failed", name),
        superseded=_manifest_list(mpath, doc, "superseded", name),
        other_scales={str(k): int(v) for k, v in other.items()} if isinstance(other, dict) else {},
        policy_records=_policy_entries(root, name, entry, by_id),
    )


def _policy_entries(
    root: Path, name: str, entry: Mapping[str, Any], runs: Mapping[str, dict[str, Any]]
) -> dict[str, Mapping[str, Any]]:
    """The weights ``bundle.json`` records of experiment ``name``, checked: each of a run it
    uses, of the sha256 that run's manifest records (the bytes are hashed when read)."""
    policies = entry.get(_POLICIES, {})
    where = f"{Path(root) / BUNDLE_FILE}: {name}"
    if not isinstance(policies, dict):
        raise StoreError(f"{where}: its policies are not an object of run ids")
    for run_id, record in policies.items():
        check_run_id(run_id)
        if run_id not in runs or not isinstance(record, dict):
            raise StoreError(f"{where}: weights of {run_id!r}, not a run the bundle uses")
        if record.get("sha256") != runs[run_id]["files"]["policies"]["sha256"]:
            raise StoreError(
                f"{where}: the weights of run {run_id} are not the ones its manifest records "
                "(sha256 mismatch); export the bundle again"
            )
    return policies


def read_bundle_policy(root: Path, part: BundleExperiment, run_id: str) -> bytes | None:
    """The bytes of run ``run_id``'s weights in the bundle at ``root`` (``part``: its
    experiment as read), checked against ``bundle.json`` and so against the run's manifest
    (None: the bundle holds none, as one exported before bundles kept weights)."""
    record = part.policy_records.get(run_id)
    if record is None:
        return None
    return _read_file(Path(root) / policy_file(part.name, run_id), record)


def bundled_policy(root: Path, run_id: str) -> LoadedPolicy:
    """The policy of run ``run_id`` of the bundle at ``root``, found in any of its experiments
    (their manifests and evaluations are read, not their training tables), with the run's
    final evaluation (:func:`~ugvbench.experiment.policy.stored_policy`)."""
    from ugvbench.experiment.policy import PolicyError, stored_policy

    check_run_id(run_id)
    for name in sorted(read_bundle(root)["experiments"]):
        part = read_bundle_experiment(root, name, tables=("evals",))
        manifest = next((m for m in part.runs if m["run_id"] == run_id), None) if part else None
        if part is None or manifest is None:
            continue
        data = read_bundle_policy(root, part, run_id)
        if data is None:
            raise PolicyError(
                f"{root}: holds run {run_id} ({manifest['algorithm']} {manifest['scenario']} "
                f"seed {manifest['seed']}) without its weights (exported before bundles kept "
                "them); make the run again (`ugvbench verify` says how) and export it with "
                "--add, which adds the weights of the same run"
            )
        evals = part.tables["evals"]
        rows = evals[evals["run_id"] == run_id]
        return stored_policy(manifest, rows, io.BytesIO(data), f"{root} ({name}) run {run_id}")
    raise PolicyError(f"{run_id}: no run of that id in the bundle {root}")


def bundled_run_ids(root: Path, name: str) -> set[str]:
    """The ids of the complete runs that the bundle at ``root`` holds of experiment ``name``
    (those it uses and those it lists as superseded; none if it does not hold the experiment):
    ``ugvbench run --skip-bundled`` does not make them again."""
    if not is_bundle(root):
        raise StoreError(
            f"--skip-bundled {root}: not a results bundle (no {BUNDLE_FILE}); give the folder "
            "that `ugvbench export` wrote"
        )
    part = read_bundle_experiment(root, name, tables=())  # the manifests alone
    return set() if part is None else {m["run_id"] for m in [*part.runs, *part.superseded]}


def _check_labels(path: Path, df: pd.DataFrame, runs: Mapping[str, dict[str, Any]]) -> None:
    """Every row's labels are those of its run's manifest."""
    bad = mislabelled(df, runs)
    if bad is not None:
        raise StoreError(
            f"{path}: rows labelled {bad[0]} are not those of a run of the bundle's "
            "manifests; export the bundle again"
        )


@dataclass(frozen=True)
class BundleRow:
    """One experiment's runs of one method in a bundle."""

    experiment: str
    scale: str
    algorithm: str
    runs: int
    failed: int
    last_ended: str


def bundle_status(root: Path) -> list[BundleRow]:
    """A bundle's runs per experiment and method (every file hashed as it is read); raises
    :class:`~ugvbench.experiment.store.StoreError` or OSError for a damaged bundle."""
    rows = []
    for name in sorted(read_bundle(root)["experiments"]):
        part = read_bundle_experiment(root, name)
        if part is None:  # listed in bundle.json, so read_bundle_experiment raised already
            continue
        for algo in sorted({m["algorithm"] for m in part.runs + part.failed}):
            ms = [m for m in part.runs if m["algorithm"] == algo]
            failed = sum(m["algorithm"] == algo for m in part.failed)
            rows.append(BundleRow(name, str(part.scale), algo, len(ms), failed, last_ended(ms)))
    return rows
