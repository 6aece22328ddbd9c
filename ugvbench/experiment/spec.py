"""Validated experiment specs (``experiments/*.toml``), run matrices and content ids.

A spec names the scenario variants, the algorithms and three scales (``paper``, ``small``,
``smoke``). Resolving it at a scale gives the run matrix: variant x algorithm x seed, each a
:class:`PlannedRun` with its :class:`~ugvbench.experiment.runner.RunConfig` and a content id,
the hash of everything the run's results depend on (resolved environment config, resolved
algorithm config, seed, budget, package version). Spec text is parsed as TOML data, never
evaluated. Errors name the file, the field (and its line where it can be found) and what is
allowed.
"""

from __future__ import annotations

import hashlib
import json
import re
import tomllib
from collections.abc import Iterator
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from ugvbench import __version__
from ugvbench.algos import registry
from ugvbench.experiment.envs import ENV_ERRORS, env_config
from ugvbench.experiment.runner import RUN_LIMITS, RunConfig, budget_problem
from ugvbench.fields import FieldError
from ugvbench.inputs import load_toml

__all__ = [
    "MAX_RUNS",
    "MAX_SEEDS",
    "NAME_PATTERN",
    "SCALES",
    "ExperimentSpec",
    "PlannedRun",
    "SpecError",
    "experiment_names",
    "find_spec",
    "ignored_overrides",
    "load_spec",
    "plan_runs",
    "run_id",
    "valid_name",
]

SCALES = ("paper", "small", "smoke")
#: Experiment and variant names: slugs, so that a name never leaves the results folder when
#: it becomes a path (``results/<experiment>/``) and reads the same in every table.
NAME_PATTERN = r"^[a-z0-9][a-z0-9-]*$"
#: Seeds per (variant, method) and runs per sweep: far above the paper's 5 seeds and 260 runs.
MAX_SEEDS = 1_000
MAX_RUNS = 10_000


def valid_name(name: object) -> bool:
    """Whether ``name`` is a slug of :data:`NAME_PATTERN` (at most 64 characters)."""
    return (
        isinstance(name, str) and len(name) <= 64 and re.fullmatch(NAME_PATTERN, name) is not None
    )


class SpecError(ValueError):
    """An invalid experiment spec; the message names the file, the field and the fix."""


class ScaleSpec(BaseModel):
    """The budget of every run at one scale."""

    model_config = ConfigDict(extra="forbid", strict=True)

    episodes: int = Field(
        gt=0, le=RUN_LIMITS["episodes"][1], description="Training episodes per run (paper: 60,000)."
    )
    seeds: int = Field(
        gt=0, le=MAX_SEEDS, description="Seeds per (variant, algorithm): 0 .. seeds - 1."
    )
    num_envs: int = Field(
        64, gt=0, le=RUN_LIMITS["num_envs"][1], description="Environments stepped together."
    )
    eval_every: int = Field(
        0,
        ge=0,
        le=RUN_LIMITS["eval_every"][1],
        description="Episodes between evaluations; 0: a tenth.",
    )
    eval_episodes: int = Field(
        10, ge=0, le=RUN_LIMITS["eval_episodes"][1], description="Episodes per evaluation."
    )
    algo_overrides: dict[str, Any] = Field(
        default_factory=dict,
        description="Config fields set for every method whose config has them.",
    )
    method_overrides: dict[str, dict[str, Any]] = Field(
        default_factory=dict,
        description="Config fields of one method, applied after algo_overrides.",
    )


