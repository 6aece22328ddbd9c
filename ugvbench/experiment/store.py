"""The Parquet store: ``results/<experiment>/`` with one file per table per run.

Layout::

    results/<experiment>/
        store.json                   schema version of this folder
        episodes/<run_id>.parquet      \\
        updates/<run_id>.parquet        | every row carries experiment, scenario,
        evals/<run_id>.parquet          | algorithm, seed, run_id
        trajectories/<run_id>.parquet  /  (final-evaluation paths, Fig. 8)
        policies/<run_id>.pt           final weights (torch.load(..., weights_only=True))
        manifests/<run_id>.json        resolved spec, scale, versions, host, times, status,
                                       the sha256 and size of each file above, and the
                                       digest of the manifest itself
        .lock                          held by the sweep that writes here

so that ``pandas.read_parquet("results/<experiment>/episodes")`` loads every run. Every file
is written to a hidden temporary name and renamed (readers skip names starting with "."), and
the manifest is written last: a run is complete only when its manifest says so and the files it
lists are there with the content hashes it records. Each table has one fixed set of columns
(the union of what the learners report), so files of different methods read as one table.

What is verified, and when (docs: the README's "The results store"):

- ``status`` and ``run`` (resume) hash every file of each run against its manifest; a run
  whose file changed is "changed" and is rerun, and the sweep says so;
- ``report`` hashes every table it reads (``--no-verify``: compares sizes instead) and
  checks that the manifest's experiment, variant, method, seed and run id agree with the
  folder, the file name, the run config and the tables' own columns; any mismatch is an error
  naming the file;
- everywhere, a manifest's ``digest`` (the sha256 of its own content) must match: an edited
  manifest (another scale, budget or label) is not a complete run.

Names become paths only once validated (experiment names and run ids are slugs); the store's
folders and files are never symbolic links (the lock is opened with ``O_NOFOLLOW``, files are
read with it; a lock that is a hard link or another user's file is refused; every other file is
written to a new temporary name and renamed over whatever was there), so a link planted in a
results folder cannot redirect a write or a read.
"""

from __future__ import annotations

import errno
import fcntl
import io
import json
import os
import platform
import re
import socket
import stat
import subprocess
import typing
from collections.abc import Collection, Iterator, Mapping
from contextlib import contextmanager, suppress
from dataclasses import asdict, dataclass, fields
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import pyarrow as pa
import torch

from ugvbench import __version__
from ugvbench.algos import registry
from ugvbench.env.metrics import BS_METRICS, EPISODE_METRICS
from ugvbench.experiment.run_files import (
    StoreError,
    WriteError,
    atomic_write,
    atomic_write_bytes,
    parquet_bytes,
    policy_bytes,
    sha256_hex,
)
from ugvbench.experiment.runner import RUN_LIMITS, RunConfig, RunResult
from ugvbench.experiment.spec import PlannedRun, valid_name
from ugvbench.inputs import load_json
from ugvbench.lockfile import lock_provenance
from ugvbench.simd import cpu_model, numpy_dispatch, torch_dispatch

__all__ = [
    "SCHEMA_VERSION",
    "TABLES",
    "ExperimentStore",
    "LockedError",
    "RunState",
    "StoreError",
    "WriteError",
    "check_run_id",
]

#: Bump when the layout or the fixed columns change; a folder of another schema is refused.
#: 2: the trajectories table; the scale in manifests. 3: the learners' columns come from the
#: registry, sorted by name (MQMIX's epsilon and utility added); ``return_per_agent``.
#: 4: every file's sha256 and size in the manifest (``files``).
SCHEMA_VERSION = 4

LABELS = ["experiment", "scenario", "algorithm", "seed", "run_id"]
#: The updates table's columns that no learner declares.
_FIXED_UPDATES = ["update", "agent", "transitions", "critic_loss", "actor_loss"]


def learner_columns(learner: type, attribute: str) -> list[str]:
    """One learner's declared columns: ``hyperparameter_names`` as ``hp_<name>``, or the names
    of its ``record_columns``."""
    declared = getattr(learner, attribute)
    return list(declared) if isinstance(declared, dict) else [f"hp_{k}" for k in declared]


def _declared(attribute: str) -> dict[str, str]:
    """The union over the registry's learners of a declared attribute, sorted by name (so a
    new learner never reorders the columns there are): column -> dtype. Declared columns are
    float64 (other methods' rows hold NaN there); a record column may not take a fixed
    column's name or the ``hp_`` prefix."""
    out: dict[str, str] = {}
    for entry in registry.ALGORITHMS.values():
        records = attribute == "record_columns"
        dtypes = entry.learner.record_columns if records else {}
        for name in learner_columns(entry.learner, attribute):
            dtype = dtypes.get(name, "float64")
            if dtype != "float64" or name in _FIXED_UPDATES or (records and name[:3] == "hp_"):
                raise TypeError(
                    f"{entry.learner.__name__}.{attribute}: {name!r} ({dtype}): declared "
                    f"columns are float64 and named apart from {_FIXED_UPDATES} and hp_*"
                )
            out[name] = dtype
    return dict(sorted(out.items()))


