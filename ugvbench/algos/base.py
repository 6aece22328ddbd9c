"""What every learner looks like to the training loop, and the off-policy cadence they share.

The loop (:mod:`ugvbench.experiment.runner`) makes exactly these calls, no others:

- per batch of B training episodes: :meth:`Learner.begin_episodes` (``explore=True``),
  :meth:`Learner.hyperparameters` (logged with the episodes and the batch's update records),
  then every step :meth:`Learner.act` and :meth:`Learner.observe`, and at the end
  :meth:`Learner.end_episodes`; both of the last return the gradient steps' records, which the
  loop logs with :attr:`Learner.transitions`;
- per evaluation: :meth:`Learner.begin_episodes` (``explore=False``), then :meth:`Learner.act`
  every step;
- at the end of the run: :meth:`Learner.policy_state_dict` and :attr:`Learner.config` (stored
  as the resolved config);
- at a checkpoint, between batches: :meth:`Learner.state_dict`, and on resume
  :meth:`Learner.load_state_dict` into a learner built with the same spec, config and seed.
  Both read the learner's attributes (:mod:`ugvbench.algos.core.state`), so a method's state
  is checkpointed whole without a line of its own; ``checkpoint_exclude`` names what its
  constructor rebuilds and a checkpoint need not hold.

What a learner declares, as class attributes: ``name``, ``discrete_actions``,
``hyperparameter_names`` (the config fields :meth:`Learner.hyperparameters` reports, logged as
``hp_<name>`` columns) and ``record_columns`` (the columns its update records hold beyond
:data:`RECORD_COLUMNS`, with their dtypes). The store's schema is built from these
(:mod:`ugvbench.experiment.store`), so a new method never edits the store.
:meth:`Learner.planned_updates` gives a run's gradient steps from its config alone, for cost
estimates (``ugvbench plan``) and benchmark projections.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
import torch
import torch.nn.functional as F

from ugvbench.algos.core.state import capture, restore
from ugvbench.env import CommNavConfig, CommNavCore

__all__ = [
    "RECORD_COLUMNS",
    "CommNavLayout",
    "EnvSpec",
    "FixedPolicy",
    "Learner",
    "OffPolicyLearner",
    "UpdateRecord",
]

#: One gradient step of one agent: {"update", "agent", "critic_loss", "actor_loss", ...}.
UpdateRecord = dict[str, Any]
#: The columns every update record has (a method may record NaN for a loss it has not).
RECORD_COLUMNS = ("update", "agent", "critic_loss", "actor_loss")


@dataclass(frozen=True)
class CommNavLayout:
    """What a CommNav observation holds (SPEC 4), for policies that read it by position: a
    UGV's is velocity, position, SIR / 10, then the targets, the other vehicles (other UGVs,
    then the mobile BSs) and the obstacles relative to it; a mobile BS's is velocity, position,
    the UGVs relative to it, their SIRs / 10 and the obstacles relative to it."""

    n_ugvs: int
    n_bs: int
    n_targets: int
    n_obstacles: int
    #: the scenario's constants, for reference policies that plan with the radio map and the
    #: reward (a site plan is public); learners never read it
    config: CommNavConfig | None = None

    def ugv_parts(self, obs: np.ndarray) -> tuple[np.ndarray, ...]:
        """A UGV's observations (B, d) -> velocity (B, 2), position (B, 2), the targets
        (B, K, 2) and the other UGVs (B, M - 1, 2), the last two relative to it."""
        b, k, m = obs.shape[0], self.n_targets, self.n_ugvs
        targets = obs[:, 5 : 5 + 2 * k].reshape(b, k, 2)
        others = obs[:, 5 + 2 * k : 5 + 2 * k + 2 * (m - 1)].reshape(b, m - 1, 2)
        return obs[:, 0:2], obs[:, 2:4], targets, others

    def bs_parts(self, obs: np.ndarray) -> tuple[np.ndarray, ...]:
        """A mobile BS's observations (B, d) -> velocity, position and the UGVs relative to it
        (B, M, 2)."""
        ugvs = obs[:, 4 : 4 + 2 * self.n_ugvs].reshape(obs.shape[0], self.n_ugvs, 2)
        return obs[:, 0:2], obs[:, 2:4], ugvs


@dataclass(frozen=True)
class EnvSpec:
    """The shapes a learner needs from the environment."""

    obs_dims: tuple[int, ...]
    act_dim: int = 2
    discrete: bool = False
    n_actions: int = 5
    max_steps: int = 25
    #: whether every agent gets the same reward (CommNav's team reward); otherwise rewards are
    #: per agent (a PettingZoo environment's), and a method with one team reward sums them
    shared_reward: bool = True
    #: CommNav's observation layout (None for other environments)
    layout: CommNavLayout | None = None

    @property
    def n_agents(self) -> int:
        """Number of agents (UGVs, then mobile BSs)."""
        return len(self.obs_dims)

    @property
    def joint_obs_dim(self) -> int:
        """Size of all observations concatenated: the centralised critic's state input."""
        return sum(self.obs_dims)

    @property
    def max_obs_dim(self) -> int:
        """Width of the stacked actor input (shorter observations are zero-padded)."""
        return max(self.obs_dims)

    @classmethod
    def from_core(cls, core: CommNavCore) -> EnvSpec:
        """The spec of a CommNav core."""
        c = core.config
        return cls(
            obs_dims=tuple(core.obs_dims),
            act_dim=2,
            discrete=not c.continuous_actions,
            n_actions=5,
            max_steps=c.max_steps,
            layout=CommNavLayout(c.n_ugvs, c.n_bs, c.n_targets, c.n_obstacles, c),
        )


