"""GA-MADDPG: config, contribution measurement, generation cadence, optimiser state across
genome switches, equivalence with MADDPG before the first generation, determinism, learning."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
import pytest
import torch

from ugvbench.algos.base import EnvSpec
from ugvbench.algos.core import Batch
from ugvbench.algos.ga_maddpg import GAMADDPG, GENES, SPREAD, GAMADDPGConfig
from ugvbench.experiment.runner import RunConfig, run

from .learning import FAST, REDUCED, final_eval_return, random_batch, random_return

SPEC = EnvSpec(obs_dims=(3, 5))  # two agents with different observation sizes
N = 64


def make(**overrides) -> GAMADDPG:
    return GAMADDPG(SPEC, GAMADDPGConfig(**overrides), seed=0)


def batch(seed: int = 0) -> Batch:
    return random_batch(SPEC, N, seed, done_rate=0.0)


def genome_dict(learner: GAMADDPG) -> dict[str, float]:
    return dict(zip(GENES, learner.ga.genome.tolist(), strict=True))


# --- config ----------------------------------------------------------------------------------
def test_config_defaults() -> None:
    c = GAMADDPGConfig()
    assert c.update_population_rate == 100  # Table 1
    assert c.fitness == "update"
    assert (c.actor_lr, c.critic_lr, c.batch_size, c.gamma) == (1e-4, 1e-3, 512, 0.99)
    assert len(c.population) == len(SPREAD) == 8
    assert c.population[0] == (1e-4, 1e-3, 0.01, 512.0, 0.1)  # the defaults come first
    assert len(set(c.population)) == 8
    low, high = np.array(c.bounds).T
    assert np.all((np.array(c.population) >= low) & (np.array(c.population) <= high))


def test_default_population_spreads_around_the_config() -> None:
    c = GAMADDPGConfig(**FAST)
    assert c.population[0] == (1e-3, 1e-3, 0.01, 128.0, 0.1)
    assert c.population[1][:2] == pytest.approx((3e-3, 3e-3))
    assert c.population[5][3] == 64.0  # 128 x 0.5
    clipped = GAMADDPGConfig(actor_lr=5e-3, batch_size=1000)
    assert clipped.population[1][0] == 1e-2  # 1.5e-2, clipped to the bound
    assert clipped.population[6][3] == 1024.0


@pytest.mark.parametrize(
    ("overrides", "field"),
    [
        ({"update_population_rate": 0}, "update_population_rate"),
        ({"update_population_rate": 2.5}, "update_population_rate"),
        ({"fitness": "reward"}, "fitness"),
        ({"elite": 8}, "elite"),
        ({"mutation_prob": -0.1}, "mutation_prob"),
        ({"crossover": "one-point"}, "crossover"),
        ({"tau_bounds": (0.1, 0.01)}, "tau_bounds"),
        ({"batch_size_bounds": (64.5, 1024)}, "batch_size_bounds"),
        ({"population": ((1e-4, 1e-4, 0.01, 512, 0.1),)}, "population"),
        ({"population": ((1e-4, 1e-4, 0.01, 512, 0.1), (1.0, 1e-4, 0.01, 512, 0.1))}, "popul"),
        ({"population": ((1e-4, 1e-4, 0.01, 512, 0.1), (1e-4, 1e-4, 0.01, 51.5, 0.1))}, "popu"),
        ({"batch_size": 0}, "batch_size"),  # MADDPG's checks still run
    ],
)
def test_config_validation(overrides: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        GAMADDPGConfig(**overrides)


def test_learner_starts_with_genome_zero() -> None:
    population = ((3e-4, 2e-3, 0.02, 256, 0.2), (1e-4, 1e-4, 0.01, 512, 0.1))
    learner = make(population=population, elite=1)
    assert learner.hyperparameters() == dict(zip(GENES, population[0], strict=True))
    assert learner.config.batch_size == 256 and isinstance(learner.config.batch_size, int)
    assert learner.actor_opt.param_groups[0]["lr"] == 3e-4
    assert learner.critic_opt.param_groups[0]["lr"] == 2e-3


# --- contribution ----------------------------------------------------------------------------
def critic_losses(learner: GAMADDPG, b: Batch, y: torch.Tensor) -> torch.Tensor:
    """Per-agent mean squared TD error, computed here from the critic's raw outputs."""
    x = torch.cat([b.obs, b.act.reshape(N, -1)], dim=-1)
    with torch.no_grad():
        q = learner.critic(x)[..., 0]  # (A, N)
    return ((q - y) ** 2).mean(dim=1)