#: Hyperparameters in force, one column per name any learner declares.
HYPERPARAMETERS = list(_declared("hyperparameter_names"))
#: Update-record columns beyond the losses, as the learners declare them.
RECORD_EXTRAS = _declared("record_columns")
#: The columns of each table, in order. The columns of learners (hyperparameters and record
#: extras) may be absent from a file written before a learner declared them: reading adds
#: them as missing values (:func:`_check_columns`).
TABLES: dict[str, list[str]] = {
    "episodes": [*LABELS, "episode", *EPISODE_METRICS, *HYPERPARAMETERS, "wall_s"],
    "updates": [*LABELS, *_FIXED_UPDATES, *RECORD_EXTRAS, *HYPERPARAMETERS],
    "evals": [*LABELS, "eval_round", "after_episodes", "eval_episode", *EPISODE_METRICS],
    "trajectories": [*LABELS, "eval_episode", "step", "entity", "index", "x", "y", "sir_db"],
}
#: The file that marks a folder as a results bundle (``ugvbench export``), which holds no store.
BUNDLE_FILE = "bundle.json"
#: Columns a stored file may lack (a learner added after it was written declares them).
LEARNER_COLUMNS = frozenset(HYPERPARAMETERS) | frozenset(RECORD_EXTRAS)
#: Metrics a run records only where its environment has them (reward version 2 on): a run
#: without them writes no such column, so a version-1 run's files are the bytes they were
#: before the metrics existed; reading adds them as missing values.
RUN_OPTIONAL = frozenset(BS_METRICS)


def is_bundle(root: Path) -> bool:
    """Whether ``root`` is a results bundle (holds :data:`BUNDLE_FILE`, even as a link, or
    the commit of a first export that was stopped before it was renamed into place)."""
    p = Path(root) / BUNDLE_FILE
    return p.exists() or p.is_symlink() or (Path(root) / f".{BUNDLE_FILE}.commit").exists()


class LockedError(StoreError):
    """Another sweep holds the results folder."""


