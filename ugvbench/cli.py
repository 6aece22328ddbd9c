"""The ``ugvbench`` command line: thin wrappers, one function per command."""

from __future__ import annotations

import errno
import json
import os
from pathlib import Path
from typing import Annotated, Any, NoReturn

import click
import typer
import typer.core
from rich.console import Console
from rich.markup import escape
from rich.table import Table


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
            _fail(message, 1)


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


def _fail(err: object, code: int = 2) -> NoReturn:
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


def _os_message(err: OSError) -> str:
    """An OS error as one line: the file, what went wrong and the fix."""
    where = err.filename if err.filename is not None else "a file"
    return f"{_short(where)}: {_OS_ERRORS.get(err.errno or 0, err.strerror or str(err))}"


def _expected(err: BaseException) -> str | None:
    """The one-line message of an expected failure (None for any other exception: a bug, which
    keeps its traceback)."""
    from rich.errors import MarkupError

    from ugvbench.config_values import FieldError
    from ugvbench.env import ConfigError
    from ugvbench.env.mpe2_compat import MPE2Unavailable
    from ugvbench.env.pz_batch import PettingZooError
    from ugvbench.experiment.cost import TimingsError
    from ugvbench.experiment.run_files import StoreError
    from ugvbench.experiment.runner import DivergedError
    from ugvbench.experiment.spec import SpecError
    from ugvbench.inputs import MAX_DEPTH, NestingError
    from ugvbench.lockfile import LockError

    if isinstance(err, OSError):
        return _os_message(err)
    if isinstance(err, RecursionError):
        return f"an input nested too deeply to read (ugvbench reads at most {MAX_DEPTH} levels)"
    if isinstance(err, MarkupError):
        return f"a message could not be printed ({err})"
    known = (DivergedError, StoreError, SpecError, TimingsError, LockError, ConfigError)
    known += (FieldError, PettingZooError, MPE2Unavailable, NestingError)
    return str(err) if isinstance(err, known) else None


def _short(path: object, keep: int = 120) -> str:
    """A path (or text) for a message: at most ``keep`` characters, the rest elided."""
    text = str(path)
    return text if len(text) <= keep else f"{text[: keep - 20]}...{text[-17:]}"


def _duration(seconds: float) -> str:
    """A CPU time for `plan`: seconds below a minute (a smoke run is not "0.0 min")."""
    return f"{seconds:.1f} s" if seconds < 60 else f"{seconds / 60:.1f} min"


def _check_paths(*named: tuple[str, Path | str | None]) -> None:
    """Refuse, before any work, a path option too long for the filesystem: a name longer than
    its NAME_MAX (255 bytes) or a path longer than ugvbench.inputs.MAX_PATH_BYTES (exit 2)."""
    from ugvbench.inputs import path_problem

    for option, path in named:
        why = path_problem(path) if path is not None else ""
        if why:
            _fail(f"{option} {_short(path)}: {why}")


def _check_folder_option(option: str, path: Path) -> None:
    """A folder option must not name a file (exit 2)."""
    if path.exists() and not path.is_dir():
        _fail(f"{option} {_short(path)}: a file, where a folder is expected; give a folder")


SetOpt = Annotated[
    list[str], typer.Option("--set", help="Algorithm config override key=value (repeat).")
]
EnvOpt = Annotated[
    list[str], typer.Option("--env", help="Environment config override key=value (repeat).")
]


def _parse_assignments(items: list[str], option: str) -> dict[str, Any]:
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
            _fail(f"{option} {_short(key.strip(), 40)}: its value is {err}")
        except ValueError:  # not JSON (or an integer of 4,300+ digits)
            out[key.strip()] = raw
    return out


def _run_config(
    env: list[str], set_: list[str], options: dict[str, str] | None = None, **settings: Any
) -> Any:
    """The RunConfig of ``train`` and ``diagnose``, checked before any work: a bad value is an
    error naming its option and field (``--set batch_size=16.5``), never a traceback later;
    ``options`` names the option of a setting where it is not ``--<setting>``."""
    from ugvbench.algos.registry import get, make_config
    from ugvbench.config_values import FieldError
    from ugvbench.env import ConfigError
    from ugvbench.env.pz_batch import is_pettingzoo_scenario
    from ugvbench.experiment.envs import ENV_ERRORS, make_run_env
    from ugvbench.experiment.runner import RunConfig

    env_overrides = _parse_assignments(env, "--env")
    algo_overrides = _parse_assignments(set_, "--set")
    try:
        cfg = RunConfig(env_overrides=env_overrides, algo_overrides=algo_overrides, **settings)
    except FieldError as err:
        if err.field in algo_overrides:
            _fail(f"--set {err.field}={algo_overrides[err.field]!r}: {err.message}")
        if err.field in env_overrides:
            _fail(f"--env {err.field}={env_overrides[err.field]!r}: {err.message}")
        if err.field in settings:
            option = (options or {}).get(err.field, "--" + err.field.replace("_", "-"))
            _fail(f"{option} {err.field}={settings[err.field]!r}: {err.message}")
        _fail(err)
    except ConfigError as err:
        _fail(f"--{err}" if str(err).startswith("scenario:") else f"--env {err}")
    except ValueError as err:  # an unknown algorithm
        _fail(err)
    try:  # a PettingZoo scenario is imported and built once, before the progress bar
        if is_pettingzoo_scenario(cfg.scenario):
            config = make_config(cfg.algorithm, **cfg.algo_overrides)
            discrete = get(cfg.algorithm).learner.uses_discrete_actions(config)
            make_run_env(cfg.scenario, cfg.env_overrides, discrete)
    except ENV_ERRORS as err:
        _fail(err)
    return cfg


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


