"""B copies of a PettingZoo ``ParallelEnv`` behind the batched interface the learners use.

:class:`PettingZooBatch` steps B copies of any parallel environment with Box observations and
Box or Discrete actions together, as :class:`~ugvbench.env.CommNavCore` steps B CommNav
environments: ``reset(seed)`` takes one seed sequence per copy and returns per-agent
observations [(B, d_i)]; ``step(actions)`` takes (B, A, act_dim) actions in [-1, 1] (mapped onto
each Box's bounds) or (B, A) move indices, and returns the observations, the rewards (B, A) **per
agent** (a centralised critic of agent i needs r_i), and whether each copy's episode ended.

A scenario is named by its module path, ``"mpe2.simple_spread_v3"``; ``kwargs`` are its
``parallel_env`` arguments (``--env N=3``). mpe2's simple_spread under a version suffix that the
installed mpe2 lacks resolves through :mod:`ugvbench.env.mpe2_compat` (``_v3`` and ``_v4`` have
the same physics); :attr:`PettingZooBatch.module` says which module was used.

Episodes have a fixed length: every agent of a copy must end at the same step (mpe2's
``max_cycles`` truncation). A copy whose agents end apart, or that ends before the others, is
refused with an error naming the step, rather than padded silently.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence
from types import ModuleType
from typing import Any

import numpy as np
from gymnasium import spaces

from ugvbench.env.mpe2_compat import SIMPLE_SPREAD_MODULES, simple_spread

__all__ = ["PettingZooBatch", "PettingZooError", "is_pettingzoo_scenario", "load_scenario_module"]


class PettingZooError(ValueError):
    """A PettingZoo scenario that cannot be trained on; the message says why and the fix."""


def is_pettingzoo_scenario(name: str) -> bool:
    """Whether a scenario name is a module path (``package.module``), not a CommNav name."""
    return "." in name


def load_scenario_module(name: str) -> ModuleType:
    """The module of a PettingZoo scenario path; mpe2's simple_spread under any known suffix."""
    package, _, leaf = name.rpartition(".")
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if package == "mpe2" and leaf in SIMPLE_SPREAD_MODULES and exc.name == name:
            return simple_spread()
        raise PettingZooError(
            f"scenario: cannot import {name!r} ({exc}); give a PettingZoo module path such as "
            f"mpe2.simple_spread_v3, or a CommNav scenario name"
        ) from None


