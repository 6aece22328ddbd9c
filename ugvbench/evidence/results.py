"""Stored results, loaded for the report: the tables of complete runs and what they came from.

The report reads the Parquet store only (it never trains, nor loads a learner): for each
experiment the complete runs of one scale, their four tables, their manifests (versions,
hosts, seeds) and what the experiment's spec expected but the folder lacks. The training
tables are read at the report's resolution (:mod:`ugvbench.evidence.windows`: about 500 windows
per run), and a bundle (:mod:`ugvbench.evidence.bundle`, what ``ugvbench export`` writes of a
store) reads as the store it was exported from. A folder of another
schema, an unreadable manifest or table of a complete run, or a table of foreign columns is a
:class:`~ugvbench.experiment.store.StoreError` that names the file.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pandas as pd

from ugvbench.algos import registry
from ugvbench.env import CommNavConfig
from ugvbench.evidence.bundle import (
    BundleExperiment,
    is_bundle,
    read_bundle,
    read_bundle_experiment,
)
from ugvbench.evidence.windows import WINDOWED
from ugvbench.experiment.identity import spec_mismatch
from ugvbench.experiment.spec import (
    SCALES,
    ExperimentSpec,
    SpecError,
    experiment_names,
    load_spec,
    valid_name,
)
from ugvbench.experiment.store import TABLES, ExperimentStore, StoreError, reward_version
from ugvbench.fields import as_tuples

__all__ = [
    "ExperimentResults",
    "Results",
    "check_results_root",
    "load_results",
    "merged",
    "resolve_experiments",
    "trains",
]


def trains(method: str) -> bool:
    """Whether ``method`` learns (False for the reference policies; True for a name the
    registry does not know, which the report treats as a method)."""
    entry = registry.ALGORITHMS.get(method)
    return entry is None or entry.learner.trains


#: Scales from the largest down: without ``--scale`` the report takes the largest one stored.
_BY_SIZE = ("paper", "small", "smoke")
assert set(_BY_SIZE) == set(SCALES)


@dataclass
class ExperimentResults:
    """The complete runs of one experiment at one scale."""

    name: str
    scale: str | None
    tables: dict[str, pd.DataFrame]
    manifests: list[dict[str, Any]]
    expected_methods: list[str]
    expected_variants: list[str]
    failed: list[dict[str, Any]] = field(default_factory=list)
    other_scales: dict[str, int] = field(default_factory=dict)
    expected_seeds: int | None = None
    superseded: list[dict[str, Any]] = field(default_factory=list)
    #: each variant's environment overrides, as its spec gives them
    variant_envs: dict[str, dict[str, Any]] = field(default_factory=dict)
    #: complete runs of the folder that another spec of this name made (manifest, why): not
    #: used (:func:`~ugvbench.experiment.identity.spec_mismatch`)
    foreign: list[tuple[dict[str, Any], str]] = field(default_factory=list)

    @property
    def available(self) -> bool:
        """Whether any complete run is stored."""
        return bool(self.manifests)

    @property
    def episodes(self) -> pd.DataFrame:
        """One row per training episode."""
        return self.tables["episodes"]

    @property
    def updates(self) -> pd.DataFrame:
        """One row per gradient step and agent."""
        return self.tables["updates"]

    @property
    def evals(self) -> pd.DataFrame:
        """One row per evaluation episode."""
        return self.tables["evals"]

    @property
    def trajectories(self) -> pd.DataFrame:
        """Paths of the final evaluation's first episodes."""
        return self.tables["trajectories"]

    def seeds(self) -> dict[tuple[str, str], int]:
        """Complete runs per (variant, method)."""
        out: dict[tuple[str, str], int] = {}
        for m in self.manifests:
            key = (m["scenario"], m["algorithm"])
            out[key] = out.get(key, 0) + 1
        return out

    def methods(self, variant: str | None = None) -> list[str]:
        """Methods with a complete run, in the spec's order (then any others)."""
        have = {a for (v, a) in self.seeds() if variant is None or v == variant}
        ordered = [a for a in self.expected_methods if a in have]
        return ordered + sorted(have - set(ordered))

    def learners(self, variant: str | None = None) -> list[str]:
        """:meth:`methods` that train (the compared methods)."""
        return [m for m in self.methods(variant) if trains(m)]

    def references(self, variant: str | None = None) -> list[str]:
        """:meth:`methods` that never train: the reference policies (zero, random, scripted)."""
        return [m for m in self.methods(variant) if not trains(m)]

    def missing(self) -> list[str]:
        """What the spec names but the folder lacks, one sentence each."""
        refused = [
            f"{self.name} ({m['scenario']}): run {m['run_id']} ({m['algorithm']} seed "
            f"{m['seed']}, {m.get('scale')} scale) is not a run of this spec: {why}; not used"
            for m, why in self.foreign
        ]
        if not self.available:
            where = f" at scale {self.scale}" if self.scale else ""
            return [f"{self.name}: no complete run stored{where}", *refused]
        have = self.seeds()
        out = refused
        for v in self.expected_variants:
            lacking = [a for a in self.expected_methods if (v, a) not in have]
            if lacking:
                out.append(f"{self.name} ({v}): no complete run of {', '.join(lacking)}")
            if self.expected_seeds:
                short = [
                    f"{a} ({have[v, a]})"
                    for a in self.expected_methods
                    if 0 < have.get((v, a), 0) < self.expected_seeds
                ]
                if short:
                    out.append(
                        f"{self.name} ({v}): fewer seeds than the {self.scale} scale's "
                        f"{self.expected_seeds}: {', '.join(short)}"
                    )
        budgets = sorted({int(m["run_config"]["episodes"]) for m in self.manifests})
        if len(budgets) > 1:
            out.append(
                f"{self.name}: runs of different budgets at the {self.scale} scale "
                f"({', '.join(map(str, budgets))} episodes); curves are cut to the shortest"
            )
        for m in self.superseded:
            out.append(
                f"{self.name} ({m['scenario']}): {m['algorithm']} seed {m['seed']} has several "
                f"complete runs; run {m['run_id']} is not used (another of a larger budget, or "
                "later, is)"
            )
        for m in self.failed:
            out.append(
                f"{self.name} ({m['scenario']}): {m['algorithm']} seed {m['seed']} failed "
                f"(run {m['run_id']}; see its manifest)"
            )
        return out

    def env_config(self, run_id: str) -> CommNavConfig:
        """The resolved environment config a run was trained on (from its manifest)."""
        for m in self.manifests:
            if m["run_id"] == run_id:
                env = {k: as_tuples(v) for k, v in m["resolved"]["env"].items()}
                env.setdefault("reward_version", reward_version(m))  # 1: made before versions
                return CommNavConfig(**env)
        raise KeyError(f"run {run_id} is not a complete run of {self.name}")

    def budget(self) -> int:
        """Training episodes per run (the largest among the stored runs)."""
        return max((int(m["run_config"]["episodes"]) for m in self.manifests), default=0)

    def select(
        self,
        methods: Sequence[str] | None = None,
        variants: Sequence[str] | None = None,
        seeds: int | None = None,
    ) -> ExperimentResults:
        """The runs of ``methods`` (all by default) in ``variants`` (all by default) of seeds
        below ``seeds`` (all by default), as an experiment that names only those: what a study
        of some of its methods, with as many seeds as its own runs, compares."""
        keep = [
            m
            for m in self.manifests
            if (methods is None or m["algorithm"] in methods)
            and (variants is None or m["scenario"] in variants)
            and (seeds is None or int(m["seed"]) < seeds)
        ]
        ids = {m["run_id"] for m in keep}
        return replace(
            self,
            tables={t: df[df["run_id"].isin(ids)] for t, df in self.tables.items()},
            manifests=keep,
            expected_methods=[m for m in self.expected_methods if methods is None or m in methods],
            expected_variants=[
                v for v in self.expected_variants if variants is None or v in variants
            ],
            failed=[],
            superseded=[],
            expected_seeds=seeds if seeds is not None else self.expected_seeds,
        )

    def mismatch(self, study: ExperimentResults) -> str | None:
        """Why this experiment's runs cannot stand in a ``study``'s comparison (another scale
        or budget), or None when they can."""
        if self.scale == study.scale and self.budget() == study.budget():
            return None
        return (
            f"stored at the {self.scale} scale with {self.budget()} episodes, the study at the "
            f"{study.scale} with {study.budget()}"
        )

    def seed_count(self) -> int:
        """The most seeds stored of any (variant, method): what a study borrowing another
        experiment's runs takes of them (its first seeds)."""
        return max(self.seeds().values(), default=0)


