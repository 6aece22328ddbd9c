"""A trained policy, used again: loaded from a run's folder or a store, evaluated anywhere.

``load_policy(path)`` takes a ``train --out`` folder (``run.json`` and ``policy.pt``);
``load_policy(run_id, results=STORE)`` a run of a results store, found by its id in any of the
store's experiments (every file checked against its manifest first). ``ugvbench.load_policy``
also takes a results bundle as ``results`` (:func:`ugvbench.evidence.bundle.bundled_policy`).
The policy acts as it did in its run's evaluations (deterministic, no exploration)::

    policy = load_policy("runs/maddpg-0")
    episodes = policy.evaluate()                              # the run's scenario and seeds
    other = policy.evaluate(scenario="generalisation-1", episodes=64)

Evaluated on its run's scenario with its run's evaluation episodes and seeds, a policy gives
the run's final evaluation exactly (the same learner code acting on the same seeded episodes).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, BinaryIO

import pandas as pd
import torch

from ugvbench.algos.base import Learner
from ugvbench.algos.registry import get
from ugvbench.experiment.envs import make_run_env
from ugvbench.experiment.run_files import StoreError
from ugvbench.experiment.run_files import load_policy as load_weights
from ugvbench.experiment.runner import RunConfig, play
from ugvbench.inputs import load_json

__all__ = ["LoadedPolicy", "PolicyError", "load_policy", "policy_weights", "stored_policy"]


class PolicyError(StoreError):
    """A policy that cannot be loaded or used where asked; the message says why."""


@dataclass
class LoadedPolicy:
    """A stored run's policy: its weights, the config of its run and where it came from."""

    weights: dict[str, torch.Tensor]
    run_config: RunConfig
    source: str
    #: the run's own final evaluation (rows of its ``evals`` table), where it was stored
    final_evaluation: pd.DataFrame | None = None

    @property
    def label(self) -> str:
        """``<method> <scenario> seed <seed>``."""
        c = self.run_config
        return f"{c.algorithm} {c.scenario} seed {c.seed}"

    def learner(
        self, scenario: str | None = None, env: dict[str, Any] | None = None
    ) -> tuple[Learner, Any]:
        """The learner acting with these weights, and the run environment it acts on:
        ``scenario`` (default: the run's) with the run's environment overrides, updated by
        ``env``."""
        c = self.run_config
        config = c.method_config
        cls = get(c.algorithm).learner
        overrides = {**c.env_overrides, **(env or {})}
        discrete = cls.uses_discrete_actions(config)
        run_env = make_run_env(scenario or c.scenario, overrides, discrete)
        learner = cls(run_env.spec, config, c.seed)
        try:
            learner.load_policy_state_dict(self.weights)
        except (ValueError, RuntimeError, AttributeError) as err:
            where = scenario or c.scenario
            raise PolicyError(f"{self.source}: cannot act on {where}: {err}") from None
        return learner, run_env

    def evaluate(
        self,
        scenario: str | None = None,
        episodes: int | None = None,
        first_seed: int = 0,
        env: dict[str, Any] | None = None,
    ) -> pd.DataFrame:
        """One row per deterministic episode (SPEC 6's metrics), on evaluation seeds
        ``first_seed ..`` (:func:`ugvbench.experiment.runner.play`); ``episodes`` defaults to
        the run's evaluation episodes."""
        n = episodes or self.run_config.eval_episodes
        learner, run_env = self.learner(scenario, env)
        previous = torch.get_num_threads()
        torch.set_num_threads(self.run_config.threads)
        try:
            metrics, _ = play(learner, run_env, n, first_seed=first_seed)
        finally:
            torch.set_num_threads(previous)
        rows = {"eval_episode": range(n), **{k: v.astype(float) for k, v in metrics.items()}}
        return pd.DataFrame(rows)


def load_policy(run: str | Path, results: Path | None = None) -> LoadedPolicy:
    """The policy of a ``train --out`` folder, or (``results``) of a store's run by id."""
    if results is not None:
        return _from_store(str(run), Path(results))
    folder = Path(run)
    meta_path, weights_path = folder / "run.json", folder / "policy.pt"
    if not meta_path.is_file() or not weights_path.is_file():
        raise PolicyError(
            f"{folder}: not a finished run's folder (no run.json and policy.pt); give a "
            "`train --out` folder, or a run id with --results STORE"
        )
    try:
        meta = load_json(meta_path.read_text())
        cfg = RunConfig(**meta["config"]["run"])
    except (OSError, ValueError, TypeError, KeyError) as err:
        raise PolicyError(f"{meta_path}: not a run's record ({err})") from None
    evals = folder / "evals.parquet"
    final = _final(pd.read_parquet(evals)) if evals.is_file() else None
    return LoadedPolicy(policy_weights(weights_path), cfg, str(folder), final)


def _from_store(run_id: str, results: Path) -> LoadedPolicy:
    from ugvbench.experiment.spec import valid_name
    from ugvbench.experiment.store import ExperimentStore, is_bundle

    if is_bundle(results):
        raise PolicyError(
            f"{results}: a results bundle; `ugvbench.load_policy` reads a bundle's runs"
        )
    stores = [
        ExperimentStore(results, folder.name)
        for folder in (sorted(results.iterdir()) if results.is_dir() else ())
        if folder.is_dir() and valid_name(folder.name)
    ]
    # the store builds the path: a run id that is not a slug is refused, never followed
    found = [s for s in stores if s.path("manifests", run_id).is_file()]
    if not found:
        raise PolicyError(f"{run_id}: no run of that id in {results}")
    store = found[0]
    state = store.check(run_id)
    if state.status != "complete":
        raise PolicyError(f"{run_id} in {store.dir}: the run is {state.status}; {state.reason}")
    evals = pd.read_parquet(store.path("evals", run_id))
    source = f"{store.dir} run {run_id}"
    return stored_policy(store.manifest(run_id), evals, store.path("policies", run_id), source)


def stored_policy(
    manifest: dict[str, Any], evals: pd.DataFrame, weights: Path | BinaryIO, source: str
) -> LoadedPolicy:
    """The policy of a store's or bundle's run: its config as its ``manifest`` records it (a
    run made before reward versions existed reads as version 1: ``with_reward_version``), its
    ``weights`` file and its final evaluation among its ``evals`` rows."""
    from ugvbench.experiment.store import with_reward_version

    cfg = RunConfig(**with_reward_version(manifest)["run_config"])
    return LoadedPolicy(policy_weights(weights, source), cfg, source, _final(evals))


def policy_weights(file: Path | BinaryIO, where: str | None = None) -> dict[str, torch.Tensor]:
    """Weights read from ``file`` (a path or bytes), tensors only (``weights_only=True``); a
    file that is not weights is a :class:`PolicyError` naming ``where`` (default: the path)."""
    where = where or str(file)
    try:
        weights = load_weights(file)
    except Exception as err:  # any torch error: not a policy file
        raise PolicyError(f"{where}: not a policy's weights ({type(err).__name__})") from None
    if not isinstance(weights, dict):
        raise PolicyError(f"{where}: not a policy's weights (not a dict of tensors)")
    return weights


def _final(evals: pd.DataFrame) -> pd.DataFrame | None:
    if evals.empty:
        return None
    return evals[evals.eval_round == evals.eval_round.max()].reset_index(drop=True)