class Learner(ABC):
    """A multi-agent learner: acts for all agents of B environments at once."""

    name: ClassVar[str]
    #: True for methods over the environment's 5 discrete moves (the loop then builds the
    #: environment with ``continuous_actions=False``).
    discrete_actions: ClassVar[bool] = False
    #: False for the reference policies, which act by a fixed rule and never update.
    trains: ClassVar[bool] = True
    #: True for policies that read CommNav's observation layout (and, the reward's probes,
    #: its constants): they act on no other environment.
    commnav_only: ClassVar[bool] = False
    #: Config fields reported by :meth:`hyperparameters` (a controller may change them).
    hyperparameter_names: ClassVar[tuple[str, ...]] = ()
    #: Update-record columns beyond :data:`RECORD_COLUMNS`: name -> dtype.
    record_columns: ClassVar[dict[str, str]] = {}
    #: Attributes a checkpoint leaves out: what the constructor rebuilds from its arguments.
    checkpoint_exclude: ClassVar[tuple[str, ...]] = ("spec",)

    config: Any
    #: Environment transitions observed so far (logged with every update record).
    transitions: int
    #: Gradient steps taken so far (an update record's ``update``).
    updates: int

    def __init__(self, spec: EnvSpec, config: Any, seed: int) -> None:
        self.spec = spec
        self.config = config
        self.seed = seed
        self.transitions = 0
        self.updates = 0
        # a record may also carry the hyperparameters in force for its step (``hp_<name>``),
        # where they change within a batch of episodes (GA-MADDPG); the loop's otherwise
        hp = frozenset(f"hp_{k}" for k in self.hyperparameter_names)
        self._record_keys = frozenset(RECORD_COLUMNS[2:]) | frozenset(self.record_columns) | hp
        seeds = np.random.SeedSequence([seed, 0x5EED])
        self.rng = np.random.default_rng(seeds)
        torch.manual_seed(int(seeds.generate_state(1)[0]))
        # joint observation -> stacked, zero-padded actor inputs (A, N, max_obs)
        idx = np.full((spec.n_agents, spec.max_obs_dim), spec.joint_obs_dim, dtype=np.int64)
        start = 0
        for i, d in enumerate(spec.obs_dims):
            idx[i, :d] = np.arange(start, start + d)
            start += d
        self._gather = torch.from_numpy(idx).reshape(-1)
        self._gather_shape = idx.shape

    # --- helpers ---------------------------------------------------------------------------
    @staticmethod
    def joint(obs: list[np.ndarray]) -> np.ndarray:
        """Per-agent observations [(B, d_i)] -> joint observation (B, sum d_i) float32."""
        return np.concatenate(obs, axis=-1, dtype=np.float32)

    def actor_inputs(self, joint_obs: torch.Tensor) -> torch.Tensor:
        """Joint observations (N, D) -> stacked per-agent inputs (A, N, max_obs)."""
        padded = F.pad(joint_obs, (0, 1))
        flat = torch.index_select(padded, 1, self._gather)  # a third of indexing's time
        return flat.view(-1, *self._gather_shape).transpose(0, 1)

    # --- the loop's interface --------------------------------------------------------------
    @abstractmethod
    def act(self, obs: list[np.ndarray], explore: bool) -> np.ndarray:
        """Actions (B, n_agents, act_dim) for per-agent observations [(B, d_i)]."""

    @abstractmethod
    def observe(
        self,
        obs: list[np.ndarray],
        actions: np.ndarray,
        reward: np.ndarray,
        next_obs: list[np.ndarray],
        done: np.ndarray,
    ) -> list[UpdateRecord]:
        """Record B transitions; perform the gradient steps now due; return their records."""

    def begin_episodes(self, num_envs: int, explore: bool) -> None:  # noqa: B027
        """Called after every reset, before the first ``act`` of a batch of ``num_envs``
        episodes (training with ``explore=True``, evaluation with False): recurrent learners
        zero their hidden states here."""

    def end_episodes(self, episodes_done: int, returns: np.ndarray) -> list[UpdateRecord]:
        """Called when a batch of training episodes ends (``episodes_done`` counts all so far,
        ``returns`` (B,) are the batch's); returns the records of gradient steps taken here
        (on-policy methods train on the finished rollout)."""
        return []

    def hyperparameters(self) -> dict[str, float]:
        """The hyperparameters in force, ``hyperparameter_names`` read from the config."""
        return {k: float(getattr(self.config, k)) for k in self.hyperparameter_names}

    @abstractmethod
    def policy_state_dict(self) -> dict[str, torch.Tensor]:
        """The decentralised policies' weights (loadable with ``weights_only=True``)."""

    def load_policy_state_dict(self, state: dict[str, torch.Tensor]) -> None:
        """Load :meth:`policy_state_dict`'s weights to act with them (``ugvbench eval``):
        ``<module>.<name>`` entries into that module, a bare ``<name>`` into that tensor. A
        :class:`ValueError` when the policy was trained on observations of other sizes."""
        dims = state.get("obs_dims")
        if dims is not None and tuple(dims.tolist()) != tuple(self.spec.obs_dims):
            raise ValueError(
                f"the policy acts on observations of sizes {tuple(dims.tolist())}, this "
                f"environment gives {tuple(self.spec.obs_dims)}: another number of vehicles, "
                "targets or obstacles"
            )
        modules: dict[str, dict[str, torch.Tensor]] = {}
        for key, value in state.items():
            head, _, rest = key.partition(".")
            if rest:
                modules.setdefault(head, {})[rest] = value
            elif key != "obs_dims":
                with torch.no_grad():
                    getattr(self, key).copy_(value)
        for head, weights in modules.items():
            getattr(self, head).load_state_dict(weights)

    def state_dict(self) -> dict[str, Any]:
        """Everything the next step depends on (networks, targets, optimisers, replay,
        generators, counters, a controller's state), as tensors and plain values
        (:func:`ugvbench.algos.core.state.capture`; loadable with ``weights_only=True``)."""
        return capture(self, exclude=self.checkpoint_exclude)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from :meth:`state_dict`'s tree; the learner was built with the same spec,
        config and seed."""
        restore(self, state)

    @classmethod
    def planned_updates(cls, config: Any, episodes: int, num_envs: int, max_steps: int) -> int:
        """Gradient steps a run of ``episodes`` episodes takes, from the config alone."""
        return 0

    @classmethod
    def uses_discrete_actions(cls, config: Any) -> bool:
        """Whether a learner of this config acts over discrete moves (the loop builds the
        environment to suit): ``discrete_actions``, unless the method lets its config choose."""
        return cls.discrete_actions

    def records(self, values: dict[str, torch.Tensor]) -> list[UpdateRecord]:
        """One record per agent of the gradient step just taken (``self.updates``).

        Each value is (A,) or (A, k) with the agents first (k is averaged: twin critics);
        every key must be a loss of :data:`RECORD_COLUMNS` or a declared ``record_columns``.
        """
        a = self.spec.n_agents
        for k, v in values.items():
            if k not in self._record_keys:
                raise ValueError(f"{self.name}: record column {k!r} is not in record_columns")
            if v.shape[0] != a:
                raise ValueError(f"{k}: agents must come first, got {tuple(v.shape)}")
        per_agent = {k: v.reshape(a, -1).mean(-1).tolist() for k, v in values.items()}
        return [
            {"update": self.updates, "agent": i, **{k: v[i] for k, v in per_agent.items()}}
            for i in range(a)
        ]


class FixedPolicy(Learner):
    """A reference policy: it acts by a fixed rule and never updates (``trains`` False)."""

    trains: ClassVar[bool] = False

    def observe(self, obs, actions, reward, next_obs, done) -> list[UpdateRecord]:
        """Counts transitions; no update."""
        self.transitions += len(actions)
        return []

    def policy_state_dict(self) -> dict[str, torch.Tensor]:
        """Nothing learnt: only the agents' observation sizes."""
        return {"obs_dims": torch.tensor(self.spec.obs_dims)}