class VariantSpec(BaseModel):
    """A scenario with environment overrides, e.g. main with mobile_bs = false, and method
    settings of its own, e.g. GA-MADDPG's fitness = "return" (an ablation)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    name: str = Field(pattern=NAME_PATTERN, max_length=64)
    scenario: str
    env: dict[str, Any] = Field(default_factory=dict)
    algo: dict[str, Any] = Field(
        default_factory=dict,
        description="Config fields of this variant for every method whose config has them, "
        "applied after the scale's overrides.",
    )


class ExperimentSpec(BaseModel):
    """One paper experiment (SPEC 9)."""

    model_config = ConfigDict(extra="forbid", strict=True)

    name: str = Field(pattern=NAME_PATTERN, max_length=64)
    description: str = ""
    paper_figures: list[str] = Field(default_factory=list)
    algorithms: list[str] = Field(min_length=1)
    variants: list[VariantSpec] = Field(min_length=1, max_length=64)
    scales: dict[Literal["paper", "small", "smoke"], ScaleSpec]

    @field_validator("algorithms")
    @classmethod
    def _known_algorithms(cls, names: list[str]) -> list[str]:
        unknown = [n for n in names if n not in registry.ALGORITHMS]
        if unknown:
            raise ValueError(
                f"unknown algorithm(s) {unknown}; allowed: {sorted(registry.ALGORITHMS)}"
            )
        if len(set(names)) != len(names):
            raise ValueError("an algorithm is listed twice")
        return names

    @field_validator("variants")
    @classmethod
    def _distinct_variants(cls, variants: list[VariantSpec]) -> list[VariantSpec]:
        names = [v.name for v in variants]
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise ValueError(f"variant name(s) {twice} given twice; every variant needs its own")
        return variants

    @field_validator("scales")
    @classmethod
    def _some_scales(cls, scales: dict[str, ScaleSpec]) -> dict[str, ScaleSpec]:
        if not scales:
            raise ValueError(f"no scale; a spec defines at least one of {list(SCALES)}")
        return scales

    def scale(self, name: str) -> ScaleSpec:
        """The scale ``name`` of this spec; a :class:`SpecError` naming the scales it defines
        if it is not one of them (a spec defines only the scales it uses)."""
        if name not in SCALES:
            raise SpecError(f"--scale: unknown scale {name!r}; choose one of {list(SCALES)}")
        if name not in self.scales:
            raise SpecError(
                f"{self.name}: defines the scale(s) {[s for s in SCALES if s in self.scales]}, "
                f"not {name!r}; choose one of them with --scale, or add [scales.{name}] to the "
                "spec"
            )
        return self.scales[name]  # type: ignore[index]


@dataclass(frozen=True)
class PlannedRun:
    """One cell of the run matrix; its :class:`RunConfig` carries the method's config, made
    once when the matrix is planned (:attr:`method_config`)."""

    experiment: str
    variant: str
    algorithm: str
    seed: int
    config: RunConfig
    run_id: str
    scale: str = "small"

    @property
    def method_config(self) -> Any:
        """The method's config, made and validated when the run was planned (a copy)."""
        return self.config.method_config

    def labels(self) -> dict[str, Any]:
        """The identifying columns every stored row carries."""
        return {
            "experiment": self.experiment,
            "scenario": self.variant,
            "algorithm": self.algorithm,
            "seed": self.seed,
            "run_id": self.run_id,
        }


_HEADER = re.compile(r"^\s*\[(\[?)\s*([^\[\]]+?)\s*\]\]?\s*(#.*)?$")
_KEY = re.compile(r"^\s*([A-Za-z0-9_.\"' -]+?)\s*=")


def _parts(dotted: str) -> list[str]:
    return [p.strip().strip("\"'") for p in dotted.split(".")]


def _line_of(text: str, loc: list[str]) -> int | None:
    """The line of the key at ``loc`` (e.g. ``["scales", "small", "episodes"]``, or
    ``["variants", "1", "env", "n_ugvs"]`` with an array's index) inside its own table, or of
    the nearest enclosing key or table there is (an inline table's key); None if none is.

    A light reading of TOML's table headers and keys, enough to point at the right one of
    several ``episodes = ...`` lines (one per scale)."""
    table: list[str] = []
    arrays: dict[str, int] = {}
    best, line_no = 0, None
    for n, line in enumerate(text.splitlines(), 1):
        header = _HEADER.match(line)
        if header:
            path: list[str] = []
            for part in _parts(header.group(2)):
                path.append(part)
                key = ".".join(path)
                if header.group(1) and len(path) == len(_parts(header.group(2))):
                    arrays[key] = arrays.get(key, -1) + 1  # a new element of [[array]]
                if key in arrays:
                    path.append(str(arrays[key]))
            table = path
        else:
            key = _KEY.match(line)
            if not key:
                continue
            path = table + _parts(key.group(1))
        if len(path) > best and path == loc[: len(path)]:
            best, line_no = len(path), n
    return line_no


