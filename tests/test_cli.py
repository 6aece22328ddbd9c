"""The command line lists only the commands that exist."""

import re

import pytest
import typer
from typer.testing import CliRunner

from ugvbench.cli import app


def test_help_lists_the_existing_commands_only():
    commands = set(typer.main.get_command(app).commands)
    assert commands == {
        "render",
        "bench",
        "train",
        "list",
        "plan",
        "run",
        "status",
        "report",
        "export",
        "verify",
        "check-lock",
        "diagnose",
        "probe",
        "eval",
    }
    res = CliRunner().invoke(app, ["--help"])
    assert res.exit_code == 0
    for cmd in commands:
        assert f" {cmd} " in res.output


def test_render_writes_the_figures_and_refuses_a_bad_format(tmp_path):
    res = CliRunner().invoke(
        app, ["render", "radio-map", "--out", str(tmp_path), "--format", "png"]
    )
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "fig02-radio-map.png",
        "fig04-site-layout.png",
    ]
    res = CliRunner().invoke(
        app, ["render", "radio-map", "--out", str(tmp_path), "--format", "bmpx"]
    )
    assert res.exit_code != 0
    assert "bmpx" in res.output and "Traceback" not in res.output


def test_check_lock_passes_on_the_checkout_and_fails_on_a_disagreement(monkeypatch, tmp_path):
    from ugvbench import lockfile

    res = CliRunner().invoke(app, ["check-lock", "--no-installed"])
    assert res.exit_code == 0, res.output
    assert "agrees with pyproject.toml" in res.output
    root = lockfile.find_project_root()
    for name in ("pyproject.toml", "requirements.lock", "lock-pins.txt"):
        (tmp_path / name).write_text((root / name).read_text())
    text = (tmp_path / "pyproject.toml").read_text()
    (tmp_path / "pyproject.toml").write_text(
        text.replace('"rich>=13",', '"rich>=13",\n    "tqdm>=4",')
    )
    monkeypatch.setattr(lockfile, "find_project_root", lambda: tmp_path)
    res = CliRunner().invoke(app, ["check-lock", "--no-installed"])
    assert res.exit_code == 1
    assert "tqdm>=4 (dependencies) has no pin in requirements.lock" in res.output
    (tmp_path / "requirements.lock").write_text("numpy>=1\n")
    res = CliRunner().invoke(app, ["check-lock"])
    assert res.exit_code == 2 and "not an exact pin" in res.output and "Traceback" not in res.output


# --- bad input: a clear error naming the field, never a traceback (issue 14) -------------------
def _said(res) -> str:
    return " ".join(res.output.split())


TRAIN = ["train", "--algorithm", "maddpg", "--episodes", "8", "--num-envs", "4"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--set", "batch_size=16.5"], "--set batch_size=16.5: should be a valid integer"),
        (["--set", "batch_size=true"], "--set batch_size=True: should be a valid integer"),
        (["--set", "batch_size=1e20"], "--set batch_size=1e+20: should be a valid integer"),
        (["--set", "hidden=100000000000"], "--set hidden=100000000000: must be at most 1,024"),
        (["--set", "actor_lr=Infinity"], "--set actor_lr=inf: should be a finite number"),
        (["--set", "actor_lr=-1e-3"], "--set actor_lr=-0.001: must be positive"),
        (["--env", "w_comm=NaN"], "--env w_comm: Input should be a finite number"),
        (["--env", "tx_power_dbm=Infinity"], "--env tx_power_dbm: Input should be a finite"),
        (["--env", "mobile_bs=yes"], "--env mobile_bs: Input should be a valid boolean"),
        (["--seed", "-1"], "--seed seed=-1: must lie in [0, 4,294,967,295]"),
        (["--episodes", "100000000000"], "--episodes episodes=100000000000: must lie in"),
    ],
)
def test_train_refuses_bad_values_before_training(tmp_path, monkeypatch, args, message):
    monkeypatch.setattr(
        "ugvbench.experiment.runner.run", lambda *a, **k: pytest.fail("training started")
    )
    res = CliRunner().invoke(app, [*TRAIN, "--out", str(tmp_path / "out"), *args])
    assert res.exit_code == 2, res.output
    assert message in _said(res) and "Traceback" not in res.output
    assert not (tmp_path / "out").exists()


def test_train_checks_that_its_output_is_writable_before_training(tmp_path, monkeypatch):
    from ugvbench.experiment import run_files

    monkeypatch.setattr(
        "ugvbench.experiment.runner.run", lambda *a, **k: pytest.fail("training started")
    )
    (tmp_path / "file").write_text("x")
    res = CliRunner().invoke(app, [*TRAIN, "--out", str(tmp_path / "file")])
    assert res.exit_code == 2 and "file: not a folder" in _said(res)

    def denied(*a, **kw):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(run_files.tempfile, "mkstemp", denied)
    res = CliRunner().invoke(app, [*TRAIN, "--out", str(tmp_path / "ro")])
    assert res.exit_code == 2 and "ro: cannot write here (Permission denied)" in _said(res)


