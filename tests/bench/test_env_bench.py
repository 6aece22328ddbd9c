"""The env benchmark runs and reports consistent figures (speed itself is never asserted)."""

import json
import sys

from typer.testing import CliRunner

from ugvbench.bench.env_bench import run_env_bench
from ugvbench.cli import app


def test_bench_reports_rates_and_ratios():
    r = run_env_bench(batch_sizes=(1, 8), seconds=0.02, rounds=1)
    assert r.mpe2_steps_per_s > 0
    assert set(r.core_steps_per_s) == {1, 8}
    for b, rate in r.core_steps_per_s.items():
        assert rate > 0
        assert abs(r.ratio_vs_mpe2[b] - rate / r.mpe2_steps_per_s) < 1e-9
    # the same machine description as bench train's
    assert set(r.machine) == {"cpu", "cores", "python", "numpy", "torch"}
    assert r.machine["torch"] != "not installed" and int(r.machine["cores"]) >= 1


def test_cli_json_is_one_object():
    res = CliRunner().invoke(
        app, ["bench", "env", "--json", "--seconds", "0.05", "--rounds", "1", "-b", "2"]
    )
    assert res.exit_code == 0, res.output
    data = json.loads(res.output)
    assert set(data["core_steps_per_s"]) == {"2"}
    assert data["scenario"] == "main" and data["fading"] == "rayleigh"


def test_cli_refuses_a_bad_batch_size():
    res = CliRunner().invoke(app, ["bench", "env", "-b", "0"])
    assert res.exit_code != 0
    assert "batch" in res.output


def test_the_reference_names_the_mpe2_module_used():
    r = run_env_bench(batch_sizes=(1,), seconds=0.01, rounds=1)
    assert r.reference.startswith("mpe2 ") and "simple_spread_v" in r.reference


def test_cli_without_mpe2_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mpe2", None)
    res = CliRunner().invoke(app, ["bench", "env", "--seconds", "0.05", "--rounds", "1"])
    assert res.exit_code == 2
    assert "mpe2 is not installed" in res.output and "Traceback" not in res.output