def git_commit() -> str | None:
    """The commit of the checkout this package runs from (None outside a git checkout)."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
            cwd=Path(__file__).resolve().parent,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None if out.returncode == 0 else None


_STRINGS = {"experiment", "scenario", "algorithm", "run_id", "entity"}
_INTEGERS = {
    "seed",
    "episode",
    "update",
    "agent",
    "transitions",
    "eval_round",
    "after_episodes",
    "eval_episode",
    "step",
    "index",
}


def _dtype(column: str) -> str:
    return "string" if column in _STRINGS else "int64" if column in _INTEGERS else "float64"


def conform(df: pd.DataFrame, table: str, labels: dict[str, Any]) -> pd.DataFrame:
    """``df`` with the label columns and exactly the table's columns (missing ones as NaN).

    A column outside the table's schema is an error: it would be silently lost when the
    folder's files are read together.
    """
    columns = TABLES[table]
    extra = sorted(set(df.columns) - set(columns))
    if extra:
        raise StoreError(
            f"{table}: columns {extra} are not in the store schema; a learner declares the "
            "columns of its records in record_columns (and hyperparameter_names)"
        )
    out = df.copy()
    for k, v in labels.items():
        out[k] = v
    columns = [c for c in columns if c in out or c not in RUN_OPTIONAL]
    for c in columns:
        if c not in out:
            out[c] = np.nan
    return out[columns].astype({c: _dtype(c) for c in columns})


#: A run id as a path component: what :func:`~ugvbench.experiment.spec.run_id` makes (16 hex
#: digits) or any other slug.
RUN_ID = re.compile(r"^[a-z0-9][a-z0-9-]{0,127}$")
#: The store's kinds of file: the tables, the weights, the manifests.
KINDS = (*TABLES, "policies", "manifests")


def check_run_id(run_id: object) -> str:
    """``run_id`` if it is a run id (a slug, :data:`RUN_ID`), else a :class:`StoreError`: the
    check before any path is built from one."""
    if not isinstance(run_id, str) or not RUN_ID.match(run_id):
        raise StoreError(f"{run_id!r}: not a run id (a slug); refusing to build a path from it")
    return run_id


@dataclass(frozen=True)
class RunState:
    """A stored run's state: ``complete``, ``failed``, ``partial`` (a file missing or of
    another size, an unreadable manifest), ``changed`` (a file whose content hash is not its
    manifest's) or ``missing``; ``reason`` says why where it is not complete."""

    status: str
    reason: str = ""


def read_regular(path: Path) -> bytes:
    """A file's bytes, refusing a symbolic link or anything but a regular file
    (:class:`StoreError`); a missing file raises FileNotFoundError."""
    try:
        # O_NONBLOCK: a FIFO planted in the folder opens at once (and is refused below)
        # instead of blocking the reader; it changes nothing for a regular file
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise StoreError(
                f"{path}: a symbolic link; a results folder holds only regular files (remove it)"
            ) from None
        raise
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise StoreError(f"{path}: not a regular file; remove it from the results folder")
        with os.fdopen(fd, "rb", closefd=False) as f:
            return f.read()
    finally:
        os.close(fd)


class ExperimentStore:
    """One experiment's results folder."""

    def __init__(self, root: Path, experiment: str) -> None:
        if not valid_name(experiment):
            raise StoreError(
                f"{experiment!r}: not an experiment name (lower-case letters, digits and "
                "hyphens); results paths are built only from such names"
            )
        self.root = Path(root)
        self.dir = self.root / experiment
        self.experiment = experiment
        #: What :meth:`manifests` passed over, and why (file -> reason).
        self.skipped: dict[Path, str] = {}

    def _check_folder(self) -> None:
        """``--results`` must be a folder (not a bundle), and the experiment's folders real
        ones."""
        if self.root.exists() and not self.root.is_dir():
            raise StoreError(f"{self.root}: not a folder; --results names a folder")
        if is_bundle(self.root):
            raise StoreError(
                f"{self.root}: a results bundle (`ugvbench export` wrote its {BUNDLE_FILE}), not "
                "a store of `ugvbench run`; runs are stored in another --results folder"
            )
        for d in (self.dir, *(self.dir / k for k in KINDS)):
            if d.is_symlink() or (d.exists() and not d.is_dir()):
                raise StoreError(
                    f"{d}: not a folder of the store (a symbolic link or a file); move it away"
                )

    # --- schema and lock -------------------------------------------------------------------
    def check_schema(self, create: bool = False) -> None:
        """Refuse a folder written with another schema; with ``create``, start a new one."""
        self._check_folder()
        marker = self.dir / "store.json"
        if marker.exists() or marker.is_symlink():
            try:
                data = load_json(read_regular(marker))  # nesting bounded (ugvbench.inputs)
            except (OSError, ValueError) as err:
                raise StoreError(f"{marker}: unreadable store marker ({err})") from None
            schema = data.get("schema") if isinstance(data, dict) else None
            if schema != SCHEMA_VERSION:
                version = data.get("ugvbench") if isinstance(data, dict) else None
                raise StoreError(
                    f"{marker}: results of store schema {schema} (ugvbench {version}), this is "
                    f"schema {SCHEMA_VERSION}; use another --results folder or move this one "
                    "away (nothing was changed)"
                )
        elif create:
            text = json.dumps({"schema": SCHEMA_VERSION, "ugvbench": __version__})
            atomic_write(marker, lambda p: p.write_text(text))

    @contextmanager
    def lock(self) -> Iterator[None]:
        """Hold the folder's lock, or raise :class:`LockedError` at once. The lock file is
        opened without following a symbolic link and must be a regular file of this user with
        one name (a hard link to another file is refused before anything is written)."""
        self._check_folder()
        path = self.dir / ".lock"
        try:
            self.dir.mkdir(parents=True, exist_ok=True)
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW, 0o644)
        except OSError as err:
            if err.errno == errno.ELOOP:
                raise StoreError(
                    f"{path}: a symbolic link; the lock must be a regular file (remove the link)"
                ) from None
            if err.errno == errno.EISDIR:
                raise StoreError(f"{path}: not a regular file; remove it") from None
            raise WriteError(
                f"{self.dir}: cannot write here ({err.strerror or err}); make it writable or "
                "choose another --results folder (nothing was run)"
            ) from None
        try:
            info = os.fstat(fd)
            if not stat.S_ISREG(info.st_mode):
                raise StoreError(f"{path}: not a regular file; remove it")
            if info.st_nlink > 1 or info.st_uid != os.geteuid():
                # a hard link (O_NOFOLLOW stops symbolic ones only) or another user's file:
                # writing our pid into it would write into a file outside the store
                why = (
                    f"a hard link ({info.st_nlink} names for one file)"
                    if info.st_nlink > 1
                    else f"owned by another user (uid {info.st_uid})"
                )
                raise StoreError(
                    f"{path}: {why}; the lock must be this folder's own file: remove it "
                    "(`rm` removes only the name), then run again (nothing was written)"
                )
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise LockedError(
                    f"{self.dir}: another `ugvbench run` is writing here (lock {path}); wait "
                    "for it to finish, or use another --results folder"
                ) from None
            os.ftruncate(fd, 0)
            os.write(fd, f"{os.getpid()} {socket.gethostname()}\n".encode())
            yield
        finally:
            os.close(fd)  # closing releases the lock; a killed process releases it too

    # --- runs ------------------------------------------------------------------------------
    def path(self, kind: str, run_id: str) -> Path:
        """Where a run's table, policy or manifest lives (``run_id`` must be a slug)."""
        if kind not in KINDS:
            raise ValueError(f"kind: {kind!r} is none of {KINDS}")
        check_run_id(run_id)
        suffix = {"policies": ".pt", "manifests": ".json"}.get(kind, ".parquet")
        return self.dir / kind / f"{run_id}{suffix}"

    def running_dir(self, run_id: str) -> Path:
        """The folder of a run while it trains: its growing tables and checkpoints
        (:mod:`ugvbench.experiment.checkpoint`), removed once the run is stored; a run
        interrupted there resumes from its checkpoint (``run_id`` must be a slug)."""
        self.path("manifests", run_id)  # validates the id
        folder = self.dir / "running"
        if folder.is_symlink() or (folder.exists() and not folder.is_dir()):
            raise StoreError(f"{folder}: not a folder of the store (a link or a file); move it")
        return folder / run_id

    def running_ids(self) -> list[str]:
        """The runs with a folder in ``running/`` (training now, or interrupted there)."""
        folder = self.dir / "running"
        if not folder.is_dir() or folder.is_symlink():
            return []
        return sorted(p.name for p in folder.iterdir() if p.is_dir() and RUN_ID.match(p.name))

    def _load_manifest(self, path: Path) -> tuple[dict[str, Any] | None, str]:
        """A manifest file's object, or None and why it is not one of this folder's."""
        try:
            m = load_json(read_regular(path))  # nesting bounded (ugvbench.inputs)
        except FileNotFoundError:
            return None, "missing"
        except (OSError, ValueError, StoreError) as err:
            return None, f"unreadable manifest ({err})"
        if not isinstance(m, dict):
            return None, f"not a run manifest (a JSON {type(m).__name__}, not an object)"
        if m.get("run_id") != path.stem:
            return None, f"its run_id {m.get('run_id')!r} is not its file name's {path.stem!r}"
        if m.get("experiment") != self.experiment:
            return None, (
                f"a run of experiment {m.get('experiment')!r}, not of this folder's "
                f"{self.experiment!r}"
            )
        return m, ""

    def manifest(self, run_id: str) -> dict[str, Any] | None:
        """A run's manifest, or None if absent, unreadable or not this folder's."""
        return self._load_manifest(self.path("manifests", run_id))[0]

    def check(self, run_id: str, verify: bool = True) -> RunState:
        """The stored state of a run; with ``verify``, every file is hashed against its
        manifest (otherwise only its size is compared)."""
        self._recover(run_id)
        m, why = self._load_manifest(self.path("manifests", run_id))
        if m is None:
            return RunState("missing") if why == "missing" else RunState("partial", why)
        why = manifest_problem(m)
        if why:
            return RunState("partial", why)
        if m.get("status") == "failed":
            return RunState("failed", str(m.get("error") or ""))
        if m.get("status") != "complete":
            return RunState("partial", f"manifest status {m.get('status')!r}")
        for kind, entry in m["files"].items():  # checked by manifest_problem
            p = self.path(kind, run_id)
            try:
                if not verify:
                    if p.is_symlink() or p.stat().st_size != entry["bytes"]:
                        return RunState("partial", f"{p}: missing or of another size")
                    continue
                data = read_regular(p)
            except (OSError, StoreError) as err:
                return RunState("partial", f"{p}: {err}")
            if sha256_hex(data) != entry["sha256"]:
                return RunState("changed", f"{p}: its content is not what the run stored")
        return RunState("complete")

    def status(self, run_id: str, verify: bool = True) -> str:
        """``complete``, ``failed``, ``partial``, ``changed`` or ``missing`` (:meth:`check`)."""
        return self.check(run_id, verify).status

    def _base_manifest(self, run: PlannedRun, started: str) -> dict[str, Any]:
        return {
            "run_id": run.run_id,
            **run.labels(),
            "scale": run.scale,
            "run_config": asdict(run.config),
            "versions": {
                "python": platform.python_version(),
                "torch": torch.__version__,
                "numpy": np.__version__,
                "numpy_simd": numpy_dispatch(),
                "torch_cpu": torch_dispatch(),
                "cpu": cpu_model(),
                "ugvbench": __version__,
            },
            "lock": lock_provenance(),
            "git_commit": git_commit(),
            "host": socket.gethostname(),
            "started": started,
            "ended": datetime.now(UTC).isoformat(),
            "schema": SCHEMA_VERSION,
        }

    def write_run(self, run: PlannedRun, result: RunResult, started: str) -> None:
        """Store a finished run: tables, weights, and the manifest that marks it complete and
        records each file's sha256 and size, all replacing a run stored before in one step
        (:meth:`_replace_run`)."""
        self._check_folder()
        labels = run.labels()
        rows, files, blobs = {}, {}, {}
        for table in TABLES:
            df = conform(getattr(result, table), table, labels)
            blobs[table] = parquet_bytes(df)
            rows[table] = len(df)
        blobs["policies"] = policy_bytes(result.policy)
        for kind, data in blobs.items():
            files[kind] = {"sha256": sha256_hex(data), "bytes": len(data)}
        manifest = {
            **self._base_manifest(run, started),
            "status": "complete",
            "error": None,
            "rows": rows,
            "files": files,
            "resolved": result.config,
            "timing": result.timing,
        }
        self._replace_run(run.run_id, blobs, self._manifest_bytes(manifest))

    def write_failure(self, run: PlannedRun, error: str, started: str) -> None:
        """Record a failed run (its error text); its tables, if any, are not trusted."""
        manifest = {**self._base_manifest(run, started), "status": "failed", "error": error}
        self._recover(run.run_id)
        atomic_write_bytes(self.path("manifests", run.run_id), self._manifest_bytes(manifest))

    @staticmethod
    def _manifest_bytes(manifest: dict[str, Any]) -> bytes:
        manifest = json.loads(json.dumps(manifest, default=str))  # as it will read back
        manifest["digest"] = manifest_digest(manifest)
        return json.dumps(manifest, indent=2, sort_keys=True).encode()

    # --- replacing a run in one step -------------------------------------------------------
    def _staged(self, kind: str, run_id: str) -> Path:
        """Where a run's new file waits until its replace is committed (hidden: never read)."""
        p = self.path(kind, run_id)
        return p.with_name(f".{p.name}.staged")

    def _commit(self, run_id: str) -> Path:
        """The new manifest of a committed replace, until its files are all in place."""
        p = self.path("manifests", run_id)
        return p.with_name(f".{p.name}.commit")

    def _replace_run(self, run_id: str, blobs: dict[str, bytes], manifest: bytes) -> None:
        """Write a run's files so that a kill, a signal or a full disk at any moment leaves the
        run stored before (if any) or the new one, complete, never neither:

        1. every new file is written beside its final name (``.NAME.staged``; the old run is
           untouched, and an error here removes them and leaves it intact);
        2. the new manifest is written as ``.RUNID.json.commit``: one rename, the commit;
        3. the staged files are renamed into place, the manifest last (:meth:`_recover`).

        A process that stops within 3 leaves the commit: the next reader of the folder
        (:meth:`manifests`, :meth:`check`) finishes the renames before it reads anything."""
        self._recover(run_id)
        self._clear_stale(run_id)
        staged = [self._staged(kind, run_id) for kind in blobs]
        try:
            for kind, path in zip(blobs, staged, strict=True):
                atomic_write_bytes(path, blobs[kind])
            atomic_write_bytes(self._commit(run_id), manifest)  # the commit
        except BaseException:
            if not os.path.lexists(self._commit(run_id)):
                for path in staged:
                    path.unlink(missing_ok=True)
            raise
        self._recover(run_id)

    def _clear_stale(self, run_id: str) -> None:
        """Remove what a writer of ``run_id`` killed before its commit left: staged files and
        temporary files (hidden names, never read; only this run's own)."""
        for kind in KINDS:
            final, staged = self.path(kind, run_id), self._staged(kind, run_id)
            names = [f".{final.name}.*.tmp", f".{staged.name}.*.tmp", staged.name]
            if kind == "manifests":
                names.append(f".{self._commit(run_id).name}.*.tmp")
            for pattern in names:
                for p in final.parent.glob(pattern) if final.parent.is_dir() else ():
                    p.unlink(missing_ok=True)

    def _recover(self, run_id: str) -> None:
        """Finish a committed replace of ``run_id`` (:meth:`_replace_run`): its staged files
        into place, then its manifest; nothing to do without a commit. Idempotent, so that
        a reader and the writer may both do it."""
        commit = self._commit(run_id)
        if not os.path.lexists(commit):
            return
        try:
            # a file not there is in place already (moved by another reader, or before a stop)
            for kind in KINDS[:-1]:
                with suppress(FileNotFoundError):
                    os.replace(self._staged(kind, run_id), self.path(kind, run_id))
            with suppress(FileNotFoundError):
                os.replace(commit, self.path("manifests", run_id))
        except OSError as err:
            raise StoreError(
                f"{commit}: run {run_id} was being replaced when its writer stopped, and its "
                f"new files cannot be moved into place here ({err.strerror or err}); run "
                f"`ugvbench status --results {self.root}` where the folder is writable"
            ) from None

    def _recover_all(self) -> None:
        """Finish every committed replace of the folder (:meth:`_recover`)."""
        folder = self.dir / "manifests"
        for p in sorted(folder.glob(".*.json.commit")) if folder.is_dir() else ():
            run_id = p.name[1 : -len(".json.commit")]
            if RUN_ID.match(run_id):
                self._recover(run_id)

    def manifests(self, strict: bool = False) -> list[dict[str, Any]]:
        """Every manifest of this folder's runs. One that is unreadable, not a JSON object, of
        another experiment or run id than its folder and file name say, or without the fields
        of its status is passed over and listed in :attr:`skipped` with the reason; with
        ``strict`` (the report) it is a :class:`StoreError` naming the file."""
        out = []
        self.skipped = {}
        self._check_folder()
        self._recover_all()
        for p in sorted((self.dir / "manifests").glob("*.json")):
            if p.name.startswith(".") or not RUN_ID.match(p.stem):
                self.skipped[p] = "not a run manifest's name"
                continue
            m, why = self._load_manifest(p)
            if m is not None:
                why = manifest_problem(m)
            if why:
                if strict:
                    raise StoreError(
                        f"{p}: {why}; this is not a run of this folder as ugvbench wrote it "
                        "(delete or move it, and rerun `ugvbench run` to redo that run)"
                    )
                self.skipped[p] = why
                continue
            out.append(m)
        return out

    def read(
        self,
        table: str,
        strict: bool = False,
        run_ids: Collection[str] | None = None,
        verify: bool = True,
    ) -> pd.DataFrame:
        """Every complete run's rows of ``table`` (files of runs not complete are skipped),
        or only those of ``run_ids``.

        With ``strict`` (the report), a complete run's file that is missing, unreadable, not
        of its manifest's content hash (with ``verify``), not of the table's columns, of other
        labels than its manifest's, or not of the row count it records is a
        :class:`StoreError` naming the file.
        """
        complete = {
            m["run_id"]: m
            for m in self.manifests(strict)
            if m.get("status") == "complete" and (run_ids is None or m["run_id"] in run_ids)
        }
        frames = []
        for r, m in complete.items():
            path = self.path(table, r)
            redo = f"delete its manifest {self.path('manifests', r).name} and rerun `ugvbench run`"
            try:
                data = read_regular(path)
                if strict and not verify and len(data) != m["files"][table]["bytes"]:
                    raise StoreError(
                        f"{path}: {len(data):,} bytes, its manifest records "
                        f"{m['files'][table]['bytes']:,}: the file was changed after the run; "
                        "`ugvbench run` reruns this run"
                    )
                if strict and verify and sha256_hex(data) != m["files"][table]["sha256"]:
                    raise StoreError(
                        f"{path}: its content is not what the run stored (sha256 mismatch with "
                        "its manifest): the file was changed or damaged after the run; "
                        "`ugvbench run` reruns this run (or pass --no-verify to skip the check)"
                    )
                df = pd.read_parquet(io.BytesIO(data))
            except (OSError, pa.ArrowException) as err:
                if not strict:
                    continue
                raise StoreError(
                    f"{path}: unreadable {table} table of a complete run ({err}); {redo}"
                ) from None
            except StoreError:
                if not strict:
                    continue
                raise
            if strict:
                df = _check_columns(path, table, df)
                _check_labels(path, df, m)
            if strict and len(df) != m["rows"].get(table, -1):
                raise StoreError(
                    f"{path}: {len(df)} rows, its manifest records {m['rows'].get(table)}; "
                    f"the file was changed after the run; {redo}"
                )
            frames.append(df)
        return (
            pd.concat(frames, ignore_index=True) if frames else pd.DataFrame(columns=TABLES[table])
        )


