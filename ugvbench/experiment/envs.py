"""What a run trains on: CommNav's batched core (the fast path) or any PettingZoo parallel
environment (:class:`~ugvbench.env.pz_batch.PettingZooBatch`), behind one small interface.

A scenario is a CommNav name (``main``, ``generalisation-1``, ...) with CommNav config overrides,
or a PettingZoo module path (``mpe2.simple_spread_v3``) with its ``parallel_env`` arguments.
:func:`make_run_env` builds either; the runner asks it for B environments stepped together
(:meth:`RunEnv.batch`), an episode accumulator (:meth:`RunEnv.accumulator`, the metrics of the
episodes table), the evaluation paths of Fig. 8 where it has them (:meth:`RunEnv.paths`) and
the config to store.

Rewards: CommNav gives one team reward (B,), every agent's; a PettingZoo environment gives its
agents' rewards (B, A), kept per agent for the learners (their critics learn r_i). The episodes
table's ``return`` is the team's: the sum over agents (CommNav: the team reward itself) and over
steps; ``return_per_agent`` is the mean over agents of their returns (CommNav: the same). The
other metrics are CommNav's (SPEC 6) and missing for a PettingZoo environment.

mpe2 scenarios default to the action space the method needs (``continuous_actions``); a
PettingZoo environment whose actions do not suit the method is an error naming both.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
import pandas as pd

from ugvbench.algos.base import EnvSpec
from ugvbench.env import CommNavCore, ConfigError, EpisodeAccumulator, scenario_config
from ugvbench.env.metrics import EPISODE_METRICS_V1
from ugvbench.env.pz_batch import PettingZooBatch, PettingZooError, is_pettingzoo_scenario

__all__ = [
    "TRAJECTORY_COLUMNS",
    "CommNavRunEnv",
    "PettingZooRunEnv",
    "RunEnv",
    "env_config",
    "make_run_env",
]

#: The columns of the trajectories table (:meth:`RunEnv.paths`).
TRAJECTORY_COLUMNS = ["eval_episode", "step", "entity", "index", "x", "y", "sir_db"]


class RunEnv(Protocol):
    """The environment side of a run."""

    spec: EnvSpec
    max_steps: int

    def batch(self, num_envs: int) -> Any:
        """B environments stepped together: ``reset(seeds)`` and ``step(actions)``, the latter
        returning (observations, rewards, done (B,) float, info)."""

    def accumulator(self, num_envs: int) -> Any:
        """Sums a batch's steps: ``add(reward, info)``, ``result()`` -> metric -> (B,)."""

    def paths(self, num_envs: int, keep: int, step: int) -> pd.DataFrame | None:
        """The first ``keep`` of the ``num_envs`` environments' positions at ``step`` (the
        trajectories table's rows), or None where the environment has none to draw."""

    def config(self) -> dict[str, Any]:
        """The resolved environment config, stored with the run."""


# --- CommNav -----------------------------------------------------------------------------------
class _CommNavBatch:
    def __init__(self, core: CommNavCore) -> None:
        self.core = core
        self._done = np.zeros(core.num_envs, dtype=np.float32)  # CommNav only truncates

    def reset(self, seed: Any) -> list[np.ndarray]:
        return self.core.reset(seed=seed)

    def step(self, actions: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, Any]:
        obs, reward, _, info = self.core.step(actions)
        return obs, reward, self._done, info


class CommNavRunEnv:
    """A CommNav scenario: :class:`CommNavCore` for every batch size the run needs."""

    def __init__(self, scenario: str, overrides: dict[str, Any], discrete: bool) -> None:
        overrides = dict(overrides)
        if discrete:
            overrides["continuous_actions"] = False  # value-based methods: the 5 moves
        self.env_config = scenario_config(scenario, **overrides)
        self._cores: dict[int, CommNavCore] = {}
        self.spec = EnvSpec.from_core(self.core(1))
        self.max_steps = self.env_config.max_steps

    def core(self, b: int) -> CommNavCore:
        """The core of ``b`` environments (built once)."""
        if b not in self._cores:
            self._cores[b] = CommNavCore(self.env_config, num_envs=b)
        return self._cores[b]

    def batch(self, num_envs: int) -> _CommNavBatch:
        """``num_envs`` CommNav environments."""
        return _CommNavBatch(self.core(num_envs))

    def accumulator(self, num_envs: int) -> EpisodeAccumulator:
        """SPEC 6's episode metrics."""
        c = self.env_config
        return EpisodeAccumulator(num_envs, c.outage_db, bs_metrics=c.reward_version >= 2)

    def paths(self, num_envs: int, keep: int, step: int) -> pd.DataFrame:
        """The vehicles of the first ``keep`` environments at ``step`` (UGVs with their SIR,
        mobile BSs), and at step 0 the obstacles and targets, which do not move; one row per
        entity."""
        core = self.core(num_envs)
        m, v = core.n_ugvs, core.n_vehicles
        groups = [("ugv", core.pos[:keep, :m], core.sir[:keep]), ("bs", core.pos[:keep, m:v], None)]
        if step == 0:
            groups += [
                ("obstacle", core.pos[:keep, v:], None),
                ("target", core.targets[:keep], None),
            ]
        frames = []
        for kind, xy, sir in groups:
            episodes, index = np.meshgrid(np.arange(keep), np.arange(xy.shape[1]), indexing="ij")
            frames.append(
                pd.DataFrame(
                    {
                        "eval_episode": episodes.ravel(),
                        "step": step,
                        "entity": kind,
                        "index": index.ravel(),
                        "x": xy[..., 0].ravel(),
                        "y": xy[..., 1].ravel(),
                        "sir_db": np.nan if sir is None else sir.ravel(),
                    }
                )
            )
        return pd.concat(frames, ignore_index=True)

    def config(self) -> dict[str, Any]:
        """The validated CommNav config."""
        return self.env_config.model_dump(mode="json")