def merged(
    name: str, parts: dict[str, ExperimentResults], absent: Sequence[str] = ()
) -> ExperimentResults:
    """Several experiments' runs as one experiment ``name`` whose variants are the keys of
    ``parts`` (each part's runs relabelled to its key), for a claim or figure across them
    (e.g. the number of UGVs over the paper's scenarios and ugv-scaling's); ``absent`` names
    the variants expected but without runs. The parts must be of one scale and budget, which
    the caller checks."""
    tables: dict[str, list[pd.DataFrame]] = {t: [] for t in TABLES}
    manifests: list[dict[str, Any]] = []
    methods: list[str] = []
    for label, res in parts.items():
        for t in TABLES:
            df = res.tables[t]
            if df.empty:  # an empty frame's object columns would untype the others
                continue
            labels = {"experiment": name, "scenario": label}
            tables[t].append(df.assign(**labels).astype({k: df[k].dtype for k in labels}))
        manifests += [{**m, "experiment": name, "scenario": label} for m in res.manifests]
        methods += [m for m in res.expected_methods if m not in methods]
    scales = {res.scale for res in parts.values()}
    return ExperimentResults(
        name=name,
        scale=scales.pop() if len(scales) == 1 else None,
        tables={
            t: pd.concat(dfs, ignore_index=True) if dfs else _empty()[t]
            for t, dfs in tables.items()
        },
        manifests=manifests,
        expected_methods=methods,
        expected_variants=[*parts, *absent],
    )


