"""Results: ``report``, ``export`` (bundle or marl-eval) and ``verify``."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer
import typer.core
from rich.markup import escape
from rich.table import Table

from ugvbench.cli.common import (
    ResultsOpt,
    VerifyOpt,
    app,
    check_paths,
    console,
    fail,
    os_message,
    short,
)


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
    from ugvbench.report.build import make_report
    from ugvbench.report.readme import FIG6, readme_block, write_readme_block
    from ugvbench.report.studies import generic

    target = out if out is not None else results / "report"
    check_paths(("--results", results), ("--out", target), ("--readme", readme))
    if readme is not None and readme.is_dir():
        fail(f"--readme {short(readme)}: a folder, where a file is expected; give a README")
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
        fail(err)
    except OSError as err:  # a figure's writer: a full disk, a folder that went away
        fail(f"{os_message(err)} (the report is not complete)", 1)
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
        fail("--readme: the README's block holds the paper's claims; report a paper experiment")
    if readme is not None:
        figure = os.path.relpath(target / f"{FIG6}.png", readme.resolve().parent)
        try:
            write_readme_block(readme, readme_block(made, str(results), figure))
        except OSError as err:
            fail(os_message(err), 1)
        except ValueError as err:
            fail(err)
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
        fail(f"--format {fmt!r}: choose bundle or marl-eval")
    if out is None:
        fail("--out: name the bundle's folder, e.g. --out results/new (export has no default)")
    check_paths(("--results", results), ("--out", out))
    if fmt == "marl-eval":
        _export_marl_eval(results, out, experiments, scale, add or replace)
        return
    try:
        made = export_bundle(results, out, experiments, scale, add=add, replace=replace)
    except (SpecError, StoreError, ValueError) as err:
        fail(err)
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
    from ugvbench.evidence.marl_eval import export_marl_eval
    from ugvbench.experiment.spec import SpecError
    from ugvbench.experiment.store import StoreError

    if merge:
        fail("--add/--replace: only for a bundle; --format marl-eval writes one new file")
    if out.suffix != ".json" or out.is_dir():
        fail(f"--out {short(out)}: --format marl-eval writes a .json file; name one")
    try:
        data = export_marl_eval(results, out, experiments, scale)
    except (SpecError, StoreError, ValueError) as err:
        fail(err)
    except OSError as err:
        fail(os_message(err), 1)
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

    check_paths(("BUNDLE", bundle), ("--results", results))
    try:
        checked = verify_bundle(bundle, results, experiment)
    except (SpecError, StoreError, ValueError) as err:
        fail(err)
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
        fail(
            f"{results}: holds no run of the bundle; rerun one first, e.g. `ugvbench run "
            f"main-comparison --scale paper -a maddpg --seeds 1 --results {results}`"
        )
    if not checked.equal:
        console.print("[red]the bundle's numbers are not reproduced[/]")
        raise typer.Exit(1)
    console.print(f"[green]{len(checked.runs)} run(s) reproduce the bundle's numbers[/]")
