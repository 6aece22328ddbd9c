"""Batched MPE point-mass physics (SPEC section 1), arrays shaped (B, entities, 2).

This is mpe2's ``World.step`` written as one array program over a batch of worlds:

- soft contact force between every colliding pair (i, j),
  ``F = contact_force * margin * logaddexp(0, -(dist - (r_i + r_j)) / margin) * delta / dist``,
  +F on i and -F on j, each only if movable;
- integration ``pos += vel * dt; vel *= 1 - damping; vel += F / m * dt``, then the optional
  ``max_speed`` clip.

Pair quantities live on a (vehicle, point) grid that the core shares with its reward and
observations: row i holds every point of the world relative to vehicle i, so the force on a
vehicle sums its row (a pair of vehicles is evaluated once in each row, with the same
magnitude) and the collisions count each pair once. Only the grid cells within 50 margins of
contact are evaluated, so no Python loop or matrix product runs over pairs. Obstacles never
push each other and never move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Physics", "PhysicsParams"]


@dataclass(frozen=True)
class PhysicsParams:
    """mpe2's world constants [M]."""

    dt: float = 0.1
    damping: float = 0.25
    mass: float = 1.0
    contact_force: float = 100.0
    contact_margin: float = 1e-3
    max_speed: float | None = None


class Physics:
    """Contact forces and integration for vehicles among points that may collide.

    The grid has one row per vehicle (V, the entities that may move) and one column per point
    of the world (N): ``radii`` (N,) and ``collide`` (N,) describe the points, vehicle i is
    column ``first_vehicle + i``, ``movable`` (V,) says which vehicles move. The core passes
    ``rel`` (B, V, N), each point minus the vehicle as complex numbers ``x + 1j y``, and
    ``dist`` (B, V, N), their lengths.
    """

    def __init__(
        self,
        radii: np.ndarray,
        collide: np.ndarray,
        first_vehicle: int,
        movable: np.ndarray,
        params: PhysicsParams,
    ) -> None:
        self.params = params
        self.radii = np.asarray(radii, dtype=np.float64)
        self.movable = np.asarray(movable, dtype=bool)
        collide = np.asarray(collide, dtype=bool)
        v, n = len(self.movable), len(self.radii)
        i = first_vehicle + np.arange(v)[:, None]  # the column of each vehicle
        j = np.arange(n)[None, :]
        rsum = self.radii[i] + self.radii[j]
        both = collide[i] & collide[j]
        #: r_i + r_j where point j pushes vehicle i (not itself, only if i moves), else -inf
        self.contact_rsum = np.where(both & (i != j) & self.movable[:, None], rsum, -np.inf)
        #: r_i + r_j for each colliding pair once (j after i), else -inf
        self.pair_rsum = np.where(both & (j > i), rsum, -np.inf)
        self._moving = self.movable[:, None].astype(np.float64)  # (V, 1) mask on the forces
        self._all_movable = bool(self.movable.all())

    def contact_forces(self, rel: np.ndarray, dist: np.ndarray) -> np.ndarray | None:
        """mpe2's soft contact force on each vehicle, (B, V, 2); None where no pair is near.

        The softplus ``logaddexp(0, z)``, ``z = (r_i + r_j - dist) / margin``, is evaluated only
        where ``z > -50``; elsewhere it is below 2e-22 and taken as 0 (a force under 1e-23, far
        below float tolerance of mpe2).
        """
        p = self.params
        z = self.contact_rsum - dist
        z /= p.contact_margin
        near = (z > -50.0).ravel().nonzero()[0]  # flat indices into the (B, V, N) grid
        if near.size == 0:
            return None
        b, v, n = dist.shape
        scale = np.logaddexp(0.0, z.take(near))
        scale *= -p.contact_force * p.contact_margin
        scale /= dist.take(near)
        push = rel.take(near) * scale  # F_i = -sum_j c k softplus_ij rel_ij / d_ij
        row = near // n  # (world, vehicle) of each near pair
        force = np.empty((b, v, 2))
        force[..., 0] = np.bincount(row, weights=push.real, minlength=b * v).reshape(b, v)
        force[..., 1] = np.bincount(row, weights=push.imag, minlength=b * v).reshape(b, v)
        return force

    def integrate(self, pos: np.ndarray, vel: np.ndarray, force: np.ndarray) -> None:
        """Advance the vehicles' ``pos`` and ``vel`` (B, V, 2) in place under ``force``."""
        p = self.params
        pos += vel * p.dt  # immovable vehicles have zero velocity: their mask is on the force
        vel *= 1.0 - p.damping
        force /= p.mass
        force *= p.dt
        if not self._all_movable:
            force *= self._moving
        vel += force
        if p.max_speed is not None:
            speed = np.sqrt(vel[..., 0] ** 2 + vel[..., 1] ** 2)[..., None]
            vel *= np.where(speed > p.max_speed, p.max_speed / np.maximum(speed, 1e-12), 1.0)
