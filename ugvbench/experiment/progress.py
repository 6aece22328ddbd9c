"""Progress of runs and sweeps: rich bars on a terminal, plain lines in a log.

Under nohup, Slurm or CI the output is not a terminal, and rich's bars would print nothing
until the end (or a bar per refresh). There, :class:`ProgressLines` prints one line per run
every ``every_s`` seconds and when the run ends::

    maddpg main seed 0: episode 12,032/60,000 (20%) · return -54.2 · evaluation -50.1 ·
    310 episodes/s · ETA 0:02:35

:func:`is_terminal` chooses (a console that is not a terminal, or ``UGVBENCH_PROGRESS=lines``).
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass

from rich.console import Console
from rich.markup import escape
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TaskID,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

__all__ = ["DEFAULT_EVERY_S", "ProgressBars", "ProgressLines", "format_eta", "is_terminal"]

#: Seconds between a run's progress lines in a log.
DEFAULT_EVERY_S = 30.0


def is_terminal(console: Console) -> bool:
    """Whether to draw bars (a terminal) rather than print lines (a log)."""
    return console.is_terminal and os.environ.get("UGVBENCH_PROGRESS") != "lines"


def format_eta(seconds: float) -> str:
    """``H:MM:SS``, or ``-`` when unknown."""
    if not math.isfinite(seconds) or seconds < 0:
        return "-"
    s = round(seconds)
    return f"{s // 3600}:{s % 3600 // 60:02d}:{s % 60:02d}"


@dataclass
class _Seen:
    start: float
    done_at_start: int
    last_line: float


class ProgressLines:
    """One plain line per run every ``every_s`` seconds, and at its last episode. The rate
    counts the episodes of this process (a resumed run's earlier ones are not timed)."""

    def __init__(self, console: Console, every_s: float = DEFAULT_EVERY_S) -> None:
        self.console, self.every_s = console, every_s
        self._seen: dict[str, _Seen] = {}

    def update(self, label: str, done: int, total: int, ret: float, evaluation: float) -> None:
        """Print a line for ``label`` if one is due (the first, every ``every_s``, the last)."""
        now = time.monotonic()
        seen = self._seen.setdefault(label, _Seen(now, done, -math.inf))  # the first is due
        if now - seen.last_line < self.every_s and done < total:
            return
        seen.last_line = now
        elapsed = now - seen.start
        rate = (done - seen.done_at_start) / elapsed if elapsed > 0 else float("nan")
        eta = (total - done) / rate if rate > 0 else float("nan")
        parts = [f"episode {done:,}/{total:,} ({100 * done // max(total, 1)}%)"]
        parts.append(f"return {ret:.1f}")
        if math.isfinite(evaluation):
            parts.append(f"evaluation {evaluation:.1f}")
        if math.isfinite(rate):
            parts.append(f"{rate:,.1f} episodes/s")
        parts.append(f"ETA {format_eta(eta)}")
        self.console.print(f"{escape(label)}: {' · '.join(parts)}", soft_wrap=True)
        if done >= total:
            del self._seen[label]


class ProgressBars:
    """rich bars: one for the runs of a sweep (optional) and one per running run."""

    COLUMNS = (
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn("{task.fields[info]}"),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
    )

    def __init__(self, console: Console) -> None:
        self.progress = Progress(*self.COLUMNS, console=console)
        self.tasks: dict[str, TaskID] = {}

    def __enter__(self) -> ProgressBars:
        self.progress.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self.progress.__exit__(*exc)  # type: ignore[arg-type]

    def add(self, key: str, description: str, total: int, done: int = 0) -> None:
        """A bar for ``key``."""
        self.tasks[key] = self.progress.add_task(description, total=total, completed=done, info="")

    def update(self, key: str, done: int, ret: float, evaluation: float) -> None:
        """Move ``key``'s bar; its text shows the returns."""
        if key in self.tasks:
            info = f"return {ret:8.1f}"
            if math.isfinite(evaluation):
                info += f" · evaluation {evaluation:8.1f}"
            self.progress.update(self.tasks[key], completed=done, info=info)

    def set_info(self, key: str, info: str) -> None:
        """Replace ``key``'s text."""
        self.progress.update(self.tasks[key], info=info)

    def advance(self, key: str) -> None:
        """One more done on ``key``'s bar."""
        self.progress.advance(self.tasks[key])

    def remove(self, key: str) -> None:
        """Drop ``key``'s bar."""
        self.progress.remove_task(self.tasks.pop(key))
