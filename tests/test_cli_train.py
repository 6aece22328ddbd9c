"""``ugvbench train`` as a user meets it: watched in a log, stopped with Ctrl-C, resumed, and
protected against overwriting a run or training nothing."""

import json
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest
import torch
from typer.testing import CliRunner

from ugvbench.cli import DEFAULT_CHECKPOINT_EVERY, app
from ugvbench.experiment.checkpoint import DEFAULT_CHECKPOINT_EVERY as CHECKPOINT_EVERY
from ugvbench.experiment.run_files import RUN_FILES

SMALL = ["--set", "batch_size=16", "--set", "learning_starts=50", "--set", "update_every=5"]
TRAIN = ["train", "--algorithm", "maddpg", "--num-envs", "4", "--eval-every", "100", *SMALL]


def _said(res) -> str:
    return " ".join(res.output.split())


def _tables(folder):
    out = {}
    for t in ("episodes", "updates", "evals", "trajectories"):
        out[t] = pd.read_parquet(folder / f"{t}.parquet").drop(columns=["wall_s"], errors="ignore")
    return out


def test_the_cli_default_cadence_is_the_checkpoint_modules():
    assert DEFAULT_CHECKPOINT_EVERY == CHECKPOINT_EVERY


@pytest.mark.slow
def test_ctrl_c_checkpoints_and_resume_finishes_the_same_run(tmp_path):
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    res = CliRunner().invoke(app, [*TRAIN, "--episodes", "400", "--out", str(whole)])
    assert res.exit_code == 0, res.output
    cmd = [sys.executable, "-m", "ugvbench.cli", *TRAIN, "--episodes", "400"]
    cmd += ["--out", str(stopped), "--checkpoint-every", "0"]
    log = tmp_path / "log"
    with open(log, "w") as f:
        proc = subprocess.Popen(cmd, stdout=f, stderr=f)
    live = stopped / "live" / "episodes"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and "episode 4/400" not in log.read_text():
        time.sleep(0.02)  # the first progress line: training is under way
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=120) == 130
    said = " ".join(log.read_text().split())
    assert f"`ugvbench train --resume {stopped}` continues" in said, said
    record = json.loads((stopped / "checkpoint.json").read_text())
    assert 0 < record["episodes"] < 400
    assert len(pd.read_parquet(live)) == record["episodes"]  # the tables so far
    res = CliRunner().invoke(app, ["train", "--resume", str(stopped)])
    assert res.exit_code == 0, res.output
    assert f"resuming maddpg main seed 0 at episode {record['episodes']:,} of 400" in _said(res)
    assert sorted(p.name for p in stopped.iterdir()) == sorted(RUN_FILES)  # no checkpoint left
    a, b = _tables(whole), _tables(stopped)
    for t in a:
        pd.testing.assert_frame_equal(a[t], b[t], check_exact=True)
    pa, pb = (torch.load(f / "policy.pt", weights_only=True) for f in (whole, stopped))
    assert all(torch.equal(pa[k], pb[k]) for k in pa)


def test_a_log_gets_progress_lines_and_the_timing_says_what_it_times(tmp_path):
    res = CliRunner().invoke(app, [*TRAIN, "--episodes", "40", "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    said = _said(res)
    assert "maddpg main seed 0: episode 4/40 (10%) · return" in said
    assert "episode 40/40 (100%)" in said and "episodes/s · ETA 0:00:00" in said
    assert "the mean of 10 episodes after 40 training episodes; the run took" in said
    assert "(of which evaluations" in said


def test_an_existing_run_is_replaced_only_with_force(tmp_path):
    out = tmp_path / "o"
    args = [*TRAIN, "--episodes", "8", "--out", str(out)]
    assert CliRunner().invoke(app, args).exit_code == 0
    before = (out / "run.json").read_bytes()
    res = CliRunner().invoke(app, [*args, "--seed", "1"])
    assert res.exit_code == 2
    assert "holds a finished run (run.json); --force replaces it (nothing was changed)" in _said(
        res
    )
    assert (out / "run.json").read_bytes() == before
    res = CliRunner().invoke(app, [*args, "--seed", "1", "--force"])
    assert res.exit_code == 0, res.output
    assert json.loads((out / "run.json").read_text())["config"]["run"]["seed"] == 1


def test_resume_takes_no_other_settings_and_needs_a_checkpoint(tmp_path):
    res = CliRunner().invoke(app, ["train", "--resume", str(tmp_path), "--episodes", "5"])
    assert res.exit_code == 2
    assert "--resume continues a run with its own config; --episodes cannot be given" in _said(res)
    res = CliRunner().invoke(app, ["train", "--resume", str(tmp_path)])
    assert res.exit_code == 2 and f"--resume {tmp_path}: no checkpoint there" in _said(res)
    res = CliRunner().invoke(app, ["train", "--out", str(tmp_path)])
    assert res.exit_code == 2 and "--algorithm: train needs a method" in _said(res)


def test_a_budget_that_never_trains_is_named_before_training(tmp_path):
    args = ["train", "--algorithm", "maddpg", "--episodes", "8", "--num-envs", "4"]
    res = CliRunner().invoke(app, [*args, "--out", str(tmp_path / "o")])
    assert res.exit_code == 0, res.output
    assert (
        "warning: maddpg would take no gradient step: its 8 episodes give 200 transitions, "
        "and learning starts at 12,800 (learning_starts); give at least 512 episodes"
    ) in _said(res)
    assert len(pd.read_parquet(tmp_path / "o" / "updates.parquet")) == 0
    res = CliRunner().invoke(app, [*args, "--algorithm", "zero", "--out", str(tmp_path / "z")])
    assert "warning" not in res.output  # a reference policy trains nothing by design
