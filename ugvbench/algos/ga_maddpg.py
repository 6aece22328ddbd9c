"""GA-MADDPG (the paper: sections 1, 3.4, 3.5, Table 1; SPEC 8): one MADDPG learner whose
hyperparameters (actor lr, critic lr, tau, batch size, exploration noise std) are a genome of a
genetic population (:mod:`ugvbench.algos.ga`), weighted by "the degree of algorithm updating".

The losses are MADDPG's (:mod:`ugvbench.algos.maddpg`; the critic's is eq. 21, L_Q). What is
added: on every gradient step of the active genome, its contribution to the update, the mean
over agents of the relative drop of each critic's TD loss on that minibatch,

    c = (1/A) sum_i (L_Q,i(theta_before) - L_Q,i(theta_after)) / L_Q,i(theta_before)

with the same targets y (L_after costs one extra critic forward, without gradient). A genome's
weight is the mean of its contributions in the current generation. So that the population is
measured, not one genome of it, the genome measured least in the generation takes over every
``measure_steps`` gradient steps (ties at random). Every ``update_population_rate`` episodes
the population evolves (eq. 20 fitness on O = 1 - w, the fraction of the loss a step leaves;
roulette selection, crossover, x0.8 / x1.2 mutation, elites only among the measured genomes),
and the best elite is active first. Switching genomes keeps the optimisers' state (only the
lr changes). Each update record carries the genes in force for its step (``hp_<name>``); the
episodes table gives the genome in force when each batch of episodes began.

Ablations (issue 17; ``fitness``):

- ``"return"`` weights a genome by the mean return of the episodes it was active in
  (PBT-style), the reward-based fitness the paper argues falls into local optima; the genome
  then rotates after every batch of episodes, which its returns measure;
- ``"frozen"``: genome 0 (the config's values) for the whole run, no rotation, no generation:
  MADDPG itself, bit for bit (the contribution is still measured and recorded, which changes
  no parameter);
- ``"random"``: random search with the same bounds and cadence: every generation a genome drawn
  log-uniformly within the bounds (:meth:`~ugvbench.algos.ga.GeneticController.resample`)
  holds for the whole generation; nothing is measured or selected.

The paper's Table 2 (the initial population) is missing from its text: by default the eight
genomes of :data:`SPREAD` around the config's own values (Table 1's) [C]. The learner starts
with genome 0, which by default is the config's values.
"""

from __future__ import annotations

from typing import ClassVar, Literal, get_args

import numpy as np
import torch

from ugvbench.algos.base import EnvSpec, UpdateRecord
from ugvbench.algos.core import Batch
from ugvbench.algos.ga import GeneticController
from ugvbench.algos.maddpg import MADDPG, MADDPGConfig
from ugvbench.fields import INT_MAX, REAL_MAX, FieldError, config_dataclass
from ugvbench.fields import sourced as _f

__all__ = ["FITNESSES", "GAMADDPG", "GENES", "SPREAD", "GAMADDPGConfig", "spread_population"]

#: What weights a genome: the paper's update contribution, or an ablation (module docstring).
Fitness = Literal["update", "return", "frozen", "random"]
FITNESSES: tuple[str, ...] = get_args(Fitness)
#: The crossovers of two parents (:mod:`ugvbench.algos.ga`).
Crossover = Literal["uniform", "blend"]
#: The genome's genes, in order: MADDPG's adaptable hyperparameters.
GENES = ("actor_lr", "critic_lr", "tau", "batch_size", "noise_std")

#: The default initial population [C]: factors on (actor_lr, critic_lr, tau, batch, noise).
SPREAD: tuple[tuple[float, ...], ...] = (
    (1.0, 1.0, 1.0, 1.0, 1.0),  # the config itself (Table 1 by default)
    (3.0, 3.0, 1.0, 1.0, 1.0),  # faster learning
    (1 / 3, 1 / 3, 1.0, 1.0, 1.0),  # slower learning
    (1.0, 3.0, 1.0, 1.0, 1.0),  # faster critic
    (3.0, 1.0, 1.0, 1.0, 1.0),  # faster actor
    (1.0, 1.0, 2.0, 0.5, 1.0),  # faster targets, smaller minibatches
    (1.0, 1.0, 0.5, 2.0, 0.5),  # slower targets, larger minibatches, less exploration
    (1.0, 1.0, 1.0, 1.0, 2.0),  # more exploration
)


