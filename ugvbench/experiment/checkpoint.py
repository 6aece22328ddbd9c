"""A running run's folder: tables that grow as it trains, and checkpoints it resumes from.

Layout (``train --out DIR`` while it trains; ``<store>/running/<run_id>/`` in a sweep)::

    DIR/live/episodes/part-00000.parquet ...   the rows so far, one part per flush
    DIR/live/updates/...  DIR/live/evals/...     (pd.read_parquet("DIR/live/episodes"))
    DIR/checkpoint-<episodes>.pt               the whole training state at a batch boundary
    DIR/checkpoint.json                        which checkpoint holds, its sha256 and size,
                                               the run config, the code version, the parts

Parts are flushed every :attr:`Checkpointing.flush_s` seconds and at every checkpoint; each is
written to a temporary name and renamed, so a reader sees whole parts only. A checkpoint is
taken every :attr:`Checkpointing.every` episodes, at the first batch boundary after a SIGINT or
SIGTERM (:func:`stop_on_signals`), never at the end: the learner (:meth:`Learner.state_dict`:
networks, targets, optimisers, replay, generators, controller), torch's global generator, the
loop's counters and timing, and the rows so far. It is written under its own name, then
``checkpoint.json`` is renamed over the old one (the commit), then the older checkpoint is
removed; a process killed at any moment leaves the old checkpoint or the new one, whole.

A checkpoint is used only by a run of the same config made by the same ugvbench version and
checkpoint format (:func:`read_checkpoint` names what differs), and only when its file has the
hash ``checkpoint.json`` records. Resumed, a run is bit-identical to the same run uninterrupted
(tables, wall-clock columns aside, and weights): every training episode is seeded by (seed,
episode), and a checkpoint falls between batches, where no environment state carries over.
"""

from __future__ import annotations

import hashlib
import json
import signal
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from ugvbench import __version__
from ugvbench.experiment.run_files import StoreError, atomic_write, atomic_write_bytes, refuse_link

__all__ = [
    "CHECKPOINT_FORMAT",
    "DEFAULT_CHECKPOINT_EVERY",
    "CheckpointError",
    "Checkpointing",
    "Interrupted",
    "LiveTables",
    "StopFlag",
    "clear_run_folder",
    "pack_rows",
    "read_checkpoint",
    "remove_leftovers",
    "stop_on_signals",
    "unpack_rows",
    "write_checkpoint",
]

#: Bump when what a checkpoint holds changes; a checkpoint of another format is not used.
CHECKPOINT_FORMAT = 1
#: Episodes between checkpoints: a minute and a half of a paper-scale MADDPG run, four minutes
#: of RMAPPO's (60,000 episodes in 3 and 11 minutes on one core); at 10,000 MADDPG's five
#: checkpoints of its growing replay (up to 0.9 GB) cost 6% of its run (`bench checkpoint`).
DEFAULT_CHECKPOINT_EVERY = 20_000
#: Seconds between flushes of the growing tables.
DEFAULT_FLUSH_S = 10.0
LIVE_TABLES = ("episodes", "updates", "evals")
MANIFEST = "checkpoint.json"


class CheckpointError(StoreError):
    """A checkpoint that cannot be used for this run; the message says why and what to do."""


class Interrupted(Exception):
    """Training stopped on a signal after a checkpoint; ``episodes`` were done."""

    def __init__(self, episodes: int, folder: Path) -> None:
        super().__init__(f"interrupted after {episodes:,} episodes; checkpoint in {folder}")
        self.episodes = episodes
        self.folder = folder


@dataclass
class StopFlag:
    """Set by a signal handler; the training loop checkpoints and stops at the next batch end."""

    signal: int | None = None

    def __bool__(self) -> bool:
        return self.signal is not None


