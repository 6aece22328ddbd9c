"""A uniformly random policy: the reference every learning test must beat by a margin."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from ugvbench.algos.base import EnvSpec, FixedPolicy
from ugvbench.fields import config_dataclass

__all__ = ["RandomPolicy", "RandomPolicyConfig"]


@config_dataclass
class RandomPolicyConfig:
    """No hyperparameters: actions are uniform on [-1, 1]^2 (or over the 5 discrete moves)."""


class RandomPolicy(FixedPolicy):
    """Uniform random actions for every agent; learns nothing."""

    name: ClassVar[str] = "random"

    def __init__(self, spec: EnvSpec, config: RandomPolicyConfig, seed: int) -> None:
        super().__init__(spec, config, seed)

    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """Uniform actions, whether exploring or not."""
        b, a = obs[0].shape[0], self.spec.n_agents
        if self.spec.discrete:
            return self.rng.integers(0, self.spec.n_actions, size=(b, a))
        return self.rng.uniform(-1.0, 1.0, size=(b, a, self.spec.act_dim))
