"""One run: (scenario, algorithm config, seed, budget) -> tables and final weights.

A run knows nothing of dispatch or storage: it takes a :class:`RunConfig` and returns a
:class:`RunResult`. It is a pure function of its config (wall-clock columns aside): torch runs
on ``threads`` threads (1 by default), the learner's generators derive from the seed, and every
training episode's environment is seeded by (seed, episode index), so the episodes a run sees
do not depend on how many environments are stepped together.

Tables (pandas DataFrames):
- ``episodes``: one row per training episode: the SPEC 6 metrics and the hyperparameters in
  force (``hp_*``, GA-MADDPG's genome);
- ``updates``: one row per gradient step and agent: losses, environment transitions so far,
  and the hyperparameters in force;
- ``evals``: every ``eval_every`` episodes, ``eval_episodes`` deterministic episodes on fixed
  evaluation seeds (the same for every run and method), one row each;
- ``trajectories``: the paths of the final evaluation's first :data:`TRAJECTORY_EPISODES`
  episodes (paper Fig. 8): one row per step and vehicle (UGVs with their SIR, mobile BSs), and
  one row at step 0 per obstacle and target, which do not move.
"""

from __future__ import annotations

import copy
import json
import time
from collections.abc import Callable
from dataclasses import InitVar, asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
import torch

from ugvbench.algos.base import RECORD_COLUMNS, Learner, UpdateRecord
from ugvbench.algos.registry import get, make_config
from ugvbench.config_values import check_pettingzoo_args
from ugvbench.env import scenario_config
from ugvbench.env.pz_batch import is_pettingzoo_scenario
from ugvbench.experiment.checkpoint import (
    CheckpointError,
    Checkpointing,
    Interrupted,
    LiveTables,
    clear_run_folder,
    pack_rows,
    read_checkpoint,
    remove_leftovers,
    unpack_rows,
    write_checkpoint,
)
from ugvbench.experiment.divergence import DivergedError, bounds_for, check_record, check_returns
from ugvbench.experiment.envs import TRAJECTORY_COLUMNS, RunEnv, make_run_env
from ugvbench.fields import FieldError, as_tuples

__all__ = [
    "EVAL_SEED",
    "RUN_LIMITS",
    "TRAJECTORY_EPISODES",
    "WALL_COLUMNS",
    "Checkpointing",
    "DivergedError",
    "Interrupted",
    "RunConfig",
    "RunResult",
    "batch_schedule",
    "budget_problem",
    "episode_length",
    "play",
    "run",
]

#: Root of the evaluation seeds: evaluation episode i is seeded by SeedSequence([EVAL_SEED, i]).
EVAL_SEED = 20_240_601
#: Columns that hold wall-clock times; everything else is a pure function of the RunConfig.
WALL_COLUMNS = ("wall_s",)
#: Final-evaluation episodes whose paths are kept (the ``trajectories`` table, Fig. 8).
TRAJECTORY_EPISODES = 4

#: ``progress(episodes_done, episodes, mean return of the last batch, mean return of the
#: last evaluation (NaN before the first))``, after every batch of training episodes
ProgressFn = Callable[[int, int, float, float], None]

#: The bounds of a run's integer settings (a typo such as ``seeds = 10**9`` is named at once).
RUN_LIMITS: dict[str, tuple[int, int]] = {
    "seed": (0, 2**32 - 1),
    "episodes": (1, 10_000_000),
    "num_envs": (1, 4_096),
    "eval_every": (0, 10_000_000),
    "eval_episodes": (0, 10_000),
    "threads": (1, 256),
}


def _overrides_key(overrides: dict[str, Any]) -> str:
    return json.dumps(overrides, sort_keys=True, default=repr)