def test_contribution_is_the_relative_drop_of_the_critic_loss() -> None:
    learner = make(critic_lr=3e-3)
    b = batch()
    y = learner.td_target(b).clone()  # the targets do not move before the critic step
    before = critic_losses(learner, b, y)
    losses = learner.update(b)
    after = critic_losses(learner, b, y)
    expected = (before - after) / before
    assert torch.all(expected > 0)  # a step lowers the loss on its own minibatch
    torch.testing.assert_close(losses["critic_loss"], before)
    torch.testing.assert_close(losses["contribution"], expected)
    assert learner.ga.counts[0] == 1
    assert learner.ga.weights[0] == pytest.approx(float(expected.mean()), rel=1e-5)


def test_weight_is_the_mean_contribution_and_records_carry_it() -> None:
    learner = make(measure_steps=4)
    contributions = []
    for seed in range(4):
        out = learner.update(batch(seed))
        contributions.append(float(out["contribution"].mean()))
    assert learner.ga.counts.tolist() == [4, 0, 0, 0, 0, 0, 0, 0]
    assert learner.ga.weights[0] == pytest.approx(np.mean(contributions), rel=1e-6)
    np.testing.assert_allclose(learner.ga.weights[1:], learner.ga.weights[0])  # the prior
    records = learner.records(out)
    assert [r["agent"] for r in records] == [0, 1]
    np.testing.assert_allclose([r["contribution"] for r in records], out["contribution"])
    assert records[0]["hp_critic_lr"] == GAMADDPGConfig().population[0][1]


def test_every_genome_is_measured_within_a_generation() -> None:
    learner = make(measure_steps=2)
    in_force = []
    for seed in range(16):  # 8 genomes x 2 steps
        out = learner.update(batch(seed))
        in_force.append(tuple(float(out[f"hp_{g}"][0]) for g in GENES))
    np.testing.assert_array_equal(learner.ga.counts, np.full(8, 2))
    assert in_force[0::2] == in_force[1::2]  # a genome holds for measure_steps steps
    assert set(in_force) == {tuple(g) for g in learner.ga.population.tolist()}
    # the records say which genes each step ran with; the learner's config follows the genome
    assert learner.hyperparameters() == genome_dict(learner)


def test_contribution_does_not_change_the_update() -> None:
    """The extra forward is side-effect free: the networks match MADDPG's after a step."""
    from ugvbench.algos.maddpg import MADDPG, MADDPGConfig

    ga, plain = make(measure_steps=10**9), MADDPG(SPEC, MADDPGConfig(), seed=0)
    for seed in range(3):
        ga.update(batch(seed))
        plain.update(batch(seed))
    for p, q in zip(ga.critic.parameters(), plain.critic.parameters(), strict=True):
        assert torch.equal(p, q)
    for p, q in zip(ga.actor_target.parameters(), plain.actor_target.parameters(), strict=True):
        assert torch.equal(p, q)


def test_return_fitness_records_returns_not_contributions() -> None:
    learner = make(fitness="return")
    learner.update(batch())
    assert learner.ga.counts.sum() == 0
    learner.end_episodes(16, np.arange(16.0))
    assert learner.ga.counts[0] == 16
    assert learner.ga.weights[0] == pytest.approx(7.5)
    assert learner.ga.ceiling is None