def test_report_of_no_results_is_an_error_not_an_empty_report(tmp_path):
    runner = CliRunner()
    res = runner.invoke(app, ["report", "--results", str(tmp_path / "nowhere")])
    assert res.exit_code == 2 and "nowhere: no such results folder" in _said(res)
    (tmp_path / "file").write_text("x")
    res = runner.invoke(app, ["report", "--results", str(tmp_path / "file")])
    assert res.exit_code == 2 and "file: not a folder" in _said(res)
    run_dir = tmp_path / "one-run"
    run_dir.mkdir()
    (run_dir / "run.json").write_text("{}")
    res = runner.invoke(app, ["report", "--results", str(run_dir)])
    assert res.exit_code == 2 and "holds no results of `ugvbench run`" in _said(res)
    assert "`ugvbench train --out`" in _said(res)
    assert not (run_dir / "report").exists()


def test_status_names_what_it_skips_and_what_changed(tmp_path):
    import json

    from tests.experiment.conftest import SPEC
    from ugvbench.experiment.spec import load_spec, plan_runs
    from ugvbench.experiment.store import ExperimentStore
    from ugvbench.experiment.sweep import run_sweep

    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC)
    results = tmp_path / "results"
    runs = plan_runs(load_spec(str(spec)), "smoke", algorithms=["random"])
    run_sweep(runs, results, workers=1)
    store = ExperimentStore(results, "tiny")
    (results / "foreign" / "manifests").mkdir(parents=True)
    (results / "foreign" / "manifests" / "x.json").write_text("[1, 2]")
    (store.dir / "manifests" / "abc.json").write_text("[1, 2]")
    (store.dir / "manifests" / "def.json").write_text(json.dumps({"status": "complete"}))
    evals = store.path("evals", runs[1].run_id)
    evals.write_bytes(evals.read_bytes()[:-1] + b"!")
    res = CliRunner().invoke(app, ["status", "--results", str(results)])
    said = _said(res)
    assert res.exit_code == 0, res.output
    assert "skipped" in said and "foreign: not a results folder of ugvbench" in said
    assert "abc.json: not a run manifest (a JSON list, not an object)" in said
    assert "def.json: its run_id None is not its file name's 'def'" in said
    assert f"tiny: changed: {evals}" in said and "`ugvbench run` reruns" in said
    res = CliRunner().invoke(app, ["status", "--results", str(results), "--no-verify"])
    assert "changed" not in _said(res)  # sizes alone: the same size
    (tmp_path / "file").write_text("x")
    res = CliRunner().invoke(app, ["status", "--results", str(tmp_path / "file")])
    assert res.exit_code == 2 and "not a folder" in _said(res)


def test_a_hostile_spec_name_writes_nothing_outside_the_results(tmp_path):
    from tests.experiment.conftest import SPEC

    spec = tmp_path / "evil.toml"
    spec.write_text(SPEC.replace('name = "tiny"', 'name = "../../escaped"'))
    res = CliRunner().invoke(app, ["run", str(spec), "--results", str(tmp_path / "r" / "s")])
    assert res.exit_code == 2 and "'../../escaped' is not a name" in _said(res)
    assert not (tmp_path / "escaped").exists() and not (tmp_path / "r").exists()


def test_ray_missing_is_named_with_its_extra(tmp_path, monkeypatch):
    import sys

    from tests.experiment.conftest import SPEC

    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC)
    monkeypatch.setitem(sys.modules, "ray", None)  # as if Ray were not installed
    args = ["run", str(spec), "--scale", "smoke", "--backend", "ray", "--results", str(tmp_path)]
    res = CliRunner().invoke(app, args)
    assert res.exit_code == 2 and "pip install 'ugvbench[ray]'" in _said(res)


def test_run_says_what_it_ignores_and_plan_bounds_the_seeds(tmp_path):
    from tests.experiment.conftest import SPEC

    spec = tmp_path / "tiny.toml"
    spec.write_text(SPEC)
    results = tmp_path / "results"
    (results / "tiny" / "manifests").mkdir(parents=True)
    (results / "tiny" / "manifests" / "stray.json").write_text('{"run_id": "other"}')
    args = ["run", str(spec), "--scale", "smoke", "-a", "random", "--seeds", "1"]
    res = CliRunner().invoke(app, [*args, "--results", str(results)])
    said = _said(res)
    assert res.exit_code == 0, res.output
    assert "ignoring 1 file(s) that are not runs of this folder" in said and "stray.json" in said
    res = CliRunner().invoke(app, ["plan", str(spec), "--seeds", "1000000000"])
    assert res.exit_code == 2 and "--seeds: must lie in [1, 1,000]" in _said(res)


