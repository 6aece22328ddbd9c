"""Every command under hostile input (issue 31, "one error path for every command"): deeply
nested JSON and TOML, names and paths too long for the filesystem, rich markup in names,
counts of zero, files where folders are expected and the reverse, damaged manifests, a full
disk, a run that diverges. Each ends in one line naming the option or the file, with exit
status 1 or 2, never a traceback; nothing here trains beyond a few episodes of ``random``."""

from __future__ import annotations

import errno
import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from tests.experiment.conftest import SPEC
from tests.report.conftest import write_store_and_bundle
from ugvbench.cli import app
from ugvbench.experiment.store import ExperimentStore, manifest_digest, manifest_problem
from ugvbench.inputs import (
    MAX_DEPTH,
    MAX_PATH_BYTES,
    NestingError,
    load_json,
    load_toml,
    path_problem,
)

TRAIN = ["train", "--algorithm", "random", "--episodes", "4", "--num-envs", "2"]
#: the test spec's smoke scale trains (its small scale would take no gradient step)
PLAN_SMOKE = ["plan", "{w}/spec.toml", "--scale", "smoke"]
DIAGNOSE = ["diagnose", "--episodes", "4", "--num-envs", "2", "--every", "2"]
SPREAD = ["--scenario", "mpe2.simple_spread_v3"]
LONG_NAME = "n" * 300  # past NAME_MAX (255)
LONG_PATH = "/".join(["p" * 200] * 25)  # 5,000 bytes: past PATH_MAX
MARKUP = "[bold]x[/"  # rich would read markup (and fail on "a[/b]")


def deep(n: int = 3000) -> str:
    """A JSON (and TOML) array nested ``n`` levels deep."""
    return "[" * n + "]" * n


def said(res) -> str:
    return " ".join(res.output.split())


def no_traceback(res) -> None:
    assert "Traceback" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)


def diverging(*args, **kwargs):
    from ugvbench.experiment.runner import DivergedError

    raise DivergedError(
        "diverged at episode 3: critic_loss of agent 0 is inf at gradient step 7; the run is "
        "stored as failed"
    )