# --- generations -----------------------------------------------------------------------------
def test_a_generation_happens_at_each_multiple_of_the_rate() -> None:
    learner = make()
    generations = {}
    for done in range(16, 16 * 14 + 1, 16):  # B = 16: 16, 32, ..., 224
        learner.end_episodes(done, np.zeros(16))
        generations[done] = learner.ga.generation
        assert learner.hyperparameters() == genome_dict(learner)
    assert generations[96] == 0
    assert generations[112] == 1  # 100 crossed
    assert generations[192] == 1
    assert generations[208] == 2  # 200 crossed
    assert generations[224] == 2


def test_a_batch_crossing_several_multiples_runs_that_many_generations() -> None:
    learner = make(update_population_rate=10)
    learner.end_episodes(35, np.zeros(35))
    assert learner.ga.generation == 3
    learner.end_episodes(39, np.zeros(4))
    assert learner.ga.generation == 3


def test_genome_switch_keeps_adam_state() -> None:
    learner = make(mutation_prob=0.5, measure_steps=1)
    for seed in range(3):
        learner.update(batch(seed))
    opts = (learner.actor_opt, learner.critic_opt)

    def snapshot() -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]]:
        return [
            (s["exp_avg"], s["exp_avg"].clone(), s["exp_avg_sq"].clone())
            for opt in opts
            for s in opt.state.values()
        ]

    lr_changed = False
    for generation in range(1, 11):
        for seed in range(8):  # every genome measured, so the generation selects
            learner.update(batch(10 * generation + seed))
        before, lr = snapshot(), learner.config.actor_lr
        learner.end_episodes(100 * generation, np.zeros(1))
        assert learner.ga.generation == generation
        after = snapshot()
        assert len(after) == len(before) > 0
        for (obj0, avg0, sq0), (obj1, avg1, sq1) in zip(before, after, strict=True):
            assert obj1 is obj0  # the same tensors, not a fresh optimiser
            assert torch.equal(avg1, avg0) and torch.equal(sq1, sq0)
        hp = genome_dict(learner)
        assert learner.actor_opt.param_groups[0]["lr"] == hp["actor_lr"]
        assert learner.critic_opt.param_groups[0]["lr"] == hp["critic_lr"]
        lr_changed |= hp["actor_lr"] != lr
    assert lr_changed
    step = float(next(iter(learner.critic_opt.state.values()))["step"])
    learner.update(batch(9))
    assert next(iter(learner.critic_opt.state.values()))["step"] == step + 1  # not reset


# --- whole runs ------------------------------------------------------------------------------
def short_run(algorithm: str, episodes: int, seed: int = 3, evals: int = 0, **overrides):
    """A run on the reduced scenario, learning from 400 transitions; ``evals`` evaluations of
    2 episodes (none by default)."""
    cfg = RunConfig(
        algorithm=algorithm,
        seed=seed,
        episodes=episodes,
        num_envs=16,
        eval_every=episodes // evals if evals else 0,
        eval_episodes=2 if evals else 0,
        env_overrides=REDUCED,
        algo_overrides={**FAST, "learning_starts": 400, **overrides},
    )
    return run(cfg)


def small_run(algorithm: str, episodes: int, **overrides) -> pd.DataFrame:
    result = short_run(algorithm, episodes, **overrides)
    return result.episodes, result.updates


def test_on_genome_zero_alone_it_trains_exactly_as_maddpg() -> None:
    ga, ga_updates = small_run("ga-maddpg", 64, measure_steps=10**9)
    plain, _ = small_run("maddpg", 64)
    assert len(ga_updates) > 0
    np.testing.assert_array_equal(ga["return"].to_numpy(), plain["return"].to_numpy())


