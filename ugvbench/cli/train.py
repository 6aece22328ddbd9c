"""One run: ``train`` (with checkpoints, resume, TensorBoard), ``eval`` of a stored policy,
``diagnose``."""

from __future__ import annotations

import json
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.core
from rich.markup import escape
from rich.table import Table

from ugvbench.cli.common import (
    DEFAULT_CHECKPOINT_EVERY,
    CheckpointEveryOpt,
    EnvOpt,
    SetOpt,
    TensorBoardOpt,
    app,
    check_folder_option,
    check_paths,
    console,
    fail,
    parse_assignments,
    short,
)


def _run_config(
    env: list[str], set_: list[str], options: dict[str, str] | None = None, **settings: Any
) -> Any:
    """The RunConfig of ``train`` and ``diagnose``, checked before any work: a bad value is an
    error naming its option and field (``--set batch_size=16.5``), never a traceback later;
    ``options`` names the option of a setting where it is not ``--<setting>``."""
    from ugvbench.algos.registry import get
    from ugvbench.env import ConfigError
    from ugvbench.env.pz_batch import is_pettingzoo_scenario
    from ugvbench.experiment.envs import ENV_ERRORS, make_run_env
    from ugvbench.experiment.runner import RunConfig
    from ugvbench.fields import FieldError

    env_overrides = parse_assignments(env, "--env")
    algo_overrides = parse_assignments(set_, "--set")
    try:
        cfg = RunConfig(env_overrides=env_overrides, algo_overrides=algo_overrides, **settings)
    except FieldError as err:
        if err.field in algo_overrides:
            fail(f"--set {err.field}={algo_overrides[err.field]!r}: {err.message}")
        if err.field in env_overrides:
            fail(f"--env {err.field}={env_overrides[err.field]!r}: {err.message}")
        if err.field in settings:
            option = (options or {}).get(err.field, "--" + err.field.replace("_", "-"))
            fail(f"{option} {err.field}={settings[err.field]!r}: {err.message}")
        fail(err)
    except ConfigError as err:
        fail(f"--{err}" if str(err).startswith("scenario:") else f"--env {err}")
    except ValueError as err:  # an unknown algorithm
        fail(err)
    try:  # a PettingZoo scenario is imported and built once, before the progress bar
        if is_pettingzoo_scenario(cfg.scenario):
            discrete = get(cfg.algorithm).learner.uses_discrete_actions(cfg.method_config)
            make_run_env(cfg.scenario, cfg.env_overrides, discrete)
    except ENV_ERRORS as err:
        fail(err)
    return cfg