@dataclass
class Results:
    """Every requested experiment's results (absent ones included, as empty)."""

    root: Path
    experiments: dict[str, ExperimentResults]

    def get(self, name: str) -> ExperimentResults | None:
        """The experiment's results, or None if none of its runs is stored."""
        r = self.experiments.get(name)
        return r if r is not None and r.available else None

    def missing(self) -> list[str]:
        """Every missing experiment, method and failed run, one sentence each."""
        return [line for r in self.experiments.values() for line in r.missing()]


def _expected(name: str, root: Path | None = None) -> ExperimentSpec | None:
    """The spec of experiment ``name``: the one a bundle at ``root`` carries in its
    ``experiments/`` folder (the specs it was made from: results/paper-v1), else the project's."""
    own = Path(root) / "experiments" / f"{name}.toml" if root is not None else None
    try:
        if own is not None and valid_name(name) and is_bundle(Path(root)) and own.is_file():
            return load_spec(str(own))
        return load_spec(name)
    except SpecError:
        return None  # a stored experiment without a spec file here: expect what is stored


def one_per_seed(
    manifests: list[dict[str, Any]],
) -> tuple[list[dict[str, Any]], list[dict[str, Any]]]:
    """One run per (variant, method, seed): the largest budget, then the latest; and the rest.

    Runs of one seed differ when made with other ``--episodes`` or another ugvbench version;
    counting them as more seeds would overstate the evidence."""
    best: dict[tuple[str, str, int], dict[str, Any]] = {}
    rest = []
    order = sorted(
        manifests,
        key=lambda m: (int(m["run_config"]["episodes"]), str(m["ended"])),
        reverse=True,
    )
    for m in order:
        key = (m["scenario"], m["algorithm"], int(m["seed"]))
        if key in best:
            rest.append(m)
        else:
            best[key] = m
    return list(best.values()), rest


