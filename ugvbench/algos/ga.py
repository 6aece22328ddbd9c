"""Genetic hyperparameter control: the paper's GA (sections 3.4-3.5, eq. 18-20; SPEC 8).

Pure numpy with one seeded ``np.random.Generator``; it knows nothing of torch or of the learner.
A population of P genomes, real vectors in a box ``low <= k <= high`` (eq. 18), some genes
integer. One genome is *active* at a time; while it is, the learner :meth:`~GeneticController.
record`s values for it (GA-MADDPG: each gradient step's contribution to the update; the
ablation: episode returns). A genome's weight w_i is the mean of its records; a genome not yet
measured has the *prior* weight: the mean weight of the genomes that have been (0 while none
has), so that it can still be a parent, but never an elite.

Within a generation the learner calls :meth:`GeneticController.rotate` every few
measurements (GA-MADDPG: every ``measure_steps`` gradient steps): the genome measured least so
far in the generation becomes active (ties at random), so that every genome of the population
is measured, not only the one that happened to be active.

One generation (:meth:`GeneticController.evolve`):

    objective  O_i = c - w_i  >= 0, to minimise        (c = ``ceiling``; see below)
    fitness    F_i = V - P O_i / sum_j O_j,   V = max_j P O_j / sum_j O_j        (paper eq. 20)
                   = P (w_i - min_j w_j) / sum_j (c - w_j)
    elitism    the k genomes of largest weight *among those measured* survive unchanged
               (ties at random, never by index); fewer than k if fewer were measured
    selection  the other P - k are children of parents drawn with probability F_i / sum_j F_j
               (roulette, with replacement; uniform when every F_i = 0)
    crossover  each pair of parents (a, b) gives two children: ``uniform``: each gene from a or
               from b with probability 1/2, the second child taking the other parent's gene
               ("exchanging a portion of chromosomes", 3.4); ``blend``: a + u (b - a) and
               b + u (a - b), u ~ U(0, 1) per gene
    mutation   each child gene, with probability ``mutation_prob``, is multiplied by 0.8 or 1.2
               (equally likely), then clipped to [low, high]; integer genes are rounded

Every genome's records are then cleared, so each generation's weights are measured afresh
(elites included), and the best elite (the genome selected by weight) is active first. A
generation in which nothing was measured (before learning starts) leaves the population as it
is: there is nothing to select on.

Eq. 20 is the paper's own choice of fitness mapping ("for this study, V is chosen as the maximum
value of the second term": the worst genome gets fitness 0); eq. 19, 1 / (1 + f), is the other
one it lists. For GA-MADDPG the ceiling is c = 1: O_i = 1 - w_i is then the mean fraction
L_after / L_before of the critic loss (eq. 21) that a gradient step leaves, which is >= 0.
``ceiling=None`` (for returns, which have no natural bound) takes c = max_j w_j + 1. The
selection probabilities F_i / sum_j F_j = (w_i - min w) / sum_j (w_j - min w) do not depend on c.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "MUTATION_FACTORS",
    "GeneticController",
    "crossover",
    "eq20_fitness",
    "mutate",
    "next_generation",
    "roulette",
]

#: A mutation multiplies a gene by one of these (SPEC 8).
MUTATION_FACTORS = (0.8, 1.2)
CROSSOVERS = ("uniform", "blend")


def eq20_fitness(objective: np.ndarray) -> np.ndarray:
    """Paper eq. 20 for objectives to minimise (>= 0): F_i = V - P O_i / sum O, with V the
    largest second term, so that the worst genome has fitness 0. All zeros if sum O = 0."""
    o = np.asarray(objective, dtype=np.float64)
    if np.any(o < 0):
        raise ValueError(f"objective: eq. 20 needs non-negative objectives, got {o}")
    total = o.sum()
    if total <= 0:
        return np.zeros_like(o)
    second = o * len(o) / total
    return second.max() - second


def roulette(fitness: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` indices drawn with replacement, with probability proportional to ``fitness``
    (uniform when all fitness values are 0)."""
    f = np.asarray(fitness, dtype=np.float64)
    total = f.sum()
    p = f / total if total > 0 else np.full(len(f), 1.0 / len(f))
    return rng.choice(len(f), size=n, p=p)


