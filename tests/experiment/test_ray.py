"""The Ray backend end to end, against a real Ray head started here on 127.0.0.1.

Run inside a network namespace that has only loopback (Ray would otherwise bind the machine's
interface address): ``unshare -n sh -c 'ip link set lo up && pytest -m ray'`` (``make
test-ray``). Outside such a namespace the test is skipped.
"""

import json
import os
import secrets
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.sweep import run_sweep

from .conftest import stored_tables

pytestmark = pytest.mark.ray
ray = pytest.importorskip("ray")


def _only_loopback() -> bool:
    return {name for _, name in socket.if_nameindex()} <= {"lo"}


@pytest.fixture
def ray_head(tmp_path, monkeypatch):
    if not _only_loopback():
        pytest.skip("run inside a loopback-only network namespace: unshare -n (see module doc)")
    token = tmp_path / "ray_token"
    token.write_text(secrets.token_hex(32))
    monkeypatch.setenv("RAY_AUTH_TOKEN_PATH", str(token))
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    ray_cli = str(Path(sys.executable).with_name("ray"))
    start = [ray_cli, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}"]
    start += ["--num-cpus=2", "--include-dashboard=false", "--disable-usage-stats"]
    subprocess.run(start, check=True, capture_output=True, env=os.environ, timeout=120)
    try:
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)


def test_ray_sweep_equals_the_local_sweep(tiny_spec, tmp_path, ray_head, monkeypatch):
    runs = plan_runs(load_spec(str(tiny_spec)), "smoke")
    local = run_sweep(runs, tmp_path / "local", workers=2)
    remote = run_sweep(runs, tmp_path / "ray", backend="ray", ray_address=ray_head)
    assert len(local.completed) == len(remote.completed) == 4
    a, b = stored_tables(tmp_path / "local"), stored_tables(tmp_path / "ray")
    for t in a:
        pd.testing.assert_frame_equal(a[t], b[t])
    # a failing task is recorded as failed and the others go on
    monkeypatch.setenv("UGVBENCH_FAULT", "raise:1")
    failing = run_sweep(runs, tmp_path / "ray-fault", backend="ray", ray_address=ray_head)
    assert sorted(r.seed for r, _ in failing.failed) == [1, 1]
    assert "injected fault" in failing.failed[0][1]


_LOCAL_HEAD_SWEEP = """
import json, sys
import ray
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.sweep import run_sweep

addresses = []
real_init = ray.init

def init(**kw):
    out = real_init(**kw)
    addresses.append(ray.util.get_node_ip_address())
    return out

ray.init = init
runs = plan_runs(load_spec(sys.argv[1]), "smoke", seeds=1, algorithms=["random"])
report = run_sweep(runs, sys.argv[2], backend="ray")
print(json.dumps([len(report.completed), addresses]))
"""


def test_without_an_address_a_local_head_starts_on_loopback(tiny_spec, tmp_path):
    """A fresh process (Ray keeps its authentication token per process), its own home for
    the token that the local head makes."""
    if not _only_loopback():
        pytest.skip("run inside a loopback-only network namespace: unshare -n (see module doc)")
    env = {k: v for k, v in os.environ.items() if not k.startswith("RAY_")}
    env["HOME"] = str(tmp_path)
    cmd = [sys.executable, "-c", _LOCAL_HEAD_SWEEP, str(tiny_spec), str(tmp_path / "results")]
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300, check=True)
    completed, addresses = json.loads(out.stdout.strip().splitlines()[-1])
    assert completed == 1 and addresses == ["127.0.0.1"]
