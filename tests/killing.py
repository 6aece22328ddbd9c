"""Killing a writer mid-write, as SIGKILL would: for the tests of replaces that must leave the
old result or the new one, never neither."""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable


def _die_at_rename(kill_at: int, write: Callable[[], None]) -> None:
    """Run ``write`` with ``os.replace`` made to end the process (no cleanup, no ``finally``)
    at its ``kill_at``-th call; exit 0 if ``write`` finished first."""
    calls = {"n": 0}
    real = os.replace

    def replace(src, dst):
        if calls["n"] == kill_at:
            os._exit(9)
        calls["n"] += 1
        real(src, dst)

    os.replace = replace  # type: ignore[assignment]
    write()
    os._exit(0)


def write_killed_at(kill_at: int, write: Callable[[], None], timeout: float = 120) -> bool:
    """Run ``write`` in a forked child killed at its ``kill_at``-th rename; whether it finished
    (no rename left to kill it at)."""
    child = multiprocessing.get_context("fork").Process(
        target=_die_at_rename, args=(kill_at, write)
    )
    child.start()
    child.join(timeout)
    return child.exitcode == 0