@app.command()
def train(
    ctx: typer.Context,
    algorithm: Annotated[
        str | None, typer.Option(help="Method name, e.g. maddpg (see the README).")
    ] = None,
    out: Annotated[Path | None, typer.Option(help="Folder for the tables and weights.")] = None,
    scenario: Annotated[
        str,
        typer.Option(
            help="main, generalisation-1, generalisation-2, or a PettingZoo module path "
            "(mpe2.simple_spread_v3; --env passes its parallel_env arguments)."
        ),
    ] = "main",
    episodes: Annotated[int, typer.Option(help="Training episodes (paper: 60,000).")] = 2000,
    seed: Annotated[int, typer.Option(help="Seed: the run is a pure function of it.")] = 0,
    num_envs: Annotated[int, typer.Option(help="Environments stepped together.")] = 64,
    eval_every: Annotated[int, typer.Option(help="Episodes between evaluations (0: 1/10).")] = 0,
    eval_episodes: Annotated[int, typer.Option(help="Episodes per evaluation.")] = 10,
    set_: SetOpt = [],  # noqa: B006 - typer reads the default
    env: EnvOpt = [],  # noqa: B006 - typer reads the default
    resume: Annotated[
        Path | None,
        typer.Option(help="Continue the interrupted run in this folder from its checkpoint."),
    ] = None,
    force: Annotated[bool, typer.Option(help="Replace the run already in --out.")] = False,
    checkpoint_every: CheckpointEveryOpt = DEFAULT_CHECKPOINT_EVERY,
    tensorboard: TensorBoardOpt = None,
) -> None:
    """Train one run and write episodes/updates/evals/trajectories.parquet, policy.pt and
    run.json to OUT. While it trains, OUT/live holds its tables so far and OUT its
    checkpoints; Ctrl-C checkpoints and stops, and --resume OUT continues."""
    from ugvbench.env import ConfigError
    from ugvbench.experiment.checkpoint import MANIFEST as CHECKPOINT_RECORD
    from ugvbench.experiment.checkpoint import (
        CheckpointError,
        Checkpointing,
        Interrupted,
        clear_run_folder,
        read_manifest,
        stop_on_signals,
    )
    from ugvbench.experiment.run_files import RUN_FILES, StoreError, check_writable, write_run_dir
    from ugvbench.experiment.runner import DivergedError, RunConfig, budget_problem

    if resume is not None:
        given = [
            f"--{name.replace('_', '-').removesuffix('-')}"
            for name in ctx.params
            if name not in ("resume", "checkpoint_every", "tensorboard")
            and getattr(ctx.get_parameter_source(name), "name", None) == "COMMANDLINE"
        ]
        if given:
            _fail(
                f"--resume continues a run with its own config; {', '.join(given)} cannot be "
                "given with it (start a new run with --out to change them)"
            )
        _check_paths(("--resume", resume))
        try:
            meta = read_manifest(resume)
            if meta is None:
                done = (resume / "run.json").exists()
                _fail(
                    f"--resume {resume}: no checkpoint there"
                    + ("; the run there is finished (run.json)" if done else "")
                    + "; start a run with --algorithm and --out"
                )
            cfg = RunConfig(**meta["config"])
        except CheckpointError as err:
            _fail(err)
        except (TypeError, ValueError) as err:
            _fail(f"--resume {resume}: its checkpoint's config is not a run config ({err})")
        out = resume
        console.print(
            f"resuming {escape(cfg.algorithm)} {escape(cfg.scenario)} seed {cfg.seed} at "
            f"episode {meta['episodes']:,} of {cfg.episodes:,}"
        )
    else:
        if algorithm is None or out is None:
            missing = " and ".join(
                o for o, v in (("--algorithm", algorithm), ("--out", out)) if v is None
            )
            _fail(f"{missing}: train needs a method and a folder (or --resume FOLDER)")
        _check_paths(("--out", out))
        if eval_episodes < 1:  # train ends by printing its final evaluation
            _fail(
                f"--eval-episodes: must be at least 1 (train reports its evaluations), "
                f"got {eval_episodes:,}"
            )
        cfg = _run_config(
            env,
            set_,
            algorithm=algorithm,
            scenario=scenario,
            seed=seed,
            episodes=episodes,
            num_envs=num_envs,
            eval_every=eval_every,
            eval_episodes=eval_episodes,
        )
        held = [n for n in ("run.json", CHECKPOINT_RECORD) if (out / n).exists()]
        if held and not force:
            what = "a finished run" if "run.json" in held else "an interrupted run"
            _fail(
                f"--out {out}: holds {what} ({held[0]}); --force replaces it"
                + (f", --resume {out} continues it" if CHECKPOINT_RECORD in held else "")
                + " (nothing was changed)"
            )
        problem = budget_problem(cfg)
        if problem is not None:
            console.print(f"[yellow]warning[/]: {escape(problem)}", soft_wrap=True)
    if tensorboard is not None:
        _check_paths(("--tensorboard", tensorboard))
        _check_folder_option("--tensorboard", tensorboard)
    try:
        check_writable(out)  # before training, not after
        if tensorboard is not None:
            check_writable(tensorboard)
        if force:  # the run's checkpoints and live tables go when it starts from episode 0
            for name in RUN_FILES:
                (out / name).unlink(missing_ok=True)
        saving = Checkpointing(out, every=checkpoint_every, resume=resume is not None)
        with stop_on_signals(saving.stop):
            result = _train_with_progress(cfg, saving, tensorboard)
    except Interrupted as err:
        console.print(
            f"[yellow]interrupted[/] after {err.episodes:,} of {cfg.episodes:,} episodes: the "
            f"checkpoint and the tables so far are in {escape(str(out))}; "
            f"`ugvbench train --resume {escape(str(out))}` continues",
            soft_wrap=True,
        )
        raise typer.Exit(130) from None
    except KeyboardInterrupt:
        kept = read_manifest(out)
        console.print(
            "[yellow]stopped at once[/] (a second Ctrl-C): "
            + (
                f"the last checkpoint, at episode {kept['episodes']:,}, is in "
                f"{escape(str(out))}; `ugvbench train --resume {escape(str(out))}` continues"
                if kept
                else "no checkpoint was taken yet"
            ),
            soft_wrap=True,
        )
        raise typer.Exit(130) from None
    except DivergedError as err:
        _fail(f"{_diverged(err)}; its tables up to there are in {out / 'live'}", 1)
    except (ValueError, ConfigError, StoreError) as err:
        _fail(err)
    try:
        paths = write_run_dir(result, out)
        clear_run_folder(out)  # the checkpoints and growing tables: the run is written
    except StoreError as err:
        _fail(err)
    final = result.evals[result.evals.eval_round == result.evals.eval_round.max()]
    t = result.timing
    console.print(
        f"final evaluation: return {final['return'].mean():.1f}, the mean of {len(final)} "
        f"episodes after {cfg.episodes:,} training episodes; the run took {t['total_s']:.1f} s "
        f"(of which evaluations {t['eval_s']:.1f} s)",
        soft_wrap=True,
    )
    for p in paths:
        console.print(f"wrote {escape(str(p))}", soft_wrap=True)


def _train_with_progress(cfg: Any, saving: Any, tensorboard: Path | None) -> Any:
    """:func:`ugvbench.experiment.runner.run` with a bar on a terminal, lines in a log."""
    from ugvbench.experiment.progress import ProgressBars, ProgressLines, is_terminal
    from ugvbench.experiment.runner import run

    label = f"{cfg.algorithm} {cfg.scenario} seed {cfg.seed}"
    more = {"checkpoint": saving, "tensorboard": tensorboard}
    if not is_terminal(console):
        lines = ProgressLines(console)
        return run(cfg, progress=lambda *p: lines.update(label, *p), **more)
    with ProgressBars(console) as bars:
        bars.add("run", escape(label), cfg.episodes)
        return run(cfg, progress=lambda d, t, r, e: bars.update("run", d, r, e), **more)


@app.command("eval")
def eval_(
    run: Annotated[str, typer.Argument(help="A `train --out` folder, or a run id with --results.")],
    results: Annotated[
        Path | None, typer.Option(help="The store or bundle that holds the run id.")
    ] = None,
    scenario: Annotated[
        str | None, typer.Option(help="Evaluate on this scenario (default: the run's).")
    ] = None,
    episodes: Annotated[
        int | None,
        typer.Option(min=1, max=100_000, help="Episodes (default: the run's evaluations')."),
    ] = None,
    seed: Annotated[
        int,
        typer.Option(min=0, max=2**31, help="The first evaluation seed (the run's own: 0)."),
    ] = 0,
    env: EnvOpt = [],  # noqa: B006 - typer reads the default
) -> None:
    """Evaluate a stored run's policy again: on its own scenario and seeds (it reproduces the
    run's final evaluation) or on another scenario, more episodes or other seeds."""
    import numpy as np

    from ugvbench import load_policy
    from ugvbench.env import ConfigError
    from ugvbench.experiment.envs import ENV_ERRORS
    from ugvbench.experiment.policy import PolicyError
    from ugvbench.experiment.run_files import StoreError
    from ugvbench.report.stats import bootstrap_ci

    _check_paths(("RUN", run), ("--results", results))
    overrides = _parse_assignments(env, "--env")
    try:
        policy = load_policy(run, results)
        table = policy.evaluate(scenario, episodes, seed, overrides)
    except (PolicyError, StoreError, ConfigError, *ENV_ERRORS) as err:
        _fail(err)
    c = policy.run_config
    own = (scenario or c.scenario) == c.scenario and not overrides
    where = f"{scenario or c.scenario}" + (" (the run's scenario)" if own else "")
    if overrides:
        where += f" with {', '.join(f'{k}={v!r}' for k, v in overrides.items())}"
    ci = bootstrap_ci(table["return"].to_numpy(), statistic=np.mean)
    console.print(
        f"{escape(policy.label)} ({escape(policy.source)}) on {escape(where)}: "
        f"{len(table)} episodes on evaluation seeds {seed:,}-{seed + len(table) - 1:,}",
        soft_wrap=True,
    )
    console.print(
        f"return {ci.estimate:.2f} [95% CI {ci.low:.2f}, {ci.high:.2f}]"
        + "".join(
            f" · {name} {table[col].mean():.2f}"
            for col, name in (
                ("comm_return", "comm return"),
                ("targets_covered", "targets covered"),
                ("final_distance", "final distance"),
            )
            if col in table
        ),
        soft_wrap=True,
    )
    final = policy.final_evaluation
    same = own and seed == 0 and final is not None and len(final) == len(table)
    if same:
        match = np.array_equal(final["return"].to_numpy(), table["return"].to_numpy())
        console.print(
            f"the run's final evaluation: {final['return'].mean():.2f}: "
            + ("reproduced exactly" if match else "[red]not reproduced[/] (another ugvbench?)")
        )


