"""``render``: the environment's figures and an evaluation episode of a stored policy."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
import typer.core
from rich.markup import escape

from ugvbench.cli.common import (
    EnvOpt,
    check_folder_option,
    check_paths,
    console,
    fail,
    os_message,
    parse_assignments,
    render_app,
)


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

    check_paths(("--out", out))
    check_folder_option("--out", out)
    if not 0 <= seed <= 2**32 - 1:
        fail(f"--seed: must lie in [0, 4,294,967,295], got {seed:,}")
    try:
        formats = check_formats(fmt)
    except ValueError as err:
        raise typer.BadParameter(str(err), param_hint="--format") from None
    try:
        check_writable(out)
        paths = write_radio_figures(out, seed=seed, formats=formats)
    except StoreError as err:
        fail(err)
    except OSError as err:
        fail(os_message(err), 1)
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

    check_paths(("RUN", run), ("--out", out), ("--results", results))
    if out.suffix.lower() not in EPISODE_FORMATS:
        fail(f"--out {out}: write a {' or '.join(EPISODE_FORMATS)} file")
    overrides = parse_assignments(env, "--env")
    try:
        policy = load_policy(run, results)
        check_writable(out.parent)
        drawn = episode_frames(policy, episode, scenario, overrides)
        write_episode(drawn, out, fps)
    except (PolicyError, ConfigError, StoreError, ValueError, *ENV_ERRORS) as err:
        fail(err)
    console.print(
        f"wrote {escape(str(out))}: {len(drawn.frames)} frames of {escape(policy.label)} on "
        f"{escape(drawn.scenario)}, evaluation seed {episode}: return {drawn.ret:.1f}, "
        f"{drawn.targets_covered:.0f} target(s) covered",
        soft_wrap=True,
    )
