"""``ugvbench verify``: check a bundle against runs made again, so a reader can test its honesty.

A run is a pure function of its config and seed, and its id is a content hash of the config:
rerunning a cell of the bundle (``ugvbench run main-comparison --scale paper -a maddpg --seeds 1
--results CHECK``) stores a run of the same id. :func:`verify_bundle` finds the bundle's runs
in that store and compares, per run:

- the store's run itself first: every file its manifest lists must be there with the sha256
  the manifest records (a file flipped, rewritten or deleted after the run is a failure, and
  nothing else of that run is compared); the bundle's files are checked against
  ``bundle.json`` as it is read;
- the config: the run config and the resolved config (hyperparameters, environment) of the two
  manifests must be equal;
- every table, always: the new run's rows at the bundle's resolution (the training tables in
  windows) against the bundle's rows of that run, every column but the wall-clock ones,
  exactly, so that a bundle whose values were rewritten (its hashes recomputed) does not
  verify; the updates, evaluations and final-evaluation paths also by the sha256 of the new
  files against those the bundle's manifest recorded of the original run's, full resolution;
- the weights by their sha256: the new run's file against the one the bundle's manifest
  recorded, and against the bundle's copy of the weights where it holds one (a bundle
  exported before bundles kept weights holds none).

What could not be checked (the wall clocks, the weights beyond their hash, the training tables
beyond the windows and the hash) and what made the bundle (ugvbench version, commit, lock) are
listed in the notes.

A bundle's first runs were reduced to windows in a table with other runs, where pandas summed
a column by compensated summation if another run's column held a NaN
(:mod:`ugvbench.evidence.windows`): an episodes column that differs is also compared with the
compensated means of the new run's rows, exactly, and the check says which columns equal so.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ugvbench.evidence.bundle import (
    bundle_columns,
    read_bundle,
    read_bundle_experiment,
    read_bundle_policy,
)
from ugvbench.evidence.windows import WINDOWED, compensated_window_means
from ugvbench.experiment.run_files import StoreError
from ugvbench.experiment.runner import WALL_COLUMNS
from ugvbench.experiment.store import TABLES, ExperimentStore, with_reward_version

__all__ = [
    "HASHED",
    "RunCheck",
    "TableCheck",
    "Verification",
    "compare_rows",
    "differences",
    "provenance_notes",
    "verify_bundle",
    "version_gaps",
]

#: What is compared by content hash (full resolution), what only at the bundle's resolution.
HASHED = ("updates", "evals", "trajectories", "policies")


@dataclass(frozen=True)
class TableCheck:
    """One file of one run: equal or not, and how it was compared or where it differs."""

    table: str
    equal: bool
    detail: str


@dataclass(frozen=True)
class RunCheck:
    """One run of the bundle, made again."""

    experiment: str
    scenario: str
    algorithm: str
    seed: int
    run_id: str
    checks: list[TableCheck]

    @property
    def equal(self) -> bool:
        """Whether everything compared is equal."""
        return all(c.equal for c in self.checks)


@dataclass
class Verification:
    """The runs compared, and what could not be."""

    runs: list[RunCheck] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    @property
    def equal(self) -> bool:
        """Whether at least one run was compared and every one is equal."""
        return bool(self.runs) and all(r.equal for r in self.runs)


def _same(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    return (x == y) | (np.isnan(x) & np.isnan(y))


def compare_rows(
    table: str,
    new: pd.DataFrame,
    old: pd.DataFrame,
    raw: pd.DataFrame | None = None,
    aside: Sequence[str] = (),
) -> TableCheck:
    """``new`` against ``old`` (rows of one run at the bundle's resolution), wall clocks and
    the columns ``aside`` aside, NaN equal to NaN; a float column that differs is compared
    again as the compensated means of the run's ``raw`` episodes, given for the episodes table
    only (module doc)."""
    columns = [c for c in bundle_columns(table) if c not in (*WALL_COLUMNS, *aside)]
    new = new[columns].reset_index(drop=True)
    old = old[columns].reset_index(drop=True)
    if new.shape != old.shape:
        return TableCheck(table, False, f"{len(new)} rows, the bundle has {len(old)}")
    differing, compensated = [], []
    for c in columns:
        a, b = new[c], old[c]
        if a.dtype.kind == "f" or b.dtype.kind == "f":
            x, y = a.to_numpy(np.float64), b.to_numpy(np.float64)
            same = _same(x, y)
            legacy = raw is not None and c in raw and not same.all()
            if legacy and _same(compensated_window_means(raw, c), y).all():
                compensated.append(c)
                continue
            if not same.all():
                gap = np.nanmax(np.abs(x - y)) if np.isfinite(x - y).any() else np.inf
                differing.append(f"{c} ({int((~same).sum())} rows, max |diff| {gap:.3g})")
        elif not a.astype(object).equals(b.astype(object)):
            differing.append(f"{c} ({int((a.astype(object) != b.astype(object)).sum())} rows)")
    if differing:
        return TableCheck(table, False, "differs: " + "; ".join(differing))
    clocks = [c for c in WALL_COLUMNS if c in bundle_columns(table)]
    aside = f", {', '.join(clocks)} aside" if clocks else ""
    sums = (
        f"; {', '.join(compensated)} equal as compensated sums, as the bundle's table was reduced"
        if compensated
        else ""
    )
    return TableCheck(
        table, True, f"equal at the bundle's resolution ({len(new)} rows{aside}){sums}"
    )


def differences(mine: dict, theirs: dict) -> list[str]:
    """What differs between two complete manifests of one run id: ``config`` (the run config
    or the resolved config) and each of :data:`HASHED` whose file's sha256 differs. Empty: the
    same run, all but its wall clocks."""
    mine, theirs = with_reward_version(mine), with_reward_version(theirs)
    same_config = (
        mine["run_config"] == theirs["run_config"] and mine["resolved"] == theirs["resolved"]
    )
    files = [k for k in HASHED if mine["files"][k]["sha256"] != theirs["files"][k]["sha256"]]
    return ([] if same_config else ["config"]) + files


def version_gaps(mine: dict, theirs: dict) -> list[str]:
    """The manifests' ``versions`` (python, torch, numpy, its SIMD targets, ugvbench) that
    differ, each as "NAME MINE, the bundle's THEIRS": where a run that differs may come from."""
    a, b = mine.get("versions") or {}, theirs.get("versions") or {}
    return [
        f"{k} {a.get(k, 'not recorded')}, the bundle's {b.get(k, 'not recorded')}"
        for k in sorted(set(a) | set(b))
        if a.get(k) != b.get(k)
    ]


def _store_check(store: ExperimentStore, run_id: str) -> TableCheck:
    """The store's run against its own manifest: every file there, each of the sha256 it
    records (a run damaged after it was made is not evidence of anything)."""
    state = store.check(run_id, verify=True)
    if state.status != "complete":
        return TableCheck(
            "store",
            False,
            f"the store's run is {state.status}: {state.reason}; nothing of it was compared "
            "(rerun it: `ugvbench run` redoes a run whose files changed)",
        )
    return TableCheck("store", True, "every file of the run is there, of its manifest's sha256")


def _check_run(
    store: ExperimentStore,
    mine: dict,
    theirs: dict,
    bundled: dict[str, pd.DataFrame],
    held: bool = False,
) -> list[TableCheck]:
    """The checks of one run: its store files against its manifest first, then its config,
    then every table's rows (at the bundle's resolution) against the bundle's rows, and each
    full-resolution file's sha256 against the one the bundle's manifest recorded."""
    run_id = mine["run_id"]
    intact = _store_check(store, run_id)
    if not intact.equal:
        return [intact]
    differ = differences(mine, theirs)
    same_config = "config" not in differ
    config = "equal" if same_config else "differ from the bundle's manifest"
    checks = [intact, TableCheck("config", same_config, f"run config and resolved config {config}")]
    # hashed by _store_check just now: read checking sizes, rows and labels, not hashing again
    raw = {t: store.read(t, strict=True, run_ids={run_id}, verify=False) for t in TABLES}
    new = raw | {t: WINDOWED[t](raw[t]) for t in TABLES if t in WINDOWED}  # bundle resolution
    for kind in TABLES:
        theirs_rows = bundled[kind][bundled[kind]["run_id"] == run_id]
        rows = compare_rows(kind, new[kind], theirs_rows, raw[kind] if kind == "episodes" else None)
        if kind not in HASHED:  # the episodes: their wall clocks differ, so no file hash
            checks.append(rows)
            continue
        digest = mine["files"][kind]["sha256"][:12]
        same_file = kind not in differ
        head = (
            f"identical to the original run's file (sha256 {digest})"
            if same_file
            else "sha256 differs from the original's"
        )
        checks.append(TableCheck(kind, same_file and rows.equal, f"{head}; {rows.detail}"))
    # the bundle's copy was hashed as read (read_bundle_policy) and is of the sha256 the
    # bundle's manifest records: it equals the new run's exactly when the manifests agree
    digest, same = mine["files"]["policies"]["sha256"], "policies" not in differ
    detail = (
        "identical to the original run's weights"
        if same
        else "the weights' sha256 differs from the original's"
    )
    copy = (
        f"the bundle's copy {'is identical' if same else 'differs'}"
        if held
        else ("the bundle holds no copy of them (exported before bundles kept weights)")
    )
    checks.append(TableCheck("policies", same, f"{detail} (sha256 {digest[:12]}); {copy}"))
    return checks


def provenance_notes(meta: dict, manifests: Sequence[dict]) -> list[str]:
    """What the bundle says made it (ugvbench version, commit, lock), and what this check
    cannot see: the episodes' wall clocks, weights beyond their hash."""
    lock = meta.get("lock") if isinstance(meta.get("lock"), dict) else None
    made = (
        f"the bundle was written by ugvbench {meta.get('ugvbench')} at commit "
        f"{str(meta.get('git_commit'))[:12]}, "
        + (
            f"lock sha256 {str(lock.get('sha256'))[:12]}"
            if lock
            else "its lock not recorded (exported before bundles recorded it)"
        )
    )
    locks = sorted(
        {str((m.get("lock") or {}).get("sha256"))[:12] for m in manifests if m.get("lock")}
    )
    if locks:
        made += f"; the runs compared were made under lock(s) {', '.join(locks)}"
    return [
        made,
        "not checked: the episodes' wall-clock columns (a clock differs on every run); the "
        "weights beyond their sha256; the training tables at full resolution beyond their "
        "sha256 (the bundle holds them in windows)",
    ]