def _check_columns(path: Path, table: str, df: pd.DataFrame) -> pd.DataFrame:
    """``df`` in the table's column order; learner columns it lacks added as missing values.

    A foreign column, a missing fixed column, a missing column that the file's own method
    declares, or columns out of order is a :class:`StoreError`.
    """
    columns = TABLES[table]
    present = [c for c in columns if c in df.columns]
    own: set[str] = set()  # the columns the file's own methods declare must be there
    for name in df["algorithm"].unique() if "algorithm" in df and len(df) else ():
        if name in registry.ALGORITHMS:
            learner = registry.ALGORITHMS[name].learner
            own |= {*learner_columns(learner, "hyperparameter_names")}
            own |= {*learner_columns(learner, "record_columns")}
    optional = (LEARNER_COLUMNS - own) | RUN_OPTIONAL
    lacking = [c for c in columns if c not in df.columns and c not in optional]
    if list(df.columns) != present or lacking:
        raise StoreError(
            f"{path}: columns {list(df.columns)} are not the {table} schema {columns}; this "
            "file was not written by this version of ugvbench"
        )
    out = df.reindex(columns=columns)
    return out.astype({c: _dtype(c) for c in columns if c not in df.columns})


#: Fields every manifest has, and those a complete run's manifest adds.
MANIFEST_FIELDS = ("run_id", "status", "experiment", "scenario", "algorithm", "seed", "digest")
COMPLETE_FIELDS = ("rows", "files", "resolved", "run_config", "versions", "ended")


