"""The learning diagnostic: its measures on a critic with a known action gradient, and on runs
that collapse and that do not."""

import json

import numpy as np
import pandas as pd
import pytest
import torch
from typer.testing import CliRunner

from ugvbench.algos import registry
from ugvbench.algos.diagnostics import _rollout, check_probeable, probe
from ugvbench.cli import app
from ugvbench.experiment.envs import make_run_env
from ugvbench.experiment.runner import RunConfig, run

SEEDS = [np.random.SeedSequence([5, i]) for i in range(8)]


def _linear_critic(learner, w: torch.Tensor):
    """Make every Q_i = a_i . w, so that dQ_i/da_i = w in every state."""
    a, d = learner.spec.n_agents, learner.spec.act_dim

    def linear_q(critic_in: torch.Tensor) -> torch.Tensor:
        acts = critic_in[..., -a * d :].reshape(*critic_in.shape[:-1], a, d)
        own = acts[torch.arange(a), :, torch.arange(a)]  # (A, N, d): agent i's own slots
        return own @ w

    learner.q_for_actor = linear_q
    return learner


def test_a_critic_linear_in_the_action_is_one_way_and_its_alignment_is_measured():
    w = torch.tensor([1.0, 0.0])
    env = make_run_env("main", {})
    p = probe(_linear_critic(registry.make_learner("maddpg", env.spec, 0), w), env, 0, 8, SEEDS)
    assert p.gradient_consistency == pytest.approx(1.0)
    # one step: the probe's states are the start states, whose targets the test reads itself
    one = make_run_env("main", {"max_steps": 1})
    learner = _linear_critic(registry.make_learner("maddpg", one.spec, 0), w)
    p = probe(learner, one, 0, 8, SEEDS)
    obs = one.batch(8).reset(SEEDS)
    cos = []
    for u in range(3):  # the x-component of the unit direction to the nearest target
        rel = obs[u][:, 5:11].reshape(8, 3, 2)
        near = rel[np.arange(8), np.linalg.norm(rel, axis=-1).argmin(axis=1)]
        cos.append(near[:, 0] / np.linalg.norm(near, axis=-1))
    assert p.target_alignment == pytest.approx(float(np.mean(cos)), abs=1e-5)
    with torch.no_grad():
        mu, _ = learner.policy(torch.from_numpy(learner.joint(obs)))
    assert p.q_start == pytest.approx(float(mu[..., 0].mean()), abs=1e-5)
    assert p.mean_abs_action == pytest.approx(float(mu.abs().mean()), abs=1e-6)
    assert p.saturated == pytest.approx(float((mu.abs() > 0.99).float().mean()))
    assert p.velocity_alignment is None  # at the start states nothing moves yet
    # two steps: the second step's states move; the velocity alignment is the mean cosine of
    # w with the velocity of the UGVs that move
    two = make_run_env("main", {"max_steps": 2})
    learner = _linear_critic(registry.make_learner("maddpg", two.spec, 0), w)
    p = probe(learner, two, 0, 8, SEEDS)
    states, _ = _rollout(learner, two, 8, SEEDS)  # the states the probe measured
    assert not np.any(states[0][0][:, 0:2])  # nothing moves at the start
    vel = np.stack([states[1][u][:, 0:2] for u in range(3)])  # own velocity first (SPEC 4)
    speed = np.linalg.norm(vel, axis=-1)
    assert (speed > 0.05).any()
    expected = (vel[..., 0] / speed)[speed > 0.05].mean()
    assert p.velocity_alignment == pytest.approx(float(expected), abs=1e-5)


def test_methods_without_a_probeable_critic_are_refused_by_name():
    with pytest.raises(ValueError, match="diagnose: mappo has no deterministic actor"):
        check_probeable(registry.get("mappo").learner)
    with pytest.raises(ValueError, match="r-maddpg's recurrent critics"):
        check_probeable(registry.get("r-maddpg").learner)
    check_probeable(registry.get("mad3pg").learner)  # the family's others are fine


#: main-comparison's small-scale cadence, under which the deterministic actors collapse as
#: updates start (issue 13)
FAST = {"update_every": 10, "learning_starts": 2000, "batch_size": 256}


def _probed(**overrides):
    probes = []
    cfg = RunConfig(
        algorithm="maddpg",
        episodes=320,
        num_envs=64,
        eval_every=64,
        eval_episodes=4,
        algo_overrides={**FAST, **overrides},
    )
    result = run(cfg, on_evaluate=lambda lr, env, done: probes.append(probe(lr, env, done, 8)))
    return cfg, result, probes


@pytest.mark.slow
def test_a_collapsing_run_shows_saturation_and_a_one_way_critic_and_a_frozen_one_does_not():
    cfg, result, probes = _probed(actor_lr=1e-3, critic_lr=1e-3)
    assert [p.episodes for p in probes] == [0, 64, 128, 192, 256, 320]
    assert probes[0].saturated < 0.05  # untrained
    assert max(p.saturated for p in probes) >= 0.5
    assert max(p.gradient_consistency for p in probes[1:]) >= 0.7
    _, _, frozen = _probed(actor_lr=1e-9, critic_lr=1e-3)  # the actors barely move
    assert max(p.saturated for p in frozen) < 0.05
    # probing leaves the run as it was: the same tables as without the hook
    plain = run(cfg)
    for table in ("episodes", "evals"):
        a, b = getattr(result, table), getattr(plain, table)
        pd.testing.assert_frame_equal(
            a.drop(columns="wall_s", errors="ignore"), b.drop(columns="wall_s", errors="ignore")
        )


def test_the_diagnose_command_prints_the_probes_and_writes_json(tmp_path):
    out = tmp_path / "probes.json"
    args = ["diagnose", "--episodes", "64", "--every", "32", "--probe-episodes", "4"]
    r = CliRunner().invoke(app, [*args, "--num-envs", "32", "--json", str(out)])
    assert r.exit_code == 0, r.output
    assert "probes over training" in r.output and "consist." in r.output
    probes = json.loads(out.read_text())
    assert [p["episodes"] for p in probes] == [0, 32, 64]
    assert "velocity_alignment" in probes[0] and "vel." in r.output
    r = CliRunner().invoke(app, ["diagnose", "--algorithm", "mappo", "--episodes", "8"])
    assert r.exit_code == 2 and "mappo has no deterministic actor" in r.output