def _spec_error(path: Path, text: str, err: ValidationError) -> SpecError:
    parts = []
    for e in err.errors():
        loc = [str(x) for x in e["loc"]]
        where = ".".join(loc) or "spec"
        line = _line_of(text, loc)
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown field (misspelt?)"
        elif e["type"] == "string_pattern_mismatch":
            msg = (
                f"{e['input']!r} is not a name of lower-case letters, digits and hyphens "
                "(e.g. main-comparison); names become folder names"
            )
        elif loc and e["type"] != "value_error":
            msg += f", got {e['input']!r}"
        parts.append(f"{where}{f' (line {line})' if line else ''}: {msg}")
    return SpecError(f"{path}: " + "; ".join(parts))


def experiments_dir() -> Path:
    """``./experiments`` if present, else the one beside the package's source tree."""
    here = Path.cwd() / "experiments"
    return here if here.is_dir() else Path(__file__).resolve().parents[2] / "experiments"


def experiment_names() -> list[str]:
    """Names of the specs in :func:`experiments_dir`."""
    return sorted(p.stem for p in experiments_dir().glob("*.toml"))


def find_spec(name_or_path: str) -> Path:
    """A spec path from a name in ``experiments/`` or a path to a TOML file."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        if not p.is_file():
            raise SpecError(f"{p}: no such spec file")
        return p
    candidate = experiments_dir() / f"{name_or_path}.toml"
    if not candidate.is_file():
        raise SpecError(
            f"EXPERIMENT: unknown experiment {name_or_path!r}; choose one of {experiment_names()} "
            "or give a path to a TOML spec"
        )
    return candidate


def load_spec(name_or_path: str) -> ExperimentSpec:
    """Parse and validate a spec; every error names the file and the field (with its line)."""
    path = find_spec(name_or_path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise SpecError(f"{path}: not a text file; a spec is UTF-8 TOML text") from None
    except OSError as err:
        raise SpecError(f"{path}: cannot read the spec ({err.strerror})") from None
    try:
        data = load_toml(text)  # nesting bounded (ugvbench.inputs.MAX_DEPTH)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{path}: not valid TOML: {err}") from None
    try:
        spec = ExperimentSpec.model_validate(data)
    except ValidationError as err:
        raise _spec_error(path, text, err) from None
    resolved: dict[str, str] = {}
    envs: list[dict[str, Any]] = []  # each variant's resolved environment
    for i, v in enumerate(spec.variants):  # environment overrides: checked by the environment
        try:
            env = env_config(v.scenario, v.env)
        except ENV_ERRORS as err:
            field, _, rest = str(err).partition(": ")
            field = field.split(".")[0]  # bs_start.0: the field, not its element
            found = [
                (m.start(), k) for k in v.env if (m := re.search(rf"\b{re.escape(k)}\b", rest))
            ]
            if field not in v.env and found:  # a check across fields: the first it names
                field = min(found)[1]
            if field in v.env:
                loc, what, msg = ["variants", str(i), "env", field], f"env.{field}", rest
            else:
                loc, what, msg = ["variants", str(i), "scenario"], "scenario", str(err)
            raise SpecError(
                f"{path}: variants[{v.name}].{what} (line {_line_of(text, loc)}): {msg}"
            ) from None
        envs.append(env)
        key = json.dumps([env, v.algo], sort_keys=True, default=str)
        if key in resolved:
            raise SpecError(
                f"{path}: variants {resolved[key]!r} and {v.name!r} resolve to the same "
                f"environment and settings (line {_line_of(text, ['variants', str(i)])}); their "
                "runs would be one and the same: drop one, or make them differ"
            )
        resolved[key] = v.name
    _check_overrides(path, text, spec, envs)
    return spec


def _check_overrides(
    path: Path, text: str, spec: ExperimentSpec, envs: list[dict[str, Any]]
) -> None:
    """Every override must be a field of one of the spec's methods' configs, of a value that
    field admits; errors name the scale, the method and the field, with its line. No method
    may run the same runs (resolved environment ``envs[i]`` and settings) in two variants."""
    known: set[str] = set()
    for name in spec.algorithms:
        known |= {f.name for f in fields(registry.ALGORITHMS[name].config)}
    for i, variant in enumerate(spec.variants):
        bad = sorted(set(variant.algo) - known) if known else []
        if bad:
            loc = ["variants", str(i), "algo", bad[0]]
            raise SpecError(
                f"{path}: variants[{variant.name}].algo.{bad[0]} (line {_line_of(text, loc)}): "
                f"not a config field of any listed method; allowed: {sorted(known)}"
            )
    for scale_name, scale in spec.scales.items():
        where = f"{path}: scales.{scale_name}"
        for method in scale.method_overrides:
            if method not in spec.algorithms:
                loc = ["scales", scale_name, "method_overrides", method]
                raise SpecError(
                    f"{where}.method_overrides.{method} (line {_line_of(text, loc)}): not one of "
                    f"the spec's algorithms {spec.algorithms}"
                )
        bad = sorted(set(scale.algo_overrides) - known) if known else []
        if bad:
            loc = ["scales", scale_name, "algo_overrides", bad[0]]
            raise SpecError(
                f"{where}.algo_overrides.{bad[0]} (line {_line_of(text, loc)}): not a config "
                f"field of any listed method; allowed: {sorted(known)}"
            )
        for method in spec.algorithms:
            own = scale.method_overrides.get(method, {})
            cells: dict[str, str] = {}  # what a run of the method resolves to -> the variant
            for i, variant in enumerate(spec.variants):
                try:
                    cell = [envs[i], _overrides(scale, method, variant)]
                except FieldError as err:
                    if err.field in variant.algo:
                        table, loc = f"variants[{variant.name}].algo", ["variants", str(i), "algo"]
                        what = f"{path}: {table}.{err.field}"
                    else:
                        kind = (
                            ["method_overrides", method] if err.field in own else ["algo_overrides"]
                        )
                        loc, what = (
                            ["scales", scale_name, *kind],
                            f"{where}.{'.'.join(kind)}.{err.field}",
                        )
                    line = _line_of(text, [*loc, err.field])
                    raise SpecError(f"{what} (line {line}), for {method}: {err.message}") from None
                key = json.dumps(cell, sort_keys=True, default=str)
                if key in cells:
                    raise SpecError(
                        f"{path}: {method} would run the same runs in variants {cells[key]!r} and "
                        f"{variant.name!r} at the {scale_name} scale (none of their settings "
                        "applies to it); run it in another experiment, or give the variants "
                        "settings that apply to it"
                    )
                cells[key] = variant.name


def _overrides(scale: ScaleSpec, method: str, variant: VariantSpec | None = None) -> dict[str, Any]:
    """The config overrides of ``method`` at ``scale`` in ``variant``: the ``algo_overrides``
    its config has, its ``method_overrides``, then the variant's ``algo`` fields its config
    has; checked (:class:`FieldError` naming the field)."""
    return _resolve(scale, method, variant)[0]


def _resolve(
    scale: ScaleSpec, method: str, variant: VariantSpec | None = None
) -> tuple[dict[str, Any], Any]:
    """:func:`_overrides` and the method's config made of them (validated, once)."""
    allowed = {f.name for f in fields(registry.ALGORITHMS[method].config)}
    out = {k: v for k, v in scale.algo_overrides.items() if k in allowed}
    out.update(scale.method_overrides.get(method, {}))
    if variant is not None:
        out.update({k: v for k, v in variant.algo.items() if k in allowed})
    return out, registry.make_config(method, **out)


