"""The reward's probes (issue 30): each does what its name says, on fresh episodes."""

import numpy as np
import pytest

from ugvbench.algos import registry
from ugvbench.algos.base import EnvSpec
from ugvbench.algos.probe_policies import radio_plan
from ugvbench.env import CommNavCore, EpisodeAccumulator, scenario_config


def _episodes(name: str, scenario: str = "main", n: int = 16, **overrides):
    core = CommNavCore(scenario_config(scenario), num_envs=n)
    learner = registry.make_learner(name, EnvSpec.from_core(core), 0, **overrides)
    acc = EpisodeAccumulator(n, 0.0)
    obs, done = core.reset(seed=3), False
    while not done:
        obs, reward, done, info = core.step(learner.act(obs, explore=False))
        acc.add(reward, info)
    return core, acc.result()


def test_the_comm_seeker_parks_at_good_sir_and_never_navigates():
    core, m = _episodes("comm-seeker")
    _, nav = _episodes("scripted")
    assert m["mean_sir_db"].mean() > nav["mean_sir_db"].mean() + 5  # better SIR by far
    assert m["targets_covered"].mean() < 0.5 and nav["targets_covered"].mean() > 2.5
    assert m["comm_return"].mean() > nav["comm_return"].mean()
    # its BS stays inside the area, the UGVs at distinct spots
    assert core.config.reward_version == 2 and (m["bs_final_outside"] == 0).all()
    plan = radio_plan(core.config, away=False)
    gaps = np.linalg.norm(plan.spots[:, None] - plan.spots[None], axis=-1)
    assert (gaps[np.triu_indices(len(plan.spots), 1)] >= 2 * core.config.ugv_radius).all()
    assert np.abs(plan.bs).max() < core.config.boundary_start


def test_bs_away_takes_the_bs_to_the_edge_or_beyond():
    core, m = _episodes("bs-away")
    plan = radio_plan(core.config, away=True)
    assert np.abs(plan.bs).max() >= core.config.arena_half
    assert m["bs_outside"].mean() > 0 and m["targets_covered"].mean() < 0.5


def test_the_navigator_with_the_bs_reaches_the_targets_and_serves_the_ugvs():
    _, m = _episodes("navigator-bs")
    _, parked = _episodes("scripted", bs_follows=False)
    assert m["targets_covered"].mean() > 2.5 and (m["bs_final_outside"] == 0).all()
    # the BS placed for the UGVs: better comm than the same navigator with the BS parked
    assert m["comm_return"].mean() > parked["comm_return"].mean()
    assert m["mean_sir_db"].mean() > parked["mean_sir_db"].mean()


@pytest.mark.parametrize("name", ["comm-seeker", "bs-away", "navigator-bs"])
def test_the_probes_refuse_what_they_cannot_plan_for(name):
    with pytest.raises(ValueError, match="this is another env"):
        registry.make_learner(name, EnvSpec(obs_dims=(4, 4)), 0)
    with pytest.raises(ValueError, match="gain: must not be negative"):
        registry.make_config(name, gain=-1.0)