class PettingZooBatch:
    """B copies of ``module.parallel_env(**kwargs)``; see the module docstring."""

    def __init__(self, scenario: str, kwargs: dict[str, Any], num_envs: int) -> None:
        self.scenario = scenario
        mod = load_scenario_module(scenario)
        self.module = mod.__name__
        if not hasattr(mod, "parallel_env"):
            raise PettingZooError(f"scenario: {self.module} has no parallel_env")
        try:
            self.envs = [mod.parallel_env(**kwargs) for _ in range(num_envs)]
        except (TypeError, ValueError, AssertionError) as exc:  # the scenario's own checks
            raise PettingZooError(f"env: {self.module}.parallel_env({kwargs}): {exc}") from None
        first = self.envs[0]
        self.agents: list[str] = list(first.possible_agents)
        self.num_envs = num_envs
        obs_spaces = [first.observation_space(a) for a in self.agents]
        act_spaces = [first.action_space(a) for a in self.agents]
        for a, s in zip(self.agents, obs_spaces, strict=True):
            if not isinstance(s, spaces.Box) or len(s.shape) != 1:
                raise PettingZooError(
                    f"{self.module}: agent {a}'s observations are {s}, not 1-D Box"
                )
        self.obs_dims = tuple(int(s.shape[0]) for s in obs_spaces)
        kinds = {type(s) for s in act_spaces}
        if kinds == {spaces.Discrete}:
            self.discrete = True
            self.n_actions = int(max(s.n for s in act_spaces))
            self.act_dim = 1
        elif kinds == {spaces.Box} and all(len(s.shape) == 1 for s in act_spaces):
            self.discrete = False
            dims = {int(s.shape[0]) for s in act_spaces}
            if len(dims) != 1:
                raise PettingZooError(f"{self.module}: agents' action sizes differ ({dims})")
            self.act_dim = dims.pop()
            self.n_actions = 0
            self._low = np.stack([s.low for s in act_spaces]).astype(np.float64)
            self._high = np.stack([s.high for s in act_spaces]).astype(np.float64)
            if not (np.isfinite(self._low).all() and np.isfinite(self._high).all()):
                raise PettingZooError(f"{self.module}: unbounded Box actions cannot be scaled")
        else:
            raise PettingZooError(
                f"{self.module}: actions must be all Discrete or all 1-D Box, got {act_spaces}"
            )
        self.max_steps = int(getattr(first.unwrapped, "max_cycles", kwargs.get("max_cycles", 0)))
        if self.max_steps < 1:
            raise PettingZooError(
                f"{self.module}: no episode length; pass it (--env max_cycles=25)"
            )
        self._t = 0

    # --- the batched interface -----------------------------------------------------------------
    def reset(self, seed: Sequence[np.random.SeedSequence]) -> list[np.ndarray]:
        """Reset copy b with an integer seed drawn from ``seed[b]``; per-agent observations."""
        if len(seed) != self.num_envs:
            raise ValueError(f"reset: {len(seed)} seeds for {self.num_envs} environments")
        obs = []
        for env, s in zip(self.envs, seed, strict=True):
            o, _ = env.reset(seed=int(s.generate_state(1)[0] % 2**31))
            obs.append(o)
        self._t = 0
        return self._stack(obs)

    def step(
        self, actions: np.ndarray
    ) -> tuple[list[np.ndarray], np.ndarray, np.ndarray, np.ndarray]:
        """Step every copy; returns (per-agent observations, rewards (B, A), truncated (B,),
        terminated (B,)). ``actions``: (B, A, act_dim) in [-1, 1], or (B, A) move indices."""
        actions = np.asarray(actions)
        obs, rewards, truncated, terminated = [], [], [], []
        self._t += 1
        for b, env in enumerate(self.envs):
            act = {a: self._action(actions[b, i], i) for i, a in enumerate(self.agents)}
            o, r, term, trunc, _ = env.step(act)
            ended = [bool(term[a] or trunc[a]) for a in self.agents]
            if any(ended) and not all(ended):
                raise PettingZooError(
                    f"{self.module}: at step {self._t} some agents ended and others did not; "
                    "only environments whose agents end together are supported"
                )
            if ended[0] != (self._t == self.max_steps):
                raise PettingZooError(
                    f"{self.module}: an episode ended at step {self._t}, not at max_cycles = "
                    f"{self.max_steps}; only fixed-length episodes are supported"
                )
            obs.append(o)
            rewards.append([float(r[a]) for a in self.agents])
            truncated.append(any(trunc[a] for a in self.agents))
            terminated.append(any(term[a] for a in self.agents))
        return (
            self._stack(obs),
            np.asarray(rewards, dtype=np.float64),
            np.asarray(truncated),
            np.asarray(terminated),
        )

    def close(self) -> None:
        """Close every copy."""
        for env in self.envs:
            env.close()

    # --- helpers -------------------------------------------------------------------------------
    def _action(self, a: np.ndarray, i: int) -> Any:
        if self.discrete:
            return int(a)
        u = np.clip(np.asarray(a, dtype=np.float64), -1.0, 1.0)
        scaled = self._low[i] + (u + 1.0) * 0.5 * (self._high[i] - self._low[i])
        return scaled.astype(np.float32)

    def _stack(self, obs: list[dict[str, np.ndarray]]) -> list[np.ndarray]:
        return [np.stack([o[a] for o in obs]).astype(np.float32) for a in self.agents]