def _write(path: Path, text: str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path


def _redigest(path: Path, edit: Callable[[dict], None]) -> None:
    """Edit a manifest and recompute its digest, as a careful forger would."""
    m = json.loads(path.read_text())
    edit(m)
    m["digest"] = manifest_digest(m)
    path.write_text(json.dumps(m))


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> Path:
    """A small store of main-comparison (one method, two seeds) and its bundle; tests copy it."""
    return write_store_and_bundle(tmp_path_factory.mktemp("hostile") / "results", seeds=2)


@pytest.fixture
def world(tmp_path, store, monkeypatch) -> Path:
    """``tmp_path`` holding: a copy of the store (``results``) and of its bundle (``bundle``),
    a file (``file``), a folder (``folder``), hostile specs and timings, a store of deep
    ``store.json``, a bundle of deep ``bundle.json``, a checkout of deep ``pyproject.toml``.
    Training stops with a divergence should any case reach it."""
    shutil.copytree(store, tmp_path / "results")
    shutil.copytree(store.parent / "b", tmp_path / "bundle")
    _write(tmp_path / "file", "x")
    (tmp_path / "folder").mkdir()
    _write(tmp_path / "spec.toml", SPEC)
    _write(tmp_path / "deep-array.toml", SPEC.replace("n_obstacles = 1", f"n_obstacles = {deep()}"))
    inline = "{a = " * 3000 + "1" + "}" * 3000
    _write(tmp_path / "deep-table.toml", SPEC.replace("n_obstacles = 1", f"n_obstacles = {inline}"))
    dotted = ".".join(["k"] * 3000)
    _write(
        tmp_path / "dotted.toml", SPEC.replace("n_obstacles = 1", f"n_obstacles = 1\n{dotted} = 1")
    )
    _write(tmp_path / "timings.json", deep(100_000))
    _write(tmp_path / "deep-store" / "main-comparison" / "store.json", deep(100_000))
    _write(tmp_path / "deep-bundle" / "bundle.json", '{"experiments": ' + deep(100_000) + "}")
    _write(tmp_path / "deep-checkout" / "pyproject.toml", f"[project]\nx = {deep()}\n")
    monkeypatch.setattr("ugvbench.experiment.runner.run", diverging)
    return tmp_path


def _manifest(root: Path, index: int = 0) -> Path:
    return sorted((root / "main-comparison" / "manifests").glob("*.json"))[index]


def _damage_manifest(edit: Callable[[dict], None]) -> Callable[[Path], None]:
    return lambda w: _redigest(_manifest(w / "results"), edit)


def _deep_manifest(w: Path) -> None:
    _manifest(w / "results").write_text(deep(100_000))


def _deep_pyproject(w: Path) -> None:
    from ugvbench import lockfile

    # undone after the test (test_hostile_input_is_one_line_naming_it), not leaked
    _PATCH.setattr(lockfile, "find_project_root", lambda: w / "deep-checkout")


def _experiments_here(w: Path) -> None:
    _write(w / "experiments" / "deep.toml", (w / "deep-array.toml").read_text())
    _PATCH.chdir(w)


#: The patches of a case's setup, undone when the case ends.
_PATCH = pytest.MonkeyPatch()


# (command, id): (arguments with {w} for the world's folder, a setup of the world or None, the
# exit statuses allowed, what the output must say)
CASES: dict[tuple[str, str], tuple[list[str], Callable[[Path], None] | None, set[int], str]] = {
    # --- train ----------------------------------------------------------------------------------
    ("train", "deep --set"): (
        [*TRAIN, "--out", "{w}/o", "--set", f"hidden={deep()}"],
        None,
        {2},
        f"--set hidden: its value is nested more than {MAX_DEPTH} levels deep",
    ),
    ("train", "deep --set, below the parser's limit"): (
        [*TRAIN, "--out", "{w}/o", "--set", f"hidden={deep(600)}"],
        None,
        {2},
        "--set hidden: its value is nested more than 64",
    ),
    ("train", "deep --env"): (
        [*TRAIN, "--out", "{w}/o", "--env", f"w_comm={deep(600)}"],
        None,
        {2},
        "--env w_comm: its value is nested more than 64",
    ),
    ("train", "deep --env of mpe2"): (
        [*TRAIN, *SPREAD, "--out", "{w}/o", "--env", f"N={deep(600)}"],
        None,
        {2},
        "--env N: its value is nested more than 64",
    ),
    ("train", "long --out name"): (
        [*TRAIN, "--out", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "the filesystem allows at most 255 per name",
    ),
    ("train", "long --out path"): (
        [*TRAIN, "--out", f"{{w}}/{LONG_PATH}"],
        None,
        {2},
        f"at most {MAX_PATH_BYTES:,} are accepted",
    ),
    ("train", "--out a file"): ([*TRAIN, "--out", "{w}/file"], None, {2}, "file: not a folder"),
    ("train", "--eval-episodes 0"): (
        [*TRAIN, "--out", "{w}/o", "--eval-episodes", "0"],
        None,
        {2},
        "--eval-episodes: must be at least 1",
    ),
    ("train", "mpe2 N=0"): (
        [*TRAIN, *SPREAD, "--out", "{w}/o", "--env", "N=0"],
        None,
        {2},
        "--env N=0: must lie in [1, 64], got 0",
    ),
    ("train", "mpe2 N=-1"): (
        [*TRAIN, *SPREAD, "--out", "{w}/o", "--env", "N=-1"],
        None,
        {2},
        "--env N=-1: must lie in [1, 64], got -1",
    ),
    ("train", "mpe2 local_ratio=5"): (
        [*TRAIN, *SPREAD, "--out", "{w}/o", "--env", "local_ratio=5"],
        None,
        {2},
        "--env local_ratio=5: must lie in [0, 1], got 5",
    ),
    ("train", "NUL in --out"): (
        [*TRAIN, "--out", "{w}/a\0b"],
        None,
        {2},
        "Invalid value for '--out'",
    ),
    ("train", "diverges"): (
        [*TRAIN, "--out", "{w}/o"],
        None,
        {1},
        "error: diverged at episode 3: critic_loss of agent 0 is inf",
    ),
    ("train", "--resume with other settings"): (
        ["train", "--resume", "{w}/folder", "--episodes", "9"],
        None,
        {2},
        "--resume continues a run with its own config; --episodes cannot be given with it",
    ),
    ("train", "--resume without a checkpoint"): (
        ["train", "--resume", "{w}/folder"],
        None,
        {2},
        "--resume {w}/folder: no checkpoint there",
    ),
    ("train", "--resume a damaged record"): (
        ["train", "--resume", "{w}/damaged"],
        lambda w: _write(w / "damaged" / "checkpoint.json", '{"file": 3}'),
        {2},
        "checkpoint.json: not a checkpoint record; remove it to start afresh",
    ),
    ("train", "--out holds a run"): (
        [*TRAIN, "--out", "{w}/done"],
        lambda w: _write(w / "done" / "run.json", "{}"),
        {2},
        "--out {w}/done: holds a finished run (run.json); --force replaces it",
    ),
    ("train", "--tensorboard a file"): (
        [*TRAIN, "--out", "{w}/o", "--tensorboard", "{w}/file"],
        None,
        {2},
        "--tensorboard {w}/file: a file, where a folder is expected",
    ),
    # --- eval and render episode ----------------------------------------------------------------
    ("eval", "not a run's folder"): (
        ["eval", "{w}/folder"],
        None,
        {2},
        "{w}/folder: not a finished run's folder",
    ),
    ("eval", "an unknown run id"): (
        ["eval", "0123456789abcdef", "--results", "{w}/results"],
        None,
        {2},
        "0123456789abcdef: no run of that id in {w}/results",
    ),
    ("eval", "an unknown run id of a bundle"): (
        ["eval", "0123456789abcdef", "--results", "{w}/bundle"],
        None,
        {2},
        "0123456789abcdef: no run of that id in the bundle {w}/bundle",
    ),
    ("eval", "a run id that is not a slug, of a bundle"): (
        ["eval", "../../etc", "--results", "{w}/bundle"],
        None,
        {2},
        "'../../etc': not a run id (a slug); refusing to build a path from it",
    ),
    ("eval", "a damaged run.json"): (
        ["eval", "{w}/broken"],
        lambda w: (
            _write(w / "broken" / "run.json", deep()),
            _write(w / "broken" / "policy.pt", "x"),
        ),
        {2},
        "run.json: not a run's record",
    ),
    ("eval", "long RUN"): (["eval", f"{{w}}/{LONG_NAME}"], None, {2}, "RUN {w}/nnn"),
    ("render episode", "not a run's folder"): (
        ["render", "episode", "{w}/folder", "--out", "{w}/e.gif"],
        None,
        {2},
        "{w}/folder: not a finished run's folder",
    ),
    ("render episode", "another format"): (
        ["render", "episode", "{w}/folder", "--out", "{w}/e.avi"],
        None,
        {2},
        "--out {w}/e.avi: write a .gif or .mp4 file",
    ),
    ("bench checkpoint", "an unknown method"): (
        ["bench", "checkpoint", "-a", MARKUP],
        None,
        {2},
        "--algorithm: algorithm: unknown algorithm '[bold]x[/'",
    ),
    ("bench checkpoint", "--every 0"): (
        ["bench", "checkpoint", "--every", "0"],
        None,
        {2},
        "--every",
    ),
    # --- diagnose -------------------------------------------------------------------------------
    ("diagnose", "--probe-episodes 0"): (
        [*DIAGNOSE, "--probe-episodes", "0"],
        None,
        {2},
        "--probe-episodes: must be at least 1",
    ),
    ("diagnose", "--every -1"): (
        [*DIAGNOSE, "--every", "-1"],
        None,
        {2},
        "--every eval_every=-1: must lie in",
    ),
    ("diagnose", "--json a folder"): (
        [*DIAGNOSE, "--json", "{w}/folder"],
        None,
        {2},
        "--json {w}/folder: a folder, where a file is expected",
    ),
    ("diagnose", "long --json"): (
        [*DIAGNOSE, "--json", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "--json {w}/nnn",
    ),
    ("diagnose", "deep --set"): (
        [*DIAGNOSE, "--set", f"hidden={deep()}"],
        None,
        {2},
        "--set hidden: its value is nested",
    ),
    ("diagnose", "diverges"): (DIAGNOSE, None, {1}, "error: diverged at episode 3"),
    # --- render ---------------------------------------------------------------------------------
    ("render radio-map", "--out a file"): (
        ["render", "radio-map", "--out", "{w}/file"],
        None,
        {2},
        "--out {w}/file: a file, where a folder is expected",
    ),
    ("render radio-map", "long --out"): (
        ["render", "radio-map", "--out", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "at most 255 per name",
    ),
    ("render radio-map", "--seed -1"): (
        ["render", "radio-map", "--out", "{w}/r", "--seed", "-1"],
        None,
        {2},
        "--seed: must lie in [0, 4,294,967,295]",
    ),
    # --- plan -----------------------------------------------------------------------------------
    ("plan", "deep spec array"): (
        ["plan", "{w}/deep-array.toml"],
        None,
        {2},
        "deep-array.toml: not valid TOML: nested more than 64 levels deep",
    ),
    ("plan", "deep inline table"): (
        ["plan", "{w}/deep-table.toml"],
        None,
        {2},
        "deep-table.toml: not valid TOML: nested more than 64 levels deep",
    ),
    ("plan", "deep dotted keys"): (
        ["plan", "{w}/dotted.toml"],
        None,
        {2},
        "dotted.toml: not valid TOML: nested more than 64",
    ),
    ("plan", "deep timings"): (
        [*PLAN_SMOKE, "--timings", "{w}/timings.json", "--results", "{w}/r"],
        None,
        {2},
        "timings.json: unreadable timings (nested more than 64",
    ),
    ("plan", "long EXPERIMENT"): (["plan", f"{{w}}/{LONG_NAME}.toml"], None, {2}, "EXPERIMENT"),
    ("plan", "long --results"): (
        ["plan", "{w}/spec.toml", "--results", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "--results {w}/nnn",
    ),
    ("plan", "deep store.json"): (
        ["plan", "main-comparison", "--results", "{w}/deep-store"],
        None,
        {2},
        "store.json: unreadable store marker (nested more than 64",
    ),
    # --- run ------------------------------------------------------------------------------------
    ("run", "long --results"): (
        ["run", "{w}/spec.toml", "--scale", "smoke", "--results", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "--results {w}/nnn",
    ),
    ("run", "--results a file"): (
        ["run", "{w}/spec.toml", "--scale", "smoke", "--results", "{w}/file"],
        None,
        {2},
        "--results {w}/file: a file, where a folder is expected",
    ),
    ("run", "deep spec"): (["run", "{w}/deep-array.toml"], None, {2}, "not valid TOML: nested"),
    ("run", "deep bundle.json to skip"): (
        ["run", "main-comparison", "--skip-bundled", "{w}/deep-bundle", "--results", "{w}/r"],
        None,
        {1, 2},
        "bundle.json: unreadable bundle file (nested more than 64",
    ),
    # --- status ---------------------------------------------------------------------------------
    ("status", "long --results"): (
        ["status", "--results", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "--results {w}/nnn",
    ),
    ("status", "deep bundle.json"): (
        ["status", "--results", "{w}/deep-bundle"],
        None,
        {2},
        "bundle.json: unreadable bundle file (nested more than 64",
    ),
    # --- report ---------------------------------------------------------------------------------
    ("report", "long --results"): (
        ["report", "--results", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "--results {w}/nnn",
    ),
    ("report", "long --out"): (
        ["report", "--results", "{w}/results", "--out", f"{{w}}/{LONG_PATH}"],
        None,
        {2},
        "--out {w}/ppp",
    ),
    ("report", "--readme a folder"): (
        ["report", "--results", "{w}/results", "--readme", "{w}/folder"],
        None,
        {2},
        "--readme {w}/folder: a folder, where a file is expected",
    ),
    ("report", "deep manifest"): (
        ["report", "main-comparison", "--results", "{w}/results", "--out", "{w}/o"],
        _deep_manifest,
        {2},
        "unreadable manifest (nested more than 64",
    ),
    ("report", "empty versions, digest recomputed"): (
        ["report", "main-comparison", "--results", "{w}/results", "--out", "{w}/o"],
        _damage_manifest(lambda m: m.update(versions={})),
        {2},
        "its versions {} are not ['python', 'torch', 'numpy', 'ugvbench']",
    ),
    ("report", "run_config a string, digest recomputed"): (
        ["report", "main-comparison", "--results", "{w}/results", "--out", "{w}/o"],
        _damage_manifest(lambda m: m.update(run_config="x")),
        {2},
        "its run_config 'x' is not an object of RunConfig's fields",
    ),
    ("report", "deep store.json"): (
        ["report", "main-comparison", "--results", "{w}/deep-store", "--out", "{w}/o"],
        None,
        {2},
        "store.json: unreadable store marker (nested more than 64",
    ),
    # --- export ---------------------------------------------------------------------------------
    ("export", "empty versions, digest recomputed"): (
        ["export", "main-comparison", "--results", "{w}/results", "--out", "{w}/new-bundle"],
        _damage_manifest(lambda m: m.update(versions={})),
        {2},
        "its versions {} are not",
    ),
    ("export", "run_config a string, digest recomputed"): (
        ["export", "main-comparison", "--results", "{w}/results", "--out", "{w}/new-bundle"],
        _damage_manifest(lambda m: m.update(run_config="x")),
        {2},
        "its run_config 'x' is not an object",
    ),
    ("export", "long --out"): (
        ["export", "--results", "{w}/results", "--out", f"{{w}}/{LONG_NAME}"],
        None,
        {2},
        "--out {w}/nnn",
    ),
    # --- verify ---------------------------------------------------------------------------------
    ("verify", "deep bundle.json"): (
        ["verify", "{w}/deep-bundle", "--results", "{w}/results"],
        None,
        {2},
        "bundle.json: unreadable bundle file (nested more than 64",
    ),
    ("verify", "long BUNDLE"): (["verify", f"{{w}}/{LONG_NAME}"], None, {2}, "BUNDLE {w}/nnn"),
    # --- bench ----------------------------------------------------------------------------------
    ("bench train", "deep timings"): (
        ["bench", "train", "--timings", "{w}/timings.json"],
        None,
        {2},
        "timings.json: unreadable timings (nested more than 64",
    ),
    ("bench train", "--timings a folder"): (
        ["bench", "train", "--save", "--timings", "{w}/folder"],
        None,
        {2},
        "--timings {w}/folder: a folder, where a timings file is expected",
    ),
    ("bench train", "an unknown method"): (
        ["bench", "train", "-a", MARKUP],
        None,
        {2},
        f"unknown algorithm {MARKUP!r}",
    ),
    ("bench plan", "deep timings"): (
        ["bench", "plan", "{w}/spec.toml", "--scale", "smoke", "--timings", "{w}/timings.json"],
        None,
        {2},
        "timings.json: unreadable timings (nested more than 64",
    ),
    ("bench plan", "deep spec"): (
        ["bench", "plan", "{w}/deep-table.toml"],
        None,
        {2},
        "not valid TOML: nested",
    ),
    ("bench env", "--batch 0"): (["bench", "env", "--batch", "0"], None, {2}, "--batch"),
    ("bench env", "--seconds inf"): (["bench", "env", "--seconds", "inf"], None, {2}, "--seconds"),
    ("plan", "--workers 10**12"): (
        ["plan", "{w}/spec.toml", "--workers", str(10**12), "--results", "{w}/r"],
        None,
        {2},
        "--workers",
    ),
    ("report", "--jobs 10**12"): (
        ["report", "--results", "{w}/results", "--jobs", str(10**12)],
        None,
        {2},
        "--jobs",
    ),
    # --- the rest -------------------------------------------------------------------------------
    ("check-lock", "deep pyproject.toml"): (
        ["check-lock", "--no-installed"],
        _deep_pyproject,
        {2},
        "pyproject.toml: not TOML (nested more than 64",
    ),
    ("probe", "deep --env"): (
        ["probe", "--env", f"w_comm={deep()}"],
        None,
        {2},
        "--env w_comm: its value is nested",
    ),
    ("probe", "--episodes 0"): (["probe", "--episodes", "0"], None, {2}, "--episodes: must lie"),
    ("list", "a deep spec"): (["list"], _experiments_here, {1, 2}, "deep.toml: not valid TOML"),
}


def _command_paths(group: typer.core.TyperGroup, prefix: str = "") -> set[str]:
    out = set()
    for name, cmd in group.commands.items():
        if hasattr(cmd, "commands"):
            out |= _command_paths(cmd, f"{prefix}{name} ")
        else:
            out.add(prefix + name)
    return out


def test_every_command_meets_hostile_input():
    commands = _command_paths(typer.main.get_command(app))
    assert commands == {command for command, _ in CASES}, "a command without hostile cases"


@pytest.mark.parametrize("key", list(CASES), ids=[f"{c}: {i}" for c, i in CASES])
def test_hostile_input_is_one_line_naming_it(world, key, monkeypatch):
    args, setup, codes, message = CASES[key]
    monkeypatch.chdir(world)
    try:
        if setup is not None:
            setup(world)
        res = CliRunner().invoke(app, [a.replace("{w}", str(world)) for a in args])
    finally:
        _PATCH.undo()
    no_traceback(res)
    assert res.exit_code in codes, res.output
    assert message.replace("{w}", str(world)) in said(res), res.output
    errors = [line for line in res.output.splitlines() if line.startswith("error:")]
    assert len(errors) <= 1  # one error, on one line


def test_status_reports_damaged_files_as_not_valid(world):
    _deep_manifest(world)
    other = _manifest(world / "results", 1)
    _redigest(other, lambda m: m.update(run_config="x"))
    res = CliRunner().invoke(app, ["status", "--results", str(world / "results")])
    no_traceback(res)
    assert res.exit_code == 0, res.output
    assert "unreadable manifest (nested more than 64 levels deep" in said(res)
    assert f"skipped {other}: its run_config 'x' is not an object" in said(res)
    res = CliRunner().invoke(app, ["status", "--results", str(world / "deep-store")])
    no_traceback(res)
    assert "store.json: unreadable store marker (nested more than 64" in said(res)


# --- rich markup in names: printed as it is -------------------------------------------------------
@pytest.mark.parametrize("name", [MARKUP, "a[/b]", "[red]"])
def test_markup_in_a_folder_name_is_printed_as_it_is(tmp_path, name):
    out = tmp_path / name
    res = CliRunner().invoke(app, [*TRAIN, "--out", str(out)])
    no_traceback(res)
    assert res.exit_code == 0, res.output
    assert f"wrote {out / 'run.json'}" in said(res)
    (tmp_path / name / "inner").mkdir()
    res = CliRunner().invoke(app, ["status", "--results", str(out)])
    no_traceback(res)
    squeezed = "".join(res.output.split())  # a table title wraps where it likes
    assert res.exit_code == 0 and f"resultsin{out}" in squeezed, res.output
    assert f"skipped{out / 'inner'}" in squeezed


# --- a full disk under the report ---------------------------------------------------------------
def _full_disk(*args, **kwargs):
    name = str(args[1]) if len(args) > 1 else "figure"
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), name)


def test_report_on_a_full_disk_is_one_line(world, monkeypatch):
    import matplotlib.figure

    args = ["report", "main-comparison", "--results", str(world / "results")]
    args += ["--out", str(world / "o"), "--jobs", "1", "--format", "png"]
    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", _full_disk)
    res = CliRunner().invoke(app, args)
    no_traceback(res)
    assert res.exit_code in (1, 2), res.output
    assert "no space left on" in said(res) and "fig02-radio-map.png" in said(res)


@pytest.mark.slow
def test_report_documents_on_a_full_disk_are_one_line(world, monkeypatch):
    from ugvbench.experiment import run_files

    replace = os.replace

    def full_at_the_documents(src, dst, *args, **kwargs):
        if Path(dst).suffix in (".md", ".html"):
            _full_disk(src, dst)
        return replace(src, dst, *args, **kwargs)

    monkeypatch.setattr("ugvbench.report.build.ALL_FIGURES", [])  # the environment's alone
    monkeypatch.setattr(run_files.os, "replace", full_at_the_documents)
    args = ["report", "main-comparison", "--results", str(world / "results")]
    res = CliRunner().invoke(app, [*args, "--out", str(world / "o")])
    no_traceback(res)
    assert res.exit_code in (1, 2), res.output
    assert f"no space left on {world / 'o'}" in said(res)


# --- the manifest's structure is checked ------------------------------------------------------
@pytest.mark.parametrize(
    ("edit", "why"),
    [
        (lambda m: m.update(versions={}), "its versions {} are not"),
        (lambda m: m.update(versions=["3.11"]), "its versions ['3.11'] are not"),
        (lambda m: m["versions"].update(torch=2), "its versions"),
        (lambda m: m.update(run_config="x"), "its run_config 'x' is not an object"),
        (lambda m: m["run_config"].pop("episodes"), "its run_config.episodes None is not a int"),
        (lambda m: m["run_config"].update(episodes="9"), "its run_config.episodes '9' is not"),
        (lambda m: m["run_config"].update(episodes=True), "its run_config.episodes True"),
        (lambda m: m["run_config"].update(episodes=0), "its run_config.episodes 0 does not lie"),
        (lambda m: m["run_config"].update(env_overrides=[]), "run_config.env_overrides []"),
        (lambda m: m.update(resolved="x"), "its resolved config 'x' is not an object"),
        (lambda m: m.update(resolved={}), "its resolved config {} is not an object"),
        (lambda m: m["resolved"].update(env=[1]), "its resolved config"),
        (lambda m: m.update(rows={"episodes": "100"}), "its rows are not a table -> count"),
        (lambda m: m.update(timing=[]), "its timing [] is not a dict"),
        (lambda m: m.update(ended=5), "its ended 5 is not a str"),
        (lambda m: m.update(lock="x"), "its lock 'x' is not a dict or null"),
    ],
)
def test_a_manifest_of_another_structure_is_refused(store, edit, why):
    m = json.loads(_manifest(store).read_text())
    assert manifest_problem(m) == ""
    edit(m)
    m["digest"] = manifest_digest(m)
    assert why in manifest_problem(m)


def test_a_damaged_manifest_is_not_a_complete_run(world):
    path = _manifest(world / "results")
    _redigest(path, lambda m: m.update(versions={}))
    state = ExperimentStore(world / "results", "main-comparison").check(path.stem)
    assert state.status == "partial" and "its versions {} are not" in state.reason


# --- the bounds themselves ----------------------------------------------------------------------
def test_json_and_toml_nest_at_most_max_depth_levels():
    assert load_json(deep(MAX_DEPTH)) == json.loads(deep(MAX_DEPTH))
    with pytest.raises(NestingError, match="line 1 column 65"):
        load_json(deep(MAX_DEPTH + 1))
    with pytest.raises(json.JSONDecodeError):  # what the callers catch
        load_json(deep(100_000).encode())
    # brackets inside strings do not count, escaped quotes included
    assert load_json('{"a": "\\"' + "[" * 500 + '"}') == {"a": '"' + "[" * 500}
    assert load_toml(f"a = {deep(MAX_DEPTH)}")["a"] is not None
    import tomllib

    with pytest.raises(tomllib.TOMLDecodeError, match="line 2, column 69"):
        load_toml(f"x = 1\na = {deep(MAX_DEPTH + 1)}")
    text = "a = '" + "[" * 500 + '\'\nb = """\n' + "{" * 500 + '"""\n# ' + "[" * 500 + "\nc = 1"
    assert load_toml(text)["c"] == 1
    with pytest.raises(NestingError, match="dotted keys"):
        load_toml(".".join(["k"] * (MAX_DEPTH + 2)) + " = 1")  # 65 tables
    # what ugvbench itself writes and ships reads as before
    root = Path(__file__).resolve().parents[1]
    for spec in (root / "experiments").glob("*.toml"):
        assert load_toml(spec.read_text()) == tomllib.loads(spec.read_text())
    for f in (root / "results").glob("*/*/manifests.json"):
        assert load_json(f.read_bytes()) == json.loads(f.read_bytes())


def test_path_lengths_are_bounded():
    assert path_problem("results/main-comparison") == ""
    assert "at most 255 per name" in path_problem(LONG_NAME)
    assert f"at most {MAX_PATH_BYTES:,}" in path_problem(LONG_PATH)
    assert "NUL" in path_problem("a\0b")
