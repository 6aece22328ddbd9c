"""The evidence layer's tests use the report's synthetic stored results (known answers,
written through the real store): its fixtures, shared."""

from tests.report.conftest import write_results

__all__ = ["write_results"]
