"""``ugvbench bench env``: env-steps per second of the batched core against mpe2.

The batched core runs the ``main`` scenario with the radio model and Rayleigh fading on, random
continuous actions, resets included. The reference is mpe2's ``simple_spread`` (``_v3``, or
``_v4`` from mpe2 1.2; :mod:`ugvbench.env.mpe2_compat`), parallel API, continuous actions, in the
same process. Measurements are interleaved over several rounds and
the median of each is kept, so that a drift in machine speed hits both sides alike.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from ugvbench.bench.machine import machine
from ugvbench.env import CommNavCore, scenario_config
from ugvbench.env.mpe2_compat import describe, simple_spread

__all__ = ["EnvBenchResult", "measure_core", "measure_mpe2", "run_env_bench"]


@dataclass
class EnvBenchResult:
    """Env-steps per second (one env-step = one environment advanced by one step)."""

    mpe2_steps_per_s: float
    core_steps_per_s: dict[int, float]
    ratio_vs_mpe2: dict[int, float]
    seconds_per_measurement: float
    rounds: int
    reference: str = "mpe2 simple_spread"
    scenario: str = "main"
    fading: str = "rayleigh"
    machine: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict:
        """A JSON-ready dict (integer keys become strings)."""
        d = asdict(self)
        d["core_steps_per_s"] = {str(k): v for k, v in self.core_steps_per_s.items()}
        d["ratio_vs_mpe2"] = {str(k): v for k, v in self.ratio_vs_mpe2.items()}
        return d


def measure_core(num_envs: int, seconds: float, seed: int = 0) -> float:
    """Env-steps per second of :class:`CommNavCore` on ``main`` with ``num_envs`` environments."""
    core = CommNavCore(scenario_config("main", fading="rayleigh"), num_envs=num_envs)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1.0, 1.0, size=(64, num_envs, core.n_agents, 2))
    core.reset(seed=seed)
    steps = 0
    start = time.perf_counter()
    while True:
        _, _, truncated, _ = core.step(actions[steps % 64])
        steps += 1
        if truncated:
            core.reset()
            if time.perf_counter() - start >= seconds:
                break
    return steps * num_envs / (time.perf_counter() - start)


def measure_mpe2(seconds: float, seed: int = 0) -> float:
    """Steps per second of mpe2's ``simple_spread`` ``parallel_env`` with continuous actions."""
    env = simple_spread().parallel_env(continuous_actions=True, max_cycles=25)
    env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    pool = [
        {a: rng.uniform(0.0, 1.0, 5).astype(np.float32) for a in env.possible_agents}
        for _ in range(64)
    ]
    steps = 0
    start = time.perf_counter()
    while True:
        env.step(pool[steps % 64])
        steps += 1
        if not env.agents:
            env.reset()
            if time.perf_counter() - start >= seconds:
                break
    return steps / (time.perf_counter() - start)


def run_env_bench(
    batch_sizes: Sequence[int] = (1, 64, 1024), seconds: float = 1.0, rounds: int = 3
) -> EnvBenchResult:
    """Interleave ``rounds`` measurements of mpe2 and of the core at each batch size.

    Raises :class:`~ugvbench.env.mpe2_compat.MPE2Unavailable` (with the fix) before measuring
    anything when mpe2 cannot be imported.
    """
    reference = describe(simple_spread())
    mpe: list[float] = []
    core: dict[int, list[float]] = {b: [] for b in batch_sizes}
    for r in range(rounds):
        mpe.append(measure_mpe2(seconds, seed=r))
        for b in batch_sizes:
            core[b].append(measure_core(b, seconds, seed=r))
    mpe_rate = float(np.median(mpe))
    rates = {b: float(np.median(v)) for b, v in core.items()}
    return EnvBenchResult(
        mpe2_steps_per_s=mpe_rate,
        core_steps_per_s=rates,
        ratio_vs_mpe2={b: v / mpe_rate for b, v in rates.items()},
        seconds_per_measurement=seconds,
        rounds=rounds,
        reference=reference,
        machine=machine(),
    )