def spread_population(
    centre: tuple[float, ...], bounds: tuple[tuple[float, float], ...]
) -> tuple[tuple[float, ...], ...]:
    """:data:`SPREAD` applied to ``centre`` (in :data:`GENES` order), clipped to ``bounds``,
    the batch size rounded. The centre itself (genome 0) must lie within the bounds, which
    :class:`GAMADDPGConfig` checks; only the spread's other genomes are clipped."""
    low, high = np.array(bounds).T
    pop = np.clip(np.array(SPREAD) * np.array(centre), low, high)
    pop[:, GENES.index("batch_size")] = np.rint(pop[:, GENES.index("batch_size")])
    return tuple(tuple(float(v) for v in row) for row in pop)


@config_dataclass
class GAMADDPGConfig(MADDPGConfig):
    """GA-MADDPG: MADDPG's hyperparameters (Table 1 [P]) plus the genetic controller's."""

    update_population_rate: int = _f(
        100, "[P Table 1]", "Episodes per generation.", ge=1, le=INT_MAX
    )
    measure_steps: int = _f(
        1,
        "[C]",
        "Gradient steps a genome stays active before the next is measured.",
        ge=1,
        le=INT_MAX,
    )
    fitness: Fitness = _f(
        "update", "[P 1]", "What weights a genome: the update contribution, or an ablation."
    )
    population: tuple[tuple[float, ...], ...] | None = _f(
        None,
        "[C]",
        "Initial genomes in GENES order, within the *_bounds; None: SPREAD around the config.",
    )
    elite: int = _f(
        2,
        "[C]",
        "Genomes that survive a generation unchanged (fewer than the genomes).",
        ge=0,
        le=INT_MAX,
    )
    mutation_prob: float = _f(
        0.05,
        "[C]",
        'Mutation probability per gene; the paper: "a very low probability".',
        ge=0,
        le=1,
    )
    crossover: Crossover = _f(
        "uniform", '[C, P 3.4 "exchanging a portion of chromosomes"]', "Crossover of two parents."
    )
    actor_lr_bounds: tuple[float, float] = _f(
        (1e-5, 1e-2), "[C]", "(low, high) of actor_lr: 0 < low < high."
    )
    critic_lr_bounds: tuple[float, float] = _f(
        (1e-5, 1e-2), "[C]", "(low, high) of critic_lr: 0 < low < high."
    )
    tau_bounds: tuple[float, float] = _f((1e-3, 0.1), "[C]", "(low, high) of tau: 0 < low < high.")
    batch_size_bounds: tuple[float, float] = _f(
        (64, 1024), "[C]", "(low, high) of batch_size: integers, 0 < low < high."
    )
    noise_std_bounds: tuple[float, float] = _f(
        (0.01, 0.5), "[C]", "(low, high) of noise_std: 0 < low < high."
    )

    def __post_init__(self) -> None:
        """The checks across fields: bounds, the config within them, the population."""
        for gene in GENES:
            lo, hi = getattr(self, f"{gene}_bounds")
            if not 0 < lo < hi <= REAL_MAX:
                raise FieldError(f"{gene}_bounds", f"need 0 < low < high <= 1e9, got {(lo, hi)}")
        lo, hi = self.batch_size_bounds
        if lo != round(lo) or hi != round(hi):
            raise FieldError("batch_size_bounds", f"must be integers, got {(lo, hi)}")
        if self.population is None:
            centre = tuple(float(getattr(self, g)) for g in GENES)
            for gene, value, (lo, hi) in zip(GENES, centre, self.bounds, strict=True):
                if not lo <= value <= hi:  # genome 0 is the config: a clip would hide it
                    raise FieldError(
                        gene,
                        f"{value:g} lies outside {gene}_bounds {(lo, hi)}, so genome 0 would not "
                        f"be the config; set {gene} within them or widen {gene}_bounds",
                    )
            self.population = spread_population(centre, self.bounds)
        self.population = tuple(tuple(float(v) for v in g) for g in self.population)
        pop = np.array(self.population)
        low, high = np.array(self.bounds).T
        if pop.ndim != 2 or pop.shape[1] != len(GENES) or len(pop) < 2:
            raise FieldError("population", f"needs at least 2 genomes of {GENES}, got {pop.shape}")
        if np.any(pop < low) or np.any(pop > high):
            raise FieldError("population", "every genome must lie within the *_bounds")
        b = pop[:, GENES.index("batch_size")]
        if np.any(b != np.rint(b)):
            raise FieldError("population", "batch sizes must be integers")
        if not self.elite < len(pop):
            raise FieldError(
                "elite", f"must be an integer in [0, {len(pop) - 1}], got {self.elite}"
            )

    @property
    def bounds(self) -> tuple[tuple[float, float], ...]:
        """(low, high) per gene, in :data:`GENES` order."""
        return tuple(tuple(getattr(self, f"{g}_bounds")) for g in GENES)


