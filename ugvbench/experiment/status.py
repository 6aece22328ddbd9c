"""What a results folder holds: ``ugvbench status``'s numbers, computed without the CLI.

:func:`store_status` reads a store's folder (one sub-folder per experiment): per experiment
and method, how many runs are complete, failed and not valid (each file checked against the
content hash its manifest records, unless ``verify`` is off), when the last one ended, and
notes on what it skipped and why (a folder that is not a store, a bundle inside it, an
unreadable manifest, a damaged run, a run training or interrupted with its checkpoint).
:func:`ugvbench.evidence.bundle.bundle_status` reads a bundle's. The command line only
renders them (:mod:`ugvbench.cli.runs`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ugvbench.experiment.checkpoint import CheckpointError, read_manifest
from ugvbench.experiment.spec import valid_name
from ugvbench.experiment.store import ExperimentStore, StoreError, is_bundle

__all__ = ["StatusRow", "StoreStatus", "last_ended", "running_notes", "store_status"]

#: The states of a stored run that `ugvbench run` makes again.
NOT_VALID = ("partial", "changed")


@dataclass(frozen=True)
class StatusRow:
    """One experiment's runs of one method in a store."""

    experiment: str
    algorithm: str
    complete: int
    failed: int
    not_valid: int
    #: the latest ``ended`` time of its runs (UTC, to the second), "" if none recorded
    last_ended: str


@dataclass
class StoreStatus:
    """What a store's folder holds (:func:`store_status`)."""

    rows: list[StatusRow] = field(default_factory=list)
    #: what was skipped and why, runs that are not valid, runs training or interrupted
    notes: list[str] = field(default_factory=list)

    @property
    def not_valid(self) -> int:
        """How many stored runs are damaged or changed (``ugvbench run`` makes them again)."""
        return sum(r.not_valid for r in self.rows)


def last_ended(manifests: list[dict[str, Any]]) -> str:
    return max((str(m.get("ended", "")) for m in manifests), default="")[:19]


def running_notes(store: ExperimentStore) -> list[str]:
    """The runs training in a store's folder now, or interrupted there: their checkpoints."""
    notes = []
    for run_id in store.running_ids():
        try:
            meta = read_manifest(store.running_dir(run_id))
        except CheckpointError as err:
            notes.append(f"{store.experiment}: running or interrupted, {err}")
            continue
        if meta is None:
            notes.append(f"{store.experiment}: {run_id} is training (no checkpoint yet)")
            continue
        c = meta["config"]
        notes.append(
            f"{store.experiment}: {c.get('algorithm')} seed {c.get('seed')} ({run_id}) is "
            f"training or was interrupted: checkpoint at episode {meta['episodes']:,} of "
            f"{c.get('episodes', 0):,}; `ugvbench run` resumes it there"
        )
    return notes


def _experiment_status(results: Path, exp_dir: Path, verify: bool, out: StoreStatus) -> None:
    store = ExperimentStore(results, exp_dir.name)
    try:
        store.check_schema()
        manifests = store.manifests()
    except (StoreError, OSError) as err:
        out.notes.append(f"skipped {exp_dir}: {err}")
        return
    out.notes += [f"skipped {p}: {why}" for p, why in store.skipped.items()]
    out.notes += running_notes(store)
    by_algo: dict[str, list[dict[str, Any]]] = {}
    for m in manifests:
        by_algo.setdefault(str(m["algorithm"]), []).append(m)
    for algo, ms in sorted(by_algo.items()):
        states = [store.check(m["run_id"], verify) for m in ms]
        invalid = [s for s in states if s.status in NOT_VALID]
        out.notes += [f"{exp_dir.name}: {s.status}: {s.reason}" for s in invalid]
        out.rows.append(
            StatusRow(
                exp_dir.name,
                algo,
                sum(s.status == "complete" for s in states),
                sum(s.status == "failed" for s in states),
                len(invalid),
                last_ended(ms),
            )
        )


def store_status(results: Path, verify: bool = True) -> StoreStatus:
    """Every experiment folder of the store at ``results`` (an existing folder), in name
    order; raises OSError if the folder cannot be listed."""
    out = StoreStatus()
    for exp_dir in sorted(p for p in Path(results).iterdir() if p.is_dir()):
        if (exp_dir / "report.md").exists() and not (exp_dir / "store.json").exists():
            continue  # `ugvbench report`'s own folder
        if is_bundle(exp_dir):
            out.notes.append(f"{exp_dir}: a results bundle (`ugvbench status --results {exp_dir}`)")
        elif not valid_name(exp_dir.name) or not (exp_dir / "store.json").is_file():
            out.notes.append(f"skipped {exp_dir}: not a results folder of ugvbench (no store.json)")
        else:
            _experiment_status(Path(results), exp_dir, verify, out)
    return out
