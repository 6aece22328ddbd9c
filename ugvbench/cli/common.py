"""The command line's shared parts: the app and its groups, the one error path, path and
option checks, the option types."""

from __future__ import annotations

import errno
from pathlib import Path
from typing import Annotated, Any, NoReturn

import click
import typer
import typer.core
from rich.console import Console
from rich.markup import escape


class _Commands(typer.core.TyperGroup):
    """The command group, with one error path for every command: an expected failure that a
    command did not catch itself (a project error, an OS error, a nesting too deep to read) is
    printed as one line (:func:`_expected`) with exit status 1, never as a traceback."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except Exception as err:
            message = _expected(err)
            if message is None:
                raise
            fail(message, 1)


app = typer.Typer(
    help="ugvbench: reproduce GA-MADDPG multi-UGV navigation under a variable cellular network.",
    no_args_is_help=True,
    add_completion=False,
    cls=_Commands,
)


def _version(show: bool) -> None:
    if show:
        from ugvbench import __version__

        console.print(f"ugvbench {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    version: Annotated[
        bool,
        typer.Option(
            "--version", callback=_version, is_eager=True, help="Print the version and exit."
        ),
    ] = False,
) -> None:
    """ugvbench: reproduce GA-MADDPG multi-UGV navigation under a variable cellular network."""


render_app = typer.Typer(
    help="Draw figures of the environment (no training needed).", no_args_is_help=True
)
bench_app = typer.Typer(
    help="Measure speed against reference implementations.", no_args_is_help=True
)
app.add_typer(render_app, name="render")
app.add_typer(bench_app, name="bench")

console = Console()


def fail(err: object, code: int = 2) -> NoReturn:
    """Print an error (its text escaped: rich would take ``[ray]`` for markup) and exit."""
    console.print(f"[red]error:[/] {escape(str(err))}", soft_wrap=True)
    raise typer.Exit(code) from None


#: What an OS error says by its errno, and the fix.
_OS_ERRORS = {
    errno.ENOSPC: "no space left on the device; free some space and run again",
    errno.EDQUOT: "disk quota exceeded; free some space and run again",
    errno.ENAMETOOLONG: "a name or path too long for the filesystem; choose a shorter one",
    errno.EACCES: "permission denied; make it accessible or choose another path",
    errno.EPERM: "not permitted; make it accessible or choose another path",
    errno.EROFS: "a read-only filesystem; choose another path",
    errno.EISDIR: "a folder, where a file is expected; give a file's path",
    errno.ENOTDIR: "not a folder (a file on the way), where a folder is expected",
    errno.EEXIST: "already exists (a file where a folder is expected?); choose another path",
    errno.ENOENT: "no such file or folder",
}


def os_message(err: OSError) -> str:
    """An OS error as one line: the file, what went wrong and the fix."""
    where = err.filename if err.filename is not None else "a file"
    return f"{short(where)}: {_OS_ERRORS.get(err.errno or 0, err.strerror or str(err))}"


def _expected(err: BaseException) -> str | None:
    """The one-line message of an expected failure (None for any other exception: a bug, which
    keeps its traceback)."""
    from rich.errors import MarkupError

    from ugvbench.env import ConfigError
    from ugvbench.env.mpe2_compat import MPE2Unavailable
    from ugvbench.env.pz_batch import PettingZooError
    from ugvbench.experiment.cost import TimingsError
    from ugvbench.experiment.run_files import StoreError
    from ugvbench.experiment.runner import DivergedError
    from ugvbench.experiment.spec import SpecError
    from ugvbench.fields import FieldError
    from ugvbench.inputs import MAX_DEPTH, NestingError
    from ugvbench.lockfile import LockError

    if isinstance(err, OSError):
        return os_message(err)
    if isinstance(err, RecursionError):
        return f"an input nested too deeply to read (ugvbench reads at most {MAX_DEPTH} levels)"
    if isinstance(err, MarkupError):
        return f"a message could not be printed ({err})"
    known = (DivergedError, StoreError, SpecError, TimingsError, LockError, ConfigError)
    known += (FieldError, PettingZooError, MPE2Unavailable, NestingError)
    return str(err) if isinstance(err, known) else None


def short(path: object, keep: int = 120) -> str:
    """A path (or text) for a message: at most ``keep`` characters, the rest elided."""
    text = str(path)
    return text if len(text) <= keep else f"{text[: keep - 20]}...{text[-17:]}"


def duration(seconds: float) -> str:
    """A CPU time for `plan`: seconds below a minute (a smoke run is not "0.0 min")."""
    return f"{seconds:.1f} s" if seconds < 60 else f"{seconds / 60:.1f} min"


def check_paths(*named: tuple[str, Path | str | None]) -> None:
    """Refuse, before any work, a path option too long for the filesystem: a name longer than
    its NAME_MAX (255 bytes) or a path longer than ugvbench.inputs.MAX_PATH_BYTES (exit 2)."""
    from ugvbench.inputs import path_problem

    for option, path in named:
        why = path_problem(path) if path is not None else ""
        if why:
            fail(f"{option} {short(path)}: {why}")


def check_folder_option(option: str, path: Path) -> None:
    """A folder option must not name a file (exit 2)."""
    if path.exists() and not path.is_dir():
        fail(f"{option} {short(path)}: a file, where a folder is expected; give a folder")


SetOpt = Annotated[
    list[str], typer.Option("--set", help="Algorithm config override key=value (repeat).")
]
EnvOpt = Annotated[
    list[str], typer.Option("--env", help="Environment config override key=value (repeat).")
]


def parse_assignments(items: list[str], option: str) -> dict[str, Any]:
    """``key=value`` pairs; values are read as JSON (numbers, booleans, lists), else strings.

    Spec text is never evaluated as code; a value nested deeper than
    :data:`ugvbench.inputs.MAX_DEPTH` levels is refused (exit 2).
    """
    from ugvbench.inputs import NestingError, load_json

    out: dict[str, Any] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        if not sep or not key.strip():
            raise typer.BadParameter(f"{item!r}: expected key=value", param_hint=option)
        try:
            out[key.strip()] = load_json(raw)
        except NestingError as err:
            fail(f"{option} {short(key.strip(), 40)}: its value is {err}")
        except ValueError:  # not JSON (or an integer of 4,300+ digits)
            out[key.strip()] = raw
    return out


TensorBoardOpt = Annotated[
    Path | None,
    typer.Option(help="Write TensorBoard logs here (`tensorboard --logdir DIR`)."),
]
#: Episodes between checkpoints (ugvbench.experiment.checkpoint); not part of a run's identity.
DEFAULT_CHECKPOINT_EVERY = 20_000
CheckpointEveryOpt = Annotated[
    int,
    typer.Option(
        min=0,
        max=10_000_000,
        help="Episodes between a run's checkpoints (0: only when interrupted).",
    ),
]


ExperimentArg = Annotated[str, typer.Argument(help="A spec name in experiments/ or a TOML path.")]
ScaleOpt = Annotated[str, typer.Option("--scale", help="paper, small or smoke.")]
SeedsOpt = Annotated[int | None, typer.Option("--seeds", help="Seeds per cell (spec's if unset).")]
AlgosOpt = Annotated[
    list[str] | None, typer.Option("--algorithms", "-a", help="Only these methods (repeat).")
]
EpisodesOpt = Annotated[int | None, typer.Option("--episodes", help="Episodes per run.")]
SkipBundledOpt = Annotated[
    Path | None,
    typer.Option(
        "--skip-bundled", help="Count the runs this bundle holds (e.g. results/paper) as made."
    ),
]
ResultsOpt = Annotated[Path, typer.Option("--results", help="The results store.")]
TimingsOpt = Annotated[
    Path | None,
    typer.Option(
        "--timings",
        help="A calibration file (default: $UGVBENCH_TIMINGS, else this user's cache).",
    ),
]


VerifyOpt = Annotated[
    bool,
    typer.Option(
        "--verify/--no-verify",
        help="Hash every stored file against its manifest (--no-verify: sizes only, faster).",
    ),
]