def crossover(
    a: np.ndarray,
    b: np.ndarray,
    rng: np.random.Generator,
    mode: str = "uniform",
    integer: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Two children of parents ``a`` and ``b`` (see the module docstring for the modes)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if mode == "uniform":
        take_a = rng.random(a.shape) < 0.5
        return np.where(take_a, a, b), np.where(take_a, b, a)
    if mode == "blend":
        u = rng.random(a.shape)
        c1, c2 = a + u * (b - a), b + u * (a - b)
        if integer is not None:  # the parents are integers, so rounding stays in their range
            c1, c2 = np.where(integer, np.rint(c1), c1), np.where(integer, np.rint(c2), c2)
        return c1, c2
    raise ValueError(f"crossover: must be one of {CROSSOVERS}, got {mode!r}")


def mutate(
    genome: np.ndarray,
    rng: np.random.Generator,
    prob: float,
    low: np.ndarray,
    high: np.ndarray,
    integer: np.ndarray | None = None,
) -> np.ndarray:
    """Each gene, with probability ``prob``, times 0.8 or 1.2; clipped; integer genes rounded."""
    g = np.asarray(genome, dtype=np.float64)
    hit = rng.random(g.shape) < prob
    factor = rng.choice(MUTATION_FACTORS, size=g.shape)
    out = np.clip(np.where(hit, g * factor, g), low, high)
    return np.where(integer, np.rint(out), out) if integer is not None else out


def next_generation(
    population: np.ndarray,
    weights: np.ndarray,
    fitness: np.ndarray,
    rng: np.random.Generator,
    *,
    elite: int,
    mutation_prob: float,
    low: np.ndarray,
    high: np.ndarray,
    integer: np.ndarray | None = None,
    mode: str = "uniform",
    measured: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The next population (P, G) and the old indices of its first rows, the elites: the
    ``elite`` genomes of largest weight among the ``measured`` ones (all, if None), largest
    first, ties in a random order; the other rows are mutated children of roulette-selected
    parents."""
    pop = np.asarray(population, dtype=np.float64)
    p = len(pop)
    order = rng.permutation(p)  # a random order first: ties are not broken by index
    w = np.asarray(weights, dtype=np.float64)[order]
    ranked = order[np.argsort(-w, kind="stable")]
    if measured is not None:
        ranked = ranked[np.asarray(measured, bool)[ranked]]
    elites = ranked[:elite]
    children: list[np.ndarray] = []
    k = len(elites)
    while len(children) < p - k:
        i, j = roulette(fitness, 2, rng)
        children += crossover(pop[i], pop[j], rng, mode, integer)
    children = [mutate(c, rng, mutation_prob, low, high, integer) for c in children[: p - k]]
    return np.concatenate([pop[elites], np.reshape(children, (-1, pop.shape[1]))]), elites


class GeneticController:
    """A population of hyperparameter genomes, their weights, and the active genome.

    ``population`` (P, G) inside ``[low, high]`` (positive bounds: mutation is multiplicative);
    ``integer`` (G,) marks integer genes. Genome 0 is active first; :meth:`rotate` moves on to
    the least-measured genome, :meth:`evolve` makes one generation.
    """

    def __init__(
        self,
        population: np.ndarray,
        low: np.ndarray,
        high: np.ndarray,
        *,
        integer: np.ndarray | None = None,
        elite: int = 2,
        mutation_prob: float = 0.05,
        crossover: str = "uniform",
        ceiling: float | None = 1.0,
        seed: int | np.random.SeedSequence = 0,
    ) -> None:
        pop = np.array(population, dtype=np.float64)
        self.low = np.asarray(low, dtype=np.float64)
        self.high = np.asarray(high, dtype=np.float64)
        g = self.low.shape[0]
        self.integer = np.zeros(g, bool) if integer is None else np.asarray(integer, bool)
        if pop.ndim != 2 or pop.shape[1] != g or len(pop) < 2:
            raise ValueError(f"population: needs shape (P >= 2, {g}), got {pop.shape}")
        if not np.all((self.low > 0) & (self.low < self.high)):
            raise ValueError(f"bounds: need 0 < low < high, got {self.low}, {self.high}")
        if np.any(pop < self.low) or np.any(pop > self.high):
            raise ValueError("population: every genome must lie within the bounds")
        if np.any(pop[:, self.integer] != np.rint(pop[:, self.integer])):
            raise ValueError("population: integer genes must hold integers")
        if not 0 <= elite < len(pop):
            raise ValueError(f"elite: must lie in [0, {len(pop) - 1}], got {elite}")
        if not 0.0 <= mutation_prob <= 1.0:
            raise ValueError(f"mutation_prob: must lie in [0, 1], got {mutation_prob}")
        if crossover not in CROSSOVERS:
            raise ValueError(f"crossover: must be one of {CROSSOVERS}, got {crossover!r}")
        self.population = pop
        self.elite, self.mutation_prob, self.mode = elite, mutation_prob, crossover
        self.ceiling = ceiling
        self.rng = np.random.default_rng(seed)
        self.sums = np.zeros(len(pop))
        self.counts = np.zeros(len(pop), dtype=np.int64)
        self.active = 0
        self.generation = 0

    @property
    def genome(self) -> np.ndarray:
        """The active genome (G,)."""
        return self.population[self.active].copy()

    def record(self, values: float | np.ndarray) -> None:
        """Add values (one, or an array of them) to the active genome's records."""
        v = np.asarray(values, dtype=np.float64).ravel()
        self.sums[self.active] += v.sum()
        self.counts[self.active] += v.size

    @property
    def weights(self) -> np.ndarray:
        """Mean record per genome; the prior (mean of the active-once weights) otherwise."""
        seen = self.counts > 0
        w = np.divide(self.sums, self.counts, out=np.zeros(len(self.sums)), where=seen)
        w[~seen] = w[seen].mean() if seen.any() else 0.0
        return w

    def fitness(self) -> np.ndarray:
        """Eq. 20 on O_i = c - w_i (module docstring)."""
        w = self.weights
        c = w.max() + 1.0 if self.ceiling is None else self.ceiling
        if np.any(w > c):
            raise ValueError(f"ceiling: weights {w} exceed the ceiling {c}")
        return eq20_fitness(c - w)

    def rotate(self) -> np.ndarray:
        """Make active the genome measured least in this generation (ties at random); returns
        it."""
        fewest = np.flatnonzero(self.counts == self.counts.min())
        self.active = int(self.rng.choice(fewest))
        return self.genome

    def resample(self) -> np.ndarray:
        """Random search in place of a generation: a new population drawn log-uniformly within
        the bounds (integer genes rounded), genome 0 active; returns it. No record is used."""
        self.generation += 1
        u = self.rng.random(self.population.shape)
        pop = self.low * (self.high / self.low) ** u  # log-uniform within [low, high]
        pop = np.where(self.integer, np.clip(np.rint(pop), self.low, self.high), pop)
        self.population = pop
        self.sums = np.zeros(len(pop))
        self.counts = np.zeros(len(pop), dtype=np.int64)
        self.active = 0
        return self.genome

    def evolve(self) -> np.ndarray:
        """One generation; returns the new active genome, the best elite (module docstring)."""
        measured = self.counts > 0
        self.generation += 1
        if not measured.any():  # nothing measured: nothing to select on
            return self.genome
        pop, elites = next_generation(
            self.population,
            self.weights,
            self.fitness(),
            self.rng,
            elite=self.elite,
            mutation_prob=self.mutation_prob,
            low=self.low,
            high=self.high,
            integer=self.integer,
            mode=self.mode,
            measured=measured,
        )
        self.population = pop
        self.sums = np.zeros(len(pop))
        self.counts = np.zeros(len(pop), dtype=np.int64)
        # the best elite first; with no elites (elite = 0), a genome drawn at random
        self.active = 0 if len(elites) else int(self.rng.integers(len(pop)))
        return self.genome
