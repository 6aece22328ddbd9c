"""The ``ugvbench`` command line: small modules that parse, call and render, one per family
of commands (:data:`COMMANDS`), on the app and helpers of :mod:`~ugvbench.cli.common`.
Importing this package registers every command, in the order ``--help`` lists them."""

from __future__ import annotations

from importlib import import_module

from ugvbench.cli.common import DEFAULT_CHECKPOINT_EVERY, app

__all__ = ["COMMANDS", "DEFAULT_CHECKPOINT_EVERY", "app", "main"]

#: The command modules, in the order their commands are listed: one run (train, eval,
#: diagnose), drawing, benchmarks, the lock, experiments (list, probe, plan, run, status),
#: results (report, export, verify).
COMMANDS = ("train", "render", "bench", "lock", "runs", "results")
for _name in COMMANDS:
    import_module(f"ugvbench.cli.{_name}")


def main() -> None:  # pragma: no cover - console entry point
    """Run the command line."""
    app()
