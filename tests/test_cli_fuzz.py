"""A bounded fuzz (hypothesis) of the commands' arguments and of the files ugvbench reads
(issue 31): hostile text, numbers out of range, damaged manifests, ``store.json``, bundles,
specs and timings files. No input may end in a traceback (an uncaught exception), and no
damaged file may be accepted as a complete run or a readable bundle. Nothing trains: the
training loop is replaced by one that diverges at once."""

from __future__ import annotations

import contextlib
import json
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from tests.experiment.conftest import SPEC
from tests.report.conftest import write_store_and_bundle
from ugvbench.cli import app
from ugvbench.experiment.cost import SHIPPED
from ugvbench.experiment.store import ExperimentStore, manifest_digest
from ugvbench.inputs import NestingError, load_json

FUZZ = settings(
    max_examples=25,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


def deep(n: int) -> str:
    return "[" * n + "]" * n


#: Text a user (or an attacker) may type: rich markup, brackets, quotes, NUL, numbers that are
#: not, overlong names and values nested past the bound.
HOSTILE = st.one_of(
    st.text(st.characters(blacklist_categories=("Cs",)), max_size=30),
    st.sampled_from(
        [
            "[bold]x[/",
            "a[/b]",
            "[red]",
            "[/]",
            "\\[",
            "{",
            "]]",
            "\0",
            "NaN",
            "Infinity",
            "-1",
            "0",
            "1e400",
            "9" * 5000,
            deep(70),
            '{"a": ' * 70 + "1" + "}" * 70,
            "n" * 300,
            ".",
            "..",
            "=",
            "",
        ]
    ),
)
NUMBERS = st.one_of(
    st.integers(-(10**12), 10**12),
    st.sampled_from([-1, 0, 1, 2, 2**31, 2**32, 2**63]),
)
JSON_VALUES = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=5), inner),
    max_leaves=6,
)


def diverging(*args, **kwargs):
    from ugvbench.experiment.runner import DivergedError

    raise DivergedError("diverged at episode 1: fuzz; the run is stored as failed")


def _name(text: str) -> str:
    """Hostile text as one path component under a test folder (never ``..``, never a slash)."""
    text = text.replace("/", "_")
    return f"x{text}" if text in ("", ".", "..") else text


def _invoke(args: list[str]):
    res = CliRunner().invoke(app, args)
    assert "Traceback" not in res.output, res.output
    assert res.exception is None or isinstance(res.exception, SystemExit), repr(res.exception)
    return res


# --- the commands' arguments --------------------------------------------------------------------
@FUZZ
@given(
    algorithm=st.one_of(st.sampled_from(["random", "maddpg", "mqmix"]), HOSTILE),
    scenario=st.one_of(st.sampled_from(["main", "mpe2.simple_spread_v3"]), HOSTILE),
    numbers=st.dictionaries(
        st.sampled_from(["--episodes", "--seed", "--num-envs", "--eval-every", "--eval-episodes"]),
        NUMBERS,
    ),
    sets=st.lists(
        st.tuples(
            st.sampled_from(["--set", "--env"]), st.sampled_from(["hidden", "N"]) | HOSTILE
        ).flatmap(
            lambda o: st.tuples(st.just(o[0]), st.just(o[1]), HOSTILE | JSON_VALUES.map(json.dumps))
        ),
        max_size=3,
    ),
    out=HOSTILE,
)
def test_train_arguments(algorithm, scenario, numbers, sets, out):
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
        mp.setattr("ugvbench.experiment.runner.run", diverging)
        args = ["train", "--algorithm", algorithm, "--scenario", scenario]
        args += ["--out", str(Path(tmp) / _name(out))]
        for option, value in numbers.items():
            args += [option, str(value)]
        for option, key, value in sets:
            args += [option, f"{key}={value}"]
        res = _invoke(args)
        assert res.exit_code in (1, 2)  # refused, or diverged (nothing trains here)


