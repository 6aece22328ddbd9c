"""The genetic controller on its own: eq. 20 fitness, roulette selection, crossover, mutation,
elitism, weights and priors, the return-based fitness; seeded, with known outcomes."""

from __future__ import annotations

import numpy as np
import pytest

from ugvbench.algos.ga import (
    GeneticController,
    crossover,
    eq20_fitness,
    mutate,
    next_generation,
    roulette,
)

LOW = np.array([1e-5, 1e-3, 64.0])
HIGH = np.array([1e-2, 0.1, 1024.0])
INTEGER = np.array([False, False, True])
POP = np.array(
    [
        [1e-4, 0.01, 512.0],
        [3e-4, 0.02, 256.0],
        [1e-3, 0.05, 128.0],
        [3e-3, 0.005, 1024.0],
    ]
)


def controller(**kwargs) -> GeneticController:
    return GeneticController(POP, LOW, HIGH, integer=INTEGER, **{"seed": 0, **kwargs})


# --- fitness (eq. 20) ------------------------------------------------------------------------
def test_eq20_known_values() -> None:
    # P = 3, sum O = 3: second term = O; V = max = 1.5
    np.testing.assert_allclose(eq20_fitness(np.array([0.5, 1.0, 1.5])), [1.0, 0.5, 0.0])
    # P = 2, O = (1, 3): second terms 0.5, 1.5
    np.testing.assert_allclose(eq20_fitness(np.array([1.0, 3.0])), [1.0, 0.0])


def test_eq20_degenerate_and_invalid() -> None:
    np.testing.assert_array_equal(eq20_fitness(np.full(4, 0.7)), np.zeros(4))
    np.testing.assert_array_equal(eq20_fitness(np.zeros(3)), np.zeros(3))
    with pytest.raises(ValueError, match="objective"):
        eq20_fitness(np.array([1.0, -0.1]))


# --- selection -------------------------------------------------------------------------------
def test_roulette_prefers_heavier_genomes() -> None:
    draws = roulette(np.array([0.0, 1.0, 3.0]), 30_000, np.random.default_rng(0))
    freq = np.bincount(draws, minlength=3) / len(draws)
    assert freq[0] == 0.0  # the worst genome (fitness 0) is never a parent
    np.testing.assert_allclose(freq[1:], [0.25, 0.75], atol=0.01)


def test_roulette_is_uniform_when_all_fitness_is_zero() -> None:
    draws = roulette(np.zeros(4), 40_000, np.random.default_rng(1))
    np.testing.assert_allclose(np.bincount(draws, minlength=4) / len(draws), 0.25, atol=0.01)


def test_roulette_is_deterministic_with_a_fixed_seed() -> None:
    f = np.array([0.2, 0.5, 0.1, 1.0])
    a = roulette(f, 50, np.random.default_rng(7))
    np.testing.assert_array_equal(a, roulette(f, 50, np.random.default_rng(7)))
    assert not np.array_equal(a, roulette(f, 50, np.random.default_rng(8)))


# --- crossover -------------------------------------------------------------------------------
def test_uniform_crossover_exchanges_genes() -> None:
    a, b = POP[0], POP[3]
    rng = np.random.default_rng(0)
    from_a = np.zeros(3)
    for _ in range(200):
        c1, c2 = crossover(a, b, rng, "uniform")
        assert np.all((c1 == a) | (c1 == b))
        np.testing.assert_array_equal(np.where(c1 == a, b, a), c2)  # complementary children
        from_a += c1 == a
    assert np.all((from_a > 60) & (from_a < 140))  # each gene from either parent, about 1/2


def test_blend_crossover_stays_between_the_parents() -> None:
    a, b = POP[1], POP[3]
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    rng = np.random.default_rng(0)
    for _ in range(200):
        c1, c2 = crossover(a, b, rng, "blend", INTEGER)
        for c in (c1, c2):
            assert np.all((c >= lo) & (c <= hi))
            assert c[2] == round(c[2])  # the batch size stays an integer
        np.testing.assert_allclose((c1 + c2)[:2], (a + b)[:2])
    with pytest.raises(ValueError, match="crossover"):
        crossover(a, b, rng, "one-point")


# --- mutation --------------------------------------------------------------------------------
def test_mutation_multiplies_by_exactly_08_or_12() -> None:
    g = np.array([1e-4, 0.01, 500.0])  # far from the bounds
    rng = np.random.default_rng(0)
    seen = set()
    for _ in range(100):
        m = mutate(g, rng, 1.0, LOW, HIGH, INTEGER)
        for k in range(2):
            assert m[k] in (g[k] * 0.8, g[k] * 1.2)
            seen.add(m[k] / g[k] > 1)
        assert m[2] in (400.0, 600.0)
    assert seen == {True, False}
    np.testing.assert_array_equal(mutate(g, rng, 0.0, LOW, HIGH, INTEGER), g)


