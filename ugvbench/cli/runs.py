"""Experiments: ``list``, ``probe``, ``plan``, ``run`` (sweeps) and ``status``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated, Any

import typer
import typer.core
from rich.markup import escape
from rich.table import Table

from ugvbench.cli.common import (
    DEFAULT_CHECKPOINT_EVERY,
    AlgosOpt,
    CheckpointEveryOpt,
    EnvOpt,
    EpisodesOpt,
    ExperimentArg,
    ResultsOpt,
    ScaleOpt,
    SeedsOpt,
    SkipBundledOpt,
    TensorBoardOpt,
    TimingsOpt,
    VerifyOpt,
    app,
    check_folder_option,
    check_paths,
    console,
    duration,
    fail,
    parse_assignments,
)


def planned(
    experiment: str,
    scale: str,
    seeds: int | None,
    algorithms: list[str] | None,
    episodes: int | None,
) -> tuple[Any, list[Any]]:
    """The validated spec and its run matrix, or a clear error (exit code 2)."""
    from ugvbench.experiment.spec import SpecError, load_spec, plan_runs

    check_paths(("EXPERIMENT", experiment))
    try:
        spec = load_spec(experiment)
        return spec, plan_runs(spec, scale, seeds=seeds, algorithms=algorithms, episodes=episodes)
    except SpecError as err:
        fail(err)


def _bundled(bundle: Path | None, name: str) -> frozenset[str]:
    """The run ids of experiment ``name`` that ``bundle`` holds (none without a bundle)."""
    from ugvbench.evidence.bundle import bundled_run_ids

    return frozenset() if bundle is None else frozenset(bundled_run_ids(bundle, name))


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
    overrides = parse_assignments(env, "--env")
    if not 2 <= episodes <= 4096:
        fail(f"--episodes: must lie in [2, 4,096], got {episodes:,}")
    try:
        for name in names:
            scenario_config(name, **overrides)
    except ConfigError as err:
        fail(f"--{err}" if str(err).startswith("scenario:") else f"--env {err}")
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
    experiment: ExperimentArg,
    scale: ScaleOpt = "small",
    seeds: SeedsOpt = None,
    algorithms: AlgosOpt = None,
    episodes: EpisodesOpt = None,
    results: ResultsOpt = Path("results"),
    workers: Annotated[
        int | None, typer.Option(help="Parallel runs to price the wall time for (default: cores).")
    ] = None,
    timings: TimingsOpt = None,
    skip_bundled: SkipBundledOpt = None,
) -> None:
    """The run matrix, what is already stored (in the store, or with --skip-bundled in a
    bundle), and the estimated CPU and wall time (computed by
    :func:`ugvbench.experiment.planning.make_plan`)."""
    from ugvbench.experiment.cost import CALIBRATION_SCENARIO, TimingsError, load_timings
    from ugvbench.experiment.planning import make_plan
    from ugvbench.experiment.store import ExperimentStore, StoreError

    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise typer.BadParameter(f"must lie in [1, {MAX_WORKERS:,}]", param_hint="--workers")
    check_paths(("--results", results), ("--timings", timings), ("--skip-bundled", skip_bundled))
    spec, runs = planned(experiment, scale, seeds, algorithms, episodes)
    store = ExperimentStore(results, spec.name)
    try:
        store.check_schema()
        loaded = load_timings(timings)
        held = _bundled(skip_bundled, spec.name)
    except (StoreError, TimingsError) as err:
        fail(err)
    plan = make_plan(spec, scale, runs, store, loaded, workers or os.cpu_count() or 1, held)
    table = Table(title=f"{spec.name} at {scale} scale")
    for col in ("variant", "algorithm", "seed", "episodes", "run id", "status", "est. CPU"):
        table.add_column(col)
    for row in plan.rows[:PLAN_ROWS]:
        r = row.run
        est = duration(row.seconds) if row.seconds is not None else "-"
        table.add_row(
            r.variant, r.algorithm, str(r.seed), f"{r.config.episodes:,}", r.run_id, row.status, est
        )
    console.print(table)
    if len(plan.rows) > PLAN_ROWS:
        console.print(f"(the first {PLAN_ROWS} of {len(plan.rows):,} runs shown)")
    summary = f"{len(plan.rows)} runs: {plan.complete} complete"
    if skip_bundled is not None:
        summary += f", {plan.bundled} held by the bundle {skip_bundled}"
    if plan.without_estimate < len(plan.rows):
        summary += (
            f"; still to run about {duration(plan.cpu_seconds)} of CPU time, "
            f"{duration(plan.wall_seconds)} of wall time on {plan.workers} worker(s)"
        )
    if plan.without_estimate:
        summary += f"; {plan.without_estimate} run(s) without an estimate"
    console.print(summary, soft_wrap=True)
    for source in plan.sources:
        where = f"measured on {source.machine or 'an unnamed machine'}"
        shipped = (
            " (shipped with ugvbench; calibrate this machine with "
            "`ugvbench bench train --all --save`)"
            if source.shipped
            else ""
        )
        console.print(f"timings: {escape(f'{source.path}, {where}')}{shipped}", soft_wrap=True)
    if plan.unpriced_agents and plan.without_estimate < len(plan.rows):
        console.print(
            f"[yellow]estimates not scaled[/]: runs of "
            f"{', '.join(map(str, plan.unpriced_agents))} agents are priced as if they had "
            f"{CALIBRATION_SCENARIO}'s (where the timings are measured): low for more agents "
            "(8 UGVs took 3-4x main's update time at the small scale), high for fewer",
            soft_wrap=True,
        )
    for key, lacking in plan.ignored.items():
        console.print(
            f"[yellow]override not applied[/]: algo_overrides.{key} is no setting of "
            f"{', '.join(lacking)} (they keep their own value)"
        )
    if plan.other_envs:
        console.print(
            f"[yellow]no estimate[/] for {', '.join(plan.other_envs)}: the timings are "
            "measured on CommNav's main"
        )
    if plan.unmeasured:
        names = " ".join(f"-a {m}" for m in plan.unmeasured)
        console.print(
            f"[yellow]not measured[/]: {', '.join(plan.unmeasured)}; estimate them with "
            f"`ugvbench bench train {names} --save`"
        )


@app.command("run")
def run_(
    experiment: ExperimentArg,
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
    skip_bundled: SkipBundledOpt = None,
    checkpoint_every: CheckpointEveryOpt = DEFAULT_CHECKPOINT_EVERY,
    tensorboard: TensorBoardOpt = None,
) -> None:
    """Run an experiment's seeded sweep; resumes, skipping runs already stored (and, with
    --skip-bundled, those of a bundle: `export --add` adds the new ones to it), and resuming
    interrupted runs from their checkpoints."""
    from ugvbench.experiment.store import StoreError
    from ugvbench.experiment.sweep import run_sweep

    if workers is not None and not 1 <= workers <= MAX_WORKERS:
        raise typer.BadParameter(f"must lie in [1, {MAX_WORKERS:,}]", param_hint="--workers")
    check_paths(("--results", results), ("--skip-bundled", skip_bundled))
    check_folder_option("--results", results)
    if tensorboard is not None:
        check_paths(("--tensorboard", tensorboard))
        check_folder_option("--tensorboard", tensorboard)
    spec, runs = planned(experiment, scale, seeds, algorithms, episodes)
    if skip_bundled is not None:
        try:
            held = _bundled(skip_bundled, spec.name)
        except StoreError as err:
            fail(err)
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
        fail(err)
    except KeyboardInterrupt:
        console.print(
            "[yellow]interrupted[/]: finished runs are stored, running ones checkpointed in "
            f"{escape(str(results / spec.name / 'running'))}; run again to resume them"
        )
        raise typer.Exit(130) from None
    if report.failed:
        raise typer.Exit(1)


def _print_bundle_status(root: Path) -> None:
    """What a bundle holds: its runs per experiment and method (every file hashed)."""
    from ugvbench.evidence.bundle import bundle_status
    from ugvbench.experiment.store import StoreError

    try:
        rows = bundle_status(root)
    except (StoreError, OSError) as err:
        fail(err)
    table = Table(title=f"results bundle {escape(str(root))} (ugvbench export)")
    for col in ("experiment", "scale", "algorithm", "runs", "failed", "last ended"):
        table.add_column(col)
    for r in rows:
        table.add_row(
            r.experiment, r.scale, escape(r.algorithm), str(r.runs), str(r.failed), r.last_ended
        )
    console.print(table)


@app.command()
def status(results: ResultsOpt = Path("results"), verify: VerifyOpt = True) -> None:
    """What the results store holds: runs per experiment and method, and their states (each
    file checked against the content hash its manifest records)."""
    from ugvbench.experiment.status import store_status
    from ugvbench.experiment.store import is_bundle

    check_paths(("--results", results))
    if not results.exists():
        console.print(f"{escape(str(results))}: no results yet", soft_wrap=True)
        return
    if not results.is_dir():
        fail(f"{results}: not a folder; --results names the folder of the results")
    if is_bundle(results):
        _print_bundle_status(results)
        return
    try:
        found = store_status(results, verify)
    except OSError as err:
        fail(f"{results}: cannot read the folder ({err.strerror or err})")
    table = Table(title=f"results in {escape(str(results))}")
    for col in ("experiment", "algorithm", "complete", "failed", "not valid", "last ended"):
        table.add_column(col)
    for r in found.rows:
        row = [r.experiment, escape(r.algorithm), str(r.complete), str(r.failed)]
        table.add_row(*row, str(r.not_valid), r.last_ended)
    console.print(table)
    for line in found.notes:
        console.print(f"[yellow]{escape(line)}[/]", soft_wrap=True)
    if found.not_valid:
        console.print("`ugvbench run` reruns the runs that are not valid")
