"""``ugvbench bench checkpoint``: what checkpoints cost a paper-scale run, in time and on disk.

For each method, a paper-scale run of ``main`` (60,000 episodes, 64 environments, Table 1's
config) is set up in this process, and then, side by side:

- the reference: ``batches`` training batches of 64 episodes, timed once the replay holds what
  it holds at the run's last checkpoint (so gradient steps are on, at full minibatch cost);
- each checkpoint the run takes (every ``every`` episodes): the replay filled to what the run
  holds then (synthetic transitions, as many as the run would have stored: min(25 x
  episodes, capacity)), the tables' rows so far, the growing tables' flush, and the checkpoint
  written (state, ``torch.save``, sha256, the commit rename) into a scratch folder.

The overhead is the checkpoints' seconds over the run's training seconds (938 batches at the
measured batch time; evaluations not counted, so it is an upper bound); the size is each
checkpoint's bytes against the replay's rows in use plus the networks' bytes.
"""

from __future__ import annotations

import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ugvbench.algos.core.episode_replay import EpisodeReplayBuffer
from ugvbench.algos.core.replay import ReplayBuffer
from ugvbench.experiment.checkpoint import DEFAULT_CHECKPOINT_EVERY, LiveTables, write_checkpoint
from ugvbench.experiment.runner import RunConfig, _Loop, batch_schedule

__all__ = ["CheckpointBenchResult", "run_checkpoint_bench"]

#: The paper-scale run (main-comparison's paper scale).
PAPER = {"episodes": 60_000, "num_envs": 64, "eval_every": 1000, "eval_episodes": 20}


@dataclass
class CheckpointBenchResult:
    """One method's measurements (seconds, bytes)."""

    algorithm: str
    every: int
    batch_s: float
    run_s: float
    checkpoint_s: list[float]
    sizes: list[int]
    bound: list[int]

    @property
    def overhead(self) -> float:
        """The checkpoints' share of the run's training time."""
        return sum(self.checkpoint_s) / self.run_s

    @property
    def size_ratio(self) -> float:
        """The largest checkpoint against the replay in use plus the networks."""
        return max(s / b for s, b in zip(self.sizes, self.bound, strict=True))


def _replay(learner: Any) -> Any:
    buffer = getattr(learner, "buffer", None)
    return buffer if isinstance(buffer, ReplayBuffer | EpisodeReplayBuffer) else None


def _fill(buffer: Any, transitions: int, rng: np.random.Generator) -> int:
    """Fill ``buffer`` as a run that has stored ``transitions`` would be; its bytes in use."""
    if isinstance(buffer, EpisodeReplayBuffer):
        rows = min(transitions // buffer.episode_length, buffer.capacity)
        buffer.episodes, buffer.transitions = rows, rows * buffer.episode_length
    else:
        rows = min(transitions, buffer.capacity)
        buffer.size, buffer._next = rows, rows % buffer.capacity
    used = 0
    for name in buffer.filled_arrays:
        arr = getattr(buffer, name)
        arr[:rows] = rng.standard_normal(arr[:rows].shape, dtype=np.float32)
        used += arr[:rows].nbytes
    return used


def _network_bytes(learner: Any) -> int:
    seen, total = set(), 0
    for value in vars(learner).values():
        if isinstance(value, torch.nn.Module):
            for t in value.state_dict().values():
                if t.data_ptr() not in seen:
                    seen.add(t.data_ptr())
                    total += t.numel() * t.element_size()
    return total


def run_checkpoint_bench(
    algorithms: list[str],
    every: int = DEFAULT_CHECKPOINT_EVERY,
    batches: int = 3,
    episodes: int = PAPER["episodes"],
) -> list[CheckpointBenchResult]:
    """Measure each method's checkpoints at the paper scale (see the module docstring;
    ``episodes``: a shorter run, for tests)."""
    out = []
    torch.set_num_threads(1)
    for algorithm in algorithms:
        cfg = RunConfig(algorithm=algorithm, scenario="main", **{**PAPER, "episodes": episodes})
        loop = _Loop(cfg)
        rng = np.random.default_rng(0)
        steps = loop.env.max_steps
        points = list(range(every, cfg.episodes, every)) if every else []
        buffer = _replay(loop.learner)
        # the reference: training batches with the replay as full as at the last checkpoint
        last = points[-1] if points else cfg.episodes
        if buffer is not None:
            _fill(buffer, last * steps, rng)
            loop.learner.transitions = last * steps
            loop.learner._ticks = last * steps // getattr(loop.learner.config, "update_every", 1)
        loop.train_batch(last, cfg.num_envs)  # warm-up
        tick = time.perf_counter()
        for k in range(batches):
            loop.train_batch(last + (k + 1) * cfg.num_envs, cfg.num_envs)
        batch_s = (time.perf_counter() - tick) / batches
        run_s = batch_s * len(batch_schedule(cfg.episodes, cfg.num_envs, cfg.episodes))
        episode_row, update_rows = loop.episode_rows[-1], loop.update_rows[-4:]
        per_episode_updates = len(loop.update_rows) / (batches + 1) / cfg.num_envs
        times, sizes, bounds = [], [], []
        with tempfile.TemporaryDirectory(prefix="ugvbench-checkpoint-bench-") as tmp:
            folder = Path(tmp)
            live = LiveTables(folder)
            for p in points:
                used = _fill(buffer, p * steps, rng) if buffer is not None else 0
                loop.episode_rows = [dict(episode_row, episode=i) for i in range(p)]
                n_updates = int(p * per_episode_updates)
                loop.update_rows = [
                    dict(update_rows[i % len(update_rows)]) for i in range(n_updates)
                ]
                tick = time.perf_counter()
                live.flush(loop.tables)
                state = loop.state_dict(p, p // cfg.eval_every)
                path = write_checkpoint(folder, {"algorithm": algorithm}, p, state, live)
                times.append(time.perf_counter() - tick)
                sizes.append(path.stat().st_size)
                bounds.append(used + _network_bytes(loop.learner))
        out.append(CheckpointBenchResult(algorithm, every, batch_s, run_s, times, sizes, bounds))
    return out