# --- PettingZoo --------------------------------------------------------------------------------
class _PettingZooBatch:
    def __init__(self, envs: PettingZooBatch) -> None:
        self.envs = envs

    def reset(self, seed: Any) -> list[np.ndarray]:
        return self.envs.reset(seed)

    def step(self, actions: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, Any]:
        obs, rewards, _, terminated = self.envs.step(actions)
        return obs, rewards, terminated.astype(np.float32), None


class PettingZooAccumulator:
    """The team's return (summed over agents and steps) and the mean per-agent return of a
    batch of B episodes; CommNav's other metrics are missing (NaN)."""

    def __init__(self, num_envs: int) -> None:
        self.returns = np.zeros(num_envs)
        self.per_agent: np.ndarray | None = None

    def add(self, reward: np.ndarray, info: Any) -> None:
        """Record one step's rewards (B, A)."""
        self.per_agent = reward.copy() if self.per_agent is None else self.per_agent + reward
        self.returns += reward.sum(axis=-1)

    def result(self) -> dict[str, np.ndarray]:
        """Metric -> (B,)."""
        assert self.per_agent is not None, "no step recorded"
        out = {k: np.full(len(self.returns), np.nan) for k in EPISODE_METRICS_V1}
        return {**out, "return": self.returns, "return_per_agent": self.per_agent.mean(axis=-1)}


def _pettingzoo_kwargs(scenario: str, overrides: dict[str, Any], discrete: bool) -> dict[str, Any]:
    kwargs = dict(overrides)
    if scenario.startswith("mpe2."):
        kwargs.setdefault("continuous_actions", not discrete)
    return kwargs


class PettingZooRunEnv:
    """A PettingZoo parallel environment: :class:`PettingZooBatch` copies per batch size."""

    def __init__(self, scenario: str, overrides: dict[str, Any], discrete: bool) -> None:
        self.scenario = scenario
        self.kwargs = _pettingzoo_kwargs(scenario, overrides, discrete)
        self._batches: dict[int, PettingZooBatch] = {}
        first = self._batch(1)
        if first.discrete != discrete:
            need, has = ("discrete", "Box") if discrete else ("continuous", "Discrete")
            raise PettingZooError(
                f"env: the method needs {need} actions, {first.module} has {has} actions with "
                f"{self.kwargs}"
            )
        self.module = first.module
        self.max_steps = first.max_steps
        self.spec = EnvSpec(
            obs_dims=first.obs_dims,
            act_dim=first.act_dim,
            discrete=discrete,
            n_actions=first.n_actions or EnvSpec.n_actions,  # (unused with Box actions)
            max_steps=first.max_steps,
            shared_reward=False,
        )

    def _batch(self, b: int) -> PettingZooBatch:
        if b not in self._batches:
            self._batches[b] = PettingZooBatch(self.scenario, self.kwargs, b)
        return self._batches[b]

    def batch(self, num_envs: int) -> _PettingZooBatch:
        """``num_envs`` copies stepped together."""
        return _PettingZooBatch(self._batch(num_envs))

    def accumulator(self, num_envs: int) -> PettingZooAccumulator:
        """The team's and the mean per-agent return."""
        return PettingZooAccumulator(num_envs)

    def paths(self, num_envs: int, keep: int, step: int) -> None:
        """None: Fig. 8's paths are CommNav's."""
        return None

    def config(self) -> dict[str, Any]:
        """The scenario, the module it resolved to and the ``parallel_env`` arguments."""
        return {"scenario": self.scenario, "module": self.module, **self.kwargs}


def make_run_env(scenario: str, overrides: dict[str, Any], discrete: bool = False) -> RunEnv:
    """The environment of a run; raises ConfigError / PettingZooError naming the problem."""
    if is_pettingzoo_scenario(scenario):
        return PettingZooRunEnv(scenario, overrides, discrete)
    return CommNavRunEnv(scenario, overrides, discrete)


def env_config(scenario: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """The validated config of a scenario with overrides, as stored (and hashed in run ids);
    a PettingZoo scenario is imported and built once to check its arguments."""
    if is_pettingzoo_scenario(scenario):
        PettingZooBatch(scenario, overrides, 1).close()
        return {"scenario": scenario, **overrides}
    return scenario_config(scenario, **overrides).model_dump(mode="json")


#: The errors a bad scenario or override raises.
ENV_ERRORS = (ConfigError, PettingZooError)