def test_mutation_respects_bounds_and_integer_batch() -> None:
    rng = np.random.default_rng(0)
    for _ in range(100):
        m = mutate(HIGH, rng, 1.0, LOW, HIGH, INTEGER)
        assert np.all(m <= HIGH) and np.all(m >= LOW)
        m = mutate(LOW, rng, 1.0, LOW, HIGH, INTEGER)
        assert np.all(m >= LOW)
        m = mutate(np.array([1e-4, 0.01, 513.0]), rng, 1.0, LOW, HIGH, INTEGER)
        assert m[2] in (410.0, 616.0)  # 410.4 and 615.6, rounded


def test_mutation_probability_is_per_gene() -> None:
    g = np.tile(POP[0], 2000)
    m = mutate(g, np.random.default_rng(0), 0.05, np.tile(LOW, 2000), np.tile(HIGH, 2000))
    assert np.mean(m != g) == pytest.approx(0.05, abs=0.01)


# --- a generation ----------------------------------------------------------------------------
def test_elitism_keeps_the_best_genomes_unchanged() -> None:
    weights = np.array([0.1, 0.4, 0.2, 0.3])
    fitness = eq20_fitness(1.0 - weights)
    for seed in range(20):
        new, elites = next_generation(
            POP, weights, fitness, np.random.default_rng(seed), elite=2, mutation_prob=1.0,
            low=LOW, high=HIGH, integer=INTEGER,
        )  # fmt: skip
        np.testing.assert_array_equal(elites, [1, 3])
        np.testing.assert_array_equal(new[:2], POP[[1, 3]])
        assert new.shape == POP.shape
        assert np.all((new >= LOW) & (new <= HIGH))
        assert np.all(new[:, 2] == np.rint(new[:, 2]))


def test_children_come_only_from_selected_parents() -> None:
    # only genome 3 has positive fitness: without mutation, every child is a copy of it
    weights = np.array([0.0, 0.0, 0.0, 1.0])
    new, _ = next_generation(
        POP, weights, np.array([0.0, 0.0, 0.0, 1.0]), np.random.default_rng(0), elite=1,
        mutation_prob=0.0, low=LOW, high=HIGH, integer=INTEGER, mode="blend",
    )  # fmt: skip
    np.testing.assert_array_equal(new, np.tile(POP[3], (4, 1)))


# --- the controller --------------------------------------------------------------------------
def test_weights_are_mean_records_with_a_population_mean_prior() -> None:
    ga = controller()
    np.testing.assert_array_equal(ga.weights, np.zeros(4))  # nothing measured: all equal
    ga.record(0.2)
    ga.record(np.array([0.4, 0.6]))
    np.testing.assert_allclose(ga.weights, [0.4, 0.4, 0.4, 0.4])
    ga.active = 2
    ga.record(0.1)
    np.testing.assert_allclose(ga.weights, [0.4, 0.25, 0.1, 0.25])  # prior: mean of 0.4, 0.1
    np.testing.assert_allclose(ga.fitness(), eq20_fitness(1.0 - ga.weights))
    assert ga.fitness()[2] == 0.0 and ga.fitness()[0] == ga.fitness().max()


def test_evolve_clears_the_records_and_starts_with_the_best_elite() -> None:
    ga = controller(elite=2)
    for i, w in enumerate([0.1, 0.5, 0.3, 0.2]):
        ga.active = i
        ga.record(w)
    genome = ga.evolve()
    assert ga.generation == 1
    np.testing.assert_array_equal(ga.population[:2], POP[[1, 2]])
    np.testing.assert_array_equal(ga.counts, [0, 0, 0, 0])  # every genome measured afresh
    assert ga.active == 0  # the best elite, genome 1 of the old population
    np.testing.assert_array_equal(genome, POP[1])


def test_an_unmeasured_genome_is_never_an_elite() -> None:
    # genome 3 was never measured: its prior (0.3, the mean of 0.1 and 0.5) beats genome 0's
    # 0.1, but it must not survive unchanged
    for seed in range(20):
        ga = controller(elite=3, seed=seed, mutation_prob=0.0)
        for i, w in [(0, 0.1), (1, 0.5)]:
            ga.active = i
            ga.record(w)
        new_weights = ga.weights
        assert new_weights[3] > new_weights[0]
        _, elites = next_generation(
            POP, new_weights, ga.fitness(), np.random.default_rng(seed), elite=3,
            mutation_prob=0.0, low=LOW, high=HIGH, integer=INTEGER,
            measured=ga.counts > 0,
        )  # fmt: skip
        np.testing.assert_array_equal(elites, [1, 0])  # only the measured, best first