def manifest_digest(m: dict[str, Any]) -> str:
    """The sha256 of a manifest's canonical JSON, its own ``digest`` left out: an edit of any
    field (the scale, the budget, a label, the resolved config) changes it."""
    body = {k: v for k, v in m.items() if k != "digest"}
    return sha256_hex(json.dumps(body, sort_keys=True, separators=(",", ":")).encode())


#: The types of the fields every manifest has.
_FIELD_TYPES = {
    "run_id": str,
    "status": str,
    "experiment": str,
    "scenario": str,
    "algorithm": str,
    "seed": int,
}


def reward_version(m: dict[str, Any]) -> int | None:
    """The reward version (SPEC 5) of a complete CommNav run's manifest: 1 where it names
    none (made before reward versions existed); None for another environment's run."""
    env = (m.get("resolved") or {}).get("env") if isinstance(m.get("resolved"), dict) else None
    if not isinstance(env, dict) or "n_ugvs" not in env:
        return None
    version = env.get("reward_version", 1)
    return version if isinstance(version, int) else None


def with_reward_version(m: dict[str, Any]) -> dict[str, Any]:
    """``m`` as a version-1 run made today records itself: a CommNav manifest written before
    reward versions existed gets ``reward_version`` 1 in its resolved environment and in its
    run config's environment overrides (where a version-1 spec puts it). Others unchanged."""
    if reward_version(m) != 1 or "reward_version" in m["resolved"]["env"]:
        return m

    def run(cfg: Any) -> Any:
        if not isinstance(cfg, dict) or not isinstance(cfg.get("env_overrides"), dict):
            return cfg
        return {**cfg, "env_overrides": {"reward_version": 1, **cfg["env_overrides"]}}

    resolved = dict(m["resolved"])
    resolved["env"] = {**resolved["env"], "reward_version": 1}
    if "run" in resolved:
        resolved["run"] = run(resolved["run"])
    return {**m, "resolved": resolved, "run_config": run(m.get("run_config"))}


