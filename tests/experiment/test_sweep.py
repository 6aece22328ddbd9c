"""Sweeps: the store's layout, resume, failures, the lock, and a kill in the middle."""

import contextlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from ugvbench.algos.registry import ALGORITHMS
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore, LockedError, StoreError
from ugvbench.experiment.sweep import run_sweep
from ugvbench.simd import cpu_model, numpy_dispatch

from .conftest import stored_tables


def _runs(spec_path: Path, **kw):
    return plan_runs(load_spec(str(spec_path)), "smoke", **kw)


def test_sweep_stores_every_run_and_resumes(tiny_spec, tmp_path):
    runs = _runs(tiny_spec)
    report = run_sweep(runs, tmp_path, workers=2)
    assert len(report.completed) == 4 and not report.failed
    eps = pd.read_parquet(tmp_path / "tiny" / "episodes")
    assert {"experiment", "scenario", "algorithm", "seed", "run_id", "episode", "return"} <= set(
        eps
    )
    assert len(eps) == 4 * 16 and set(eps.scenario) == {"small-world"}
    store = ExperimentStore(tmp_path, "tiny")
    m = store.manifest(runs[0].run_id)
    assert m["status"] == "complete" and m["versions"]["ugvbench"]
    assert m["versions"]["numpy_simd"] == numpy_dispatch()  # the workers' numpy, as ours
    assert m["versions"]["cpu"] == cpu_model() and m["versions"]["cpu"] != "unknown"
    assert {"started", "ended", "host", "resolved", "rows", "git_commit"} <= set(m)
    again = run_sweep(runs, tmp_path, workers=2)
    assert len(again.skipped) == 4 and not again.completed
    forced = run_sweep(runs, tmp_path, workers=2, force=True)
    assert len(forced.completed) == 4


# a worker that raises in the fast tier; one that dies or is killed (signals) in the slow one
@pytest.mark.parametrize(
    "mode",
    [
        "raise",
        pytest.param("die", marks=pytest.mark.slow),
        pytest.param("kill", marks=pytest.mark.slow),
    ],
)
def test_a_failing_run_does_not_stop_the_others(tiny_spec, tmp_path, monkeypatch, mode):
    runs = _runs(tiny_spec, algorithms=["maddpg", "random"])
    monkeypatch.setenv("UGVBENCH_FAULT", f"{mode}:1")
    report = run_sweep(runs, tmp_path, workers=2)
    assert sorted(r.seed for r in report.completed) == [0, 0]
    assert sorted(r.seed for r, _ in report.failed) == [1, 1]
    store = ExperimentStore(tmp_path, "tiny")
    failed = store.manifest(report.failed[0][0].run_id)
    assert failed["status"] == "failed"
    expected = {"raise": "injected fault", "die": "exit code 3", "kill": "SIGKILL"}[mode]
    assert expected in failed["error"]
    assert set(store.read("episodes").seed) == {0}  # only complete runs are read
    monkeypatch.delenv("UGVBENCH_FAULT")
    retry = run_sweep(runs, tmp_path, workers=2)
    assert sorted(r.seed for r in retry.completed) == [1, 1] and len(retry.skipped) == 2
    assert set(retry.rerun.values()) == {"failed"}


def test_partial_runs_are_rerun(tiny_spec, tmp_path):
    runs = _runs(tiny_spec, algorithms=["random"], seeds=1)
    run_sweep(runs, tmp_path, workers=1)
    store = ExperimentStore(tmp_path, "tiny")
    store.path("evals", runs[0].run_id).unlink()
    assert store.status(runs[0].run_id) == "partial"
    report = run_sweep(runs, tmp_path, workers=1)
    assert (
        report.rerun == {runs[0].run_id: "partial"} and store.status(runs[0].run_id) == "complete"
    )


def test_a_second_sweep_on_the_same_folder_is_refused(tiny_spec, tmp_path):
    runs = _runs(tiny_spec, algorithms=["random"], seeds=1)
    store = ExperimentStore(tmp_path, "tiny")
    with store.lock(), pytest.raises(LockedError, match="another `ugvbench run`"):
        run_sweep(runs, tmp_path, workers=1)
    assert not (tmp_path / "tiny" / "manifests").exists()


