"""`plan`'s numbers, computed without the command line: each run's status and estimate, what
is left, its wall time on N workers, and the methods the timings cannot price."""

import copy

from ugvbench.experiment.cost import load_timings, wall_seconds
from ugvbench.experiment.planning import make_plan
from ugvbench.experiment.spec import load_spec, plan_runs
from ugvbench.experiment.store import ExperimentStore
from ugvbench.experiment.sweep import run_sweep


def test_the_plan_counts_what_is_stored_and_prices_what_is_left(tiny_spec, tmp_path):
    spec = load_spec(str(tiny_spec))
    runs = plan_runs(spec, "smoke")  # maddpg and random, 2 seeds each
    run_sweep([r for r in runs if r.seed == 0], tmp_path, workers=1)
    store = ExperimentStore(tmp_path, spec.name)
    timings = load_timings(None)
    plan = make_plan(spec, "smoke", runs, store, timings, workers=2)
    assert [r.status for r in plan.rows] == ["complete" if r.seed == 0 else "missing" for r in runs]
    assert plan.complete == 2 and plan.without_estimate == 0
    left = sorted((r.seconds for r in plan.rows if r.run.seed == 1), reverse=True)
    assert plan.todo_seconds() == left and plan.cpu_seconds == sum(left) > 0
    assert plan.wall_seconds == wall_seconds(left, 2) < plan.cpu_seconds
    assert [s.shipped for s in plan.sources] == [True] and plan.unmeasured == []
    lacking = copy.deepcopy(timings)
    del lacking["methods"]["maddpg"], lacking["sources"]["maddpg"]
    plan = make_plan(spec, "smoke", runs, store, lacking, workers=1)
    assert plan.unmeasured == ["maddpg"] and plan.without_estimate == 2
    assert plan.cpu_seconds == plan.wall_seconds  # one worker: the sum


def test_a_bundle_s_runs_count_as_made_where_the_store_lacks_them(tiny_spec, tmp_path):
    spec = load_spec(str(tiny_spec))
    runs = plan_runs(spec, "smoke")
    run_sweep([runs[0]], tmp_path, workers=1)
    store = ExperimentStore(tmp_path, spec.name)
    held = frozenset({runs[0].run_id, runs[1].run_id})  # one also stored, one only bundled
    plan = make_plan(spec, "smoke", runs, store, load_timings(None), workers=1, bundled=held)
    assert [r.status for r in plan.rows] == ["complete", "bundled", "missing", "missing"]
    assert plan.complete == 1 and plan.bundled == 1
    assert plan.todo_seconds() == sorted((r.seconds for r in plan.rows[2:]), reverse=True)
