"""The batched CommNav core: B environments stepped as one numpy array program.

Entities, in this order along axis 1 of ``pos`` and ``vel`` (B, E, 2):
UGVs (M), mobile BSs (W), obstacles (O). Targets are a separate (B, K, 2) array: they do not
collide. Agents are the vehicles, UGVs first: ``ugv_0 .. ugv_{M-1}, bs_0 .. bs_{W-1}``.

One step (SPEC 1-5, paper eq. 1-8):
1. action forces (``sensitivity * a``, continuous ``a`` in [-1, 1]^2 or one of 5 moves) plus
   mpe2's soft contact forces, then integration (:mod:`ugvbench.env.physics`);
2. each UGV's SIR from the radio model (:mod:`ugvbench.env.radio`) with this step's fading;
3. the team reward of SPEC 5, given to every agent,
   ``r = w_comm sum_u q_u - w_dist sum_k min_u |p_u - target_k| - w_coll n_coll
   - w_bound sum_v bound(p_v)`` over the bounded vehicles (the UGVs in reward version 1, every
   vehicle in version 2);
4. observations (SPEC 4) and the per-step metrics of :class:`StepInfo`.

Every point of the world relative to every vehicle (and its length) is computed once per state
and shared: by the reward (nearest UGVs, collisions), the observations (one gather from a
per-environment row that holds the whole world) and the next step's contact forces.

Randomness: every environment of the batch owns a :class:`numpy.random.Generator`. A reset
draws, per environment, the UGV, target and obstacle positions and the fading of the whole
episode, so that ``step`` has no Python loop over environments or entities and the batch
equals B independent environments seeded alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ugvbench.env.config import CommNavConfig
from ugvbench.env.physics import Physics, PhysicsParams
from ugvbench.env.radio import RadioModel

__all__ = ["DISCRETE_MOVES", "CommNavCore", "SeedLike", "StepInfo"]

#: The 5 discrete moves of mpe2: no-op, -x, +x, -y, +y [M].
DISCRETE_MOVES = np.array([[0.0, 0.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])

_LN10 = float(np.log(10.0))

SeedLike = int | np.random.SeedSequence | Sequence[int | np.random.SeedSequence] | None


@dataclass(slots=True)
class StepInfo:
    """Per-step quantities of every environment, from which SPEC 6's episode metrics are built.

    Shapes: ``sir_db`` (B, M); all others (B,).
    """

    sir_db: np.ndarray  #: faded SIR of each UGV (dB), eq. 1
    comm: np.ndarray  #: communication term w_comm * sum_u q_u (eq. 6)
    distance: np.ndarray  #: sum over targets of the nearest UGV's distance (eq. 7)
    collisions: np.ndarray  #: pairs in contact that involve a vehicle (eq. 8's count)
    boundary: np.ndarray  #: the boundary term: simple_tag's penalty over the bounded vehicles
    outside: np.ndarray  #: UGVs outside the arena
    covered: np.ndarray  #: targets within cover_radius of a UGV
    bs_outside: np.ndarray  #: mobile BSs outside the arena
    bs_ugv_distance: np.ndarray  #: mean distance from the mobile BSs to the UGVs (NaN: no BS)


class CommNavCore:
    """B CommNav environments in lockstep (all episodes are ``max_steps`` long).

    ``reset`` returns the per-agent observations, a list of arrays (B, obs_dim_i) float32;
    ``step(actions)`` takes an array (B, n_agents, 2) (continuous) or (B, n_agents) of ints
    (discrete) and returns ``(obs, reward (B,), truncated: bool, StepInfo)``. After the step
    that truncates, call ``reset`` again.
    """

    def __init__(self, config: CommNavConfig, num_envs: int = 1) -> None:
        if int(num_envs) < 1:
            raise ValueError(f"num_envs: must be at least 1, got {num_envs}")
        c = config
        self.config = c
        self.num_envs = int(num_envs)
        self.n_ugvs, self.n_bs, self.n_obstacles = c.n_ugvs, c.n_bs, c.n_obstacles
        self.n_targets = c.n_targets
        self.n_vehicles = c.n_vehicles
        self.n_entities = c.n_vehicles + c.n_obstacles
        self.agents = [f"ugv_{i}" for i in range(c.n_ugvs)] + [f"bs_{i}" for i in range(c.n_bs)]
        self.n_agents = len(self.agents)

        # the physics grid: one row per vehicle, one column per point [targets | entities]
        radii = np.array(
            [c.target_radius] * c.n_targets
            + [c.ugv_radius] * c.n_ugvs
            + [c.bs_radius] * c.n_bs
            + [c.obstacle_radius] * c.n_obstacles
        )
        collide = np.arange(len(radii)) >= c.n_targets  # targets do not collide
        movable = np.array([True] * c.n_ugvs + [c.mobile_bs] * c.n_bs, dtype=bool)
        params = PhysicsParams(
            dt=c.dt,
            damping=c.damping,
            mass=c.mass,
            contact_force=c.contact_force,
            contact_margin=c.contact_margin,
            max_speed=c.max_speed,
        )
        self.physics = Physics(radii, collide, c.n_targets, movable, params)
        self.radio = RadioModel(c) if c.radio else None
        if self.radio is not None:  # sites as x + 1j y, (S, B): mobile BSs (each step), then ring
            ring = self.radio.fixed_sites @ np.array([1.0, 1j])
            self._zsites = np.zeros((c.n_sites, num_envs), dtype=np.complex128)
            self._zsites[c.n_bs :] = ring[:, None]
        self._bs_start = np.asarray(c.bs_start, dtype=np.float64).reshape(c.n_bs, 2)

        b, m, v, k, e = self.num_envs, c.n_ugvs, c.n_vehicles, c.n_targets, self.n_entities
        n = k + e  # points of the world: [targets | UGVs | BSs | obstacles]
        # Everything an observation or the state reads lives in one float64 row per environment,
        # so that all observations are one gather (SPEC 4): the points, the velocities, every
        # point relative to every vehicle, and SIR / 10; the row length is kept even so that
        # the complex views stay aligned.
        cols = {"points": 2 * n, "vel": 2 * e, "rel": 2 * v * n, "sir": m}
        start = dict(zip(cols, np.cumsum([0, *cols.values()])[:-1].tolist(), strict=True))
        width = sum(cols.values())
        self._world = np.zeros((b, width + width % 2))
        w = self._world

        def block(name: str) -> np.ndarray:
            return w[:, start[name] : start[name] + cols[name]]

        #: every point of the world, [targets | UGVs | BSs | obstacles], shaped (B, K + E, 2)
        self._points = block("points").reshape(b, n, 2)
        self.targets = self._points[:, :k]  # (B, K, 2) view
        self.pos = self._points[:, k:]  # (B, E, 2) view, entity order
        self.vel = block("vel").reshape(b, e, 2)
        # the same points as complex numbers x + 1j y (views): 2-D differences and distances
        # of broadcast pairs are then single array operations
        self._zpoints = self._points.view(np.complex128)[..., 0]  # (B, K + E)
        self._zpos = self._zpoints[:, k:]  # (B, E)
        #: every point relative to every vehicle, point - vehicle, (B, V, K + E) complex, and
        #: the distances: shared by the reward, the observations and the next step's forces
        self._rel = block("rel").view(np.complex128).reshape(b, v, n)
        self._dist = np.zeros((b, v, n))
        self._sir_obs = block("sir")  # SIR_dB / 10 as observed
        self.sir = np.zeros((b, m))

        # Observation gathers (SPEC 4), column indices into the world row. UGV u: its velocity,
        # position, SIR and every point but itself relative to it; BS w: its velocity and
        # position, the UGVs relative to it, every UGV's SIR, the obstacles relative to it.
        def xy(name: str, q: int) -> list[int]:
            return [start[name] + 2 * q, start[name] + 2 * q + 1]

        def rel(i: int, qs: list[int]) -> list[int]:
            return [x for q in qs for x in xy("rel", i * n + q)]

        sir = [start["sir"] + u for u in range(m)]
        gather = [
            xy("vel", u)
            + xy("points", k + u)
            + sir[u : u + 1]
            + rel(u, [q for q in range(n) if q != k + u])
            for u in range(m)
        ]
        gather += [
            xy("vel", i)
            + xy("points", k + i)
            + rel(i, list(range(k, k + m)))
            + sir
            + rel(i, list(range(k + v, n)))
            for i in range(m, v)
        ]
        self.obs_dims = [len(g) for g in gather]
        self._obs_take = np.array([x for g in gather for x in g], dtype=np.intp)
        ends = np.cumsum(self.obs_dims).tolist()
        self._obs_slices = [slice(a, z) for a, z in zip([0, *ends[:-1]], ends, strict=True)]
        self._state_take = np.array(
            list(range(start["points"] + 2 * k, start["points"] + 2 * n))  # positions
            + list(range(start["vel"], start["vel"] + 2 * e))
            + list(range(start["points"], start["points"] + 2 * k))  # targets
            + sir,
            dtype=np.intp,
        )
        # The per-environment sums of the reward and the metrics are one reduction: each term
        # is written into its rows of ``_terms`` (terms, B), then summed by segment.
        # the boundary penalty is computed for every vehicle; the reward sums the bounded ones
        # (SPEC 5: the UGVs in reward version 1, every vehicle in version 2)
        w = c.n_bs
        segments = {"q": m, "nearest": k, "covered": k, "collisions": v * n}
        segments |= {"boundary": 2 * m, "bs_boundary": 2 * w, "outside": m, "bs_outside": w}
        segments = {name: size for name, size in segments.items() if size}
        self._bs_bounded = c.bounded_vehicles > m
        bounds = np.cumsum([0, *segments.values()]).tolist()
        self._terms = np.zeros((bounds[-1], b))
        self._segment_starts = np.array(bounds[:-1], dtype=np.intp)
        self._segment = {name: i for i, name in enumerate(segments)}
        rows = {name: slice(bounds[i], bounds[i + 1]) for i, name in enumerate(segments)}
        self._q = self._terms[rows["q"]].T  # (B, M) views
        self._nearest = self._terms[rows["nearest"]].T if k else None  # (B, K)
        self._covered = self._terms[rows["covered"]].T if k else None
        self._contacts = self._terms[rows["collisions"]].T.reshape(b, v, n)
        self._boundary_terms = self._terms[rows["boundary"].start : bounds[-1]]  # and outside
        last = rows["bs_boundary"].stop if w else rows["boundary"].stop
        self._bound = self._terms[rows["boundary"].start : last].T  # (B, 2V): UGVs, then BSs
        outside_rows = slice(rows["outside"].start, bounds[-1])
        self._outside = self._terms[outside_rows].T  # (B, V)
        self._contact: np.ndarray | None = None  # this state's contact forces, for the next step
        self.t = 0
        self._fading: np.ndarray | None = None
        self._draws = np.empty((b, m + k + c.n_obstacles, 2))
        self._fade_draws: np.ndarray | None = None  # the buffer reset draws the fading into
        #: flat offset of (b, t = 0, u, cell 0) in a fading array (B, max_steps + 1, M, cells)
        self._fade_offset = (
            np.arange(b)[:, None] * ((c.max_steps + 1) * m * c.n_cells)
            + np.arange(m)[None, :] * c.n_cells
        )
        self._rngs: list[np.random.Generator] | None = None
        self._needs_reset = True

    # --- sizes -----------------------------------------------------------------------------
    @property
    def ugv_obs_dim(self) -> int:
        """vel 2 + pos 2 + SIR 1 + targets 2K + other vehicles 2(V-1) + obstacles 2O (SPEC 4)."""
        c = self.config
        return 5 + 2 * c.n_targets + 2 * (c.n_vehicles - 1) + 2 * c.n_obstacles

    @property
    def bs_obs_dim(self) -> int:
        """vel 2 + pos 2 + UGVs 2M + UGV SIRs M + obstacles 2O (SPEC 4)."""
        c = self.config
        return 4 + 3 * c.n_ugvs + 2 * c.n_obstacles

    # --- reset -----------------------------------------------------------------------------
    def _generators(self, seed: SeedLike) -> list[np.random.Generator]:
        b = self.num_envs
        if seed is None:
            return self._rngs or [np.random.default_rng() for _ in range(b)]
        if isinstance(seed, int | np.integer | np.random.SeedSequence):
            root = (
                seed
                if isinstance(seed, np.random.SeedSequence)
                else np.random.SeedSequence(int(seed))
            )
            return [np.random.default_rng(s) for s in root.spawn(b)]
        seeds = list(seed)
        if len(seeds) != b:
            raise ValueError(f"seed: got {len(seeds)} seeds for {b} environments; give one each")
        return [np.random.default_rng(s) for s in seeds]

    def reset(self, seed: SeedLike = None) -> list[np.ndarray]:
        """Start a new episode in every environment and return the observations.

        ``seed``: an int or SeedSequence (environment b gets child b of it), a sequence of one
        seed per environment, or None to continue each environment's own random stream.
        """
        c = self.config
        self._rngs = self._generators(seed)
        m, k, v = c.n_ugvs, c.n_targets, c.n_vehicles
        draws = self._draws
        fading = None
        if c.radio and c.fading == "rayleigh":
            if self._fade_draws is None:
                self._fade_draws = np.empty((self.num_envs, c.max_steps + 1, m, c.n_cells))
            fading = self._fade_draws
        for i, rng in enumerate(
            self._rngs
        ):  # one loop over environments per episode, none per step
            rng.random(out=draws[i])
            if fading is not None:
                rng.standard_exponential(out=fading[i])
        draws = c.spawn_half * (2.0 * draws - 1.0)  # uniform in [-s, s)^2
        self.vel[:] = 0.0
        self.pos[:, :m] = draws[:, :m]
        self.pos[:, m:v] = self._bs_start
        self.pos[:, v:] = draws[:, m + k :]
        self.targets[:] = draws[:, m : m + k]
        self._fading = fading
        self.t = 0
        self._needs_reset = False
        self._derive(0)
        return self._observations()

    def set_state(
        self,
        pos: np.ndarray,
        vel: np.ndarray | None = None,
        targets: np.ndarray | None = None,
        fading: np.ndarray | None = None,
    ) -> list[np.ndarray]:
        """Put every environment in a hand-built state (tests, parity checks, figures).

        ``pos``/``vel`` (B, E, 2) in entity order, ``targets`` (B, K, 2), ``fading``
        (B, max_steps + 1, M, cells) or None for no fading. Starts a new episode at t = 0.
        """
        self.pos[:] = pos
        self.vel[:] = 0.0 if vel is None else vel
        self.vel[:, self.n_vehicles :] = 0.0  # immovable entities never move
        self.vel[:, : self.n_vehicles][:, ~self.physics.movable] = 0.0
        if targets is not None:
            self.targets[:] = targets
        if fading is not None:
            fading = np.array(fading, dtype=np.float64, order="C")
            expected = (self.num_envs, self.config.max_steps + 1, self.n_ugvs, self.config.n_cells)
            if fading.shape != expected:
                raise ValueError(f"fading: expected shape {expected}, got {fading.shape}")
        self._fading = fading
        self.t = 0
        self._needs_reset = False
        self._derive(0)
        return self._observations()

    # --- step ------------------------------------------------------------------------------
    def action_forces(self, actions: np.ndarray) -> np.ndarray:
        """Forces (B, n_agents, 2) from continuous or discrete actions [M]."""
        c = self.config
        a = np.asarray(actions)
        if c.continuous_actions:
            if a.shape != (self.num_envs, self.n_agents, 2):
                raise ValueError(
                    f"actions: expected shape {(self.num_envs, self.n_agents, 2)}, got {a.shape}"
                )
            return np.minimum(np.maximum(a, -1.0), 1.0) * c.sensitivity
        if a.shape != (self.num_envs, self.n_agents):
            raise ValueError(
                f"actions: expected shape {(self.num_envs, self.n_agents)}, got {a.shape}"
            )
        return DISCRETE_MOVES[a.astype(np.intp)] * c.sensitivity

    def step(self, actions: np.ndarray) -> tuple[list[np.ndarray], np.ndarray, bool, StepInfo]:
        """Advance every environment one step; see the module docstring for the order."""
        if self._needs_reset:
            raise RuntimeError("step() called before reset() or after the episode ended")
        c = self.config
        force = self.action_forces(actions)
        if self._contact is not None:
            force += self._contact
        v = self.n_vehicles
        self.physics.integrate(self.pos[:, :v], self.vel[:, :v], force)
        self.t += 1
        self._derive(self.t)
        reward, info = self._reward()
        truncated = self.t >= c.max_steps
        self._needs_reset = truncated
        return self._observations(), reward, truncated, info

    # --- pieces ----------------------------------------------------------------------------
    def _derive(self, t: int) -> None:
        """Quantities of the current state that reward, observations and the next step share."""
        k, v = self.n_targets, self.n_vehicles
        zp = self._zpoints
        np.subtract(zp[:, None, :], zp[:, k : k + v, None], out=self._rel)
        np.abs(self._rel, out=self._dist)
        self._contact = self.physics.contact_forces(self._rel, self._dist)
        self.sir = self._sir(t)
        np.divide(self.sir, 10.0, out=self._sir_obs)

    def _sir(self, t: int) -> np.ndarray:
        """Each UGV's SIR (B, M) in dB (eq. 1), cells laid out first: (site, sector, B, M).

        The serving cell's mean power is the maximum over cells; with fading, the faded total
        is one contraction with this step's gains and the serving cell's gain one gather.
        """
        if self.radio is None:
            return np.zeros((self.num_envs, self.n_ugvs))
        m, v = self.n_ugvs, self.n_vehicles
        zu = self._zpos[:, :m]  # (B, M)
        self._zsites[: self.n_bs] = self._zpos[:, m:v].T
        power = self.radio.cell_powers(zu[None] - self._zsites[:, :, None], sector_axis=1)
        power = power.reshape(-1, self.num_envs, m)  # (cells, B, M), cells site-major
        serving = power.max(axis=0)
        if self._fading is None:
            return self.radio.sir_from_powers(serving, power.sum(axis=0))
        index = power.argmax(axis=0)
        index += self._fade_offset
        n = m * self.config.n_cells
        gains = self._fading.reshape(-1)[t * n :]
        serving *= np.take(gains, index)
        total = np.einsum("cbm,bmc->bm", power, self._fading[:, t])
        return self.radio.sir_from_powers(serving, total)

    def _reward(self) -> tuple[np.ndarray, StepInfo]:
        """Team reward of SPEC 5 (paper eq. 6-8) and the step's metrics."""
        c = self.config
        k, m = self.n_targets, self.n_ugvs
        np.maximum(self.sir, c.sir_clip_low_db, out=self._q)
        np.minimum(self._q, c.sir_clip_high_db, out=self._q)  # q_u * sir_scale_db (eq. 6)
        if k:  # nearest UGV to each target (eq. 7), a running minimum over the UGVs
            np.copyto(self._nearest, self._dist[:, 0, :k])
            for u in range(1, m):
                np.minimum(self._nearest, self._dist[:, u, :k], out=self._nearest)
            np.less(self._nearest, c.cover_radius, out=self._covered)
        np.less(self._dist, self.physics.pair_rsum, out=self._contacts)  # eq. 8's pairs
        v = self.n_vehicles
        x = np.abs(self.pos[:, :v].reshape(self.num_envs, -1))  # (B, 2V): |coordinates|
        if x.max() < c.boundary_start:  # the common case: every vehicle well inside
            self._boundary_terms.fill(0.0)
        else:
            out = x > c.arena_half
            self.boundary_penalty(x, out, out=self._bound)
            np.logical_or(out[:, 0::2], out[:, 1::2], out=self._outside)
        sums = np.add.reduceat(self._terms, self._segment_starts, axis=0)
        seg = self._segment
        q = sums[seg["q"]]
        if c.reward_version >= 2 and c.radio:  # the shortfall below the high clip (SPEC 5)
            q = q - m * c.sir_clip_high_db
        comm = (c.w_comm / c.sir_scale_db) * q
        if k:
            distance = sums[seg["nearest"]]
            covered = sums[seg["covered"]].astype(np.int64)
        else:
            distance = np.zeros(self.num_envs)
            covered = np.zeros(self.num_envs, dtype=np.int64)
        collisions = sums[seg["collisions"]].astype(np.int64)
        boundary = sums[seg["boundary"]]
        outside = sums[seg["outside"]].astype(np.int64)
        if self.n_bs:
            bs_outside = sums[seg["bs_outside"]].astype(np.int64)
            if self._bs_bounded:
                boundary = boundary + sums[seg["bs_boundary"]]
            bs_ugvs = self._dist[:, m : self.n_vehicles, k : k + m].mean(axis=(1, 2))
        else:
            bs_outside = np.zeros(self.num_envs, dtype=np.int64)
            bs_ugvs = np.full(self.num_envs, np.nan)
        reward = comm - c.w_dist * distance - c.w_coll * collisions - c.w_bound * boundary
        info = StepInfo(
            self.sir, comm, distance, collisions, boundary, outside, covered, bs_outside, bs_ugvs
        )
        return reward, info

    def boundary_penalty(
        self, x: np.ndarray, outside: np.ndarray | None = None, out: np.ndarray | None = None
    ) -> np.ndarray:
        """mpe2 simple_tag's ``bound`` per coordinate ``x = |p|``: 0 below ``boundary_start``,
        then linear up to the arena edge, then ``min(exp(2 x - 2 a), 10)``.

        ``outside`` (``x > arena_half``) may be passed when the caller has it already; ``out``
        receives the result.
        """
        c = self.config
        a, s = c.arena_half, c.boundary_start
        pen = np.subtract(x, s, out=out)
        np.maximum(pen, 0.0, out=pen)
        pen *= 1.0 / (a - s) if a > s else 0.0
        outside = x > a if outside is None else outside
        if outside.any():
            np.copyto(pen, np.exp(np.minimum(2.0 * (x - a), _LN10)), where=outside)
        return pen

    def _observations(self) -> list[np.ndarray]:
        """Per-agent observations (SPEC 4), each (B, obs_dim) float32: one gather of the world."""
        obs = np.take(self._world, self._obs_take, axis=1).astype(np.float32)
        return [obs[:, s] for s in self._obs_slices]

    def state(self) -> np.ndarray:
        """Global state (B, S) float32: positions and velocities of all entities, targets, SIR."""
        return np.take(self._world, self._state_take, axis=1).astype(np.float32)