@contextmanager
def _run_failures(kept: str, *more: type[Exception]) -> Iterator[None]:
    """The expected failures of ``train``'s and ``diagnose``'s run as one-line errors: a
    diverged run (``kept``: what is left of it), a bad value, and ``more``."""
    from ugvbench.env import ConfigError
    from ugvbench.experiment.runner import DivergedError

    try:
        yield
    except DivergedError as err:
        fail(f"{_diverged(err)}; {kept}", 1)
    except (ValueError, ConfigError, *more) as err:
        fail(err)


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
    from ugvbench.experiment.checkpoint import MANIFEST as CHECKPOINT_RECORD
    from ugvbench.experiment.checkpoint import (
        CheckpointError,
        clear_run_folder,
        read_manifest,
    )
    from ugvbench.experiment.run_files import StoreError, write_run_dir
    from ugvbench.experiment.runner import RunConfig, budget_problem

    if resume is not None:
        given = [
            f"--{name.replace('_', '-').removesuffix('-')}"
            for name in ctx.params
            if name not in ("resume", "checkpoint_every", "tensorboard")
            and getattr(ctx.get_parameter_source(name), "name", None) == "COMMANDLINE"
        ]
        if given:
            fail(
                f"--resume continues a run with its own config; {', '.join(given)} cannot be "
                "given with it (start a new run with --out to change them)"
            )
        check_paths(("--resume", resume))
        try:
            meta = read_manifest(resume)
            if meta is None:
                done = (resume / "run.json").exists()
                fail(
                    f"--resume {resume}: no checkpoint there"
                    + ("; the run there is finished (run.json)" if done else "")
                    + "; start a run with --algorithm and --out"
                )
            cfg = RunConfig(**meta["config"])
        except CheckpointError as err:
            fail(err)
        except (TypeError, ValueError) as err:
            fail(f"--resume {resume}: its checkpoint's config is not a run config ({err})")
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
            fail(f"{missing}: train needs a method and a folder (or --resume FOLDER)")
        check_paths(("--out", out))
        if eval_episodes < 1:  # train ends by printing its final evaluation
            fail(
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
            fail(
                f"--out {out}: holds {what} ({held[0]}); --force replaces it"
                + (f", --resume {out} continues it" if CHECKPOINT_RECORD in held else "")
                + " (nothing was changed)"
            )
        problem = budget_problem(cfg)
        if problem is not None:
            console.print(f"[yellow]warning[/]: {escape(problem)}", soft_wrap=True)
    if tensorboard is not None:
        check_paths(("--tensorboard", tensorboard))
        check_folder_option("--tensorboard", tensorboard)
    with _run_failures(f"its tables up to there are in {out / 'live'}", StoreError):
        result = _train(cfg, out, force, checkpoint_every, resume is not None, tensorboard)
    try:
        paths = write_run_dir(result, out)
        clear_run_folder(out)  # the checkpoints and growing tables: the run is written
    except StoreError as err:
        fail(err)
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


def _train(
    cfg: Any, out: Path, force: bool, every: int, resume: bool, tensorboard: Path | None
) -> Any:
    """``train``'s run in ``out``, checkpointed every ``every`` episodes (``resume``: from the
    checkpoint there); a stop (Ctrl-C, a signal) ends the command after a checkpoint."""
    from ugvbench.experiment.checkpoint import (
        Checkpointing,
        Interrupted,
        read_manifest,
        stop_on_signals,
    )
    from ugvbench.experiment.run_files import RUN_FILES, check_writable

    try:
        check_writable(out)  # before training, not after
        if tensorboard is not None:
            check_writable(tensorboard)
        if force:  # the run's checkpoints and live tables go when it starts from episode 0
            for name in RUN_FILES:
                (out / name).unlink(missing_ok=True)
        saving = Checkpointing(out, every=every, resume=resume)
        with stop_on_signals(saving.stop):
            return _train_with_progress(cfg, saving, tensorboard)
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

    check_paths(("RUN", run), ("--results", results))
    overrides = parse_assignments(env, "--env")
    try:
        policy = load_policy(run, results)
        table = policy.evaluate(scenario, episodes, seed, overrides)
    except (PolicyError, StoreError, ConfigError, *ENV_ERRORS) as err:
        fail(err)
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
    from ugvbench.experiment.run_files import StoreError, atomic_write, check_writable
    from ugvbench.experiment.runner import EVAL_SEED, run

    check_paths(("--json", json_out))
    if probe_episodes < 1:  # each probe needs episodes to roll out
        fail(
            f"--probe-episodes: must be at least 1 (each probe rolls out episodes), "
            f"got {probe_episodes:,}"
        )
    if json_out is not None:  # before training, not after
        if json_out.is_dir():
            fail(f"--json {short(json_out)}: a folder, where a file is expected; give a file name")
        try:
            check_writable(json_out.parent)
        except StoreError as err:
            fail(f"--json: {err}")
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

    with _run_failures("nothing was written"):
        check_probeable(registry.get(algorithm).learner)  # before training, not after
        what = f"training {escape(algorithm)} on {escape(scenario)} and probing every {every}"
        with console.status(what):
            result = run(cfg, on_evaluate=measure)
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
            fail(err, 1)
        console.print(f"wrote {escape(str(json_out))}", soft_wrap=True)