class OffPolicyLearner(Learner):
    """openai/maddpg's cadence: one gradient step per agent every ``update_every`` environment
    transitions, once the buffer holds ``learning_starts`` of them. Steps that fall due before
    learning starts are skipped, as in openai/maddpg; the count is per transition, so it does
    not depend on how many environments B are stepped together.

    Subclasses give :meth:`make_buffer` (built into ``self.buffer`` by this constructor) and
    :meth:`update` (one gradient step on a minibatch, returning its record values);
    :meth:`stored_actions` may change what the replay keeps of the actions.
    """

    buffer: Any

    def __init__(self, spec: EnvSpec, config: Any, seed: int) -> None:
        super().__init__(spec, config, seed)
        self._ticks = 0
        self.buffer = self.make_buffer()

    @classmethod
    def replay_fill(cls, config: Any, before: int, step: int, num_envs: int, max_steps: int) -> int:
        """Transitions the replay holds after ``step`` (1..max_steps) steps of a batch of
        ``num_envs`` episodes that began with ``before`` observed: each one as it comes, up to
        the replay's capacity (``buffer_size``)."""
        return min(before + step * num_envs, config.buffer_size)

    @classmethod
    def planned_updates(cls, config: Any, episodes: int, num_envs: int, max_steps: int) -> int:
        """The gradient steps :meth:`updates_due` gives over a run, counted step by step with the
        replay's fill (:meth:`replay_fill`), so exact for replays that store with a lag."""
        total, done, ticks = 0, 0, 0
        while done < episodes:
            b = min(num_envs, episodes - done)
            before = done * max_steps
            for step in range(1, max_steps + 1):
                stored = cls.replay_fill(config, before, step, b, max_steps)
                due, ticks = cls._due(config, before + step * b, ticks, stored)
                total += due
            done += b
        return total

    @abstractmethod
    def make_buffer(self) -> Any:
        """The replay: ``add(obs, act, rew, next_obs, done)``, ``sample(n, rng)``, ``len``."""

    @abstractmethod
    def update(self, batch: Any) -> dict[str, torch.Tensor]:
        """One gradient step of every agent on ``batch``; the values to record (:meth:`records`)."""

    def stored_actions(self, actions: np.ndarray) -> np.ndarray:
        """What the replay keeps of the actions (B, A, act_dim): the actions themselves."""
        return actions

    def observe(self, obs, actions, reward, next_obs, done) -> list[UpdateRecord]:
        """Store B transitions and take the gradient steps now due (``update_every``)."""
        stored = self.stored_actions(actions)
        self.buffer.add(self.joint(obs), stored, reward, self.joint(next_obs), done)
        records: list[UpdateRecord] = []
        for _ in range(self.updates_due(len(actions), len(self.buffer))):
            batch = self.buffer.sample(self.config.batch_size, self.rng)
            records += self.records(self.update(batch))
        return records

    def updates_due(self, n_new: int, buffer_size: int) -> int:
        """Count ``n_new`` transitions; return how many gradient steps to take now.

        A step falls due at every multiple of ``update_every`` transitions from the one at
        which the buffer first holds ``learning_starts`` transitions; so the total does not
        depend on how many transitions arrive at once.
        """
        self.transitions += n_new
        due, self._ticks = self._due(self.config, self.transitions, self._ticks, buffer_size)
        return due

    @staticmethod
    def _due(config: Any, transitions: int, ticks_before: int, buffer_size: int) -> tuple[int, int]:
        """(steps due, ticks counted) after ``transitions``, ``ticks_before`` counted so far."""
        ue, ls = config.update_every, config.learning_starts
        ticks = transitions // ue
        first = -(-ls // ue)  # the first tick with a full enough buffer
        due = ticks - max(ticks_before, first - 1)
        return (max(due, 0) if buffer_size >= ls else 0), ticks
