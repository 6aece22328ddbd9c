"""``ugvbench export``: a store's results as a bundle (:mod:`ugvbench.report.bundle`).

The bundle holds exactly what the report loads of the store: :func:`export_bundle` loads each
experiment with the report's own loader (every table hashed against its manifest, one run per
seed, the training tables in windows) and writes it, so that the report of the bundle is the
report of the store.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from ugvbench.experiment.run_files import StoreError
from ugvbench.experiment.spec import experiment_names
from ugvbench.report.bundle import (
    BUNDLE_FILE,
    BundleExperiment,
    experiment_files,
    is_bundle,
    write_bundle,
)
from ugvbench.report.results import check_results_root, load_results

__all__ = ["ExportSummary", "export_bundle"]


@dataclass(frozen=True)
class ExportSummary:
    """What an export wrote: per experiment its scale and runs, and the bundle's bytes."""

    path: Path
    experiments: dict[str, tuple[str | None, int]]
    bytes: int


def export_bundle(
    results: Path,
    out: Path,
    experiments: Sequence[str] | None = None,
    scale: str | None = None,
) -> ExportSummary:
    """Write the bundle of the store at ``results`` into ``out``: the ``experiments`` (default:
    every spec that has complete runs there) at ``scale`` (default: the largest stored per
    experiment). ``out`` may be a bundle already: it is rewritten, and the experiments it held
    that are not exported now are removed from it. It may not be a store or another folder."""
    results, out = Path(results), Path(out)
    if is_bundle(results):
        raise StoreError(f"{results}: a bundle already; export reads a store of `ugvbench run`")
    if out.resolve() == results.resolve():
        raise StoreError(f"--out {out}: the store itself; give the bundle its own folder")
    if out.exists() and (not out.is_dir() or (any(out.iterdir()) and not is_bundle(out))):
        raise StoreError(
            f"{out}: a folder that is not a bundle (no {BUNDLE_FILE}); export into a new or "
            "empty folder, or into an earlier bundle to replace it"
        )
    check_results_root(results)
    loaded = load_results(results, list(experiments) if experiments else experiment_names(), scale)
    parts = [
        BundleExperiment(
            name=r.name,
            scale=r.scale,
            tables=r.tables,
            runs=r.manifests,
            failed=r.failed,
            superseded=r.superseded,
            other_scales=r.other_scales,
        )
        for r in loaded.experiments.values()
        if r.available
    ]
    if not parts:
        raise StoreError(f"{results}: no complete run of {sorted(loaded.experiments)} to export")
    path = write_bundle(out, parts)
    files = [path, *(out / f for p in parts for f in experiment_files(p.name))]
    return ExportSummary(
        path=path,
        experiments={p.name: (p.scale, len(p.runs)) for p in parts},
        bytes=sum(f.stat().st_size for f in files),
    )