@FUZZ
@given(
    numbers=st.dictionaries(
        st.sampled_from(["--episodes", "--every", "--probe-episodes", "--num-envs", "--seed"]),
        NUMBERS,
    ),
    json_out=st.none() | HOSTILE,
    algorithm=st.one_of(st.just("maddpg"), HOSTILE),
)
def test_diagnose_arguments(numbers, json_out, algorithm):
    with tempfile.TemporaryDirectory() as tmp, pytest.MonkeyPatch.context() as mp:
        mp.setattr("ugvbench.experiment.runner.run", diverging)
        args = ["diagnose", "--algorithm", algorithm]
        for option, value in numbers.items():
            args += [option, str(value)]
        if json_out is not None:
            args += ["--json", str(Path(tmp) / _name(json_out))]
        res = _invoke(args)
        assert res.exit_code in (1, 2)


@FUZZ
@given(
    command=st.sampled_from(["plan", "status", "report", "export", "verify", "render", "run"]),
    name=HOSTILE,
    other=HOSTILE,
    number=NUMBERS,
)
def test_path_and_name_arguments(command, name, other, number):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        spec = root / "tiny.toml"
        spec.write_text(SPEC)
        path = str(root / _name(name))
        args = {
            "plan": ["plan", str(spec), "--results", path, "--seeds", str(number)],
            "status": ["status", "--results", path],
            "report": ["report", other, "--results", path, "--out", str(root / "o")],
            "export": ["export", other, "--results", path, "--out", str(root / "b")],
            "verify": ["verify", path, "--results", str(root / "r"), "-e", other],
            "render": ["render", "radio-map", "--out", path, "--format", "bmpx"],
            "run": ["run", str(root / f"{_name(other)}.toml"), "--results", path],
        }[command]
        res = _invoke(args)
        assert res.exit_code in (0, 1, 2)
        if command in ("report", "export", "verify", "render", "run"):
            assert res.exit_code in (1, 2)  # nothing there to use


# --- the files ugvbench reads -------------------------------------------------------------------
@pytest.fixture(scope="module")
def base(tmp_path_factory) -> Path:
    """A store of main-comparison (one run) and its bundle."""
    return write_store_and_bundle(tmp_path_factory.mktemp("fuzz") / "results", seeds=1)


def _mutate(data: bytes, edits: list[tuple[int, int, bytes]]) -> bytes:
    """``data`` with each (position, bytes removed, bytes inserted) applied in turn."""
    for at, cut, put in edits:
        at %= len(data) + 1
        data = data[:at] + put + data[at + cut :]
    return data


EDITS = st.lists(
    st.tuples(
        st.integers(0, 10**6),
        st.integers(0, 4),
        st.sampled_from([b"", b"[", b"]", b"{", b"}", b'"', b",", b"0", b"\\", b" ", b"\xff"])
        | st.binary(max_size=3)
        | st.just(deep(80).encode()),
    ),
    min_size=1,
    max_size=3,
)


def _same_json(a: bytes, b: bytes) -> bool:
    try:
        return load_json(a) == load_json(b)
    except ValueError:
        return False


def _one_manifest(root: Path) -> Path:
    return next((root / "main-comparison" / "manifests").glob("*.json"))


def _store_marker(root: Path) -> Path:
    return root / "main-comparison" / "store.json"


