"""PettingZoo ``ParallelEnv`` over the batched core with B = 1.

>>> from ugvbench.env import parallel_env
>>> env = parallel_env("main")
>>> obs, infos = env.reset(seed=0)

Agents are ``ugv_0 .. ugv_{M-1}`` and ``bs_0 .. bs_{W-1}``. Every agent receives the same team
reward (SPEC 5). Episodes end by truncation after ``max_steps``; then ``agents`` is empty.
Infos carry the step's team metrics (and each UGV's own SIR).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from ugvbench.env.config import CommNavConfig, scenario_config
from ugvbench.env.core import CommNavCore, StepInfo
from ugvbench.env.render import close_window, show_frame

__all__ = ["CommNavParallelEnv", "parallel_env"]


class CommNavParallelEnv(ParallelEnv):
    """The CommNav environment (one instance) with PettingZoo's parallel API."""

    metadata: ClassVar[dict[str, Any]] = {
        "name": "commnav_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 6,
        "is_parallelizable": True,
    }

    def __init__(self, config: CommNavConfig, render_mode: str | None = None) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: {render_mode!r} is not one of {self.metadata['render_modes']} "
                "(or None)"
            )
        self.config = config
        self.core = CommNavCore(config, num_envs=1)
        self.possible_agents = list(self.core.agents)
        self.agents: list[str] = []
        self.render_mode = render_mode
        self._trails: list[np.ndarray] = []  # the UGVs' positions since the reset (render)
        self._drawer: Any = None
        self._obs_spaces = {
            a: spaces.Box(-np.inf, np.inf, shape=(d,), dtype=np.float32)
            for a, d in zip(self.possible_agents, self.core.obs_dims, strict=True)
        }
        if config.continuous_actions:
            self._act_spaces: dict[str, spaces.Space] = {
                a: spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32) for a in self.possible_agents
            }
        else:
            self._act_spaces = {a: spaces.Discrete(5) for a in self.possible_agents}
        self.state_space = spaces.Box(
            -np.inf, np.inf, shape=(self.core.state().shape[-1],), dtype=np.float32
        )

    def observation_space(self, agent: str) -> spaces.Space:
        """The (cached) observation space of ``agent``."""
        return self._obs_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space:
        """The (cached) action space of ``agent``."""
        return self._act_spaces[agent]

    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, dict[str, Any]]]:
        """Start an episode; ``seed`` makes it (and the episodes after it) repeatable."""
        obs = self.core.reset(seed=seed)
        self.agents = list(self.possible_agents)
        self._trails = [self._ugv_positions()]
        return self._obs_dict(obs), {a: {} for a in self.agents}

    def step(
        self, actions: dict[str, Any]
    ) -> tuple[
        dict[str, np.ndarray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        """Step with one action per live agent; a missing agent's action is a no-op."""
        if not self.agents:
            raise RuntimeError("step() called on a finished episode; call reset() first")
        if self.config.continuous_actions:
            a = np.zeros((1, self.core.n_agents, 2))
            for i, name in enumerate(self.possible_agents):
                if name in actions:
                    a[0, i] = np.asarray(actions[name], dtype=np.float64).reshape(2)
        else:
            a = np.zeros((1, self.core.n_agents), dtype=np.int64)
            for i, name in enumerate(self.possible_agents):
                if name in actions:
                    a[0, i] = int(actions[name])
        obs, reward, truncated, info = self.core.step(a)
        self._trails.append(self._ugv_positions())
        r = float(reward[0])
        agents = self.agents
        obs_d = self._obs_dict(obs)
        rewards = dict.fromkeys(agents, r)
        terminations = dict.fromkeys(agents, False)
        truncations = dict.fromkeys(agents, bool(truncated))
        infos = self._infos(info)
        if truncated:
            self.agents = []
        return obs_d, rewards, terminations, truncations, infos

    def render(self) -> np.ndarray | None:
        """``render_mode="rgb_array"``: the current state as an (H, W, 3) uint8 picture (the
        UGVs each in its own colour with its trail and SIR, the mobile BS over the mean-SIR
        map, targets, obstacles; :class:`ugvbench.env.render.FrameDrawer`). ``"human"``: the
        same picture in a matplotlib window where a display exists (none on a headless
        machine), returning None. None without a render mode."""
        if self.render_mode is None:
            return None
        frame = self._frame()
        if self.render_mode == "human":
            show_frame(frame, self.metadata["render_fps"])
            return None
        return frame

    def close(self) -> None:
        """Close a human-mode window, if one was opened."""
        close_window()

    def _frame(self) -> np.ndarray:
        from ugvbench.env.render import FrameDrawer  # matplotlib only when drawing

        if self._drawer is None:
            self._drawer = FrameDrawer(self.config)
        core, m, v = self.core, self.core.n_ugvs, self.core.n_vehicles
        trails = np.stack(self._trails, axis=1) if self._trails else np.zeros((m, 0, 2))
        return self._drawer.draw(
            core.pos[0, :m],
            core.pos[0, m:v],
            core.targets[0],
            core.pos[0, v:],
            core.sir[0],
            trails=list(trails),
            title=f"{self.metadata['name']}: step {len(self._trails) - 1}",
        )

    def _ugv_positions(self) -> np.ndarray:
        return self.core.pos[0, : self.core.n_ugvs].copy()

    def state(self) -> np.ndarray:
        """Global state: all positions and velocities, targets and UGV SIRs."""
        return self.core.state()[0]

    def _obs_dict(self, obs: list[np.ndarray]) -> dict[str, np.ndarray]:
        return {a: o[0] for a, o in zip(self.possible_agents, obs, strict=True)}

    def _infos(self, info: StepInfo) -> dict[str, dict[str, Any]]:
        team = {
            "comm": float(info.comm[0]),
            "distance": float(info.distance[0]),
            "collisions": int(info.collisions[0]),
            "boundary": float(info.boundary[0]),
            "outside": int(info.outside[0]),
            "covered": int(info.covered[0]),
        }
        out = {}
        for i, a in enumerate(self.possible_agents):
            d = dict(team)
            if i < self.core.n_ugvs:
                d["sir_db"] = float(info.sir_db[0, i])
            out[a] = d
        return out


def parallel_env(
    scenario: str = "main", render_mode: str | None = None, **overrides: Any
) -> CommNavParallelEnv:
    """A PettingZoo ParallelEnv of a named scenario with config ``overrides`` (SPEC 2);
    ``render_mode="rgb_array"`` makes :meth:`CommNavParallelEnv.render` return pictures.

    Example: ``parallel_env("main", mobile_bs=False, continuous_actions=False)``.
    """
    return CommNavParallelEnv(scenario_config(scenario, **overrides), render_mode=render_mode)
