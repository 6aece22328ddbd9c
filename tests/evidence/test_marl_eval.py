"""`export --format marl-eval`: a store's (or a bundle's) evaluations in marl-eval's raw-data
JSON, every value the store's, in marl-eval's nesting."""

import json

import pandas as pd
import pytest
from typer.testing import CliRunner

from tests.report.conftest import FIVE, REFERENCES, write_synthetic
from ugvbench.cli import app
from ugvbench.evidence.export import export_bundle
from ugvbench.evidence.marl_eval import METRICS
from ugvbench.evidence.results import load_results


def _rows(data: dict) -> pd.DataFrame:
    """Every value of a marl-eval file as a row."""
    rows = []
    for env, tasks in data.items():
        for task, algos in tasks.items():
            for algo, runs in algos.items():
                for run, steps in runs.items():
                    for step, values in steps.items():
                        count = values.get("step_count")
                        for metric, series in values.items():
                            if metric != "step_count":
                                head = (env, task, algo, run, step, count, metric)
                                rows += [(*head, i, v) for i, v in enumerate(series)]
    columns = ["env", "task", "algo", "run", "step", "step_count", "metric", "episode", "value"]
    return pd.DataFrame(rows, columns=columns)


@pytest.mark.slow
def test_a_store_and_its_bundle_export_the_same_marl_eval_file(tmp_path):
    root = write_synthetic(tmp_path / "r", "generalisation-2", {**FIVE, **REFERENCES}, seeds=3)
    export_bundle(root, tmp_path / "b")
    runner, files = CliRunner(), []
    for source in ("r", "b"):
        out = tmp_path / f"{source}.json"
        args = ["export", "--results", str(tmp_path / source), "--format", "marl-eval"]
        r = runner.invoke(app, [*args, "--out", str(out)])
        assert r.exit_code == 0, r.output
        assert f"generalisation-2: {3 * len({**FIVE, **REFERENCES})} runs of 1 task(s)" in r.output
        files.append(out.read_bytes())
    assert files[0] == files[1]
    data = json.loads(files[0])
    (task,) = data["generalisation-2"]
    assert sorted(data["generalisation-2"][task]) == sorted({**FIVE, **REFERENCES})
    got = _rows(data)
    evals = load_results(root, ["generalisation-2"]).get("generalisation-2").evals
    # a metric with a missing value anywhere (here the references' comm return) is left out
    exported = [m for m in METRICS if m in evals and evals[m].notna().all()]
    assert sorted(set(got.metric)) == sorted(exported) and "return" in exported
    for (algo, seed), ev in evals.groupby(["algorithm", "seed"], observed=True):
        mine = got[(got.algo == algo) & (got.run == f"seed_{seed}")]
        rounds = sorted(ev.eval_round.unique())
        assert sorted(set(mine.step) - {"absolute_metrics"}) == sorted(
            f"step_{k}" for k in range(len(rounds))
        )
        for k, r in enumerate(rounds):
            this = ev[ev.eval_round == r].sort_values("eval_episode")
            step = mine[mine.step == f"step_{k}"]
            assert set(step.step_count) == {int(this.after_episodes.iloc[0]) * 25}
            for metric in exported:
                values = step[step.metric == metric].sort_values("episode").value.to_list()
                assert values == this[metric].to_list(), (algo, seed, k, metric)
        last = mine[mine.step == f"step_{len(rounds) - 1}"]
        absolute = mine[mine.step == "absolute_metrics"]
        key = ["metric", "episode"]
        pd.testing.assert_series_equal(
            absolute.sort_values(key).value.reset_index(drop=True),
            last.sort_values(key).value.reset_index(drop=True),
        )


def test_marl_eval_export_refuses_what_it_cannot_write(tmp_path):
    root = write_synthetic(tmp_path / "r", "generalisation-2", {"maddpg": 1.0}, seeds=1)
    base = ["export", "--results", str(root), "--format", "marl-eval"]
    runner = CliRunner()
    r = runner.invoke(app, [*base, "--out", str(tmp_path / "x")])
    assert r.exit_code == 2 and "writes a .json file" in r.output
    r = runner.invoke(app, [*base, "--out", str(tmp_path / "x.json"), "--add"])
    assert r.exit_code == 2 and "only for a bundle" in r.output
    r = runner.invoke(app, [*base[:-1], "csv", "--out", str(tmp_path / "x.json")])
    assert r.exit_code == 2 and "choose bundle or marl-eval" in r.output
