"""``bench``: speed measured against references side by side (environment, training,
plan, checkpoints)."""

from __future__ import annotations

import json
import os
from typing import Annotated

import typer
import typer.core
from rich.markup import escape
from rich.table import Table

from ugvbench.cli.common import (
    DEFAULT_CHECKPOINT_EVERY,
    AlgosOpt,
    EpisodesOpt,
    ExperimentArg,
    ScaleOpt,
    TimingsOpt,
    bench_app,
    check_paths,
    console,
    fail,
    short,
)
from ugvbench.cli.runs import MAX_WORKERS, planned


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
        fail(err)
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
    check_paths(("--timings", path))
    if path.is_dir():
        fail(f"--timings {short(path)}: a folder, where a timings file is expected")
    try:  # before any timing: the methods, and the calibration file that is read and written
        for a in names:
            get(a)
        load_timings(timings)
        if save:
            load_timings(path)
    except (ValueError, TimingsError) as err:
        fail(err)
    try:
        results = []
        for a in names:
            results.append(run_train_bench(a, episodes=episodes, num_envs=num_envs))
            if save:
                save_timing(results[-1].timing(), a, path)
        measured = {r.algorithm: r.costs for r in results}
        base = load_timings(timings)["methods"]
    except (ValueError, TimingsError) as err:
        fail(err)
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
    experiment: ExperimentArg,
    scale: ScaleOpt = "small",
    algorithms: AlgosOpt = None,
    episodes: EpisodesOpt = None,
    timings: TimingsOpt = None,
    as_json: Annotated[bool, typer.Option("--json", help="Print one JSON object.")] = False,
) -> None:
    """Set `ugvbench plan`'s estimate against the measured time of one run per method."""
    from ugvbench.bench.plan_bench import run_plan_bench
    from ugvbench.experiment.cost import TimingsError, load_timings

    check_paths(("--timings", timings))
    planned(experiment, scale, 1, algorithms, episodes)  # spec and option errors first
    try:
        checks = run_plan_bench(experiment, load_timings(timings), scale, episodes, algorithms)
    except TimingsError as err:
        fail(err)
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
            fail(f"--algorithm: {err}")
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