#: The versions every manifest records (as text); others (SIMD targets) may be of any type.
VERSION_FIELDS = ("python", "torch", "numpy", "ugvbench")
#: The resolved config's parts, each an object; a complete run's has its environment's.
RESOLVED_PARTS = ("run", "env", "algorithm")


def _structure_problem(m: dict[str, Any]) -> str:
    """Why the structured fields of a manifest are not what this version writes ("" if they
    are): ``versions`` an object of :data:`VERSION_FIELDS` as text, ``run_config`` an object
    with every :class:`RunConfig` field of its type and within
    :data:`~ugvbench.experiment.runner.RUN_LIMITS`, ``resolved`` an object of objects
    (:data:`RESOLVED_PARTS`), ``rows`` counts and ``timing`` an object. Checked where present;
    :data:`COMPLETE_FIELDS` says which a complete run must have."""
    versions = m.get("versions", {})
    if "versions" in m and (
        not isinstance(versions, dict)
        or not all(isinstance(versions.get(k), str) for k in VERSION_FIELDS)
    ):
        return f"its versions {_brief(versions)} are not {list(VERSION_FIELDS)} -> version text"
    if "run_config" in m:
        config = m["run_config"]
        if not isinstance(config, dict):
            return f"its run_config {_brief(config)} is not an object of RunConfig's fields"
        for f in fields(RunConfig):
            kind = typing.get_origin(_RUN_CONFIG_HINTS[f.name]) or _RUN_CONFIG_HINTS[f.name]
            value = config.get(f.name)
            if not isinstance(value, kind) or isinstance(value, bool):
                return f"its run_config.{f.name} {_brief(value)} is not a {kind.__name__}"
            low, high = RUN_LIMITS.get(f.name, (None, None))
            if low is not None and not low <= value <= high:
                return f"its run_config.{f.name} {value!r} does not lie in [{low}, {high}]"
    resolved = m.get("resolved", {})
    if "resolved" in m and (
        not isinstance(resolved, dict)
        or not all(isinstance(resolved.get(k, {}), dict) for k in RESOLVED_PARTS)
        or (m.get("status") == "complete" and "env" not in resolved)
    ):
        return f"its resolved config {_brief(resolved)} is not an object of {list(RESOLVED_PARTS)}"
    rows = m.get("rows", {})
    if not isinstance(rows, dict) or not all(
        isinstance(v, int) and not isinstance(v, bool) for v in rows.values()
    ):
        return "its rows are not a table -> count object"
    for key, kinds in _OTHER_TYPES.items():
        if key in m and (not isinstance(m[key], kinds) or isinstance(m[key], bool)):
            names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
            return f"its {key} {_brief(m[key])} is not a {names}"
    return ""


