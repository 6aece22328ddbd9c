"""Replacing a stored run (a ``--force`` rerun) is one step: killed at any write, or out of
disk space, the store holds the run stored before or the new one, complete, never neither."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pandas as pd
import pytest

from ugvbench.experiment.runner import RunConfig, RunResult
from ugvbench.experiment.spec import PlannedRun
from ugvbench.experiment.store import ExperimentStore, WriteError

from ..killing import write_killed_at

RUN = PlannedRun(
    "main-comparison",
    "main",
    "zero",
    0,
    RunConfig(algorithm="zero", scenario="main", seed=0, episodes=200),
    "replaced-run",
    "smoke",
)


def _result(level: float) -> RunResult:
    episodes = pd.DataFrame({"episode": [0, 1, 2], "return": [level, level + 1, level + 2]})
    evals = pd.DataFrame(
        {"eval_round": [0], "after_episodes": [3], "eval_episode": [0], "return": [level]}
    )
    return RunResult(
        episodes=episodes,
        updates=pd.DataFrame({"update": [], "agent": [], "transitions": []}),
        evals=evals,
        trajectories=pd.DataFrame({"eval_episode": [], "step": [], "entity": []}),
        policy={},
        timing={"total_s": 1.0},
        config={"env": {}},
    )


def _returns(root: Path) -> list[float]:
    store = ExperimentStore(root, RUN.experiment)
    state = store.check(RUN.run_id)
    assert state.status == "complete", state.reason
    return store.read("episodes", strict=True)["return"].tolist()


def test_a_replace_killed_at_every_write_leaves_the_old_run_or_the_new(tmp_path):
    root = tmp_path / "results"
    store = ExperimentStore(root, RUN.experiment)
    store.check_schema(create=True)
    store.write_run(RUN, _result(0.0), "2026-01-01")
    old, new = [0.0, 1.0, 2.0], [100.0, 101.0, 102.0]
    seen, kill_at = [], 0
    while True:
        finished = write_killed_at(
            kill_at, lambda: store.write_run(RUN, _result(100.0), "2026-01-01")
        )
        assert _returns(root) in (old, new), kill_at  # complete, old or new
        seen.append(_returns(root) == new)
        if finished:  # every rename was tried
            break
        store.write_run(RUN, _result(0.0), "2026-01-01")  # the old run again, for the next
        kill_at += 1
    assert kill_at >= 6  # a rename per file and the commit: every step was killed once
    assert seen[0] is False and seen[-1] is True  # killed before the commit: old; after: new
    leftovers = [p.name for p in (root / RUN.experiment).rglob(".*") if p.name != ".lock"]
    assert leftovers == [], leftovers


def test_a_full_disk_during_a_replace_keeps_the_run_stored_before(tmp_path, monkeypatch):
    root = tmp_path / "results"
    store = ExperimentStore(root, RUN.experiment)
    store.check_schema(create=True)
    store.write_run(RUN, _result(0.0), "2026-01-01")
    real, calls = os.fsync, {"n": 0}

    def full(fd):
        calls["n"] += 1
        if calls["n"] == 3:  # the third file of the new run
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(fd)

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(WriteError, match=r"no space left.*what was stored before is intact"):
        store.write_run(RUN, _result(100.0), "2026-01-01")
    monkeypatch.undo()
    assert _returns(root) == [0.0, 1.0, 2.0]
    leftovers = [p.name for p in (root / RUN.experiment).rglob(".*") if p.name != ".lock"]
    assert leftovers == [], leftovers
