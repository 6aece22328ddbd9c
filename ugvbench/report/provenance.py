"""Where a report's numbers come from: the experiments, runs and environments it read.

:func:`made_from` is the report's section "What this report was made from" (per experiment its
scale, runs, methods, seeds, budget, failed runs and reward version, then the versions,
commits, locked environments and hosts of the runs); :func:`runs_table` its "Runs used";
:func:`reward_versions` and :func:`locks` the summaries they print.
"""

from __future__ import annotations

from collections.abc import Callable

from ugvbench.evidence.results import ExperimentResults, Results
from ugvbench.experiment.store import reward_version
from ugvbench.report.document import Bullets, Paragraph, Table
from ugvbench.report.style import method_label

__all__ = ["locks", "made_from", "reward_versions", "runs_table"]


def _seeds(res: ExperimentResults) -> str:
    counts = sorted(set(res.seeds().values()))
    if not counts:
        return "0"
    return str(counts[0]) if len(counts) == 1 else f"{counts[0]}-{counts[-1]}"


def made_from(results: Results) -> list[Table | Bullets | Paragraph]:
    """The report's section "What this report was made from": per experiment its scale, runs,
    methods, seeds, budget, failed runs, other scales and reward version; the versions, commits,
    locks and hosts of the runs, and when they ended."""
    rows = []
    manifests = []
    for name, res in results.experiments.items():
        manifests += res.manifests
        others = ", ".join(f"{n} at {s}" for s, n in sorted(res.other_scales.items()))
        rows.append(
            [
                name,
                res.scale or "-",
                str(len(res.manifests)),
                ", ".join(method_label(m) for m in res.methods()) or "-",
                _seeds(res),
                str(res.budget()) if res.available else "-",
                str(len(res.failed)),
                others or "-",
                reward_versions(res.manifests),
            ]
        )
    table = Table(
        [
            "experiment",
            "scale",
            "complete runs",
            "methods",
            "seeds per method",
            "episodes per run",
            "failed runs",
            "other scales (not used)",
            "reward version",
        ],
        rows,
    )

    def values(key: Callable[[dict], object]) -> str:
        found = sorted({str(key(m)) for m in manifests})
        return ", ".join(found) if found else "-"

    versions = Bullets(
        [
            f"ugvbench: {values(lambda m: m['versions']['ugvbench'])}",
            f"torch: {values(lambda m: m['versions']['torch'])}; numpy: "
            f"{values(lambda m: m['versions']['numpy'])}; python: "
            f"{values(lambda m: m['versions']['python'])}",
            f"git commits: {values(lambda m: m.get('git_commit'))}",
            f"locked environments: {locks(manifests)}",
            f"hosts: {values(lambda m: m.get('host'))}",
            "runs ended between "
            + (
                f"{min(str(m['ended']) for m in manifests)[:19]} and "
                f"{max(str(m['ended']) for m in manifests)[:19]} (UTC)"
                if manifests
                else "-"
            ),
        ]
    )
    return [
        Paragraph(f"Results folder: {results.root}. Only complete runs are used."),
        table,
        versions,
    ]


def reward_versions(manifests: list[dict]) -> str:
    """The reward versions (SPEC 5) of the runs, e.g. ``2`` or ``1 (3 runs), 2 (5 runs)``;
    ``-`` for runs of other environments or none."""
    counts: dict[int, int] = {}
    for m in manifests:
        v = reward_version(m)
        if v is not None:
            counts[v] = counts.get(v, 0) + 1
    if len(counts) <= 1:
        return ", ".join(str(v) for v in counts) or "-"
    return ", ".join(f"{v} ({n} run{'s' * (n != 1)})" for v, n in sorted(counts.items()))


def locks(manifests: list[dict]) -> str:
    """The lock files (sha256, first 12 hex digits) the runs were made under, with run counts."""
    counts: dict[str, int] = {}
    for m in manifests:
        lock = m.get("lock")
        if not isinstance(lock, dict) or not isinstance(lock.get("sha256"), str):
            key = "no lock recorded (not run from a locked checkout)"
        elif lock.get("matches") is True:
            key = f"{lock.get('file', 'lock')} sha256 {lock['sha256'][:12]}"
        else:
            differs = lock.get("differs") or ["unknown"]
            key = (
                f"{lock.get('file', 'lock')} sha256 {lock['sha256'][:12]}, but the installed "
                f"packages differed ({differs[0]}{', ...' if len(differs) > 1 else ''})"
            )
        counts[key] = counts.get(key, 0) + 1
    if not counts:
        return "-"
    return "; ".join(f"{key} ({n} run{'s' * (n != 1)})" for key, n in sorted(counts.items()))


def runs_table(results: Results) -> Table:
    """Every run the report used: what, which seed, its id, budget and when it ended."""
    rows = [
        [
            name,
            str(m["scenario"]),
            method_label(str(m["algorithm"])),
            str(m["seed"]),
            str(m["run_id"]),
            str(m["run_config"]["episodes"]),
            str(m["ended"])[:19],
        ]
        for name, res in results.experiments.items()
        for m in res.manifests
    ]
    header = ["experiment", "variant", "method", "seed", "run id", "episodes", "ended (UTC)"]
    return Table(header, rows)