def _diverged(err: Exception) -> str:
    """A DivergedError's message for a command that stores nothing (train, diagnose)."""
    return str(err).split("; the run is stored as failed")[0]


@app.command()
def diagnose(
    algorithm: Annotated[str, typer.Option(help="A method of the MADDPG family.")] = "maddpg",
    scenario: Annotated[str, typer.Option(help="As for train.")] = "main",
    episodes: Annotated[int, typer.Option(help="Training episodes.")] = 3000,
    every: Annotated[int, typer.Option(help="Episodes between probes.")] = 250,
    probe_episodes: Annotated[int, typer.Option(help="Episodes each probe rolls out.")] = 16,
    seed: Annotated[int, typer.Option(help="Seed of the run.")] = 0,
    num_envs: Annotated[int, typer.Option(help="Environments stepped together.")] = 64,
    set_: SetOpt = [],  # noqa: B006 - typer reads the default
    env: EnvOpt = [],  # noqa: B006 - typer reads the default
    json_out: Annotated[
        Path | None, typer.Option("--json", help="Also write the probes to this JSON file.")
    ] = None,
) -> None:
    """Train one run and probe it as it learns: action saturation, the critics' action
    gradients (consistency across states, alignment with the nearest target) and Q against
    the discounted return (docs/algorithms.md, "Diagnosing a collapse")."""
    import numpy as np

    from ugvbench.algos import registry
    from ugvbench.algos.diagnostics import Probe, check_probeable, probe
    from ugvbench.env import ConfigError
    from ugvbench.experiment.run_files import StoreError, atomic_write, check_writable
    from ugvbench.experiment.runner import EVAL_SEED, DivergedError, run

    _check_paths(("--json", json_out))
    if probe_episodes < 1:  # each probe needs episodes to roll out
        _fail(
            f"--probe-episodes: must be at least 1 (each probe rolls out episodes), "
            f"got {probe_episodes:,}"
        )
    if json_out is not None:  # before training, not after
        if json_out.is_dir():
            _fail(
                f"--json {_short(json_out)}: a folder, where a file is expected; give a file name"
            )
        try:
            check_writable(json_out.parent)
        except StoreError as err:
            _fail(f"--json: {err}")
    probes: list[Probe] = []
    cfg = _run_config(
        env,
        set_,
        {"eval_every": "--every", "eval_episodes": "--probe-episodes"},
        algorithm=algorithm,
        scenario=scenario,
        seed=seed,
        episodes=episodes,
        num_envs=num_envs,
        eval_every=every,
        eval_episodes=probe_episodes,
    )
    seeds = [np.random.SeedSequence([EVAL_SEED, 10_000 + i]) for i in range(probe_episodes)]

    def measure(learner: Any, run_env: Any, done: int) -> None:
        probes.append(probe(learner, run_env, done, probe_episodes, seeds))

    try:
        check_probeable(registry.get(algorithm).learner)  # before training, not after
        what = f"training {escape(algorithm)} on {escape(scenario)} and probing every {every}"
        with console.status(what):
            result = run(cfg, on_evaluate=measure)
    except DivergedError as err:
        _fail(f"{_diverged(err)}; nothing was written", 1)
    except (ValueError, ConfigError) as err:
        _fail(err)
    evals = result.evals.groupby("after_episodes")["return"].mean() if len(result.evals) else {}
    table = Table(
        title=f"{escape(algorithm)} on {escape(scenario)}, seed {seed}: probes over training"
    )
    cols = ("episodes", "steps", "eval", "|a|", "sat.", "consist.", "align.", "vel.", "Q(s0)")
    for col in cols:
        table.add_column(col, justify="right")
    table.add_column("G(s0)", justify="right")
    table.add_column("warning")
    for p in probes:
        table.add_row(
            f"{p.episodes:,}",
            f"{p.updates:,}",
            f"{evals.get(p.episodes, float('nan')):.1f}",
            f"{p.mean_abs_action:.2f}",
            f"{p.saturated:.0%}",
            f"{p.gradient_consistency:.2f}",
            "-" if p.target_alignment is None else f"{p.target_alignment:+.2f}",
            "-" if p.velocity_alignment is None else f"{p.velocity_alignment:+.2f}",
            f"{p.q_start:.1f}",
            f"{p.return_start:.1f}",
            ", ".join(p.warnings()),
        )
    console.print(table)
    console.print(
        "steps: gradient steps; eval: the run's evaluation return there; |a|, sat.: "
        "mean |action| and share beyond 0.99; consist.: length of the mean unit dQ_i/da_i "
        "(1: the critic pushes one way everywhere); align.: its cosine with the direction to "
        "the nearest target; vel.: its cosine with the UGV's own velocity (+: 'keep going', "
        "-: 'brake'); Q(s0), G(s0): the critics' value of the start states and the "
        "discounted return that followed"
    )
    if json_out is not None:
        text = json.dumps([p.to_json() for p in probes], indent=2)
        try:
            atomic_write(json_out, lambda p: p.write_text(text))
        except StoreError as err:
            _fail(err, 1)
        console.print(f"wrote {escape(str(json_out))}", soft_wrap=True)


@render_app.command("radio-map")
def render_radio_map(
    out: Annotated[Path, typer.Option(help="Folder for the figures.")] = Path("figures"),
    seed: Annotated[
        int, typer.Option(help="Seed of the layout of UGVs, obstacles and targets.")
    ] = 0,
    fmt: Annotated[
        list[str], typer.Option("--format", help="File formats to write (png, pdf, svg).")
    ] = ["png", "pdf"],  # noqa: B006 - typer reads the default
) -> None:
    """Fig. 2 (SIR map as the mobile BS moves) and Fig. 4 (site layout with sectors)."""
    from ugvbench.experiment.run_files import StoreError, check_writable
    from ugvbench.report.radio_figures import write_radio_figures
    from ugvbench.report.style import check_formats

    _check_paths(("--out", out))
    _check_folder_option("--out", out)
    if not 0 <= seed <= 2**32 - 1:
        _fail(f"--seed: must lie in [0, 4,294,967,295], got {seed:,}")
    try:
        formats = check_formats(fmt)
    except ValueError as err:
        raise typer.BadParameter(str(err), param_hint="--format") from None
    try:
        check_writable(out)
        paths = write_radio_figures(out, seed=seed, formats=formats)
    except StoreError as err:
        _fail(err)
    except OSError as err:
        _fail(_os_message(err), 1)
    for p in paths:
        console.print(f"wrote {escape(str(p))}", soft_wrap=True)


@render_app.command("episode")
def render_episode(
    run: Annotated[str, typer.Argument(help="A `train --out` folder, or a run id with --results.")],
    out: Annotated[Path, typer.Option(help="The file to write: .gif (or .mp4 with ffmpeg).")],
    results: Annotated[
        Path | None, typer.Option(help="The store or bundle that holds the run id.")
    ] = None,
    episode: Annotated[
        int, typer.Option(min=0, max=2**31, help="Evaluation seed (0: Fig. 8's first).")
    ] = 0,
    scenario: Annotated[
        str | None, typer.Option(help="Play on this scenario (default: the run's).")
    ] = None,
    fps: Annotated[float, typer.Option(min=0.5, max=60, help="Frames per second.")] = 6.0,
    env: EnvOpt = [],  # noqa: B006 - typer reads the default
) -> None:
    """One deterministic evaluation episode of a stored policy, drawn step by step: each UGV
    in its own colour with its trail and SIR, the mobile BS over its mean-SIR map."""
    from ugvbench import load_policy
    from ugvbench.env import ConfigError
    from ugvbench.experiment.envs import ENV_ERRORS
    from ugvbench.experiment.policy import PolicyError
    from ugvbench.experiment.run_files import StoreError, check_writable
    from ugvbench.report.episode import EPISODE_FORMATS, episode_frames, write_episode

    _check_paths(("RUN", run), ("--out", out), ("--results", results))
    if out.suffix.lower() not in EPISODE_FORMATS:
        _fail(f"--out {out}: write a {' or '.join(EPISODE_FORMATS)} file")
    overrides = _parse_assignments(env, "--env")
    try:
        policy = load_policy(run, results)
        check_writable(out.parent)
        drawn = episode_frames(policy, episode, scenario, overrides)
        write_episode(drawn, out, fps)
    except (PolicyError, ConfigError, StoreError, ValueError, *ENV_ERRORS) as err:
        _fail(err)
    console.print(
        f"wrote {escape(str(out))}: {len(drawn.frames)} frames of {escape(policy.label)} on "
        f"{escape(drawn.scenario)}, evaluation seed {episode}: return {drawn.ret:.1f}, "
        f"{drawn.targets_covered:.0f} target(s) covered",
        soft_wrap=True,
    )