def _empty() -> dict[str, pd.DataFrame]:
    return {t: pd.DataFrame(columns=cols) for t, cols in TABLES.items()}


def windowed(tables: dict[str, pd.DataFrame]) -> dict[str, pd.DataFrame]:
    """A store's tables at the report's resolution: episodes and updates in windows."""
    return {**tables, **{t: reduce(tables[t]) for t, reduce in WINDOWED.items()}}


def load_experiment(
    root: Path,
    name: str,
    scale: str | None = None,
    verify: bool = True,
    spec: ExperimentSpec | None = None,
) -> ExperimentResults:
    """One experiment's complete runs at ``scale`` (by default the largest scale stored);
    ``verify``: hash each table against its manifest (a bundle's files are always hashed);
    ``spec``: the experiment's spec (default: the one of its name, :func:`_expected`)."""
    spec = spec if spec is not None else _expected(name, root)
    methods = list(spec.algorithms) if spec else []
    variants = [v.name for v in spec.variants] if spec else []
    envs = {v.name: dict(v.env) for v in spec.variants} if spec else {}
    refuse = (lambda m: spec_mismatch(spec, m)) if spec else (lambda m: "")
    loaded, foreign = (
        _from_bundle(root, name, scale, refuse)
        if is_bundle(root)
        else _from_store(root, name, scale, verify, refuse)
    )
    if loaded is None and spec is None:
        raise SpecError(
            f"{name}: no such experiment (no spec in experiments/, no folder {Path(root) / name}); "
            f"choose from {experiment_names()}"
        )
    if loaded is None:
        return ExperimentResults(
            name, scale, _empty(), [], methods, variants, variant_envs=envs, foreign=foreign
        )
    if not variants:  # no spec: expect what is stored
        variants = sorted({m["scenario"] for m in loaded.runs})
        methods = sorted({m["algorithm"] for m in loaded.runs})
    chosen = loaded.scale
    return ExperimentResults(
        name=name,
        scale=chosen,
        tables=loaded.tables,
        manifests=sorted(loaded.runs, key=lambda m: (m["scenario"], m["algorithm"], m["seed"])),
        expected_methods=methods,
        expected_variants=variants,
        failed=loaded.failed,
        other_scales=loaded.other_scales,
        expected_seeds=spec.scales[chosen].seeds if spec and chosen in spec.scales else None,
        superseded=loaded.superseded,
        variant_envs=envs,
        foreign=foreign,
    )


#: Why a complete run's manifest is not one of the spec's runs ("" if it is one).
Refuse = Callable[[dict[str, Any]], str]
Foreign = list[tuple[dict[str, Any], str]]


def _from_bundle(
    root: Path, name: str, scale: str | None, refuse: Refuse
) -> tuple[BundleExperiment | None, Foreign]:
    """The bundle's experiment (its runs that ``refuse`` passes), or only the count of its
    runs where it is of another scale; and the runs refused, with why."""
    loaded = read_bundle_experiment(root, name)
    if loaded is None:
        return None, []
    if scale is not None and loaded.scale != scale:
        others = {**loaded.other_scales, str(loaded.scale): len(loaded.runs)}
        others.pop(scale, None)  # the bundle holds no run of the requested scale
        return BundleExperiment(name, scale, _empty(), [], other_scales=others), []
    foreign = [(m, why) for m in loaded.runs if (why := refuse(m))]
    if not foreign:
        return loaded, []
    out = {m["run_id"] for m, _ in foreign}
    tables = {t: df[~df["run_id"].isin(out)] for t, df in loaded.tables.items()}
    runs = [m for m in loaded.runs if m["run_id"] not in out]
    return replace(loaded, tables=tables, runs=runs), foreign