def test_the_frozen_genome_is_maddpg_bit_for_bit() -> None:
    """The ablation's frozen GA-MADDPG (issue 17) through generations: the same returns,
    losses, evaluations and weights as MADDPG at the same seed."""
    # 4 generations due
    ga = short_run("ga-maddpg", 96, seed=5, evals=2, fitness="frozen", update_population_rate=20)
    plain = short_run("maddpg", 96, seed=5, evals=2)
    assert len(plain.updates) > 0
    np.testing.assert_array_equal(ga.episodes["return"], plain.episodes["return"])
    for column in ("critic_loss", "actor_loss"):
        np.testing.assert_array_equal(ga.updates[column], plain.updates[column])
    np.testing.assert_array_equal(ga.evals["return"], plain.evals["return"])
    assert ga.policy.keys() == plain.policy.keys()
    for key, value in plain.policy.items():
        assert torch.equal(ga.policy[key], value), key
    # the genome never moved: Table 1's values on every step
    assert ga.updates["hp_actor_lr"].nunique() == 1


def test_random_search_holds_one_drawn_genome_per_generation() -> None:
    learner = make(fitness="random", update_population_rate=10)
    start = genome_dict(learner)
    learner.update(batch())
    assert genome_dict(learner) == start and learner.ga.counts.sum() == 0  # no rotation
    seen = []
    for done in range(5, 61, 5):
        learner.end_episodes(done, np.zeros(5))
        seen.append(learner.hyperparameters())
    assert learner.ga.generation == 6
    assert seen[0] == start  # 5 episodes: no generation yet
    drawn = {tuple(sorted(h.items())) for h in seen[1:]}
    assert len(drawn) == 6 and tuple(sorted(start.items())) not in drawn
    assert seen[1] == seen[2] and seen[2] != seen[3]  # changes only when a generation is due
    low, high = np.array(learner.config.bounds).T
    genome = learner.ga.genome
    assert np.all((genome >= low) & (genome <= high))


def test_runs_rotate_genomes_every_measure_steps_and_are_deterministic() -> None:
    episodes, updates = small_run("ga-maddpg", 128, update_population_rate=40, measure_steps=3)
    again, again_updates = small_run("ga-maddpg", 128, update_population_rate=40, measure_steps=3)
    pd.testing.assert_frame_equal(
        episodes.drop(columns="wall_s"), again.drop(columns="wall_s"), check_exact=True
    )
    pd.testing.assert_frame_equal(updates, again_updates, check_exact=True)
    steps = updates[updates.agent == 0].sort_values("update")
    genes = steps[[f"hp_{g}" for g in GENES]].to_numpy()
    assert len({tuple(g) for g in genes.tolist()}) > 2  # more than one genome measured
    # a genome holds for 3 steps (a generation may cut it short; a genome drawn twice in a
    # row, or two equal genomes, read as one longer run)
    change = np.flatnonzero(np.any(genes[1:] != genes[:-1], axis=1)) + 1
    assert len(change) > 10 and np.mean(np.diff(change) == 3) > 0.8
    assert np.isfinite(updates.contribution).all()


@pytest.mark.slow
def test_learning_beats_random() -> None:
    start = time.perf_counter()
    learned = final_eval_return("ga-maddpg", 400, {**FAST, "update_population_rate": 50})
    seconds = time.perf_counter() - start
    rand = random_return()
    print(f"ga-maddpg final return {learned:.2f}, random {rand:.2f}, {seconds:.1f} s")
    assert learned > rand + 10.0


def test_a_config_gene_outside_its_bounds_is_refused_not_clipped():
    # genome 0 is the config: a clip would train on another value than the config says
    with pytest.raises(ValueError, match=r"batch_size: 16 lies outside batch_size_bounds"):
        GAMADDPGConfig(batch_size=16)
    config = GAMADDPGConfig(batch_size=16, batch_size_bounds=(8, 1024))
    assert config.population[0][GENES.index("batch_size")] == 16
    assert config.population[5][GENES.index("batch_size")] == 8  # halved, within the bounds