class GAMADDPG(MADDPG):
    """MADDPG with genetic hyperparameter control; see the module docstring.

    Inspection: ``ga.population`` (P, 5) in :data:`GENES` order, ``ga.weights``,
    ``ga.fitness()``, ``ga.active``, ``ga.generation``; :meth:`hyperparameters` is the active
    genome. Update records carry each agent's ``contribution``.
    """

    name: ClassVar[str] = "ga-maddpg"
    #: the update contribution of the critic step (eq. 20's fitness term); each record also
    #: carries the genes in force for its step (``hp_<gene>``)
    record_columns: ClassVar[dict[str, str]] = {"contribution": "float64"}
    config: GAMADDPGConfig

    def __init__(self, spec: EnvSpec, config: GAMADDPGConfig, seed: int) -> None:
        super().__init__(spec, config, seed)
        c = self.config
        low, high = np.array(c.bounds).T
        self.ga = GeneticController(
            np.array(c.population),
            low,
            high,
            integer=np.array([g == "batch_size" for g in GENES]),
            elite=c.elite,
            mutation_prob=c.mutation_prob,
            crossover=c.crossover,
            ceiling=1.0 if c.fitness == "update" else None,  # contributions are <= 1
            seed=np.random.SeedSequence([seed, 0x6A]),  # apart from the learner's generator
        )
        self._use(self.ga.genome)  # also starts the count of steps on it

    def _use(self, genome: np.ndarray) -> None:
        """Put ``genome`` in force (optimiser state kept)."""
        self.set_hyperparameters(dict(zip(GENES, genome, strict=True)))
        self._steps_on_genome = 0

    def update(self, batch: Batch) -> dict[str, torch.Tensor]:
        """MADDPG's step, recorded with the genes in force; then, under the update fitness,
        the next genome is measured every ``measure_steps`` steps."""
        genes = {f"hp_{g}": float(getattr(self.config, g)) for g in GENES}
        values = super().update(batch)
        a = self.spec.n_agents
        values.update({k: torch.full((a,), v, dtype=torch.float64) for k, v in genes.items()})
        if self.config.fitness == "update":  # under "return", batches of episodes rotate it
            self._steps_on_genome += 1
            if self._steps_on_genome >= self.config.measure_steps:
                self._use(self.ga.rotate())
        return values

    # --- the contribution of a gradient step -----------------------------------------------
    def after_critic_step(
        self, batch: Batch, y: torch.Tensor, loss_before: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        """The step's contribution (L_before - L_after) / L_before per agent, L_after the critic
        loss on the same minibatch and targets right after the critic step; recorded as the
        genome's fitness (``fitness="update"``) and with the step."""
        with torch.no_grad():
            after = self.critic_loss(batch, y)
        contribution = (loss_before - after) / loss_before.clamp_min(1e-12)
        if self.config.fitness == "update":
            self.ga.record(float(contribution.mean()))
        return {"contribution": contribution}

    # --- generations -----------------------------------------------------------------------
    def end_episodes(self, episodes_done: int, returns: np.ndarray) -> list[UpdateRecord]:
        """Record returns (``fitness="return"``); one generation (``"random"``: a new random
        genome) per multiple of ``update_population_rate`` that ``episodes_done`` has crossed,
        then switch genome; ``"frozen"`` never switches."""
        fitness = self.config.fitness
        if fitness == "frozen":
            return []
        if fitness == "return":
            self.ga.record(returns)
        due = episodes_done // self.config.update_population_rate - self.ga.generation
        for _ in range(due):
            if fitness == "random":
                self.ga.resample()
            else:
                self.ga.evolve()
        if due > 0:
            self._use(self.ga.genome)
        elif fitness == "return":
            self._use(self.ga.rotate())
        return []
