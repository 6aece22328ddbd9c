"""ugvbench: reproduction harness and benchmark for GA-MADDPG multi-UGV navigation."""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from typing import TYPE_CHECKING

from ugvbench.simd import hold_dispatch

hold_dispatch()  # before numpy and torch are imported: a run's numbers do not depend on the CPU

try:
    __version__ = version("ugvbench")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "load_policy"]

if TYPE_CHECKING:
    from ugvbench.experiment.policy import LoadedPolicy


def load_policy(run: str | Path, results: str | Path | None = None) -> LoadedPolicy:
    """A stored run's policy, to evaluate again (``policy.evaluate(scenario=...)``): ``run`` a
    ``train --out`` folder, or a run id of the store or bundle at ``results``
    (:mod:`ugvbench.experiment.policy`, :func:`ugvbench.evidence.bundle.bundled_policy`).
    Imported on first use: the command line starts without torch."""
    from ugvbench.experiment.store import is_bundle

    if results is not None and is_bundle(Path(results)):
        from ugvbench.evidence.bundle import bundled_policy

        return bundled_policy(Path(results), str(run))
    from ugvbench.experiment.policy import load_policy as load

    return load(run, None if results is None else Path(results))