def _from_store(
    root: Path, name: str, scale: str | None, verify: bool, refuse: Refuse
) -> tuple[BundleExperiment | None, Foreign]:
    """What the report reads of a store's experiment folder (None if there is none): the
    complete runs that ``refuse`` passes; and those it refused, with why."""
    store = ExperimentStore(root, name)
    if not store.dir.is_dir():
        return None, []
    store.check_schema()
    manifests = store.manifests(strict=True)
    complete = [m for m in manifests if m.get("status") == "complete"]
    counts: dict[str, int] = {}
    for m in complete:
        counts[str(m.get("scale"))] = counts.get(str(m.get("scale")), 0) + 1
    chosen = scale or next((s for s in _BY_SIZE if s in counts), None)
    at_scale = [m for m in complete if m.get("scale") == chosen]
    foreign = [(m, why) for m in at_scale if (why := refuse(m))]
    out = {m["run_id"] for m, _ in foreign}
    keep, superseded = one_per_seed([m for m in at_scale if m["run_id"] not in out])
    ids = {m["run_id"] for m in keep}
    tables = {t: store.read(t, strict=True, run_ids=ids, verify=verify) for t in TABLES}
    failed = [m for m in manifests if m.get("status") == "failed" and m.get("scale") == chosen]
    others = {s: n for s, n in counts.items() if s != chosen}
    part = BundleExperiment(name, chosen, windowed(tables), keep, failed, superseded, others)
    return part, foreign


def load_results(
    root: Path,
    names: Sequence[str],
    scale: str | None = None,
    verify: bool = True,
    specs: Mapping[str, ExperimentSpec] | None = None,
) -> Results:
    """The results of experiments ``names`` under ``root`` (see :func:`load_experiment`);
    an experiment without a folder there is empty (:meth:`Results.get` gives None). ``specs``:
    the specs of some of them by name (a spec file of one's own; the others by name)."""
    if scale is not None and scale not in SCALES:
        raise SpecError(f"--scale: unknown scale {scale!r}; choose one of {list(SCALES)}")
    root, specs = Path(root), specs or {}
    return Results(root, {n: load_experiment(root, n, scale, verify, specs.get(n)) for n in names})


def resolve_experiments(
    experiments: Sequence[str] | None,
) -> tuple[list[str], dict[str, ExperimentSpec]]:
    """The names of ``experiments`` (default: every spec in ``experiments/``), each an
    experiment name or a spec file's path (``.toml``, as ``run`` and ``plan`` take), and the
    specs of those given as files, by name."""
    if not experiments:
        return experiment_names(), {}
    names, specs = [], {}
    for given in experiments:
        if given.endswith(".toml") or "/" in given or os.sep in given:
            spec = load_spec(given)
            if spec.name in specs:
                raise SpecError(f"{given}: a second spec named {spec.name!r}; give one of them")
            specs[spec.name] = spec
            names.append(spec.name)
        elif valid_name(given):
            names.append(given)
        else:
            raise SpecError(
                f"{given!r}: not an experiment name or a spec file (.toml); choose from "
                f"{experiment_names()} or give a spec's path"
            )
    return list(dict.fromkeys(names)), specs


def check_results_root(root: Path) -> None:
    """A :class:`StoreError` unless ``root`` is a bundle or a folder holding at least one
    experiment's results (``<experiment>/store.json``): the report of a folder that does not
    exist, is a file, or holds no experiment folder (e.g. a ``train --out`` folder) is an
    error, not an empty report."""
    if not root.exists():
        raise StoreError(
            f"{root}: no such results folder; `ugvbench run EXPERIMENT --results {root}` "
            "makes one, or give --results the folder that holds them"
        )
    if not root.is_dir():
        raise StoreError(f"{root}: not a folder; --results names the folder of the results")
    if is_bundle(root):
        read_bundle(root)  # a bundle file of this format, unedited
        return
    if not any((d / "store.json").is_file() for d in root.iterdir() if d.is_dir()):
        hint = (
            "; it holds one run of `ugvbench train --out`, whose files are read directly"
            if (root / "run.json").exists()
            else ""
        )
        raise StoreError(
            f"{root}: holds no results of `ugvbench run` (no <experiment>/store.json){hint}"
        )
