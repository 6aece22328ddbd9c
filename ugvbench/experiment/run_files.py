"""Write one run's tables and weights into a folder, atomically (``ugvbench train --out DIR``),
and the file primitives the results store shares.

Every file is serialised in memory first, then written to a temporary name in the same folder
and renamed into place, so a killed process never leaves a half-written file under a final
name, and a full disk is reported as "no space left on <folder>" (not as a serialiser's
internal error) with what was stored before intact. Renaming replaces a symbolic or hard link
at the final name rather than writing through it, and a folder that is a symbolic link is
refused (:func:`refuse_link`), so a link planted in an output folder never carries a write out
of it. Weights are a plain state dict of tensors, loadable with
``torch.load(path, weights_only=True)``.
"""

from __future__ import annotations

import errno
import hashlib
import io
import json
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

import pandas as pd
import torch

from ugvbench.lockfile import lock_provenance

if TYPE_CHECKING:
    from ugvbench.experiment.runner import RunResult

__all__ = [
    "RUN_FILES",
    "StoreError",
    "WriteError",
    "atomic_write",
    "atomic_write_bytes",
    "check_writable",
    "load_policy",
    "parquet_bytes",
    "policy_bytes",
    "refuse_link",
    "sha256_hex",
    "write_run_dir",
]


class StoreError(RuntimeError):
    """A results folder that cannot be used as it is; the message names the file."""


class WriteError(StoreError):
    """A file that could not be written (no space left, no permission, a read-only folder);
    the message names the folder and what to do."""


def _write_error(err: OSError, path: Path) -> WriteError:
    if err.errno in (errno.ENOSPC, errno.EDQUOT):
        return WriteError(
            f"no space left on {path.parent} (writing {path.name}); free some space and run "
            "again: what was stored before is intact"
        )
    return WriteError(
        f"cannot write {path} ({err.strerror or err}); make the folder writable or choose another"
    )


#: The files a complete run folder holds.
RUN_FILES = (
    "episodes.parquet",
    "updates.parquet",
    "evals.parquet",
    "trajectories.parquet",
    "policy.pt",
    "run.json",
)


def _file_mode() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _file_mode()
#: The tables of a run, in the order they are written.
TABLE_NAMES = ("episodes", "updates", "evals", "trajectories")


def refuse_link(folder: Path) -> None:
    """A folder ugvbench writes into must not be a symbolic link: a link planted where the
    output goes (``results/report`` linked to a folder elsewhere) would carry every file
    written there out of it. A :class:`WriteError` naming the folder and its target."""
    folder = Path(folder)
    if folder.is_symlink():
        try:
            target = f" (to {os.readlink(folder)})"
        except OSError:
            target = ""
        raise WriteError(
            f"{folder}: a symbolic link{target}; ugvbench writes only into a real folder, "
            "never through a link: remove the link, or name the folder it points to "
            "(nothing was written)"
        )


def atomic_write(path: Path, write: Callable[[Path], None]) -> Path:
    """Call ``write(tmp)`` on a temporary file next to ``path``, then rename it to ``path``;
    an OS error (no space, no permission) is a :class:`WriteError` naming the folder.

    The temporary file is new (``mkstemp``), and the rename replaces whatever ``path`` was (a
    symbolic or hard link planted there included) instead of writing through it; a folder
    that is a symbolic link is refused (:func:`refuse_link`)."""
    tmp: str | None = None
    refuse_link(path.parent)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        os.close(fd)
        write(Path(tmp))
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except OSError as err:
        raise _write_error(err, path) from None
    finally:
        if tmp is not None and os.path.lexists(tmp):
            Path(tmp).unlink()
    return path


def sha256_hex(data: bytes) -> str:
    """The sha256 of ``data``, as the manifests record it."""
    return hashlib.sha256(data).hexdigest()


def atomic_write_bytes(path: Path, data: bytes) -> str:
    """Write ``data`` to ``path`` atomically (:func:`atomic_write`); returns its sha256."""

    def write(p: Path) -> None:
        with open(p, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())  # on disk before the manifest that vouches for it

    atomic_write(path, write)
    return sha256_hex(data)


def check_writable(folder: Path) -> None:
    """Make ``folder`` if needed and check that a file can be created there, before any work
    starts; a :class:`WriteError` naming the folder otherwise (a symbolic link included:
    :func:`refuse_link`)."""
    folder = Path(folder)
    refuse_link(folder)
    if folder.exists() and not folder.is_dir():
        raise WriteError(f"{folder}: not a folder; give a folder to write into")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=".ugvbench-write-check.", dir=folder)
        os.close(fd)
        os.unlink(tmp)
    except OSError as err:
        raise WriteError(
            f"{folder}: cannot write here ({err.strerror or err}); make it writable or choose "
            "another folder (nothing was run)"
        ) from None


def parquet_bytes(df: pd.DataFrame) -> bytes:
    """``df`` as a Parquet file's bytes."""
    buf = io.BytesIO()
    df.to_parquet(buf, index=False)
    return buf.getvalue()


def policy_bytes(policy: dict[str, torch.Tensor]) -> bytes:
    """Weights as ``torch.save``'s bytes."""
    buf = io.BytesIO()
    torch.save(policy, buf)
    return buf.getvalue()


def write_run_dir(result: RunResult, out: Path, extra: dict[str, Any] | None = None) -> list[Path]:
    """Write episodes/updates/evals/trajectories as Parquet, the policy weights and ``run.json``.

    ``run.json`` holds the config, the timing and the lock the process ran under
    (:func:`ugvbench.lockfile.lock_provenance`).
    """
    out = Path(out)
    meta = {
        "config": result.config,
        "timing": result.timing,
        "lock": lock_provenance(),
        **(extra or {}),
    }
    text = json.dumps(meta, indent=2, sort_keys=True, default=str)
    files = {f"{t}.parquet": parquet_bytes(getattr(result, t)) for t in TABLE_NAMES}
    files["policy.pt"] = policy_bytes(result.policy)
    files["run.json"] = text.encode()
    paths = []
    for name, data in files.items():
        atomic_write_bytes(out / name, data)
        paths.append(out / name)
    return paths


def load_policy(path: Path | BinaryIO) -> dict[str, torch.Tensor]:
    """Load saved policy weights (a path or a binary file) safely: tensors only, never
    arbitrary objects."""
    return torch.load(path, weights_only=True)
