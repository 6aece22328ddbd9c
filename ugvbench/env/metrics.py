"""Episode metrics of SPEC section 6, accumulated from the per-step :class:`StepInfo`.

``return`` (sum of r_t), ``return_per_agent`` (the mean over agents of their returns: the same,
since the team reward is every agent's; a PettingZoo environment's agents have their own),
``comm_return`` (sum of the comm term), ``mean_sir_db`` (mean over
UGV-steps), ``outage_rate`` (share of UGV-steps with SIR below the outage threshold),
``collisions`` (sum of n_coll), ``outside`` (UGV-steps outside the arena), ``final_distance``
(the distance term at the last step) and ``targets_covered`` (at the last step).

Reward version 2 adds where the mobile BS went (:data:`BS_METRICS`): ``bs_outside`` (BS-steps
outside the arena), ``bs_final_outside`` (mobile BSs outside at the last step) and
``bs_final_ugv_distance`` (the mean distance from the mobile BSs to the UGVs at the last step).
A version-1 run records the metrics of its time alone, so its tables are those it was stored
with (:data:`EPISODE_METRICS_V1`).
"""

from __future__ import annotations

import numpy as np

from ugvbench.env.core import StepInfo

__all__ = ["BS_METRICS", "EPISODE_METRICS", "EPISODE_METRICS_V1", "EpisodeAccumulator"]

#: The episode metrics of reward version 1 (and of other environments), in table order.
EPISODE_METRICS_V1 = (
    "return",
    "return_per_agent",
    "comm_return",
    "mean_sir_db",
    "outage_rate",
    "collisions",
    "outside",
    "final_distance",
    "targets_covered",
)
#: Where the mobile BS went: recorded from reward version 2 on.
BS_METRICS = ("bs_outside", "bs_final_outside", "bs_final_ugv_distance")
#: Names of every episode metric, in the order the tables store them.
EPISODE_METRICS = (*EPISODE_METRICS_V1, *BS_METRICS)


class EpisodeAccumulator:
    """Sums the step quantities of a batch of B episodes; :meth:`result` gives SPEC 6's metrics.

    A step costs a few in-place additions: the SIR and the outages are summed per UGV, (B, M),
    and over the UGVs only when the result is asked for.
    """

    def __init__(self, num_envs: int, outage_db: float = 0.0, bs_metrics: bool = True) -> None:
        self.num_envs = num_envs
        self.outage_db = outage_db
        #: whether :meth:`result` reports :data:`BS_METRICS` (reward version 2 on)
        self.bs_metrics = bs_metrics
        self.reset()

    def reset(self) -> None:
        """Forget the episodes so far."""
        b = self.num_envs
        self.steps = 0
        self._return = np.zeros(b)
        self._comm = np.zeros(b)
        self._collisions = np.zeros(b)
        self._outside = np.zeros(b)
        self._bs_outside = np.zeros(b)
        self._sir_sum: np.ndarray | float = 0.0  # (B, M) after the first step
        self._outage: np.ndarray | int = 0
        self._ugv_steps = 0
        self._last: StepInfo | None = None

    def add(self, reward: np.ndarray, info: StepInfo) -> None:
        """Record one step of every environment."""
        self._return += reward
        self._comm += info.comm
        self._collisions += info.collisions
        self._outside += info.outside
        self._bs_outside += info.bs_outside
        self._sir_sum = self._sir_sum + info.sir_db
        self._outage = self._outage + (info.sir_db < self.outage_db)
        self._ugv_steps += info.sir_db.shape[-1]
        self.steps += 1
        self._last = info

    def result(self) -> dict[str, np.ndarray]:
        """The episode metrics, each an array (B,)."""
        if self._last is None:
            raise RuntimeError("no step recorded yet")
        n = max(self._ugv_steps, 1)
        last = self._last
        bs = {}
        if self.bs_metrics:
            bs = {
                "bs_outside": self._bs_outside.copy(),
                "bs_final_outside": np.asarray(last.bs_outside, dtype=np.float64).copy(),
                "bs_final_ugv_distance": np.asarray(last.bs_ugv_distance, np.float64).copy(),
            }
        return {
            "return": self._return.copy(),
            "return_per_agent": self._return.copy(),
            "comm_return": self._comm.copy(),
            "mean_sir_db": np.sum(self._sir_sum, axis=-1) / n,
            "outage_rate": np.sum(self._outage, axis=-1) / n,
            "collisions": self._collisions.copy(),
            "outside": self._outside.copy(),
            "final_distance": np.asarray(self._last.distance, dtype=np.float64).copy(),
            "targets_covered": np.asarray(self._last.covered, dtype=np.float64).copy(),
            **bs,
        }