def test_report_checks_that_its_output_is_writable_before_reading(tmp_path, monkeypatch):
    from ugvbench.experiment import run_files
    from ugvbench.experiment.store import ExperimentStore

    ExperimentStore(tmp_path, "main-comparison").check_schema(create=True)

    def denied(*a, **kw):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(run_files.tempfile, "mkstemp", denied)
    monkeypatch.setattr(
        "ugvbench.report.build.load_results", lambda *a, **k: pytest.fail("results were read")
    )
    res = CliRunner().invoke(
        app, ["report", "--results", str(tmp_path), "--out", str(tmp_path / "o")]
    )
    assert res.exit_code == 2 and "o: cannot write here (Permission denied)" in _said(res)


def test_a_bad_scenario_is_named_before_training(tmp_path, monkeypatch):
    monkeypatch.setattr(
        "ugvbench.experiment.runner.run", lambda *a, **k: pytest.fail("training started")
    )
    for scenario, message in [
        ("nowhere", "error: --scenario: unknown scenario 'nowhere'"),
        ("os.path", "error: scenario: posixpath has no parallel_env"),
    ]:
        res = CliRunner().invoke(app, [*TRAIN, "--scenario", scenario, "--out", str(tmp_path)])
        assert res.exit_code == 2 and _said(res).startswith(message), res.output


def test_values_found_by_review_are_named_not_tracebacks(tmp_path, monkeypatch):
    monkeypatch.setattr(
        "ugvbench.experiment.runner.run", lambda *a, **k: pytest.fail("training started")
    )
    long = "1" * 5000  # past Python's 4,300-digit limit for int()
    res = CliRunner().invoke(app, [*TRAIN, "--out", str(tmp_path), "--set", f"batch_size={long}"])
    assert res.exit_code == 2 and "--set batch_size=" in _said(res)
    assert isinstance(res.exception, SystemExit)  # an exit, not an uncaught error
    spread = ["--scenario", "mpe2.simple_spread_v3", "--out", str(tmp_path)]
    for value, message in [("NaN", "--env N=nan: values must be finite"), ("100000", "at most 64")]:
        res = CliRunner().invoke(app, [*TRAIN, *spread, "--env", f"N={value}"])
        assert res.exit_code == 2 and message in _said(res), res.output


def test_a_spec_env_key_with_regex_characters_is_named(tmp_path):
    from tests.experiment.conftest import SPEC

    spec = tmp_path / "odd.toml"
    spec.write_text(SPEC.replace("n_obstacles = 1", 'n_obstacles = 1\n"a(" = 1'))
    res = CliRunner().invoke(app, ["plan", str(spec), "--scale", "smoke"])
    assert res.exit_code == 2 and "unknown field" in _said(res)
    assert isinstance(res.exception, SystemExit)


def test_plan_says_when_it_prices_other_agent_counts_unscaled(tmp_path):
    results = ["--results", str(tmp_path / "results")]
    res = CliRunner().invoke(app, ["plan", "ugv-scaling", "--scale", "paper", *results])
    assert res.exit_code == 0, res.output
    said = _said(res)
    assert "estimates not scaled: runs of 7, 9 agents are priced as if they had main's" in said
    res = CliRunner().invoke(app, ["plan", "reward-sensitivity", "--scale", "paper", *results])
    assert res.exit_code == 0 and "estimates not scaled" not in _said(res)


def test_version_and_plan_estimates_below_a_minute_in_seconds():
    from ugvbench import __version__

    r = CliRunner().invoke(app, ["--version"])
    assert r.exit_code == 0 and r.output.strip() == f"ugvbench {__version__}"
    r = CliRunner().invoke(app, ["plan", "main-comparison", "--scale", "smoke", "-a", "maddpg"])
    assert r.exit_code == 0 and re.search(r"\d+\.\d s ", r.output) and "0.0 min" not in r.output


def test_plan_counts_a_bundle_s_runs_as_made(tmp_path):
    from pathlib import Path

    from ugvbench.evidence.bundle import bundled_run_ids

    bundle = Path(__file__).resolve().parents[1] / "results" / "paper"
    held = len(bundled_run_ids(bundle, "main-comparison"))
    args = ["plan", "main-comparison", "--scale", "paper", "--results", str(tmp_path / "r")]
    res = CliRunner().invoke(app, [*args, "--skip-bundled", str(bundle)])
    assert res.exit_code == 0, res.output
    assert f"80 runs: 0 complete, {held} held by the bundle" in _said(res)
    res = CliRunner().invoke(app, [*args, "--skip-bundled", str(tmp_path)])
    assert res.exit_code == 2 and "not a results bundle" in _said(res)