def test_a_folder_of_another_schema_is_refused_untouched(tiny_spec, tmp_path):
    marker = tmp_path / "tiny" / "store.json"
    marker.parent.mkdir(parents=True)
    marker.write_text('{"schema": 0, "ugvbench": "0.0.1"}')
    with pytest.raises(StoreError, match=r"store\.json: results of store schema 0"):
        run_sweep(_runs(tiny_spec), tmp_path, workers=1)
    assert sorted(p.name for p in marker.parent.iterdir()) == ["store.json"]


@pytest.mark.slow
def test_resume_after_sigkill_gives_the_uninterrupted_results(tiny_spec, tmp_path):
    """A sweep killed with SIGKILL mid-way, then rerun, ends with the same tables (bit for bit
    apart from wall-clock columns) as a sweep that was never interrupted."""
    whole, killed = tmp_path / "whole", tmp_path / "killed"
    run_sweep(_runs(tiny_spec), whole, workers=1)
    cmd = [sys.executable, "-m", "ugvbench.cli", "run", str(tiny_spec), "--scale", "smoke"]
    cmd += ["--results", str(killed), "--workers", "1"]
    proc = subprocess.Popen(
        cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    manifests = killed / "tiny" / "manifests"
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and len(list(manifests.glob("*.json"))) < 1:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver, its forkserver and its worker
    proc.wait()
    done_before = len(list(manifests.glob("*.json")))
    assert 1 <= done_before < 4, "the kill should land mid-way"
    report = run_sweep(_runs(tiny_spec), killed, workers=1)
    assert len(report.skipped) == done_before
    a, b = stored_tables(whole), stored_tables(killed)
    for t in a:
        pd.testing.assert_frame_equal(a[t], b[t])


LONG_SPEC = """
name = "tiny"
description = "one run long enough to stop in the middle"
algorithms = ["maddpg"]
[[variants]]
name = "small-world"
scenario = "main"
[scales.paper]
episodes = 100
seeds = 1
[scales.small]
episodes = 100
seeds = 1
[scales.smoke]
episodes = 400
seeds = 1
num_envs = 4
eval_every = 100
eval_episodes = 2
[scales.smoke.algo_overrides]
batch_size = 16
learning_starts = 50
update_every = 5
"""


@pytest.mark.slow
@pytest.mark.parametrize("group", [False, True], ids=["driver", "process-group"])
def test_a_sweep_stopped_mid_run_resumes_it_from_its_checkpoint(tmp_path, group):
    """SIGTERM to a sweep's driver, or to its whole process group (as `kill -TERM -PGID` or a
    batch system does): its running run checkpoints at its next batch end, no traceback is
    printed; the next sweep resumes the run there (and says so), and the stored run is the run
    uninterrupted, bit for bit apart from wall-clock columns."""
    spec = tmp_path / "tiny.toml"
    spec.write_text(LONG_SPEC)
    whole, stopped = tmp_path / "whole", tmp_path / "stopped"
    run_sweep(_runs(spec), whole, workers=1)
    cmd = [sys.executable, "-m", "ugvbench.cli", "run", str(spec), "--scale", "smoke"]
    cmd += ["--results", str(stopped), "--workers", "1", "--checkpoint-every", "40"]
    log = tmp_path / "log"
    with open(log, "w") as out:
        proc = subprocess.Popen(cmd, start_new_session=True, stdout=out, stderr=out)
    folder = stopped / "tiny" / "running" / _runs(spec)[0].run_id
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and not (folder / "checkpoint.json").exists():
        time.sleep(0.02)
    if group:  # the worker gets it too, and may find the driver gone when it reports
        os.killpg(proc.pid, signal.SIGTERM)
    else:
        proc.send_signal(signal.SIGTERM)  # the driver only: it asks its worker to stop
    assert proc.wait(timeout=120) == 130
    time.sleep(1.0)  # the worker's last words, if any, after the driver's exit
    said = log.read_text()
    assert "running ones checkpointed in" in said and "Traceback" not in said, said
    record = json.loads((folder / "checkpoint.json").read_text())
    assert 40 <= record["episodes"] < 400 and len(pd.read_parquet(folder / "live" / "episodes"))
    report = run_sweep(_runs(spec), stopped, workers=1)
    assert report.rerun == {} and len(report.completed) == 1
    assert not folder.exists()  # the run is stored: its running folder is gone
    a, b = stored_tables(whole), stored_tables(stopped)
    for t in a:
        pd.testing.assert_frame_equal(a[t], b[t])


def test_a_run_whose_file_changed_is_rerun_and_the_sweep_says_why(tiny_spec, tmp_path, capsys):
    runs = _runs(tiny_spec, algorithms=["random"], seeds=2)
    run_sweep(runs, tmp_path, workers=1)
    store = ExperimentStore(tmp_path, "tiny")
    path = store.path("evals", runs[1].run_id)
    df = pd.read_parquet(path)
    df.assign(**{"return": 174.0}).to_parquet(path, index=False)  # same rows, other values
    capsys.readouterr()
    report = run_sweep(runs, tmp_path, workers=1)
    said = capsys.readouterr().out
    assert report.rerun == {runs[1].run_id: "changed"} and len(report.skipped) == 1
    assert "rerunning 1 run(s) that were changed since they were stored" in said
    assert path.name in said.replace("\n", "")
    assert (pd.read_parquet(path)["return"] != 174.0).all()  # the run's own values again


def test_a_forced_rerun_that_fails_keeps_the_complete_result(tiny_spec, tmp_path, monkeypatch):
    runs = _runs(tiny_spec, algorithms=["random"], seeds=1)
    run_sweep(runs, tmp_path, workers=1)
    store = ExperimentStore(tmp_path, "tiny")
    before = store.manifest(runs[0].run_id)
    monkeypatch.setenv("UGVBENCH_FAULT", "raise:0")
    report = run_sweep(runs, tmp_path, workers=1, force=True)
    assert [r.run_id for r, _ in report.failed] == [r.run_id for r in report.kept]
    assert store.manifest(runs[0].run_id) == before
    assert store.status(runs[0].run_id) == "complete"


def _full_disk_on_the_second_run(monkeypatch):
    """Writes of the second run's weights fail as on a full disk."""
    import builtins
    import errno

    from ugvbench.experiment import run_files

    seen: list[str] = []

    class Full:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    def fake_open(path, mode="r", *args, **kw):
        f = builtins.open(path, mode, *args, **kw)  # noqa: SIM115 - handed to the caller
        if "w" in mode and Path(path).parent.name == "policies":
            seen.append(str(path))
            if len(seen) > 1:
                return Full(f)
        return f

    monkeypatch.setattr(run_files, "open", fake_open, raising=False)


def test_a_full_disk_is_named_and_the_store_stays_consistent(tiny_spec, tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from ugvbench.cli import app

    _full_disk_on_the_second_run(monkeypatch)
    args = ["run", str(tiny_spec), "--scale", "smoke", "-a", "random", "--results", str(tmp_path)]
    res = CliRunner().invoke(app, [*args, "--workers", "1"])
    assert res.exit_code == 2, res.output
    said = " ".join(res.output.split())
    assert "error: no space left on" in said and "policies" in said and "intact" in said
    assert "Traceback" not in res.output
    store = ExperimentStore(tmp_path, "tiny")
    runs = _runs(tiny_spec, algorithms=["random"])
    assert [store.status(r.run_id) for r in runs] == ["complete", "missing"]
    assert not [p for p in (tmp_path / "tiny").rglob(".*") if p.name != ".lock"]  # no temp files
    monkeypatch.undo()
    report = run_sweep(runs, tmp_path, workers=1)  # space freed: the sweep resumes
    assert len(report.skipped) == 1 and len(report.completed) == 1


def test_an_unwritable_results_folder_is_named_before_any_run(tiny_spec, tmp_path, monkeypatch):
    # a read-only folder, as root (who may write anywhere) cannot make one: creating a file fails
    from ugvbench.experiment import dispatch, run_files

    def denied(*a, **kw):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(run_files.tempfile, "mkstemp", denied)
    monkeypatch.setattr(dispatch.LocalPool, "execute", lambda *a: pytest.fail("a run started"))
    with pytest.raises(StoreError, match=r"tiny: cannot write here \(Permission denied\)"):
        run_sweep(_runs(tiny_spec), tmp_path, workers=1)
    assert not (tmp_path / "tiny" / "manifests").exists()


@pytest.mark.slow
def test_all_ten_methods_and_the_references_run_main_comparison_at_smoke_scale(tmp_path):
    runs = plan_runs(load_spec("main-comparison"), "smoke")
    report = run_sweep(runs, tmp_path, workers=2)
    assert not report.failed and len(report.completed) == 10 + 6
    eps = pd.read_parquet(tmp_path / "main-comparison" / "episodes")
    assert eps.groupby("algorithm").size().to_dict() == {r.algorithm: 8 for r in runs}
    ups = pd.read_parquet(tmp_path / "main-comparison" / "updates")
    learners = {r.algorithm for r in runs if ALGORITHMS[r.algorithm].learner.trains}
    assert len(learners) == 10
    assert set(ups.algorithm) == learners  # every method took gradient steps, no reference did
    # version 2's metrics: where the BS went, in every run's episodes (SPEC 6)
    assert eps[["bs_outside", "bs_final_outside", "bs_final_ugv_distance"]].notna().all().all()


def _dispatched(monkeypatch) -> list[str]:
    """The algorithms of the runs the local pool is handed, in order (none is run)."""
    from ugvbench.experiment import dispatch

    order: list[str] = []
    monkeypatch.setattr(
        dispatch.LocalPool,
        "execute",
        lambda self, runs, *a: order.extend(r.algorithm for r in runs),
    )
    return order


def test_runs_are_dispatched_longest_first(tiny_spec, tmp_path, monkeypatch):
    from ugvbench.experiment.cost import COMPONENTS, save_timing

    costs = {k: [1.0, 0.0] for k in COMPONENTS}
    save_timing(costs, "random")  # the user's calibration (the test's own file)
    save_timing({**costs, "update": [100.0, 0.0]}, "maddpg")
    order = _dispatched(monkeypatch)
    runs = sorted(_runs(tiny_spec), key=lambda r: r.algorithm != "random")  # random first
    run_sweep(runs, tmp_path, workers=1)
    assert order == ["maddpg", "maddpg", "random", "random"]


def test_an_unreadable_calibration_leaves_the_plans_order_and_says_so(
    tiny_spec, tmp_path, monkeypatch, capsys
):
    import os

    Path(os.environ["UGVBENCH_TIMINGS"]).write_text("{not json")
    order = _dispatched(monkeypatch)
    runs = sorted(_runs(tiny_spec), key=lambda r: r.algorithm != "random")  # random first
    run_sweep(runs, tmp_path, workers=1)
    assert order == [r.algorithm for r in runs]
    out = " ".join(capsys.readouterr().out.split())
    assert "runs in the plan's order" in out and "unreadable timings" in out


def test_status_names_the_runs_training_or_interrupted_in_a_store(tiny_spec, tmp_path):
    from typer.testing import CliRunner

    from ugvbench.cli import app
    from ugvbench.experiment.checkpoint import Checkpointing
    from ugvbench.experiment.runner import run

    runs = plan_runs(load_spec(str(tiny_spec)), "smoke", algorithms=["maddpg"], seeds=2)
    run_sweep(runs[:1], tmp_path, workers=1)

    class Stop(Exception):
        pass

    def stop(done, total, ret, ev):
        if done == 16:
            raise Stop

    folder = ExperimentStore(tmp_path, "tiny").running_dir(runs[1].run_id)
    with contextlib.suppress(Stop):
        run(runs[1].config, progress=stop, checkpoint=Checkpointing(folder, every=8))
    res = CliRunner().invoke(app, ["status", "--results", str(tmp_path)])
    assert res.exit_code == 0, res.output
    assert (
        f"tiny: maddpg seed 1 ({runs[1].run_id}) is training or was interrupted: checkpoint "
        "at episode 8 of 16; `ugvbench run` resumes it there"
    ) in " ".join(res.output.split())
