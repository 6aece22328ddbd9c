"""Every method's short run at a fixed seed matches its stored tables.

The stored runs (``tests/algos/regression/``) are kept per reward version (SPEC 5): those of
version 1 (``METHOD-TABLE.parquet``) were made before the learner redesign (issue 11) and still
hold, so version 1 is the reward it was; version 2's (``METHOD-v2-TABLE.parquet``) since issue
30. A change to a method's results must be deliberate: regenerate them with
``UGVBENCH_WRITE_REGRESSION=1 pytest tests/algos/test_regression.py`` and name the change and its
reason in the CHANGELOG. The comparison allows float rounding (a reordered sum on another CPU),
never a different computation. The final policy is checked through the final evaluation's
episodes (``evals``), which it alone decides.

Rounding on another CPU: the tables were stored on AMD EPYCs, where MKL's matrix kernels are
not Intel's (``ugvbench.simd``); on an Intel Xeon (AVX-512) the learners' 16-episode runs
drift from them by up to 4.9e-5 of a column's largest magnitude (GA-MADDPG's final distance
under version 1; most columns by 1e-6 to 1e-5), the reference policies not at all. A float
column therefore matches when every value is within ``RTOL`` of itself plus ``SCALE_TOL`` of
its column's largest magnitude: four times that drift, while a real change of computation
moves a column by far more (:func:`test_the_tolerance_sees_a_one_percent_change`).
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from ugvbench.algos.registry import ALGORITHMS, make_config
from ugvbench.experiment.runner import WALL_COLUMNS, RunConfig, run
from ugvbench.experiment.spec import load_spec, plan_runs

STORED = Path(__file__).parent / "regression"
TABLES = ("episodes", "updates", "evals")
WRITE = os.environ.get("UGVBENCH_WRITE_REGRESSION") == "1"
#: The float columns' tolerance (module doc): relative to each value, and to the column's scale.
RTOL, SCALE_TOL = 1e-6, 2e-4
#: Columns added since the tables were stored (named in the CHANGELOG): MQMIX's epsilon and
#: mean utility were not logged before ...
ADDED = {("mqmix", "updates"): ["epsilon", "utility"]}
#: ... and every run's episodes and evaluations, ``return_per_agent`` (CommNav: the return).
ADDED_TO_ALL = {"episodes": ["return_per_agent"], "evals": ["return_per_agent"]}


def _short_run(method: str, version: int) -> RunConfig:
    """main-comparison's smoke settings for ``method``, 16 episodes, seed 1 (the random policy,
    which the comparison does not hold, with MADDPG's run settings), under reward ``version``."""
    runs = plan_runs(load_spec("main-comparison"), "smoke", seeds=2, episodes=16)
    by = {(p.algorithm, p.seed): p.config for p in runs}
    cfg = by.get((method, 1)) or replace(by[("maddpg", 1)], algorithm=method, algo_overrides={})
    return replace(cfg, env_overrides={**cfg.env_overrides, "reward_version": version})


def _stored(method: str, version: int, table: str) -> Path:
    return STORED / (
        f"{method}-{table}.parquet" if version == 1 else f"{method}-v2-{table}.parquet"
    )


#: (method, reward version): every method under version 2; those stored before it under 1
CASES = [(m, 2) for m in sorted(ALGORITHMS)] + [
    (m, 1) for m in sorted(ALGORITHMS) if _stored(m, 1, "evals").is_file()
]


@pytest.mark.parametrize(("method", "version"), CASES)
def test_a_short_run_matches_the_stored_one(method: str, version: int):
    cfg = _short_run(method, version)
    result = run(cfg)
    tables = {
        t: getattr(result, t).drop(columns=list(WALL_COLUMNS), errors="ignore") for t in TABLES
    }
    if WRITE and version == 2:  # version 1's tables are the first bundle's reward: kept
        STORED.mkdir(exist_ok=True)
        for t, df in tables.items():
            df.to_parquet(_stored(method, version, t), index=False)
        pytest.skip("stored anew")
    trains = ALGORITHMS[method].learner.trains
    assert len(tables["updates"]) > 0 or not trains, "the run must take gradient steps"
    # the cost model's count is the steps the run took
    config = make_config(method, **cfg.algo_overrides)
    planned = ALGORITHMS[method].learner.planned_updates(config, cfg.episodes, cfg.num_envs, 25)
    assert planned == tables["updates"]["update"].nunique()
    for t, df in tables.items():
        stored = pd.read_parquet(_stored(method, version, t))
        added = sorted(set(df.columns) - set(stored.columns))
        expected = [
            c
            for c in ADDED.get((method, t), []) + ADDED_TO_ALL.get(t, [])
            if c not in stored.columns  # (tables stored since have them)
        ]
        assert added == sorted(expected), f"{t}: new columns {added}"
        assert_matches(df[stored.columns], stored, t)


def assert_matches(new: pd.DataFrame, stored: pd.DataFrame, table: str) -> None:
    """``new`` equals ``stored``: every column but floats exactly, floats within the CPU
    tolerance (module doc), NaN where the stored table has NaN."""
    assert list(new.columns) == list(stored.columns) and len(new) == len(stored), table
    for c in stored.columns:
        a, b = new[c].to_numpy(), stored[c].to_numpy()
        if b.dtype.kind != "f":
            assert (a == b).all(), f"{table}.{c}: differs"
            continue
        a, b = a.astype(np.float64), b.astype(np.float64)
        assert (np.isnan(a) == np.isnan(b)).all(), f"{table}.{c}: NaN elsewhere"
        scale = np.nanmax(np.abs(b)) if np.isfinite(b).any() else 0.0
        gap = np.abs(a - b)[~np.isnan(b)]
        allowed = (RTOL * np.abs(b) + SCALE_TOL * scale)[~np.isnan(b)]
        worst = np.argmax(gap - allowed) if len(gap) else 0
        assert (gap <= allowed).all(), (
            f"{table}.{c}: {int((gap > allowed).sum())} value(s) beyond the tolerance; the worst "
            f"{gap[worst]:.3g} apart (allowed {allowed[worst]:.3g}, column scale {scale:.3g})"
        )


@pytest.mark.parametrize("change", ["actor_lr", "gamma"])
def test_the_tolerance_sees_a_one_percent_change(change: str):
    """MADDPG's short run with one hyperparameter 1% off does not match its stored tables: the
    tolerance is rounding's, not a computation's."""
    cfg = _short_run("maddpg", 2)
    default = getattr(make_config("maddpg", **cfg.algo_overrides), change)
    cfg = replace(cfg, algo_overrides={**cfg.algo_overrides, change: default * 0.99})
    result = run(cfg)
    failed = []
    for t in TABLES:
        stored = pd.read_parquet(_stored("maddpg", 2, t))
        df = getattr(result, t).drop(columns=list(WALL_COLUMNS), errors="ignore")
        try:
            assert_matches(df[stored.columns], stored, t)
        except AssertionError:
            failed.append(t)
    assert failed, f"a 1% change of {change} matched the stored tables"
