"""``check-lock``: the installed packages against the lock file."""

from __future__ import annotations

from typing import Annotated

import typer
import typer.core
from rich.markup import escape

from ugvbench.cli.common import (
    app,
    console,
    fail,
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
        fail(err)
    for p in problems:
        console.print(f"[red]lock:[/] {escape(p)}", soft_wrap=True)
    if problems:
        raise typer.Exit(1)
    what = " and the installed packages match it" if installed else ""
    console.print(f"{LOCK_NAME} agrees with pyproject.toml{what}")
