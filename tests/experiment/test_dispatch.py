"""The local process pool: a process per run, results handed back with their weights, a run
that raises or whose process dies reported as failed while the others go on."""

from __future__ import annotations

import io
from dataclasses import asdict
from pathlib import Path

import pytest
import torch

from ugvbench.experiment.dispatch import LocalPool, Outcome, run_portable
from ugvbench.experiment.runner import run
from ugvbench.experiment.spec import load_spec, plan_runs


def _runs(spec: Path):
    return plan_runs(load_spec(str(spec)), "smoke")


def _execute(pool: LocalPool, runs) -> tuple[list[str], list[Outcome], list[tuple]]:
    started: list[str] = []
    done: list[Outcome] = []
    progress: list[tuple] = []
    pool.execute(
        runs,
        on_start=lambda r: started.append(r.run_id),
        on_progress=lambda r, d, t, ret, ev: progress.append((r.run_id, d, t)),
        on_done=done.append,
    )
    return started, done, progress


def test_every_run_comes_back_with_its_weights_as_a_run_in_this_process(tiny_spec):
    runs = _runs(tiny_spec)
    started, done, progress = _execute(LocalPool(workers=2), runs)
    assert sorted(started) == sorted(r.run_id for r in runs)
    assert sorted(o.run.run_id for o in done) == sorted(started) and all(o.ok for o in done)
    # progress is best effort (a report that arrives after its run's result is dropped)
    assert progress and {rid for rid, _, _ in progress} <= set(started)
    assert all(0 < d <= t == 16 for _, d, t in progress)
    mine = next(o for o in done if o.run.algorithm == "maddpg" and o.run.seed == 0)
    here = run(mine.run.config)
    assert torch.equal(mine.result.policy["actor.net.0.weight"], here.policy["actor.net.0.weight"])
    assert mine.result.episodes["return"].tolist() == here.episodes["return"].tolist()


@pytest.mark.parametrize(
    ("mode", "error"),
    [("raise", "injected fault"), ("die", "exit code 3"), ("kill", "signal SIGKILL")],
)
def test_a_failing_worker_is_reported_and_the_others_finish(tiny_spec, monkeypatch, mode, error):
    monkeypatch.setenv("UGVBENCH_FAULT", f"{mode}:1")
    _, done, _ = _execute(LocalPool(workers=2), _runs(tiny_spec))
    failed = [o for o in done if not o.ok]
    assert {o.run.seed for o in failed} == {1} and len(failed) == 2
    assert all(error in o.error for o in failed)
    assert all(o.ok for o in done if o.run.seed == 0)


def test_run_portable_sends_weights_as_bytes_that_load_safely(tiny_spec):
    (r, *_) = _runs(tiny_spec)
    result, weights = run_portable(asdict(r.config))
    assert result.policy == {} and isinstance(weights, bytes)
    loaded = torch.load(io.BytesIO(weights), weights_only=True)
    assert "actor.net.0.weight" in loaded


def test_a_local_ray_head_listens_on_loopback_only_without_its_dashboard(tiny_spec, monkeypatch):
    ray = pytest.importorskip("ray")
    from ugvbench.experiment.dispatch import RayPool

    seen: dict = {}

    class Stop(Exception):
        pass

    def init(**kw):
        seen.clear()
        seen.update(kw)
        raise Stop

    monkeypatch.setattr(ray, "init", init)
    run = _runs(tiny_spec)[:1]
    with pytest.raises(Stop):
        _execute(RayPool(None), run)
    assert seen["address"] == "local"  # a new head, never one found on the machine
    assert seen["_node_ip_address"] == "127.0.0.1" and seen["include_dashboard"] is False
    with pytest.raises(Stop):
        _execute(RayPool("10.1.2.3:6379"), run)  # the user's cluster, as given
    assert seen["address"] == "10.1.2.3:6379" and "_node_ip_address" not in seen


def _closed_loopback_port() -> int:
    import socket

    with socket.socket() as s:  # bound, never listening: a connection is refused at once
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_ray_address_where_nothing_answers_is_an_error_within_seconds(monkeypatch):
    import socket
    import time

    from ugvbench.experiment import dispatch
    from ugvbench.experiment.dispatch import check_ray_address

    address = f"127.0.0.1:{_closed_loopback_port()}"
    start = time.monotonic()
    with pytest.raises(RuntimeError, match=rf"--ray-address {address}: no Ray cluster answers"):
        check_ray_address(address)
    assert time.monotonic() - start < 2
    with pytest.raises(RuntimeError, match=r"not a Ray cluster's address; give HOST:PORT"):
        check_ray_address("127.0.0.1")
    asked: list = []

    def silent(where, timeout):  # a host that drops the packets: the probe's own timeout
        asked.append((where, timeout))
        raise TimeoutError("timed out")

    monkeypatch.setattr(dispatch.socket, "create_connection", silent)
    with pytest.raises(RuntimeError, match=r"\(nothing answered within 5 s\)"):
        check_ray_address("ray://[::1]:10001")
    assert asked == [(("::1", 10001), 5.0)]
    check_ray_address("auto")  # Ray's to find: not probed
    assert len(asked) == 1 and socket.create_connection is silent


def test_run_refuses_a_ray_address_that_does_not_answer_before_touching_the_store(
    tiny_spec, tmp_path
):
    from typer.testing import CliRunner

    from ugvbench.cli import app

    address = f"127.0.0.1:{_closed_loopback_port()}"
    args = ["run", str(tiny_spec), "--scale", "smoke", "--backend", "ray"]
    res = CliRunner().invoke(
        app, [*args, "--ray-address", address, "--results", str(tmp_path / "r")]
    )
    out = " ".join(res.output.split())
    assert res.exit_code == 2 and "Traceback" not in res.output, res.output
    assert f"--ray-address {address}: no Ray cluster answers there" in out
    assert not (tmp_path / "r").exists()
