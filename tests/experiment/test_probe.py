"""``ugvbench probe``: the calibration of SPEC 5's reward versions, measured as the docs say."""

import pytest
from typer.testing import CliRunner

from ugvbench.cli import app
from ugvbench.experiment.probe import probe_table, separation


@pytest.mark.parametrize(
    "scenario",
    ["main", pytest.param("generalisation-1", marks=pytest.mark.slow), "generalisation-2"],
)
def test_version_2_poses_the_task_and_version_1_does_not(scenario):
    """SPEC 5: under version 2 the weakest navigator's 95% interval lies above every
    non-navigator's, on 64 episodes; under version 1 the comm seeker beats the navigators."""
    v2 = probe_table([scenario])
    gap = separation(v2).iloc[0]
    assert gap.margin > 5, gap.to_dict()
    assert gap.best_other == "comm-seeker"  # the strongest exploit, beaten
    v1 = probe_table([scenario], {"reward_version": 1})
    assert separation(v1).iloc[0].margin < -20
    best = v1.sort_values("return").iloc[-1]
    assert not best.navigates and best.targets_covered < 0.5
    # the comm term still matters: of the navigators, the BS serving them has the better comm
    nav = v2.set_index("policy")
    assert nav.loc["navigator-bs", "comm_return"] > nav.loc["scripted", "comm_return"]


def test_the_cli_prints_the_margins_and_names_bad_input():
    runner = CliRunner()
    r = runner.invoke(app, ["probe", "--scenario", "generalisation-2", "--episodes", "8"])
    assert r.exit_code == 0, r.output
    assert "generalisation-2: weakest navigator" in " ".join(r.output.split())
    r = runner.invoke(app, ["probe", "--scenario", "generalisation-2", "--markdown"])
    assert r.exit_code == 0 and "| generalisation-2 | comm-seeker |" in r.output
    r = runner.invoke(app, ["probe", "--env", "reward_version=3"])
    assert r.exit_code == 2 and "--env reward_version" in r.output and "Traceback" not in r.output
    r = runner.invoke(app, ["probe", "--scenario", "mian"])
    assert r.exit_code == 2 and "unknown scenario 'mian'" in r.output
    r = runner.invoke(app, ["probe", "--episodes", "1"])
    assert r.exit_code == 2 and "--episodes" in r.output
