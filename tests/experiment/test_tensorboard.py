"""TensorBoard logs of a run, read back with TensorBoard's own reader."""

from pathlib import Path

import numpy as np
import pytest
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

from ugvbench.experiment.checkpoint import Checkpointing
from ugvbench.experiment.runner import run

from .test_checkpoint import _cfg  # the same small runs


def _scalars(folder: Path) -> dict[str, list[tuple[int, float]]]:
    acc = EventAccumulator(str(folder))
    acc.Reload()
    return {t: [(e.step, e.value) for e in acc.Scalars(t)] for t in acc.Tags()["scalars"]}


def test_a_run_logs_training_evaluation_losses_and_genes(tmp_path):
    result = run(_cfg("ga-maddpg"), tensorboard=tmp_path)
    logged = _scalars(tmp_path)
    assert {"train/return", "train/targets_covered", "eval/return", "loss/critic_loss"} <= set(
        logged
    )
    assert {"hp/actor_lr", "hp/batch_size", "hp/noise_std"} <= set(logged)
    assert [s for s, _ in logged["train/return"]] == [4, 8, 12, 16, 20, 24]
    evals = result.evals.groupby("after_episodes")["return"].mean()
    steps, values = zip(*logged["eval/return"], strict=True)
    assert list(steps) == list(evals.index)
    np.testing.assert_allclose(values, evals.to_numpy(), rtol=1e-6)  # float32 in the events


def test_a_resumed_run_logs_each_episode_once(tmp_path):
    class Stop(Exception):
        pass

    def stop(done, total, ret, ev):
        if done == 16:
            raise Stop  # after the checkpoint at 12: episodes 13-16 are logged twice

    board, saving = tmp_path / "tb", Checkpointing(tmp_path / "run", every=12)
    with pytest.raises(Stop):
        run(_cfg("maddpg"), progress=stop, checkpoint=saving, tensorboard=board)
    run(_cfg("maddpg"), checkpoint=Checkpointing(tmp_path / "run", every=12), tensorboard=board)
    steps = [s for s, _ in _scalars(board)["train/return"]]
    assert steps == [4, 8, 12, 16, 20, 24]
