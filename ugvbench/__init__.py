"""ugvbench: reproduction harness and benchmark for GA-MADDPG multi-UGV navigation."""

from importlib.metadata import PackageNotFoundError, version

from ugvbench.simd import hold_dispatch

hold_dispatch()  # before numpy and torch are imported: a run's numbers do not depend on the CPU

try:
    __version__ = version("ugvbench")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["__version__", "load_policy"]


def __getattr__(name: str) -> object:
    """``ugvbench.load_policy`` (imported on first use: the command line starts without torch)."""
    if name == "load_policy":
        from ugvbench.experiment.policy import load_policy

        return load_policy
    raise AttributeError(f"module 'ugvbench' has no attribute {name!r}")