_RUN_CONFIG_HINTS = typing.get_type_hints(RunConfig)
#: The types of the other fields a manifest may have (checked where present).
_OTHER_TYPES: dict[str, tuple[type, ...]] = {
    "timing": (dict,),
    "variant": (str,),
    "scale": (str,),
    "started": (str,),
    "ended": (str,),
    "host": (str,),
    "schema": (int,),
    "git_commit": (str, type(None)),
    "error": (str, type(None)),
    "lock": (dict, type(None)),
}


def _brief(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else f"{text[:57]}..."


def manifest_problem(m: dict[str, Any]) -> str:
    """Why a manifest is not one this version wrote ("" if it is): a field missing or of
    another type (:func:`_structure_problem`: its versions, run config, resolved config,
    rows, timing), a digest that its content does not give (the manifest was edited), or a
    method or seed that its run config contradicts."""
    need = MANIFEST_FIELDS + (COMPLETE_FIELDS if m.get("status") == "complete" else ())
    lacking = [k for k in need if k not in m]
    if lacking:
        return f"the run manifest lacks {lacking} (not written by this version of ugvbench)"
    for key, kind in _FIELD_TYPES.items():
        if not isinstance(m[key], kind) or isinstance(m[key], bool):
            return f"its {key} {m[key]!r} is not a {kind.__name__}"
    if m.get("digest") != manifest_digest(m):
        return (
            "its content is not what the run wrote (the digest of the manifest does not "
            "match: it was edited after the run)"
        )
    why = _structure_problem(m)
    if why:
        return why
    config = m.get("run_config")
    if isinstance(config, dict):
        for key in ("algorithm", "seed"):
            if key in config and config[key] != m[key]:
                return (
                    f"its {key} {m[key]!r} is not its run config's {config[key]!r} "
                    "(the manifest was edited)"
                )
    if m.get("status") == "complete":
        if not isinstance(m.get("rows"), dict):
            return "its rows are not a table -> count object"
        files = m.get("files")
        if (
            not isinstance(files, dict)
            or set(files) != set(KINDS[:-1])
            or not all(
                isinstance(e, dict)
                and isinstance(e.get("sha256"), str)
                and isinstance(e.get("bytes"), int)
                for e in files.values()
            )
        ):
            return f"its files are not {list(KINDS[:-1])} -> sha256 and bytes"
    return ""


def mislabelled(
    df: pd.DataFrame, runs: Mapping[str, Mapping[str, Any]]
) -> tuple[dict[str, Any], Mapping[str, Any] | None] | None:
    """The first distinct :data:`LABELS` row of ``df`` that is not its run's manifest's (from
    ``runs``, by run id), with that manifest (None if no run has its id); None if every row's
    labels are its manifest's."""
    if df.empty:
        return None
    for row in df[LABELS].drop_duplicates().itertuples(index=False):
        values = dict(zip(LABELS, row, strict=True))
        m = runs.get(str(values["run_id"]))
        if m is None or any(pd.isna(values[k]) or m[k] != values[k] for k in LABELS):
            return values, m
    return None


def _check_labels(path: Path, df: pd.DataFrame, m: dict[str, Any]) -> None:
    """A table's label columns must hold its manifest's experiment, variant, method, seed and
    run id, and only those."""
    bad = mislabelled(df, {m["run_id"]: m})
    if bad is not None:
        column = next(k for k in LABELS if pd.isna(bad[0][k]) or bad[0][k] != m[k])
        raise StoreError(
            f"{path}: its {column} column holds {bad[0][column]!r}, its manifest "
            f"{m['run_id']}.json says {m[column]!r}; the file or the manifest was changed or "
            "moved from another run (delete both and rerun `ugvbench run`)"
        )