@dataclass
class RunConfig:
    """Everything a run depends on.

    Built, it is validated, its method's config too (:func:`make_config`), made once and
    carried (:attr:`method_config`); ``algo_config`` (not a field) hands over a config already
    made from ``algo_overrides`` (a planned run's: :func:`ugvbench.experiment.spec.plan_runs`
    makes one per method and variant), so that it is not made again."""

    algorithm: str = "maddpg"
    scenario: str = "main"
    seed: int = 0
    episodes: int = 2000
    num_envs: int = 64
    eval_every: int = 0  # 0: episodes // 10 (at least 1)
    eval_episodes: int = 10
    env_overrides: dict[str, Any] = field(default_factory=dict)
    algo_overrides: dict[str, Any] = field(default_factory=dict)
    threads: int = 1
    algo_config: InitVar[Any] = None

    def __post_init__(self, algo_config: Any) -> None:
        for name, (low, high) in RUN_LIMITS.items():
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool):
                raise FieldError(name, f"must be an integer, got {value!r}")
            if not low <= value <= high:
                raise FieldError(name, f"must lie in [{low:,}, {high:,}], got {value:,}")
        entry = get(self.algorithm)  # an unknown name is named with the known ones
        if algo_config is None:
            algo_config = make_config(self.algorithm, **self.algo_overrides)  # a FieldError
        elif not isinstance(algo_config, entry.config) or any(
            getattr(algo_config, k) != as_tuples(v) for k, v in self.algo_overrides.items()
        ):
            raise ValueError(f"algo_config: not {self.algorithm}'s config of {self.algo_overrides}")
        self._remember(algo_config)
        if is_pettingzoo_scenario(self.scenario):  # its arguments are checked when it is built
            check_pettingzoo_args(self.env_overrides)
        else:
            scenario_config(self.scenario, **self.env_overrides)  # ConfigError naming the field

    @property
    def method_config(self) -> Any:
        """The method's validated config, a copy (a learner may change its own): the one made
        when this config was built, made again only if its algorithm or overrides have been
        changed since."""
        algorithm, key, made = self._made
        if (algorithm, key) != (self.algorithm, _overrides_key(self.algo_overrides)):
            made = make_config(self.algorithm, **self.algo_overrides)
            self._remember(made)
        return copy.copy(made)

    def _remember(self, config: Any) -> None:
        # an attribute, not a field: asdict(), which a run records, leaves it out
        self._made = (self.algorithm, _overrides_key(self.algo_overrides), config)

    @property
    def resolved_eval_every(self) -> int:
        """Episodes between evaluations."""
        return self.eval_every or max(1, self.episodes // 10)


@dataclass
class RunResult:
    """The tables of a run, its final policy weights and where its time went."""

    episodes: pd.DataFrame
    updates: pd.DataFrame
    evals: pd.DataFrame
    trajectories: pd.DataFrame
    policy: dict[str, torch.Tensor]
    timing: dict[str, float]
    config: dict[str, Any]


def _episode_seeds(root: int, first: int, n: int) -> list[np.random.SeedSequence]:
    return [np.random.SeedSequence([root, 1, first + i]) for i in range(n)]


#: Called after each evaluation with the learner, the run environment and the episodes done.
EvaluateHook = Callable[[Learner, RunEnv, int], None]


class _Loop:
    """The training loop's state; one method per phase so that each reads on its own."""

    def __init__(self, cfg: RunConfig, on_evaluate: EvaluateHook | None = None) -> None:
        self.cfg = cfg
        self.on_evaluate = on_evaluate
        config = cfg.method_config
        learner_cls = get(cfg.algorithm).learner
        self.env = make_run_env(
            cfg.scenario, cfg.env_overrides, learner_cls.uses_discrete_actions(config)
        )
        self.learner: Learner = learner_cls(self.env.spec, config, cfg.seed)
        #: how large a loss or return may grow before the run is diverged (divergence.py)
        self.bounds = bounds_for(getattr(self.env, "env_config", None))
        # learn_s: the learner's observe and end_episodes calls; store_s (and store_steps, a
        # count): the observe calls that took no gradient step, the replay writes alone
        self.timing = {
            "env_s": 0.0,
            "act_s": 0.0,
            "learn_s": 0.0,
            "eval_s": 0.0,
            "store_s": 0.0,
            "store_steps": 0,
        }
        self.episode_rows: list[dict[str, Any]] = []
        self.update_rows: list[dict[str, Any]] = []
        self.eval_rows: list[dict[str, Any]] = []
        self.trajectory_frames: list[pd.DataFrame] = []
        self.start = time.perf_counter()

    @property
    def last_evaluation(self) -> float:
        """The mean return of the latest evaluation's episodes (NaN before the first)."""
        rows = self.eval_rows
        if not rows:
            return float("nan")
        last = [r["return"] for r in rows[-self.cfg.eval_episodes :]]
        return float(np.mean(last))

    @property
    def tables(self) -> dict[str, list[dict[str, Any]]]:
        """The rows so far of the tables that grow during training."""
        return {"episodes": self.episode_rows, "updates": self.update_rows, "evals": self.eval_rows}

    def state_dict(self, done: int, round_: int) -> dict[str, Any]:
        """The loop between batches, whole: what a checkpoint holds (:mod:`.checkpoint`)."""
        return {
            "learner": self.learner.state_dict(),
            "torch_rng": torch.get_rng_state(),
            "done": done,
            "round": round_,
            "timing": dict(self.timing),
            "elapsed_s": time.perf_counter() - self.start,
            "tables": {name: pack_rows(rows) for name, rows in self.tables.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> tuple[int, int]:
        """Continue from :meth:`state_dict`; returns (episodes done, evaluation round)."""
        self.learner.load_state_dict(state["learner"])
        torch.set_rng_state(state["torch_rng"])
        self.timing.update(state["timing"])
        self.start = time.perf_counter() - state["elapsed_s"]
        tables = {name: unpack_rows(packed) for name, packed in state["tables"].items()}
        self.episode_rows = tables["episodes"]
        self.update_rows = tables["updates"]
        self.eval_rows = tables["evals"]
        return state["done"], state["round"]

    def train_batch(self, first: int, b: int) -> dict[str, np.ndarray]:
        """Episodes ``first .. first + b - 1``, stepped together; returns their metrics."""
        envs, learner, t = self.env.batch(b), self.learner, self.timing
        tick = time.perf_counter()
        obs = envs.reset(_episode_seeds(self.cfg.seed, first, b))
        t["env_s"] += time.perf_counter() - tick
        learner.begin_episodes(b, explore=True)
        acc = self.env.accumulator(b)
        hp = {f"hp_{k}": v for k, v in learner.hyperparameters().items()}
        for _ in range(self.env.max_steps):
            t0 = time.perf_counter()
            actions = learner.act(obs, explore=True)
            t1 = time.perf_counter()
            next_obs, reward, done, info = envs.step(actions)
            t2 = time.perf_counter()
            records = learner.observe(obs, actions, reward, next_obs, done)
            t3 = time.perf_counter()
            t["act_s"] += t1 - t0
            t["env_s"] += t2 - t1
            t["learn_s"] += t3 - t2
            if not records:
                t["store_s"] += t3 - t2
                t["store_steps"] += 1
            acc.add(reward, info)
            obs = next_obs
            self.log_updates(records, hp, first + b)
        metrics = acc.result()
        check_returns(metrics["return"], first, self.bounds)
        wall = time.perf_counter() - self.start
        for i in range(b):
            row = {"episode": first + i, **{k: float(v[i]) for k, v in metrics.items()}}
            self.episode_rows.append({**row, **hp, "wall_s": wall})
        tick = time.perf_counter()
        self.log_updates(learner.end_episodes(first + b, metrics["return"]), hp, first + b)
        t["learn_s"] += time.perf_counter() - tick
        return metrics

    def log_updates(self, records: list[UpdateRecord], hp: dict[str, float], episode: int) -> None:
        """The update table's rows: each record with the transitions so far and ``hp`` (the
        hyperparameters in force for the batch), unless the record gives its step's own.
        A non-finite loss, or one beyond its bound (:mod:`ugvbench.experiment.divergence`), is
        :class:`DivergedError` (``episode``: the batch's last)."""
        for r in records:
            check_record(r, episode, self.bounds)
            self.update_rows.append({**r, "transitions": self.learner.transitions, **hp, **r})

    def evaluate(self, after: int, round_: int, record_paths: bool = False) -> None:
        """Deterministic episodes on the fixed evaluation seeds (``record_paths``: keep the
        first :data:`TRAJECTORY_EPISODES` episodes' paths)."""
        n = self.cfg.eval_episodes
        if n == 0:
            return
        tick = time.perf_counter()
        keep = TRAJECTORY_EPISODES if record_paths else 0
        metrics, paths = play(self.learner, self.env, n, keep_paths=keep)
        self.trajectory_frames += paths
        check_returns(metrics["return"], after, self.bounds, evaluation=True)
        for i in range(n):
            row = {"eval_round": round_, "after_episodes": after, "eval_episode": i}
            self.eval_rows.append({**row, **{k: float(v[i]) for k, v in metrics.items()}})
        self.timing["eval_s"] += time.perf_counter() - tick
        if self.on_evaluate is not None:
            self.on_evaluate(self.learner, self.env, after)


def play(
    learner: Learner, env: RunEnv, n: int, first_seed: int = 0, keep_paths: int = 0
) -> tuple[dict[str, np.ndarray], list[pd.DataFrame]]:
    """``n`` deterministic episodes of ``learner`` on ``env``, stepped together, on the
    evaluation seeds ``first_seed .. first_seed + n - 1`` (episode i seeded by
    ``SeedSequence([EVAL_SEED, 1, first_seed + i])``; a run's evaluations use 0 .. n - 1).
    Returns the episodes' metrics (SPEC 6, (n,) each) and, for the first ``keep_paths``
    episodes, their paths, one frame per step (:meth:`RunEnv.paths`; static entities at 0)."""
    envs = env.batch(n)
    obs = envs.reset(_episode_seeds(EVAL_SEED, first_seed, n))
    learner.begin_episodes(n, explore=False)
    acc = env.accumulator(n)
    keep = min(n, keep_paths)
    frames: list[pd.DataFrame] = []

    def record(step: int) -> None:
        frame = env.paths(n, keep, step) if keep else None
        if frame is not None:
            frames.append(frame)

    record(0)
    for t in range(1, env.max_steps + 1):
        obs, reward, _, info = envs.step(learner.act(obs, explore=False))
        acc.add(reward, info)
        record(t)
    return acc.result(), frames


def episode_length(cfg: RunConfig) -> int:
    """Steps per episode of the run's environment (a PettingZoo one is built to ask it)."""
    if is_pettingzoo_scenario(cfg.scenario):
        discrete = get(cfg.algorithm).learner.uses_discrete_actions(cfg.method_config)
        return make_run_env(cfg.scenario, cfg.env_overrides, discrete).max_steps
    return scenario_config(cfg.scenario, **cfg.env_overrides).max_steps


def budget_problem(cfg: RunConfig) -> str | None:
    """Why the run would train nothing, or None: a learning method whose budget never
    reaches its first gradient step (an off-policy replay that never fills to
    ``learning_starts``). Reference policies train nothing by design."""
    entry = get(cfg.algorithm)
    if not entry.learner.trains:
        return None
    config = cfg.method_config
    steps = episode_length(cfg)
    if entry.learner.planned_updates(config, cfg.episodes, cfg.num_envs, steps):
        return None
    transitions = cfg.episodes * steps
    starts = getattr(config, "learning_starts", None)
    why = f"its {cfg.episodes:,} episodes give {transitions:,} transitions"
    if starts is not None:
        why += f", and learning starts at {starts:,} (learning_starts)"
    high = cfg.episodes * 2  # the fewest episodes that train, by doubling then bisection
    while high <= RUN_LIMITS["episodes"][1] and not entry.learner.planned_updates(
        config, high, cfg.num_envs, steps
    ):
        high *= 2
    low = cfg.episodes
    while high - low > 1:
        mid = (low + high) // 2
        if entry.learner.planned_updates(config, mid, cfg.num_envs, steps):
            high = mid
        else:
            low = mid
    fix = f"give at least {high:,} episodes" + (", or a smaller learning_starts" if starts else "")
    return f"{cfg.algorithm} would take no gradient step: {why}; {fix}"


def batch_schedule(episodes: int, num_envs: int, eval_every: int) -> list[tuple[int, bool]]:
    """The training loop's schedule: each batch's number of episodes (``num_envs``, the last
    one what is left) and whether an evaluation follows it (once ``eval_every`` more episodes
    are done, and after the last batch; one more precedes the first). The cost model
    (:mod:`ugvbench.experiment.cost`) prices runs from it."""
    schedule, done, next_eval = [], 0, eval_every
    while done < episodes:
        b = min(num_envs, episodes - done)
        done += b
        evaluate = done >= next_eval or done == episodes
        while next_eval <= done:
            next_eval += eval_every
        schedule.append((b, evaluate))
    return schedule


def run(
    cfg: RunConfig,
    progress: ProgressFn | None = None,
    on_evaluate: EvaluateHook | None = None,
    checkpoint: Checkpointing | None = None,
    tensorboard: Path | None = None,
) -> RunResult:
    """Train one run; ``progress`` (:data:`ProgressFn`) after every batch;
    ``on_evaluate(learner, env, episodes_done)`` after each evaluation (e.g. a diagnostic;
    it must leave the learner as it found it, so that the run stays a function of cfg).

    ``checkpoint``: grow the tables in its folder and checkpoint there, starting from the
    folder's checkpoint when there is one (:mod:`ugvbench.experiment.checkpoint`); the result
    is the same as without. A stop signal ends the run with :class:`Interrupted` after a
    checkpoint. ``tensorboard``: a folder for TensorBoard logs of the run
    (:mod:`ugvbench.experiment.tensorboard`)."""
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(cfg.threads)
    board = None
    try:
        loop = _Loop(cfg, on_evaluate)
        done, round_ = 0, 0
        live, resumed = _start(cfg, checkpoint)
        if resumed is not None:
            done, round_ = loop.load_state_dict(resumed)
        if tensorboard is not None:
            from ugvbench.experiment.tensorboard import TensorBoardLog

            board = TensorBoardLog(tensorboard, start=done)
        if done == 0:
            loop.evaluate(0, round_)
            if board is not None:
                board.evaluation(0, loop.eval_rows)
        passed = 0
        for b, evaluate in batch_schedule(cfg.episodes, cfg.num_envs, cfg.resolved_eval_every):
            passed += b
            if passed <= done:  # batches a resumed run has done
                continue
            if board is not None:  # where this batch's rows begin
                seen = (len(loop.episode_rows), len(loop.update_rows), len(loop.eval_rows))
            metrics = loop.train_batch(done, b)
            done += b
            if evaluate:
                round_ += 1
                loop.evaluate(done, round_, record_paths=done == cfg.episodes)
            if board is not None:
                board.batch(done, loop.episode_rows[seen[0] :], loop.update_rows[seen[1] :])
                if evaluate:
                    board.evaluation(done, loop.eval_rows[seen[2] :])
            if progress is not None:
                ret = float(metrics["return"].mean())
                progress(done, cfg.episodes, ret, loop.last_evaluation)
            if live is not None:
                live.after_batch(loop, done, round_)
        timing = dict(loop.timing, total_s=time.perf_counter() - loop.start)
        return RunResult(
            episodes=pd.DataFrame(loop.episode_rows),
            updates=pd.DataFrame(loop.update_rows, columns=_update_columns(loop)),
            evals=pd.DataFrame(loop.eval_rows),
            trajectories=_trajectories(loop.trajectory_frames),
            policy=loop.learner.policy_state_dict(),
            timing=timing,
            config={
                "run": asdict(cfg),
                "env": loop.env.config(),
                "algorithm": asdict(loop.learner.config),
            },
        )
    finally:
        if board is not None:
            board.close()
        torch.set_num_threads(previous_threads)


class _Live:
    """A run's folder while it trains: its growing tables, its checkpoints (the cadence of
    :class:`Checkpointing`) and the checkpoint it resumes from."""

    def __init__(self, cfg: RunConfig, checkpoint: Checkpointing) -> None:
        self.cfg, self.checkpoint = cfg, checkpoint
        self.config = asdict(cfg)
        self.tables = LiveTables(checkpoint.folder)
        self.last = 0  # episodes at the last checkpoint

    def after_batch(self, loop: _Loop, done: int, round_: int) -> None:
        """Flush the tables when due; checkpoint when due or asked to stop (never at the end)."""
        c = self.checkpoint
        due = c.every > 0 and done // c.every > self.last // c.every
        if done < self.cfg.episodes and (due or c.stop):
            self.tables.flush(loop.tables)
            state = loop.state_dict(done, round_)
            write_checkpoint(c.folder, self.config, done, state, self.tables)
            self.last = done
            if c.stop:
                raise Interrupted(done, c.folder)
        elif time.monotonic() - self.tables.last_flush >= c.flush_s or done == self.cfg.episodes:
            self.tables.flush(loop.tables)


def _start(
    cfg: RunConfig, checkpoint: Checkpointing | None
) -> tuple[_Live | None, dict[str, Any] | None]:
    """The run's folder made ready, and the state to resume from: the folder's checkpoint, or
    None (the folder emptied of what an earlier start left)."""
    if checkpoint is None:
        return None, None
    live = _Live(cfg, checkpoint)
    checkpoint.folder.mkdir(parents=True, exist_ok=True)
    remove_leftovers(checkpoint.folder)
    found = None
    if checkpoint.resume:
        try:
            found = read_checkpoint(checkpoint.folder, live.config)
        except CheckpointError:
            if checkpoint.on_refused == "error":
                raise
    if found is None:
        clear_run_folder(checkpoint.folder)
        checkpoint.folder.mkdir(parents=True, exist_ok=True)
        return live, None
    state, meta = found
    live.tables.resume(meta["parts"], meta["rows"])
    live.last = int(meta["episodes"])
    return live, state


def _update_columns(loop: _Loop) -> list[str] | None:
    """Column names for an empty updates table (no gradient step fell due)."""
    if loop.update_rows:
        return None
    learner = loop.learner
    hp = [f"hp_{k}" for k in learner.hyperparameter_names]
    return [*RECORD_COLUMNS, *learner.record_columns, "transitions", *hp]


def _trajectories(frames: list[pd.DataFrame]) -> pd.DataFrame:
    if not frames:
        return pd.DataFrame(columns=TRAJECTORY_COLUMNS)
    out = pd.concat(frames, ignore_index=True)
    return out.sort_values(["eval_episode", "entity", "index", "step"], ignore_index=True)