@contextlib.contextmanager
def _damaged(source: Path, name: str, pick: Callable[[Path], Path], edits) -> Iterator[tuple]:
    """A copy of the folder ``source`` (as ``name`` in a temporary folder) with the file that
    ``pick`` chooses mutated by ``edits``: (the copy, the file, the file's bytes before)."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / name
        shutil.copytree(source, root)
        path = pick(root)
        good = path.read_bytes()
        path.write_bytes(_mutate(good, edits))
        yield root, path, good


@FUZZ
@given(edits=EDITS)
def test_a_damaged_manifest_is_never_a_complete_run(base, edits):
    with _damaged(base, "results", _one_manifest, edits) as (root, path, good):
        state = ExperimentStore(root, "main-comparison").check(path.stem)
        if not _same_json(good, path.read_bytes()):
            assert state.status != "complete", state
        res = _invoke(["status", "--results", str(root)])
        assert res.exit_code == 0


#: Fields of a complete manifest and where their type is checked.
TYPED = [
    "run_id",
    "status",
    "experiment",
    "scenario",
    "algorithm",
    "seed",
    "rows",
    "files",
    "resolved",
    "run_config",
    "versions",
    "ended",
    "started",
    "timing",
    "scale",
    "host",
    "schema",
]


@FUZZ
@given(
    where=st.sampled_from(TYPED)
    | st.sampled_from(["run_config", "versions"]).flatmap(
        lambda k: st.tuples(
            st.just(k),
            st.sampled_from(
                ["episodes", "seed", "algorithm", "env_overrides", "threads"]
                if k == "run_config"
                else ["python", "torch", "numpy", "ugvbench"]
            ),
        )
    ),
    value=JSON_VALUES,
)
def test_a_forged_manifest_of_another_type_is_refused(base, where, value):
    """A field replaced by a value of another type, the digest recomputed, is not complete."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp) / "results"
        shutil.copytree(base, root)
        path = _one_manifest(root)
        m = json.loads(path.read_text())
        parent, key = (m[where[0]], where[1]) if isinstance(where, tuple) else (m, where)
        if type(value) is type(parent[key]) or (type(value), type(parent[key])) == (int, bool):
            return  # the same type: a forgery the digest cannot tell
        parent[key] = value
        m["digest"] = manifest_digest(m)
        path.write_text(json.dumps(m))
        state = ExperimentStore(root, "main-comparison").check(path.stem)
        assert state.status != "complete", (where, value)
        _invoke(["status", "--results", str(root)])


@FUZZ
@given(target=st.sampled_from(["bundle.json", "main-comparison/manifests.json"]), edits=EDITS)
def test_a_damaged_bundle_is_refused(base, target, edits):
    with _damaged(base.parent / "b", "b", lambda b: b / target, edits) as (bundle, path, good):
        res = _invoke(["status", "--results", str(bundle)])
        if res.exit_code == 0:  # read as a bundle: only if the text says what it said
            same = path.read_bytes() == good
            assert same or (target == "bundle.json" and _same_json(good, path.read_bytes()))
        else:
            assert res.exit_code == 2 and str(path.name) in res.output


@FUZZ
@given(edits=EDITS)
def test_a_damaged_store_marker_is_refused(base, edits):
    with _damaged(base, "results", _store_marker, edits) as (root, path, good):
        res = _invoke(["status", "--results", str(root)])
        assert res.exit_code == 0
        try:
            readable = load_json(path.read_bytes()).get("schema") == load_json(good)["schema"]
        except (ValueError, AttributeError):
            readable = False
        if not readable:
            assert "store.json" in " ".join(res.output.split())


@FUZZ
@given(
    edits=st.lists(
        st.tuples(
            st.integers(0, 10**5),
            st.integers(0, 3),
            st.sampled_from(["[", "]", "{", "}", "=", '"', "'", "\n", "#", "[[x]]", deep(80)])
            | HOSTILE,
        ),
        min_size=1,
        max_size=3,
    )
)
def test_a_damaged_spec_or_timings_file_is_named(edits):
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        spec = root / "tiny.toml"
        text = SPEC
        timings = SHIPPED.read_text()
        for at, cut, put in edits:
            at %= len(text) + 1
            text = text[:at] + put + text[at + cut :]
            j = at % (len(timings) + 1)
            timings = timings[:j] + put + timings[j + cut :]
        spec.write_text(text)
        (root / "t.json").write_text(timings)
        res = _invoke(["plan", str(spec), "--scale", "smoke", "--results", str(root / "r")])
        assert res.exit_code in (0, 2)
        args = ["plan", "main-comparison", "--timings", str(root / "t.json")]
        res = _invoke([*args, "--results", str(root / "r")])
        assert res.exit_code in (0, 2)
        if res.exit_code == 2:
            assert "t.json" in res.output


def test_the_fuzz_helpers():
    assert _mutate(b"abc", [(1, 1, b"X")]) == b"aXc"
    assert _name("..") == "x.." and "/" not in _name("a/b")
    with pytest.raises(NestingError):
        load_json(deep(80))
