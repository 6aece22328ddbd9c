"""Run identity beyond the name: is a stored run one that a spec asks for?

A store's folder is named by the experiment, and two specs may call themselves
``main-comparison`` (a user's copy with other reward weights, an earlier version of the
project's). A run's content id already hashes everything its results depend on, but a report
reads every complete run of the folder, so it must also know which of them *this* spec would
make. :func:`spec_mismatch` compares what a manifest records it was made of (its run config:
scenario, environment and method overrides, vectorised environments, evaluation schedule; and
its resolved environment, every field the spec resolves but the action space, which the method
sets) with what the spec gives that cell at the manifest's scale. The resolved method config is
not compared: GA-MADDPG records the hyperparameters it ended with, and the method overrides
are the spec's part of it. Only the seed and the budget may differ: a run of more seeds or of
another ``--episodes`` is the same spec's (the report keeps one run per seed, the largest
budget). A run made before reward versions existed reads as version 1
(:func:`~ugvbench.experiment.store.with_reward_version`).
"""

from __future__ import annotations

import json
from functools import cache
from typing import Any

from ugvbench.experiment.envs import env_config
from ugvbench.experiment.spec import ExperimentSpec, _overrides
from ugvbench.experiment.store import with_reward_version

__all__ = ["METHOD_ENV_FIELDS", "RUN_FIELDS", "manifest_cell", "spec_cell", "spec_mismatch"]

#: The run-config fields a spec fixes for a cell (the seed and the budget are the sweep's).
RUN_FIELDS = (
    "scenario",
    "num_envs",
    "eval_every",
    "eval_episodes",
    "env_overrides",
    "algo_overrides",
)


def _canonical(value: Any) -> Any:
    """``value`` as it reads back from a manifest's JSON (tuples as lists, keys as strings)."""
    return json.loads(json.dumps(value, sort_keys=True, default=str))


def spec_cell(spec: ExperimentSpec, scale: str, variant: str, algorithm: str) -> dict | None:
    """What ``spec`` makes a run of (``variant``, ``algorithm``) at ``scale`` of: the
    :data:`RUN_FIELDS` and ``env`` (the resolved environment), as a manifest's JSON holds
    them; None if the spec has no such cell."""
    text = _cell_json(spec.model_dump_json(), scale, variant, algorithm)
    return None if text is None else json.loads(text)


@cache
def _cell_json(spec_json: str, scale: str, variant: str, algorithm: str) -> str | None:
    """:func:`spec_cell` as JSON text, cached per spec content (a report asks once per run)."""
    spec = ExperimentSpec.model_validate_json(spec_json)
    found = next((v for v in spec.variants if v.name == variant), None)
    s = spec.scales.get(scale)
    if found is None or s is None or algorithm not in spec.algorithms:
        return None
    overrides = _overrides(s, algorithm, found)
    cell = {
        "scenario": found.scenario,
        "num_envs": s.num_envs,
        "eval_every": s.eval_every,
        "eval_episodes": s.eval_episodes,
        "env_overrides": dict(found.env),
        "algo_overrides": overrides,
        "env": env_config(found.scenario, found.env),
    }
    return json.dumps(_canonical(cell), sort_keys=True)


def manifest_cell(m: dict[str, Any]) -> dict[str, Any]:
    """What a complete run's manifest records it was made of, in :func:`spec_cell`'s terms."""
    m = with_reward_version(m)
    config = m.get("run_config") if isinstance(m.get("run_config"), dict) else {}
    resolved = m.get("resolved") if isinstance(m.get("resolved"), dict) else {}
    cell = {k: config.get(k) for k in RUN_FIELDS}
    cell["env"] = resolved.get("env")
    return _canonical(cell)


#: Resolved environment fields a method sets, not the spec (value-based methods: the 5 moves).
METHOD_ENV_FIELDS = frozenset({"continuous_actions"})


def _field_gaps(name: str, mine: Any, theirs: Any) -> list[str]:
    if name == "env" and isinstance(theirs, dict):
        mine = mine if isinstance(mine, dict) else {}
        keys = sorted(set(theirs) - METHOD_ENV_FIELDS)  # the fields the spec resolves
        return [
            f"{name}.{k} {mine.get(k, 'unset')!r} (the spec's {theirs.get(k, 'unset')!r})"
            for k in keys
            if mine.get(k, "unset") != theirs.get(k, "unset")
        ]
    return [] if mine == theirs else [f"{name} {mine!r} (the spec's {theirs!r})"]


def spec_mismatch(spec: ExperimentSpec, m: dict[str, Any], limit: int = 4) -> str:
    """Why the complete run of manifest ``m`` is not a run ``spec`` makes ("" if it is one):
    its variant, method or scale not the spec's, or the fields it was made with that differ
    from the spec's (the first ``limit`` of them, and how many more)."""
    variants = [v.name for v in spec.variants]
    if m.get("scenario") not in variants:
        return f"its variant {m.get('scenario')!r} is not one of the spec's {variants}"
    if m.get("algorithm") not in spec.algorithms:
        return f"its method {m.get('algorithm')!r} is not one of the spec's"
    want = spec_cell(spec, str(m.get("scale")), str(m["scenario"]), str(m["algorithm"]))
    if want is None:
        return f"its scale {m.get('scale')!r} is not one of the spec's"
    have = manifest_cell(m)
    gaps = [g for k in want for g in _field_gaps(k, have.get(k), want[k])]
    if not gaps:
        return ""
    more = f" and {len(gaps) - limit} more" if len(gaps) > limit else ""
    return f"made with {'; '.join(gaps[:limit])}{more}"
