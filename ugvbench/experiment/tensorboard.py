"""TensorBoard logs of a run (``--tensorboard DIR`` on ``train`` and ``run``).

Written with torch's :class:`torch.utils.tensorboard.SummaryWriter` (the ``tensorboard``
package's event format; ``tensorboard --logdir DIR`` opens it). The x axis is training
episodes. After every batch of episodes:

- ``train/<metric>``: the batch's mean of each episode metric (return, comm_return,
  targets_covered, final_distance, ...; SPEC 6);
- ``loss/<name>``: the mean over the batch's gradient steps and agents of each loss and
  record column (critic_loss, actor_loss, a method's own: entropy, q_taken, ...);
- ``hp/<name>``: the hyperparameters in force (GA-MADDPG's genes as they change);

and after every evaluation ``eval/<metric>``: the evaluation episodes' mean. A resumed run's
writer purges what the interrupted one logged after its checkpoint, so the curves have no
doubled segment.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["TensorBoardLog"]

#: Episode-table columns that are not metrics.
_NOT_METRICS = frozenset({"episode", "wall_s"})
#: Update-table columns that are not losses or records.
_NOT_RECORDS = frozenset({"update", "agent", "transitions"})


def _means(rows: list[dict[str, Any]], skip: frozenset[str]) -> dict[str, float]:
    """Each numeric column's mean over ``rows`` (NaN entries ignored; absent if all NaN)."""
    keys = {k for r in rows for k in r if k not in skip}
    out = {}
    for k in sorted(keys):
        values = [float(r[k]) for r in rows if isinstance(r.get(k), int | float)]
        finite = [v for v in values if math.isfinite(v)]
        if finite:
            out[k] = float(np.mean(finite))
    return out


class TensorBoardLog:
    """A run's TensorBoard writer; ``start``: episodes already done (a resumed run)."""

    def __init__(self, folder: Path, start: int = 0) -> None:
        from torch.utils.tensorboard import SummaryWriter

        self.folder = Path(folder)
        # what was logged after the checkpoint (steps beyond ``start``) is purged
        self.writer = SummaryWriter(str(self.folder), purge_step=start + 1 if start else None)

    def batch(
        self, done: int, episodes: list[dict[str, Any]], updates: list[dict[str, Any]]
    ) -> None:
        """Log one batch of training episodes and its gradient steps at ``done`` episodes."""
        for k, v in _means(episodes, _NOT_METRICS).items():
            group = "hp" if k.startswith("hp_") else "train"
            self.writer.add_scalar(f"{group}/{k.removeprefix('hp_')}", v, done)
        for k, v in _means(updates, _NOT_RECORDS).items():
            if not k.startswith("hp_"):
                self.writer.add_scalar(f"loss/{k}", v, done)

    def evaluation(self, done: int, rows: list[dict[str, Any]]) -> None:
        """Log one evaluation's episodes at ``done`` training episodes."""
        skip = frozenset({"eval_round", "after_episodes", "eval_episode"})
        for k, v in _means(rows, skip).items():
            self.writer.add_scalar(f"eval/{k}", v, done)

    def close(self) -> None:
        """Flush and close the event file."""
        self.writer.close()