def verify_bundle(
    bundle: Path, results: Path, experiments: Sequence[str] | None = None
) -> Verification:
    """Compare the runs of the store at ``results`` that the bundle at ``bundle`` also holds
    (of ``experiments``, default all of the bundle's) with the bundle's records of them."""
    meta = read_bundle(bundle)
    names = list(experiments) if experiments else sorted(meta["experiments"])
    out = Verification()
    compared: list[dict] = []
    for name in names:
        part = read_bundle_experiment(bundle, name)
        if part is None:
            raise StoreError(
                f"{name}: not an experiment of the bundle {bundle} (it holds "
                f"{sorted(meta['experiments'])})"
            )
        store = ExperimentStore(results, name)
        if not store.dir.is_dir():
            out.notes.append(f"{name}: no runs in {results}")
            continue
        store.check_schema()
        theirs = {m["run_id"]: m for m in part.runs}
        mine = [m for m in store.manifests(strict=True) if m.get("status") == "complete"]
        for m in mine:
            if m["run_id"] not in theirs:
                out.notes.append(
                    f"{name}: run {m['run_id']} ({m['algorithm']} seed {m['seed']}, "
                    f"{m['scale']} scale) is not a run of the bundle (another config or seed)"
                )
                continue
            held = read_bundle_policy(bundle, part, m["run_id"]) is not None  # hashed as read
            checks = _check_run(store, m, theirs[m["run_id"]], part.tables, held)
            compared.append(m)
            labels = (m["scenario"], m["algorithm"], int(m["seed"]), m["run_id"])
            out.runs.append(RunCheck(name, *labels, checks))
            gaps = version_gaps(m, theirs[m["run_id"]])
            if gaps and not out.runs[-1].equal:
                out.notes.append(f"{m['run_id']} differs; it was made with {'; '.join(gaps)}")
        done = {r.run_id for r in out.runs if r.experiment == name}
        if len(theirs) > len(done):
            out.notes.append(
                f"{name}: {len(theirs) - len(done)} of the bundle's {len(theirs)} runs not rerun"
            )
    if out.runs:
        out.notes.extend(provenance_notes(meta, compared))
    return out