def test_elite_ties_are_broken_at_random_not_by_index() -> None:
    weights = np.array([0.2, 0.2, 0.1, 0.1])
    fitness = eq20_fitness(1.0 - weights)
    firsts = [
        next_generation(
            POP, weights, fitness, np.random.default_rng(seed), elite=1, mutation_prob=0.0,
            low=LOW, high=HIGH, integer=INTEGER,
        )[1][0]
        for seed in range(200)
    ]  # fmt: skip
    assert set(firsts) == {0, 1}
    assert 0.35 < np.mean(np.array(firsts) == 0) < 0.65


def visits(seed: int, n: int) -> list[int]:
    """The active genomes of ``n`` measurements, one per rotation."""
    ga, seen = controller(seed=seed), []
    for _ in range(n):
        seen.append(ga.active)
        ga.record(0.1)
        ga.rotate()
    return seen


def test_rotation_measures_every_genome_of_a_generation() -> None:
    seen = visits(1, 8)  # two measurements each
    assert set(seen[:4]) == set(seen[4:]) == {0, 1, 2, 3}  # each once before any twice
    orders = {tuple(visits(seed, 4)) for seed in range(10)}
    assert len(orders) > 1  # ties go at random, not by index


def test_a_generation_without_measurements_keeps_the_population() -> None:
    ga = controller(mutation_prob=1.0)
    ga.evolve()
    assert ga.generation == 1
    np.testing.assert_array_equal(ga.population, POP)


def test_controller_is_deterministic() -> None:
    def history(seed: int) -> np.ndarray:
        ga = controller(seed=seed, mutation_prob=0.3)
        out = []
        for g in range(5):
            for _ in range(4):
                ga.record(0.1 * (g % 3) + 0.01 * ga.active)
                ga.rotate()
            out.append(ga.evolve())
        return np.array(out)

    np.testing.assert_array_equal(history(3), history(3))
    assert not np.array_equal(history(3), history(4))


def test_return_fitness_ranks_by_return() -> None:
    ga = controller(ceiling=None)  # returns have no natural bound
    returns = [-12.0, 3.5, -1.0, 0.5]
    for i, r in enumerate(returns):
        ga.active = i
        ga.record(np.array([r - 1.0, r + 1.0]))  # two episodes, mean r
    np.testing.assert_allclose(ga.weights, returns)
    f = ga.fitness()
    np.testing.assert_array_equal(np.argsort(f), np.argsort(returns))
    assert f[0] == 0.0
    # the selection probabilities are (w - min w) / sum (w - min w), whatever the ceiling
    w = np.array(returns)
    np.testing.assert_allclose(f / f.sum(), (w - w.min()) / (w - w.min()).sum())


def test_weights_above_the_ceiling_are_refused() -> None:
    ga = controller(ceiling=0.5)
    ga.record(1.0)
    with pytest.raises(ValueError, match="ceiling"):
        ga.fitness()


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"elite": 4}, "elite"),
        ({"elite": -1}, "elite"),
        ({"mutation_prob": 1.5}, "mutation_prob"),
        ({"crossover": "one-point"}, "crossover"),
        ({"population": POP[:1]}, "population"),
        ({"population": POP * 100}, "population"),
        ({"population": POP + np.array([0, 0, 0.5])}, "population"),
        ({"low": np.array([0.0, 1e-3, 64.0])}, "bounds"),
    ],
)
def test_controller_validation(kwargs: dict, field: str) -> None:
    args = {"population": POP, "low": LOW, "high": HIGH, "integer": INTEGER, **kwargs}
    with pytest.raises(ValueError, match=field):
        GeneticController(**args)


def test_random_search_draws_log_uniformly_within_the_bounds() -> None:
    ga = controller(seed=3)
    ga.record(1.0)
    drawn = np.array([ga.resample() for _ in range(400)])
    assert ga.generation == 400 and ga.active == 0 and ga.counts.sum() == 0
    assert np.all((drawn >= LOW) & (drawn <= HIGH))
    assert np.all(drawn[:, 2] == np.rint(drawn[:, 2]))  # the integer gene
    # log-uniform: the median near the geometric middle of the bounds, not the arithmetic one
    middle = np.sqrt(LOW * HIGH)
    assert np.allclose(np.median(drawn[:, :2], axis=0), middle[:2], rtol=0.35)
    assert np.median(drawn[:, 0]) < 0.1 * (LOW[0] + HIGH[0]) / 2
    again = controller(seed=3)
    again.record(1.0)
    np.testing.assert_array_equal(drawn[:5], [again.resample() for _ in range(5)])
