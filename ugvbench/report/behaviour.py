"""What the policies do at the end of training, beside what they score (issue 30): whether a
method that wins solves the task or finds a way to score without it.

:func:`behaviour` gives, per method of one experiment and variant, over its runs' final
evaluation round (SPEC 6's metrics): the final return's IQM and 95% interval, the mean comm
return, targets covered (of the scenario's), final distance, and where the mobile BS ended:
the share of episodes that end with it outside the 2 x 2 km area and its mean distance from the
UGVs. A run of reward version 2 records the BS's end in its evaluations
(``bs_final_outside``, ``bs_final_ugv_distance``, every episode); an older run is read from its
final-evaluation paths (the trajectories table: the episodes it kept), and the table says which.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from ugvbench.evidence.results import ExperimentResults
from ugvbench.report.scores import final_scores, intervals
from ugvbench.report.stats import Interval

__all__ = ["Behaviour", "behaviour"]


@dataclass(frozen=True)
class Behaviour:
    """One method's final evaluations: its score and what it did."""

    method: str
    runs: int
    score: Interval  #: final evaluation return, IQM over runs
    comm_return: float
    targets_covered: float
    n_targets: int | None
    final_distance: float
    bs_outside: float  #: share of final-evaluation episodes that end with the BS outside
    bs_ugv_distance: float  #: mean BS-UGV distance at the end (km)
    bs_from: str  #: "evaluations" (every episode) or "paths" (the kept episodes), or "-"


def _last_round(evals: pd.DataFrame) -> pd.DataFrame:
    last = evals.groupby("run_id")["eval_round"].transform("max")
    return evals[evals["eval_round"] == last]


def _bs_from_paths(paths: pd.DataFrame, arena_half: float = 1.0) -> pd.DataFrame:
    """Per (run_id, eval_episode): the BS outside at the last step (0/1) and its mean
    distance from the UGVs then, from the trajectories table."""
    if paths.empty:
        return pd.DataFrame(columns=["run_id", "outside", "distance"])
    last = paths.groupby("run_id")["step"].transform("max")
    end = paths[paths["step"] == last]
    keys = ["run_id", "eval_episode"]
    bs = end[end.entity == "bs"].groupby(keys, observed=True)[["x", "y"]].mean()
    ugvs = end[end.entity == "ugv"][[*keys, "x", "y"]]
    joined = ugvs.merge(bs.reset_index(), on=keys, suffixes=("", "_bs"))
    dist = np.hypot(joined.x - joined.x_bs, joined.y - joined.y_bs)
    out = pd.DataFrame({"distance": dist.groupby([joined[k] for k in keys]).mean()})
    out["outside"] = (bs[["x", "y"]].abs().max(axis=1) > arena_half).astype(float)
    return out.reset_index()


def _n_targets(res: ExperimentResults, variant: str) -> int | None:
    for m in res.manifests:
        env = (m.get("resolved") or {}).get("env") or {}
        if m.get("scenario") == variant and isinstance(env.get("n_targets"), int):
            return int(env["n_targets"])
    return None


def behaviour(res: ExperimentResults, variant: str | None = None) -> list[Behaviour]:
    """Every method's final behaviour in ``variant`` (default: the experiment's first),
    highest final return first."""
    evals = res.evals
    if variant is None and len(evals):
        variant = str(evals["scenario"].iloc[0])
    evals = evals[evals["scenario"] == variant]
    if evals.empty:
        return []
    last = _last_round(evals)
    scores = intervals(final_scores(evals))
    paths = res.tables.get("trajectories", pd.DataFrame())
    paths = paths[paths.run_id.isin(set(last.run_id))] if len(paths) else paths
    from_paths = _bs_from_paths(paths)
    out = []
    for method, g in last.groupby("algorithm", observed=True):
        if method not in scores:
            continue
        recorded = "bs_final_outside" in g and g["bs_final_outside"].notna().all()
        if recorded:
            outside, dist, source = (
                g.bs_final_outside.mean(),
                g.bs_final_ugv_distance.mean(),
                "evaluations",
            )
        else:
            p = from_paths[from_paths.run_id.isin(set(g.run_id))]
            source = "paths" if len(p) else "-"
            outside = p.outside.mean() if len(p) else np.nan
            dist = p.distance.mean() if len(p) else np.nan
        out.append(
            Behaviour(
                method=str(method),
                runs=int(g.run_id.nunique()),
                score=scores[method],
                comm_return=float(g.comm_return.mean()),
                targets_covered=float(g.targets_covered.mean()),
                n_targets=_n_targets(res, str(variant)),
                final_distance=float(g.final_distance.mean()),
                bs_outside=float(outside),
                bs_ugv_distance=float(dist),
                bs_from=source,
            )
        )
    return sorted(out, key=lambda b: -b.score.estimate)
