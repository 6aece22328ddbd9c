"""What the policies do (issue 30): the report's table beside the returns."""

from pathlib import Path

import numpy as np
import pytest

from ugvbench.evidence.results import load_experiment
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.sweep import run_sweep
from ugvbench.report.behaviour import behaviour

ROOT = Path(__file__).resolve().parents[2]


def test_the_version_1_bundle_s_winners_do_not_navigate_and_send_the_bs_away():
    """The issue's measurements, read back from the committed bundle's paths."""
    res = load_experiment(ROOT / "results" / "paper-v1", "main-comparison")
    rows = {b.method: b for b in behaviour(res)}
    best = max((b for b in rows.values() if b.method != "scripted"), key=lambda b: b.score.estimate)
    assert best.method == "rmappo" and best.targets_covered == pytest.approx(0.10)
    assert best.bs_outside == 1.0 and best.bs_from == "paths" and best.n_targets == 3
    assert rows["mad3pg"].bs_outside == 1.0 and rows["ga-maddpg"].bs_outside == 0.95
    scripted = rows["scripted"]
    assert scripted.targets_covered == pytest.approx(2.90) and scripted.bs_outside == 0


def test_a_version_2_run_s_bs_is_read_from_every_evaluation(tmp_path):
    runs = [
        r
        for r in plan_runs(load_spec("generalisation-2"), "smoke", seeds=1)
        if r.algorithm in ("bs-away", "navigator-bs")
    ]
    run_sweep(runs, tmp_path, workers=1)
    res = load_experiment(tmp_path, "generalisation-2")
    rows = {b.method: b for b in behaviour(res)}
    assert {b.bs_from for b in rows.values()} == {"evaluations"}
    assert rows["navigator-bs"].targets_covered > 1.5 > rows["bs-away"].targets_covered
    assert rows["navigator-bs"].bs_outside == 0 and rows["navigator-bs"].n_targets == 2
    assert np.isfinite(rows["bs-away"].bs_ugv_distance)
    assert next(b.method for b in behaviour(res)) == "navigator-bs"  # highest return first