@contextmanager
def stop_on_signals(flag: StopFlag | None = None) -> Iterator[StopFlag]:
    """While inside, SIGINT and SIGTERM set the returned flag (a second SIGINT a second or
    more later interrupts at once, as Ctrl-C does; one sent twice at once, by a terminal and a
    wrapper such as ``timeout``, counts once); the previous handlers come back on exit. Main
    thread only."""
    flag = StopFlag() if flag is None else flag
    first = [0.0]

    def handle(signum: int, frame: Any) -> None:
        if flag and signum == signal.SIGINT and time.monotonic() - first[0] > 1.0:
            raise KeyboardInterrupt
        if not flag:
            first[0] = time.monotonic()
        flag.signal = signum

    previous = {s: signal.signal(s, handle) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield flag
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


@dataclass
class Checkpointing:
    """Where and how often a run keeps its growing tables and checkpoints."""

    folder: Path
    #: episodes between checkpoints (0: only on a signal)
    every: int = DEFAULT_CHECKPOINT_EVERY
    #: seconds between flushes of the growing tables
    flush_s: float = DEFAULT_FLUSH_S
    #: set by :func:`stop_on_signals`: checkpoint at the next batch end and stop
    stop: StopFlag = field(default_factory=StopFlag)
    #: whether to start from the folder's checkpoint when there is one
    resume: bool = True
    #: a checkpoint that cannot be used (another config or version, a damaged file): "error"
    #: raises its :class:`CheckpointError`; "restart" starts from episode 0 (a sweep's runs)
    on_refused: str = "error"

    def __post_init__(self) -> None:
        self.folder = Path(self.folder)
        if self.every < 0:
            raise ValueError(f"checkpoint_every: must not be negative, got {self.every}")
        if self.on_refused not in ("error", "restart"):
            raise ValueError(f"on_refused: error or restart, got {self.on_refused!r}")


class LiveTables:
    """The growing tables of a run folder: new rows flushed as Parquet parts."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder) / "live"
        self.parts = dict.fromkeys(LIVE_TABLES, 0)
        self.rows = dict.fromkeys(LIVE_TABLES, 0)
        self.last_flush = time.monotonic()

    def part(self, table: str, index: int) -> Path:
        """The path of one part."""
        return self.folder / table / f"part-{index:05d}.parquet"

    def flush(self, tables: dict[str, list[dict[str, Any]]]) -> None:
        """Write each table's rows beyond those flushed as one new part."""
        for name in LIVE_TABLES:
            rows = tables[name]
            if len(rows) > self.rows[name]:
                data = pd.DataFrame(rows[self.rows[name] :])
                atomic_write(self.part(name, self.parts[name]), lambda p, d=data: d.to_parquet(p))
                self.parts[name] += 1
                self.rows[name] = len(rows)
        self.last_flush = time.monotonic()

    def resume(self, parts: dict[str, int], rows: dict[str, int]) -> None:
        """Back to a checkpoint's parts: the parts written after it are removed."""
        self.parts, self.rows = dict(parts), dict(rows)
        for name in LIVE_TABLES:
            folder = self.folder / name
            for p in sorted(folder.glob("part-*.parquet")) if folder.is_dir() else ():
                if int(p.stem.removeprefix("part-")) >= parts[name]:
                    p.unlink()


def pack_rows(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Table rows (dicts of numbers) as columns of tensors, for a checkpoint: pickling tens of
    thousands of dicts costs seconds to save and more to load with ``weights_only``; columns
    cost milliseconds. Each column keeps its rows' presence, and integers stay integers, so
    :func:`unpack_rows` gives back the same dicts (keys in order of first appearance)."""
    keys: dict[str, None] = {}
    for r in rows:
        keys.update(dict.fromkeys(r))
    columns: dict[str, Any] = {}
    n = len(rows)
    for k in keys:
        present = np.fromiter((k in r for r in rows), dtype=bool, count=n)
        values = [r[k] for r in rows if k in r] if not present.all() else [r[k] for r in rows]
        types = set(map(type, values))
        if types == {int}:
            data: Any = torch.from_numpy(np.array(values, dtype=np.int64))
        elif types <= {int, float}:
            data = torch.from_numpy(np.array(values, dtype=np.float64))
            if int in types:  # mixed: keep which were integers
                ints = np.fromiter((type(v) is int for v in values), dtype=bool, count=len(values))
                columns[f"{k}\0int"] = torch.from_numpy(ints)
        else:  # anything else as it is (plain values load with weights_only)
            data = values
        mask = None if present.all() else torch.from_numpy(present)
        columns[k] = {"present": mask, "values": data}
    return {"n": len(rows), "keys": list(keys), "columns": columns}


def unpack_rows(packed: dict[str, Any]) -> list[dict[str, Any]]:
    """The rows :func:`pack_rows` packed."""
    rows: list[dict[str, Any]] = [{} for _ in range(packed["n"])]
    for k in packed["keys"]:
        col = packed["columns"][k]
        values = col["values"]
        values = values.tolist() if isinstance(values, torch.Tensor) else list(values)
        ints = packed["columns"].get(f"{k}\0int")
        if ints is not None:
            values = [int(v) if i else v for v, i in zip(values, ints.tolist(), strict=True)]
        if col["present"] is None:
            for row, v in zip(rows, values, strict=True):
                row[k] = v
            continue
        at = iter(values)
        for row, here in zip(rows, col["present"].tolist(), strict=True):
            if here:
                row[k] = next(at)
    return rows


class _Hashing:
    """A file that hashes what is written through it (``torch.save`` writes sequentially)."""

    def __init__(self, f: Any, digest: Any) -> None:
        self.f, self.digest = f, digest

    def write(self, data: bytes) -> int:
        self.digest.update(data)
        return self.f.write(data)

    def flush(self) -> None:
        self.f.flush()


def _sha256_file(path: Path) -> str:
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()


def write_checkpoint(
    folder: Path, config: dict[str, Any], episodes: int, state: dict[str, Any], live: LiveTables
) -> Path:
    """Write ``state`` as the folder's checkpoint after ``episodes`` (see the module
    docstring for the order of the writes); returns the checkpoint's path."""
    folder = Path(folder)
    name = f"checkpoint-{episodes:09d}.pt"
    digest = hashlib.sha256()

    def save(p: Path) -> None:
        with open(p, "wb") as f:
            torch.save(state, _Hashing(f, digest))  # hashed as written: no second read

    path = atomic_write(folder / name, save)
    meta = {
        "format": CHECKPOINT_FORMAT,
        "ugvbench": __version__,
        "config": config,
        "episodes": episodes,
        "file": name,
        "sha256": digest.hexdigest(),
        "size": path.stat().st_size,
        "parts": live.parts,
        "rows": live.rows,
    }
    atomic_write_bytes(folder / MANIFEST, json.dumps(meta, indent=2, sort_keys=True).encode())
    for old in folder.glob("checkpoint-*.pt"):
        if old.name != name:
            old.unlink(missing_ok=True)
    return path


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The folder's ``checkpoint.json``, or None when there is none; a
    :class:`CheckpointError` when it cannot be read."""
    path = Path(folder) / MANIFEST
    refuse_link(Path(folder))
    if not path.exists():
        return None
    try:
        meta = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise CheckpointError(f"{path}: unreadable ({err}); remove it to start afresh") from None
    shape = {"file": str, "config": dict, "episodes": int, "parts": dict, "rows": dict}
    if not isinstance(meta, dict) or not all(isinstance(meta.get(k), t) for k, t in shape.items()):
        raise CheckpointError(f"{path}: not a checkpoint record; remove it to start afresh")
    return meta


def read_checkpoint(folder: Path, config: dict[str, Any]) -> tuple[dict[str, Any], dict] | None:
    """The state and record of the folder's checkpoint for a run of ``config``, or None when
    there is none. A :class:`CheckpointError` naming what differs when it belongs to another
    config, version or format, or when its file is not the one its record vouches for."""
    meta = read_manifest(folder)
    if meta is None:
        return None
    where = Path(folder) / MANIFEST
    if meta.get("format") != CHECKPOINT_FORMAT or meta.get("ugvbench") != __version__:
        raise CheckpointError(
            f"{where}: made by ugvbench {meta.get('ugvbench')} (checkpoint format "
            f"{meta.get('format')}); this is {__version__} (format {CHECKPOINT_FORMAT}): it "
            "cannot be resumed here; remove the folder's checkpoint to start afresh"
        )
    if meta.get("config") != config:
        theirs = meta.get("config") or {}
        diff = [
            f"{k} {theirs.get(k)!r} (this run's {config.get(k)!r})"
            for k in sorted(set(config) | set(theirs))
            if theirs.get(k) != config.get(k)
        ]
        raise CheckpointError(
            f"{where}: a checkpoint of another run: {'; '.join(diff)}; resume it with its own "
            "config, or remove it to start afresh"
        )
    path = Path(folder) / Path(meta["file"]).name
    if not path.is_file() or path.stat().st_size != meta.get("size"):
        raise CheckpointError(f"{path}: missing or not of its recorded size; it cannot be used")
    if _sha256_file(path) != meta.get("sha256"):
        raise CheckpointError(f"{path}: its content is not what was written (sha256 differs)")
    try:
        state = torch.load(path, weights_only=True)
    except Exception as err:  # a torch error of any kind: the file is not a checkpoint
        raise CheckpointError(f"{path}: cannot be loaded ({type(err).__name__})") from None
    return state, meta


def clear_run_folder(folder: Path) -> None:
    """Remove a run folder's checkpoints, growing tables and leftovers (a run that is done, or
    one that starts again from episode 0); the folder itself when it is left empty."""
    folder = Path(folder)
    if not folder.is_dir() or folder.is_symlink():
        return
    remove_leftovers(folder)
    for p in [*folder.glob("checkpoint-*.pt"), folder / MANIFEST]:
        p.unlink(missing_ok=True)
    live = folder / "live"
    for name in LIVE_TABLES:
        for p in (live / name).glob("*") if (live / name).is_dir() else ():
            p.unlink()
        with suppress(OSError):
            (live / name).rmdir()
    with suppress(OSError):
        live.rmdir()
    with suppress(OSError):
        folder.rmdir()


def remove_leftovers(folder: Path) -> None:
    """Temporary files of a writer killed mid-write (never read)."""
    for p in Path(folder).glob(".checkpoint*.tmp"):
        p.unlink(missing_ok=True)
    live = Path(folder) / "live"
    for p in live.glob("*/.part-*.tmp") if live.is_dir() else ():
        p.unlink(missing_ok=True)