def ignored_overrides(spec: ExperimentSpec, scale: str) -> dict[str, list[str]]:
    """For each ``algo_overrides`` key of ``scale``, the spec's methods whose configs lack it
    and which therefore keep their own value (the reference policies, which do not train, left
    out)."""
    out: dict[str, list[str]] = {}
    for key in spec.scale(scale).algo_overrides:
        lacking = [
            m
            for m in spec.algorithms
            if registry.ALGORITHMS[m].learner.trains
            and key not in {f.name for f in fields(registry.ALGORITHMS[m].config)}
        ]
        if lacking:
            out[key] = lacking
    return out


def run_id(payload: dict[str, Any]) -> str:
    """The content id: a hash of the canonical JSON of everything a run depends on.

    A version-1 environment (``reward_version`` 1, SPEC 5) is hashed without that field, as
    every environment was before reward versions existed: the runs of the first paper bundle
    keep their ids, and made again they are found and verified under them.
    """
    env = payload.get("env")
    if isinstance(env, dict) and env.get("reward_version") == 1:
        payload = {**payload, "env": {k: v for k, v in env.items() if k != "reward_version"}}
    blob = json.dumps(payload, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(blob.encode()).hexdigest()[:16]


def plan_runs(
    spec: ExperimentSpec,
    scale: str = "small",
    seeds: int | None = None,
    algorithms: list[str] | None = None,
    episodes: int | None = None,
) -> list[PlannedRun]:
    """The run matrix of ``spec`` at ``scale``, with command-line overrides; its size is
    checked (:data:`MAX_RUNS`) before any run is built."""
    s = spec.scale(scale)
    if seeds is not None and not 1 <= seeds <= MAX_SEEDS:
        raise SpecError(f"--seeds: must lie in [1, {MAX_SEEDS:,}], got {seeds:,}")
    low, high = RUN_LIMITS["episodes"]
    if episodes is not None and not low <= episodes <= high:
        raise SpecError(f"--episodes: must lie in [{low:,}, {high:,}], got {episodes:,}")
    names = list(spec.algorithms)
    if algorithms:
        unknown = [a for a in algorithms if a not in spec.algorithms]
        if unknown:
            raise SpecError(
                f"--algorithms: {unknown} not in experiment {spec.name}; its methods: {names}"
            )
        names = [a for a in names if a in algorithms]
    n_seeds = seeds if seeds is not None else s.seeds
    total = len(spec.variants) * len(names) * n_seeds
    if total > MAX_RUNS:
        raise SpecError(
            f"{spec.name}: {total:,} runs at the {scale} scale ({len(spec.variants)} variants x "
            f"{len(names)} methods x {n_seeds:,} seeds), more than {MAX_RUNS:,}; lower --seeds "
            "or split the sweep with --algorithms"
        )
    return list(_iter_runs(spec, scale, names, n_seeds, episodes))


def _iter_runs(
    spec: ExperimentSpec, scale: str, names: list[str], n_seeds: int, episodes: int | None
) -> Iterator[PlannedRun]:
    s = spec.scale(scale)
    for variant in spec.variants:
        env = env_config(variant.scenario, variant.env)
        for name in names:
            overrides, method_config = _resolve(s, name, variant)  # one per variant and method
            algo_cfg = asdict(method_config)
            for seed in range(n_seeds):
                cfg = RunConfig(
                    algorithm=name,
                    scenario=variant.scenario,
                    seed=seed,
                    episodes=episodes if episodes is not None else s.episodes,
                    num_envs=s.num_envs,
                    eval_every=s.eval_every,
                    eval_episodes=s.eval_episodes,
                    env_overrides=dict(variant.env),
                    algo_overrides=overrides,
                    algo_config=method_config,
                )
                if seed == 0 and (problem := budget_problem(cfg)) is not None:
                    raise SpecError(
                        f"{spec.name}: the {scale} scale's {variant.name} runs: {problem} "
                        f"(scales.{scale}.episodes, or --episodes)"
                    )
                payload = {
                    "env": env,
                    "algorithm": name,
                    "algo_config": algo_cfg,
                    "seed": seed,
                    "budget": [
                        cfg.episodes,
                        cfg.num_envs,
                        cfg.resolved_eval_every,
                        cfg.eval_episodes,
                    ],
                    "ugvbench": __version__,
                }
                yield PlannedRun(
                    experiment=spec.name,
                    variant=variant.name,
                    algorithm=name,
                    seed=seed,
                    config=cfg,
                    run_id=run_id(payload),
                    scale=scale,
                )
