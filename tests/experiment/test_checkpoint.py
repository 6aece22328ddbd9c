"""Checkpoints and resume: a run killed (SIGKILL) anywhere and resumed is the run uninterrupted,
bit for bit; the tables grow as it trains; a checkpoint of another run is refused."""

import dataclasses
import json
import multiprocessing
import os
import signal
from functools import cache
from pathlib import Path

import pandas as pd
import pytest
import torch

from ugvbench.algos.registry import ALGORITHMS
from ugvbench.experiment import checkpoint as ck
from ugvbench.experiment.checkpoint import CheckpointError, Checkpointing, read_manifest
from ugvbench.experiment.runner import WALL_COLUMNS, RunConfig, RunResult, run

from .conftest import small_config

#: 24 episodes of 4 environments; off-policy learning starts after 12 (300 transitions)
SMALL = {"batch_size": 16, "learning_starts": 300, "update_every": 10, "update_population_rate": 4}
#: kill points (episodes): 8, after the checkpoint at 4 and before learning starts; 16, mid-run
EVERY = 4


def _cfg(algorithm: str) -> RunConfig:
    return small_config(algorithm, SMALL, episodes=24, num_envs=4, eval_every=8, eval_episodes=2)


@cache
def _uninterrupted(algorithm: str) -> RunResult:
    return run(_cfg(algorithm))


def _killed_child(algorithm: str, folder: str, kill_at: int, in_write: bool) -> None:
    """Train with checkpoints every EVERY episodes; SIGKILL at episode ``kill_at`` (before that
    batch's checkpoint), or, ``in_write``, in the middle of the second checkpoint's write."""
    if in_write:
        real, calls = torch.save, {"n": 0}

        def save(obj, f):
            calls["n"] += 1
            if calls["n"] == 2:
                f.write(b"PK\x03\x04" + b"\0" * 100)  # half a file under its temporary name
                f.flush()
                os.kill(os.getpid(), signal.SIGKILL)
            real(obj, f)

        ck.torch.save = save  # the checkpoint module's torch only matters: this is a child

    def progress(done: int, total: int, ret: float, evaluation: float) -> None:
        if done == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)

    run(_cfg(algorithm), progress=progress, checkpoint=Checkpointing(Path(folder), every=EVERY))
    os._exit(0)


def _kill(algorithm: str, folder: Path, kill_at: int = 0, in_write: bool = False) -> None:
    child = multiprocessing.get_context("fork").Process(
        target=_killed_child, args=(algorithm, str(folder), kill_at, in_write)
    )
    child.start()
    child.join(300)
    assert child.exitcode == -signal.SIGKILL


def _assert_identical(a: RunResult, b: RunResult) -> None:
    for t in ("episodes", "updates", "evals", "trajectories"):
        x, y = getattr(a, t), getattr(b, t)
        x, y = (d.drop(columns=[c for c in WALL_COLUMNS if c in d]) for d in (x, y))
        pd.testing.assert_frame_equal(x, y, check_exact=True)
    assert a.policy.keys() == b.policy.keys()
    for k in a.policy:
        assert torch.equal(a.policy[k], b.policy[k]), k


def _resume(algorithm: str, folder: Path) -> RunResult:
    return run(_cfg(algorithm), checkpoint=Checkpointing(folder, every=EVERY))


@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_method_killed_mid_run_resumes_bit_identical(algorithm, tmp_path):
    _kill(algorithm, tmp_path, kill_at=16)
    assert read_manifest(tmp_path)["episodes"] == 12
    _assert_identical(_uninterrupted(algorithm), _resume(algorithm, tmp_path))


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", list(ALGORITHMS))
def test_every_method_killed_early_or_in_a_checkpoint_write_resumes_bit_identical(
    algorithm, tmp_path
):
    early, writing = tmp_path / "early", tmp_path / "writing"
    _kill(algorithm, early, kill_at=8)  # checkpoint at 4: no gradient step yet (off-policy)
    assert read_manifest(early)["episodes"] == 4
    _assert_identical(_uninterrupted(algorithm), _resume(algorithm, early))
    _kill(algorithm, writing, in_write=True)  # the second checkpoint (8) is half written
    assert read_manifest(writing)["episodes"] == 4
    assert list(writing.glob(".checkpoint-*.tmp"))  # the killed writer's leftover
    _assert_identical(_uninterrupted(algorithm), _resume(algorithm, writing))
    assert not writing.exists() or not list(writing.glob(".checkpoint-*.tmp"))


def test_the_tables_grow_as_the_run_trains(tmp_path):
    seen = []

    def progress(done: int, total: int, ret: float, evaluation: float) -> None:
        live = tmp_path / "live" / "episodes"
        seen.append(len(pd.read_parquet(live)) if live.is_dir() else 0)

    cfg = _cfg("maddpg")
    run(cfg, progress=progress, checkpoint=Checkpointing(tmp_path, every=8, flush_s=0.0))
    # progress is called before each batch's flush: it sees the rows of the batches before
    assert seen == [0, 4, 8, 12, 16, 20]
    evals = pd.read_parquet(tmp_path / "live" / "evals")
    assert sorted(evals.after_episodes.unique()) == [0, 8, 16, 24]


def test_a_checkpoint_of_another_run_or_version_is_refused(tmp_path):
    _kill("maddpg", tmp_path, kill_at=16)
    other = dataclasses.replace(_cfg("maddpg"), seed=1)
    with pytest.raises(CheckpointError, match=r"another run: seed 0 \(this run's 1\)"):
        run(other, checkpoint=Checkpointing(tmp_path, every=EVERY))
    record = tmp_path / "checkpoint.json"
    meta = json.loads(record.read_text())
    record.write_text(json.dumps({**meta, "ugvbench": "0.0.1"}))
    with pytest.raises(CheckpointError, match=r"made by ugvbench 0\.0\.1"):
        _resume("maddpg", tmp_path)
    record.write_text(json.dumps(meta))
    pt = tmp_path / meta["file"]
    data = bytearray(pt.read_bytes())
    data[len(data) // 2] ^= 0xFF
    pt.write_bytes(bytes(data))
    with pytest.raises(CheckpointError, match="sha256 differs"):
        _resume("maddpg", tmp_path)
    # starting afresh is always possible, and leaves the folder as a new run's
    fresh = run(_cfg("maddpg"), checkpoint=Checkpointing(tmp_path, every=EVERY, resume=False))
    _assert_identical(_uninterrupted("maddpg"), fresh)


def test_packed_rows_come_back_as_the_same_table():
    rows = [
        {"episode": 0, "return": 1.5, "hp_lr": 0.1},
        {"episode": 1, "return": float("nan"), "extra": 3},
        {"return": 2.0, "extra": 4.5, "name": "x"},  # a mixed column, a string, missing keys
    ]
    back = ck.unpack_rows(ck.pack_rows(rows))
    assert [type(r.get("extra")) for r in back] == [type(None), int, float]
    pd.testing.assert_frame_equal(pd.DataFrame(back), pd.DataFrame(rows), check_exact=True)
    assert ck.unpack_rows(ck.pack_rows([])) == []