@bench_app.command("env")
def bench_env(
    seconds: Annotated[
        float, typer.Option(help="Seconds per measurement.", min=0.05, max=600.0)
    ] = 1.0,
    rounds: Annotated[
        int, typer.Option(help="Interleaved rounds; the median is kept.", min=1, max=1000)
    ] = 5,
    batch: Annotated[
        list[int], typer.Option("--batch", "-b", help="Batch sizes B of the core.")
    ] = [1, 64, 1024],  # noqa: B006 - typer reads the default
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Env-steps per second of the batched core (main, radio and fading on) against mpe2."""
    from ugvbench.bench.env_bench import run_env_bench
    from ugvbench.env.mpe2_compat import MPE2Unavailable

    if any(not 1 <= b <= 65_536 for b in batch):
        raise typer.BadParameter("every batch size must lie in [1, 65,536]", param_hint="--batch")
    try:
        result = run_env_bench(batch_sizes=batch, seconds=seconds, rounds=rounds)
    except MPE2Unavailable as err:
        _fail(err)
    if as_json:
        typer.echo(json.dumps(result.to_json()))
        return
    table = Table(title=f"CommNav batched core vs {result.reference} (one process, one core)")
    table.add_column("implementation")
    table.add_column("B", justify="right")
    table.add_column("env-steps/s", justify="right")
    table.add_column("x mpe2", justify="right")
    table.add_row(result.reference, "1", f"{result.mpe2_steps_per_s:,.0f}", "1.0")
    for b, rate in result.core_steps_per_s.items():
        table.add_row("ugvbench core", str(b), f"{rate:,.0f}", f"{result.ratio_vs_mpe2[b]:.1f}")
    console.print(table)
    console.print(
        f"median of {result.rounds} interleaved rounds of {result.seconds_per_measurement:g} s each"
    )


@app.command("check-lock")
def check_lock(
    installed: Annotated[
        bool, typer.Option(help="Also check that the installed packages are the locked ones.")
    ] = True,
) -> None:
    """Check that pyproject.toml and requirements.lock agree (and the environment matches)."""
    from ugvbench.lockfile import LOCK_NAME, LockError, check_project, find_project_root

    root = find_project_root()
    if root is None:
        console.print(
            f"[red]error:[/] no {LOCK_NAME} beside this ugvbench's pyproject.toml: check-lock "
            "works in a source checkout (git clone, then `make venv`)"
        )
        raise typer.Exit(2)
    try:
        problems = check_project(root, installed=installed)
    except LockError as err:
        _fail(err)
    for p in problems:
        console.print(f"[red]lock:[/] {escape(p)}", soft_wrap=True)
    if problems:
        raise typer.Exit(1)
    what = " and the installed packages match it" if installed else ""
    console.print(f"{LOCK_NAME} agrees with pyproject.toml{what}")


ScaleOpt = Annotated[str, typer.Option("--scale", help="paper, small or smoke.")]
SeedsOpt = Annotated[int | None, typer.Option("--seeds", help="Seeds per cell (spec's if unset).")]
AlgosOpt = Annotated[
    list[str] | None, typer.Option("--algorithms", "-a", help="Only these methods (repeat).")
]
EpisodesOpt = Annotated[int | None, typer.Option("--episodes", help="Episodes per run.")]
ResultsOpt = Annotated[Path, typer.Option("--results", help="The results store.")]
TimingsOpt = Annotated[
    Path | None,
    typer.Option(
        "--timings",
        help="A calibration file (default: $UGVBENCH_TIMINGS, else this user's cache).",
    ),
]


def _planned(
    experiment: str,
    scale: str,
    seeds: int | None,
    algorithms: list[str] | None,
    episodes: int | None,
) -> tuple[Any, list[Any]]:
    """The validated spec and its run matrix, or a clear error (exit code 2)."""
    from ugvbench.experiment.spec import SpecError, load_spec, plan_runs

    _check_paths(("EXPERIMENT", experiment))
    try:
        spec = load_spec(experiment)
        return spec, plan_runs(spec, scale, seeds=seeds, algorithms=algorithms, episodes=episodes)
    except SpecError as err:
        _fail(err)


@app.command("list")
def list_() -> None:
    """The experiments, algorithms and scenarios there are."""
    from ugvbench.algos import registry
    from ugvbench.env import SCENARIOS
    from ugvbench.experiment.spec import experiment_names, load_spec

    table = Table(title="experiments")
    for col in ("name", "paper figures", "algorithms", "variants"):
        table.add_column(col)
    for name in experiment_names():
        spec = load_spec(name)
        table.add_row(
            name,
            ", ".join(spec.paper_figures),
            str(len(spec.algorithms)),
            ", ".join(v.name for v in spec.variants),
        )
    console.print(table)
    algos = Table(title="algorithms")
    for col in ("name", "reference"):
        algos.add_column(col)
    for name, entry in registry.ALGORITHMS.items():
        algos.add_row(name, entry.reference)
    console.print(algos)
    console.print("scenarios: " + ", ".join(SCENARIOS))


@app.command()
def probe(
    scenario: Annotated[
        list[str], typer.Option(help="Scenario (repeat; default: all three of the paper).")
    ] = [],  # noqa: B006 - typer reads the default
    env: EnvOpt = [],  # noqa: B006
    episodes: Annotated[int, typer.Option(help="Evaluation episodes per policy.")] = 64,
    seed: Annotated[
        int, typer.Option(help="Seed of the episodes (every policy meets the same).")
    ] = 0,
    markdown: Annotated[bool, typer.Option(help="Print Markdown tables (for the docs).")] = False,
) -> None:
    """Does the reward pose the task? The reference policies scored on the same episodes, and
    the margin between the weakest navigator and the strongest policy that does not navigate
    (SPEC 5; --env reward_version=1 for the first bundle's reward)."""
    from ugvbench.env import SCENARIOS, ConfigError, scenario_config
    from ugvbench.experiment.probe import probe_table, separation

    names = scenario or list(SCENARIOS)
    overrides = _parse_assignments(env, "--env")
    if not 2 <= episodes <= 4096:
        _fail(f"--episodes: must lie in [2, 4,096], got {episodes:,}")
    try:
        for name in names:
            scenario_config(name, **overrides)
    except ConfigError as err:
        _fail(f"--{err}" if str(err).startswith("scenario:") else f"--env {err}")
    with console.status(f"evaluating the reference policies on {episodes} episodes"):
        table = probe_table(names, overrides, episodes, seed)
    gaps = separation(table)
    version = scenario_config(names[0], **overrides).reward_version
    if markdown:
        console.print(_probe_markdown(table, gaps), soft_wrap=True, markup=False)
        return
    out = Table(title=f"reference policies, reward version {version}, {episodes} episodes")
    for col in ("scenario", "policy", "return [95% CI]", "comm", "targets", "final dist", "SIR dB"):
        out.add_column(col)
    for r in table.itertuples():
        out.add_row(
            r.scenario,
            r.policy,
            f"{r._4:.1f} [{r.return_low:.1f}, {r.return_high:.1f}]",
            f"{r.comm_return:.1f}",
            f"{r.targets_covered:.2f}",
            f"{r.final_distance:.2f}",
            f"{r.mean_sir_db:.1f}",
        )
    console.print(out)
    for g in gaps.itertuples():
        verdict = "separated" if g.margin > 0 else "[red]NOT separated[/]"
        console.print(
            f"{g.scenario}: weakest navigator {g.navigator} (low {g.navigator_low:.1f}) against "
            f"{g.best_other} (high {g.other_high:.1f}): margin {g.margin:+.1f}, {verdict}"
        )


def _probe_markdown(table: Any, gaps: Any) -> str:
    """The probe's tables in Markdown (docs/environment.md's calibration)."""
    lines = [
        "| scenario | policy | return [95% CI] | comm return | targets covered | final distance "
        "| mean SIR (dB) | collisions | BS steps outside |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in table.to_dict("records"):
        lines.append(
            f"| {r['scenario']} | {r['policy']} | {r['return']:.1f} [{r['return_low']:.1f}, "
            f"{r['return_high']:.1f}] | {r['comm_return']:.1f} | {r['targets_covered']:.2f} | "
            f"{r['final_distance']:.2f} | {r['mean_sir_db']:.1f} | {r['collisions']:.1f} | "
            f"{r['bs_outside']:.1f} |"
        )
    lines += ["", "| scenario | weakest navigator (low) | strongest other (high) | margin |"]
    lines.append("| --- | --- | --- | --- |")
    for g in gaps.to_dict("records"):
        lines.append(
            f"| {g['scenario']} | {g['navigator']} ({g['navigator_low']:.1f}) | "
            f"{g['best_other']} ({g['other_high']:.1f}) | {g['margin']:+.1f} |"
        )
    return "\n".join(lines)


#: Rows of the run matrix that ``plan`` prints (the totals count every run).
PLAN_ROWS = 200
#: The most workers (parallel runs, cores) that ``plan``, ``run`` and ``bench train`` take.
MAX_WORKERS = 4096


@app.command()
def plan(
    experiment: Annotated[str, typer.Argument(help="A spec name in experiments/ or a TOML path.")],
    scale: ScaleOpt = "small",
    seeds: SeedsOpt = None,
    algorithms: AlgosOpt = None,
    episodes: EpisodesOpt = None,
    results: ResultsOpt = Path("results"),
    workers: Annotated[
        int | None, typer.Option(help="Parallel runs to price the wall time for (default: cores).")
    ] = None,
    timings: TimingsOpt = None,
) -> None:
    """The run matrix, what is already stored, and the estimated CPU and wall time."""
    from ugvbench.env.pz_batch import is_pettingzoo_scenario
    from ugvbench.experiment.cost import (
        CALIBRATION_SCENARIO,
        SHIPPED,
        TimingsError,
        estimate_seconds,
        load_timings,
        unpriced_agents,
        wall_seconds,
    )
    from ugvbench.experiment.spec import ignored_overrides
    from ugvbench.experiment.store import ExperimentStore, StoreError
    from ugvbench.experiment.sweep import classify

    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise typer.BadParameter(f"must lie in [1, {MAX_WORKERS:,}]", param_hint="--workers")
    _check_paths(("--results", results), ("--timings", timings))
    spec, runs = _planned(experiment, scale, seeds, algorithms, episodes)
    store = ExperimentStore(results, spec.name)
    try:
        store.check_schema()
        timings = load_timings(timings)
    except (StoreError, TimingsError) as err:
        _fail(err)
    status = classify(runs, store)
    table = Table(title=f"{spec.name} at {scale} scale")
    for col in ("variant", "algorithm", "seed", "episodes", "run id", "status", "est. CPU"):
        table.add_column(col)
    todo: list[Any] = []
    unmeasured: set[str] = set()
    other_envs: set[str] = set()
    without = 0  # runs with no estimate
    estimates = {r.run_id: estimate_seconds(r, timings) for r in runs}
    for r in runs:
        est = estimates[r.run_id]
        if est is None:
            without += 1
            if is_pettingzoo_scenario(r.config.scenario):
                other_envs.add(r.config.scenario)
            else:
                unmeasured.add(r.algorithm)
        elif status[r.run_id] != "complete":
            todo.append(r)
        if table.row_count < PLAN_ROWS:
            table.add_row(
                r.variant,
                r.algorithm,
                str(r.seed),
                f"{r.config.episodes:,}",
                r.run_id,
                status[r.run_id],
                _duration(est) if est is not None else "-",
            )
    console.print(table)
    if len(runs) > PLAN_ROWS:
        console.print(f"(the first {PLAN_ROWS} of {len(runs):,} runs shown)")
    done = sum(s == "complete" for s in status.values())
    summary = f"{len(runs)} runs: {done} complete"
    n = workers or os.cpu_count() or 1
    if without < len(runs):
        # the sweep's order, longest first (todo holds only runs with an estimate)
        seconds = sorted((estimates[r.run_id] or 0.0 for r in todo), reverse=True)
        summary += (
            f"; still to run about {_duration(sum(seconds))} of CPU time, "
            f"{_duration(wall_seconds(seconds, n))} of wall time on {n} worker(s)"
        )
    if without:
        summary += f"; {without} run(s) without an estimate"
    console.print(summary, soft_wrap=True)
    used = sorted(
        {timings["sources"][r.algorithm] for r in runs if r.algorithm in timings["sources"]}
    )
    for source in used:
        m = timings["machines"].get(source, {})
        where = f"measured on {m.get('cpu', 'an unnamed machine')}" if m else "measured elsewhere"
        shipped = (
            " (shipped with ugvbench; calibrate this machine with "
            "`ugvbench bench train --all --save`)"
            if source == str(SHIPPED)
            else ""
        )
        console.print(f"timings: {escape(f'{source}, {where}')}{shipped}", soft_wrap=True)
    other_agents = sorted({a for r in runs if (a := unpriced_agents(r)) is not None})
    if other_agents and without < len(runs):
        console.print(
            f"[yellow]estimates not scaled[/]: runs of {', '.join(map(str, other_agents))} "
            f"agents are priced as if they had {CALIBRATION_SCENARIO}'s (where the timings are "
            "measured): low for more agents (8 UGVs took 3-4x main's update time at the small "
            "scale), high for fewer",
            soft_wrap=True,
        )
    for key, lacking in ignored_overrides(spec, scale).items():
        console.print(
            f"[yellow]override not applied[/]: algo_overrides.{key} is no setting of "
            f"{', '.join(lacking)} (they keep their own value)"
        )
    if other_envs:
        console.print(
            f"[yellow]no estimate[/] for {', '.join(sorted(other_envs))}: the timings are "
            "measured on CommNav's main"
        )
    if unmeasured:
        names = " ".join(f"-a {m}" for m in sorted(unmeasured))
        console.print(
            f"[yellow]not measured[/]: {', '.join(sorted(unmeasured))}; estimate them with "
            f"`ugvbench bench train {names} --save`"
        )


@app.command("run")
def run_(
    experiment: Annotated[str, typer.Argument(help="A spec name in experiments/ or a TOML path.")],
    scale: ScaleOpt = "small",
    seeds: SeedsOpt = None,
    algorithms: AlgosOpt = None,
    episodes: EpisodesOpt = None,
    results: ResultsOpt = Path("results"),
    workers: Annotated[int | None, typer.Option(help="Parallel runs (default: cores).")] = None,
    force: Annotated[bool, typer.Option(help="Rerun even the runs already stored.")] = False,
    backend: Annotated[str, typer.Option(help="local (process pool) or ray.")] = "local",
    ray_address: Annotated[
        str | None, typer.Option(help="Ray cluster HOST:PORT (default: start a local Ray).")
    ] = None,
    skip_bundled: Annotated[
        Path | None,
        typer.Option(help="Skip the runs this bundle holds (e.g. results/paper), too."),
    ] = None,
    checkpoint_every: CheckpointEveryOpt = DEFAULT_CHECKPOINT_EVERY,
    tensorboard: TensorBoardOpt = None,
) -> None:
    """Run an experiment's seeded sweep; resumes, skipping runs already stored (and, with
    --skip-bundled, those of a bundle: `export --add` adds the new ones to it), and resuming
    interrupted runs from their checkpoints."""
    from ugvbench.evidence.bundle import bundled_run_ids
    from ugvbench.experiment.store import StoreError
    from ugvbench.experiment.sweep import run_sweep

    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise typer.BadParameter(f"must lie in [1, {MAX_WORKERS:,}]", param_hint="--workers")
    _check_paths(("--results", results), ("--skip-bundled", skip_bundled))
    _check_folder_option("--results", results)
    if tensorboard is not None:
        _check_paths(("--tensorboard", tensorboard))
        _check_folder_option("--tensorboard", tensorboard)
    spec, runs = _planned(experiment, scale, seeds, algorithms, episodes)
    if skip_bundled is not None:
        try:
            held = bundled_run_ids(skip_bundled, spec.name)
        except StoreError as err:
            _fail(err)
        console.print(
            f"{sum(r.run_id in held for r in runs)} of {len(runs)} run(s) held by the bundle "
            f"{escape(str(skip_bundled))}: skipped"
        )
        runs = [r for r in runs if r.run_id not in held]
    try:
        report = run_sweep(
            runs,
            results,
            workers=workers,
            force=force,
            console=console,
            backend=backend,
            ray_address=ray_address,
            checkpoint_every=checkpoint_every,
            tensorboard=tensorboard,
        )
    except (StoreError, ValueError, RuntimeError) as err:
        _fail(err)
    except KeyboardInterrupt:
        console.print(
            "[yellow]interrupted[/]: finished runs are stored, running ones checkpointed in "
            f"{escape(str(results / spec.name / 'running'))}; run again to resume them"
        )
        raise typer.Exit(130) from None
    if report.failed:
        raise typer.Exit(1)


VerifyOpt = Annotated[
    bool,
    typer.Option(
        "--verify/--no-verify",
        help="Hash every stored file against its manifest (--no-verify: sizes only, faster).",
    ),
]


def _bundle_status(root: Path) -> None:
    """What a bundle holds: its runs per experiment and method (every file hashed)."""
    from ugvbench.evidence.bundle import read_bundle, read_bundle_experiment
    from ugvbench.experiment.store import StoreError

    table = Table(title=f"results bundle {escape(str(root))} (ugvbench export)")
    for col in ("experiment", "scale", "algorithm", "runs", "failed", "last ended"):
        table.add_column(col)
    try:
        for name in sorted(read_bundle(root)["experiments"]):
            part = read_bundle_experiment(root, name)
            assert part is not None  # listed in the bundle file
            for algo in sorted({m["algorithm"] for m in part.runs + part.failed}):
                ms = [m for m in part.runs if m["algorithm"] == algo]
                failed = sum(m["algorithm"] == algo for m in part.failed)
                ended = max((str(m.get("ended", "")) for m in ms), default="")[:19]
                row = [name, str(part.scale), escape(algo), str(len(ms)), str(failed), ended]
                table.add_row(*row)
    except (StoreError, OSError) as err:
        _fail(err)
    console.print(table)


def _running_notes(store: Any) -> list[str]:
    """The runs training in a store's folder now, or interrupted there: their checkpoints."""
    from ugvbench.experiment.checkpoint import CheckpointError, read_manifest

    notes = []
    for run_id in store.running_ids():
        try:
            meta = read_manifest(store.running_dir(run_id))
        except CheckpointError as err:
            notes.append(f"{store.experiment}: running or interrupted, {err}")
            continue
        if meta is None:
            notes.append(f"{store.experiment}: {run_id} is training (no checkpoint yet)")
            continue
        c = meta["config"]
        notes.append(
            f"{store.experiment}: {c.get('algorithm')} seed {c.get('seed')} ({run_id}) is "
            f"training or was interrupted: checkpoint at episode {meta['episodes']:,} of "
            f"{c.get('episodes', 0):,}; `ugvbench run` resumes it there"
        )
    return notes


@app.command()
def status(results: ResultsOpt = Path("results"), verify: VerifyOpt = True) -> None:
    """What the results store holds: runs per experiment and method, and their states (each
    file checked against the content hash its manifest records)."""
    from ugvbench.experiment.spec import valid_name
    from ugvbench.experiment.store import ExperimentStore, StoreError, is_bundle

    _check_paths(("--results", results))
    if not results.exists():
        console.print(f"{escape(str(results))}: no results yet", soft_wrap=True)
        return
    if not results.is_dir():
        _fail(f"{results}: not a folder; --results names the folder of the results")
    if is_bundle(results):
        _bundle_status(results)
        return
    table = Table(title=f"results in {escape(str(results))}")
    for col in ("experiment", "algorithm", "complete", "failed", "not valid", "last ended"):
        table.add_column(col)
    notes: list[str] = []
    try:
        folders = sorted(p for p in results.iterdir() if p.is_dir())
    except OSError as err:
        _fail(f"{results}: cannot read the folder ({err.strerror or err})")
    for exp_dir in folders:
        if (exp_dir / "report.md").exists() and not (exp_dir / "store.json").exists():
            continue  # `ugvbench report`'s own folder
        if is_bundle(exp_dir):
            notes.append(f"{exp_dir}: a results bundle (`ugvbench status --results {exp_dir}`)")
            continue
        if not valid_name(exp_dir.name) or not (exp_dir / "store.json").is_file():
            notes.append(f"skipped {exp_dir}: not a results folder of ugvbench (no store.json)")
            continue
        store = ExperimentStore(results, exp_dir.name)
        try:
            store.check_schema()
            manifests = store.manifests()
        except (StoreError, OSError) as err:
            notes.append(f"skipped {exp_dir}: {err}")
            continue
        notes += [f"skipped {p}: {why}" for p, why in store.skipped.items()]
        notes += _running_notes(store)
        by_algo: dict[str, list[dict[str, Any]]] = {}
        for m in manifests:
            by_algo.setdefault(str(m["algorithm"]), []).append(m)
        for algo, ms in sorted(by_algo.items()):
            states = [store.check(m["run_id"], verify) for m in ms]
            invalid = [s for s in states if s.status in ("partial", "changed")]
            notes += [f"{exp_dir.name}: {s.status}: {s.reason}" for s in invalid]
            table.add_row(
                exp_dir.name,
                escape(algo),
                str(sum(s.status == "complete" for s in states)),
                str(sum(s.status == "failed" for s in states)),
                str(len(invalid)),
                max(str(m.get("ended", "")) for m in ms)[:19],
            )
    console.print(table)
    for line in notes:
        console.print(f"[yellow]{escape(line)}[/]", soft_wrap=True)
    if any(": changed: " in n or ": partial: " in n for n in notes):
        console.print("`ugvbench run` reruns the runs that are not valid")


@app.command()
def report(
    experiments: Annotated[
        list[str] | None,
        typer.Argument(
            help="Experiments to report, by name or spec file (default: every spec in "
            "experiments/)."
        ),
    ] = None,
    results: ResultsOpt = Path("results"),
    out: Annotated[
        Path | None,
        typer.Option(help="Folder for figures and documents [default: RESULTS/report]."),
    ] = None,
    scale: Annotated[
        str | None, typer.Option(help="Scale to report (default: the largest one stored).")
    ] = None,
    fmt: Annotated[
        list[str], typer.Option("--format", help="Figure formats (PNG is always written).")
    ] = ["png", "pdf"],  # noqa: B006 - typer reads the default
    jobs: Annotated[
        int | None,
        typer.Option(
            help="Processes drawing figures [default: up to 2, the cores there are].",
            min=1,
            max=64,
        ),
    ] = None,
    verify: VerifyOpt = True,
    readme: Annotated[
        Path | None,
        typer.Option(help="Also write the claims table and Fig. 6 into this README's block."),
    ] = None,
) -> None:
    """Every figure and the paper's claims, from the stored results alone (every table read
    is first checked against the content hash its manifest records). An experiment of one's
    own (a spec file, as `run` takes) gets the generic study: learning curves, final-performance
    intervals, probability of improvement and performance profiles."""
    from ugvbench.experiment.spec import SpecError
    from ugvbench.experiment.store import StoreError
    from ugvbench.report.build import FIG6, make_report, readme_block, write_readme_block
    from ugvbench.report.studies import generic

    target = out if out is not None else results / "report"
    _check_paths(("--results", results), ("--out", target), ("--readme", readme))
    if readme is not None and readme.is_dir():
        _fail(f"--readme {_short(readme)}: a folder, where a file is expected; give a README")
    try:
        made = make_report(
            results,
            target,
            experiments,
            scale,
            tuple(fmt),
            on_figure=lambda stem: console.print(f"[dim]drew {stem}[/dim]"),
            jobs=jobs,
            verify=verify,
        )
    except (SpecError, StoreError, ValueError) as err:
        _fail(err)
    except OSError as err:  # a figure's writer: a full disk, a folder that went away
        _fail(f"{_os_message(err)} (the report is not complete)", 1)
    for line in made.missing:
        console.print(f"[yellow]missing:[/yellow] {escape(line)}", soft_wrap=True)
    for stem, why in made.missing_figures.items():
        console.print(f"[yellow]not drawn:[/yellow] {stem}: {escape(why)}", soft_wrap=True)
    if made.claims or made.beyond:
        table = Table(title="the paper's claims")
        for col in ("#", "experiment", "verdict", "why"):
            table.add_column(col)
        colours = {"supported": "green", "not supported": "red", "inconclusive": "yellow"}
        for c in [*made.claims, *made.beyond]:
            v = str(c.verdict)
            row = [escape(str(c.number)), escape(str(c.experiment)), f"[{colours[v]}]{v}[/]"]
            table.add_row(*row, escape(c.reason))
        console.print(table)
    for name, found in made.studies.items():
        for line in generic.summary(found):
            console.print(f"{escape(name)}: {escape(line)}", soft_wrap=True)
    n = sum(len(p) for p in made.figures.values())
    console.print(
        f"wrote {len(made.figures)} figures ({n} files) and {made.documents[0].name}, "
        f"{made.documents[1].name} to {escape(str(target))}",
        soft_wrap=True,
    )
    if readme is not None and not made.claims:
        _fail("--readme: the README's block holds the paper's claims; report a paper experiment")
    if readme is not None:
        figure = os.path.relpath(target / f"{FIG6}.png", readme.resolve().parent)
        try:
            write_readme_block(readme, readme_block(made, str(results), figure))
        except OSError as err:
            _fail(_os_message(err), 1)
        except ValueError as err:
            _fail(err)
        console.print(f"wrote the claims block of {escape(str(readme))}", soft_wrap=True)


@app.command()
def export(
    experiments: Annotated[
        list[str] | None,
        typer.Argument(help="Experiments to export (default: every one stored)."),
    ] = None,
    results: ResultsOpt = Path("results"),
    out: Annotated[
        Path | None,
        typer.Option(
            help="The bundle's folder: new or empty, or a bundle with --add or --replace "
            "(no default: a committed bundle is never replaced by accident)."
        ),
    ] = None,
    scale: Annotated[
        str | None, typer.Option(help="Scale to export (default: the largest one stored).")
    ] = None,
    add: Annotated[
        bool, typer.Option(help="Keep what the bundle at OUT holds; add the store's runs to it.")
    ] = False,
    replace: Annotated[
        bool, typer.Option(help="Replace the bundle at OUT whole with the store's runs.")
    ] = False,
    fmt: Annotated[
        str,
        typer.Option(
            "--format",
            help="bundle (a folder for `report` and git) or marl-eval (one JSON file for "
            "marl-eval's plots, from a store or a bundle).",
        ),
    ] = "bundle",
) -> None:
    """Write the results bundle of a store: what the report reads of it (the training tables in
    windows, evaluations, paths and manifests whole) and the runs' weights, small enough to
    commit (`ugvbench eval RUN_ID --results OUT` evaluates a run's policy again); `ugvbench report
    --results OUT` reads it as it reads the store. With --add, the bundle grows: a sweep
    spread over machines whose stores do not last (`run --skip-bundled OUT`); with --replace,
    the bundle is the store's alone. Either way the bundle is replaced in one step: stopped at
    any moment, it is the bundle before or the new one."""
    from ugvbench.evidence.export import export_bundle
    from ugvbench.experiment.spec import SpecError
    from ugvbench.experiment.store import StoreError

    if fmt not in ("bundle", "marl-eval"):
        _fail(f"--format {fmt!r}: choose bundle or marl-eval")
    if out is None:
        _fail("--out: name the bundle's folder, e.g. --out results/new (export has no default)")
    _check_paths(("--results", results), ("--out", out))
    if fmt == "marl-eval":
        _export_marl_eval(results, out, experiments, scale, add or replace)
        return
    try:
        made = export_bundle(results, out, experiments, scale, add=add, replace=replace)
    except (SpecError, StoreError, ValueError) as err:
        _fail(err)
    for name, (at, runs) in made.experiments.items():
        new = f" ({made.added.get(name, 0)} added)" if add else ""
        weights = made.weights.get(name, 0)
        held = "each with its weights" if weights == runs else f"{weights} with their weights"
        console.print(f"{name}: {runs} runs at the {at} scale{new}, {held}")
    console.print(f"wrote {escape(str(made.path.parent))} ({made.bytes / 1e6:.1f} MB)")


def _export_marl_eval(
    results: Path, out: Path, experiments: list[str] | None, scale: str | None, merge: bool
) -> None:
    """`export --format marl-eval`: the results as marl-eval's JSON (evidence.marl_eval)."""
    from ugvbench.evidence.marl_eval import marl_eval_data, write_marl_eval
    from ugvbench.evidence.results import check_results_root, load_results, resolve_experiments
    from ugvbench.experiment.run_files import check_writable
    from ugvbench.experiment.spec import SpecError
    from ugvbench.experiment.store import StoreError

    if merge:
        _fail("--add/--replace: only for a bundle; --format marl-eval writes one new file")
    if out.suffix != ".json" or out.is_dir():
        _fail(f"--out {_short(out)}: --format marl-eval writes a .json file; name one")
    try:
        check_results_root(results)
        names, specs = resolve_experiments(experiments)
        loaded = load_results(results, names, scale, specs=specs)
        data = marl_eval_data(loaded)
        if not data:
            raise StoreError(f"{results}: no evaluation of {names} to export")
        check_writable(out.parent)
        write_marl_eval(out, data)
    except (SpecError, StoreError, ValueError) as err:
        _fail(err)
    except OSError as err:
        _fail(_os_message(err), 1)
    for name, tasks in data.items():
        runs = sum(len(r) for algos in tasks.values() for r in algos.values())
        console.print(f"{escape(name)}: {runs} runs of {len(tasks)} task(s)", soft_wrap=True)
    console.print(f"wrote {escape(str(out))} (marl-eval's raw-data JSON)", soft_wrap=True)


@app.command()
def verify(
    bundle: Annotated[Path, typer.Argument(help="The bundle (e.g. results/paper).")],
    results: ResultsOpt = Path("results"),
    experiment: Annotated[
        list[str] | None,
        typer.Option("--experiment", "-e", help="Only these experiments (repeat)."),
    ] = None,
) -> None:
    """Check the bundle against runs made again: every run of RESULTS that the bundle holds
    (the same run id) must have the bundle's config and numbers (exit status 1 otherwise)."""
    from ugvbench.evidence.verify import verify_bundle
    from ugvbench.experiment.spec import SpecError
    from ugvbench.experiment.store import StoreError

    _check_paths(("BUNDLE", bundle), ("--results", results))
    try:
        checked = verify_bundle(bundle, results, experiment)
    except (SpecError, StoreError, ValueError) as err:
        _fail(err)
    table = Table(title=escape(f"runs of {results} against the bundle {bundle}"))
    for col in ("experiment", "method", "seed", "run id", "equal", "differs"):
        table.add_column(col)
    for r in checked.runs:
        same = [c.table for c in r.checks if c.equal]
        differ = [c.table for c in r.checks if not c.equal]
        row = [escape(str(v)) for v in (r.experiment, r.algorithm, r.seed, r.run_id)]
        table.add_row(*row, f"[green]{', '.join(same)}[/]", f"[red]{', '.join(differ)}[/]")
    console.print(table)
    for r in checked.runs:
        for c in r.checks:
            colour = "dim" if c.equal else "red"
            line = escape(f"{r.run_id} {c.table}: {c.detail}")
            console.print(f"[{colour}]{line}[/]", soft_wrap=True)
    for line in checked.notes:
        console.print(f"[yellow]{escape(line)}[/]", soft_wrap=True)
    if not checked.runs:
        _fail(
            f"{results}: holds no run of the bundle; rerun one first, e.g. `ugvbench run "
            f"main-comparison --scale paper -a maddpg --seeds 1 --results {results}`"
        )
    if not checked.equal:
        console.print("[red]the bundle's numbers are not reproduced[/]")
        raise typer.Exit(1)
    console.print(f"[green]{len(checked.runs)} run(s) reproduce the bundle's numbers[/]")


@bench_app.command("train")
def bench_train(
    algorithm: Annotated[
        list[str] | None, typer.Option("--algorithm", "-a", help="Methods to time (repeat).")
    ] = None,
    all_methods: Annotated[bool, typer.Option("--all", help="Time every method.")] = False,
    episodes: Annotated[
        int, typer.Option(help="Episodes of the first timed run (the second has a quarter).")
    ] = 4000,
    num_envs: Annotated[int, typer.Option(help="Environments stepped together.", min=4)] = 64,
    workers: Annotated[
        int | None, typer.Option(help="Cores for the whole paper's wall time (default: all).")
    ] = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
    save: Annotated[
        bool, typer.Option(help="Record the fitted costs in this machine's calibration file.")
    ] = False,
    timings: TimingsOpt = None,
) -> None:
    """Time training on main per method, fit its costs, project its paper-scale run and the
    whole paper (on 1 and --workers cores)."""
    from ugvbench.algos.registry import ALGORITHMS, get
    from ugvbench.bench.train_bench import paper_projection, run_train_bench
    from ugvbench.experiment.cost import TimingsError, load_timings, save_timing, timings_path

    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise typer.BadParameter(f"must lie in [1, {MAX_WORKERS:,}]", param_hint="--workers")
    names = list(ALGORITHMS) if all_methods else (algorithm or ["maddpg"])
    path = timings if timings is not None else timings_path()
    _check_paths(("--timings", path))
    if path.is_dir():
        _fail(f"--timings {_short(path)}: a folder, where a timings file is expected")
    try:  # before any timing: the methods, and the calibration file that is read and written
        for a in names:
            get(a)
        load_timings(timings)
        if save:
            load_timings(path)
    except (ValueError, TimingsError) as err:
        _fail(err)
    try:
        results = []
        for a in names:
            results.append(run_train_bench(a, episodes=episodes, num_envs=num_envs))
            if save:
                save_timing(results[-1].timing(), a, path)
        measured = {r.algorithm: r.costs for r in results}
        base = load_timings(timings)["methods"]
    except (ValueError, TimingsError) as err:
        _fail(err)
    n = workers or os.cpu_count() or 1
    paper = paper_projection({"methods": {**base, **measured}}, n)
    if as_json:
        out = {
            "methods": {
                r.algorithm: {
                    "projected_s": r.projected_full_s,
                    "split_s": r.projected,
                    **r.to_json(),
                }
                for r in results
            },
            "paper": paper,
        }
        typer.echo(json.dumps(out))
        return
    if save:
        console.print(f"recorded {escape(', '.join(names))} in {escape(str(path))}", soft_wrap=True)
    table = Table(title=f"Training on main, {episodes:,} episodes timed, one thread")
    cols = ("method", "timed s", "updates", "env", "act", "other", "updates s", "eval", "paper run")
    for col in cols:
        table.add_column(col, justify="right")
    for r in results:
        p = r.projected
        table.add_row(
            r.algorithm,
            f"{r.total_s:.1f}",
            str(r.updates),
            *(f"{p[k]:.0f}" for k in ("env", "act", "other", "update", "eval")),
            f"{r.projected_full_s:.0f} s",
        )
    console.print(table)
    console.print("env .. eval: the paper-scale run's projected seconds by component")
    wall = paper["wall_s"]
    line = (
        f"the whole paper ({paper['priced']} of {paper['runs']} runs priced): "
        f"{paper['cpu_s'] / 3600:.1f} CPU-hours; wall {wall['1'] / 3600:.1f} h on 1 core, "
        f"{wall[str(n)] / 3600:.1f} h on {n}"
    )
    if paper["unpriced"]:
        line += f"; not measured: {', '.join(paper['unpriced'])}"
    console.print(line, soft_wrap=True)


@bench_app.command("plan")
def bench_plan(
    experiment: Annotated[str, typer.Argument(help="A spec name in experiments/ or a TOML path.")],
    scale: ScaleOpt = "small",
    algorithms: AlgosOpt = None,
    episodes: EpisodesOpt = None,
    timings: TimingsOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Set `ugvbench plan`'s estimate against the measured time of one run per method."""
    from ugvbench.bench.plan_bench import run_plan_bench
    from ugvbench.experiment.cost import TimingsError, load_timings

    _check_paths(("--timings", timings))
    _planned(experiment, scale, 1, algorithms, episodes)  # spec and option errors first
    try:
        checks = run_plan_bench(experiment, load_timings(timings), scale, episodes, algorithms)
    except TimingsError as err:
        _fail(err)
    if as_json:
        typer.echo(json.dumps({c.algorithm: c.to_json() for c in checks}))
        return
    table = Table(title=escape(f"plan's estimates against the runs, {experiment} at {scale} scale"))
    for col in ("method", "episodes", "estimated s", "measured s", "estimate / measured"):
        table.add_column(col, justify="right")
    for c in checks:
        est = "-" if c.estimate_s is None else f"{c.estimate_s:.1f}"
        ratio = "-" if c.ratio is None else f"{c.ratio:.2f}"
        table.add_row(c.algorithm, f"{c.episodes:,}", est, f"{c.measured_s:.1f}", ratio)
    console.print(table)
    ratios = [c.ratio for c in checks if c.ratio is not None]
    if ratios:
        worst = max(ratios, key=lambda r: abs(r - 1.0))
        console.print(f"worst estimate/measured: {worst:.2f} (1.00 is exact)")


@bench_app.command("checkpoint")
def bench_checkpoint(
    algorithms: Annotated[
        list[str] | None, typer.Option("--algorithm", "-a", help="Methods (repeat).")
    ] = None,
    every: Annotated[
        int, typer.Option(min=1, max=60_000, help="Episodes between checkpoints.")
    ] = DEFAULT_CHECKPOINT_EVERY,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """What checkpoints cost a paper-scale run of each method: their seconds against the run's
    training batches timed side by side, and their bytes against the replay and networks."""
    from dataclasses import asdict

    from ugvbench.algos.registry import get
    from ugvbench.bench.checkpoint_bench import run_checkpoint_bench

    names = algorithms or ["maddpg", "rmappo"]
    for name in names:
        try:
            get(name)
        except ValueError as err:
            _fail(f"--algorithm: {err}")
    results = run_checkpoint_bench(names, every=every)
    if as_json:
        rows = {r.algorithm: {**asdict(r), "overhead": r.overhead} for r in results}
        typer.echo(json.dumps(rows))
        return
    table = Table(title=f"checkpoints of a paper-scale run (60,000 episodes), every {every:,}")
    heads = ("method", "batch s", "run s", "checkpoints", "their s", "overhead", "largest MB")
    for col in (*heads, "replay + networks MB"):
        table.add_column(col, justify="right")
    for r in results:
        table.add_row(
            r.algorithm,
            f"{r.batch_s:.3f}",
            f"{r.run_s:.0f}",
            str(len(r.checkpoint_s)),
            f"{sum(r.checkpoint_s):.1f}",
            f"{100 * r.overhead:.1f}%",
            f"{max(r.sizes, default=0) / 1e6:.0f}",
            f"{max(r.bound, default=0) / 1e6:.0f}",
        )
    console.print(table)


def main() -> None:  # pragma: no cover - console entry point
    """Run the command line."""
    app()


if __name__ == "__main__":  # pragma: no cover - python -m ugvbench.cli
    main()
