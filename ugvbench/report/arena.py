"""Drawing the CommNav arena: entity circles, site stars, square km axes, legend markers.

Shared by the environment's figures (Fig. 2, Fig. 4) and the path maps of trained policies
(Fig. 8), so that every figure draws a UGV, a BS, an obstacle and a target alike.
"""

from __future__ import annotations

import string

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

from ugvbench.report.style import PALETTE

__all__ = [
    "arena_axes",
    "draw_circles",
    "draw_sites",
    "entity_paths",
    "legend_marker",
    "num",
    "panel_label",
]


def entity_paths(
    episode: pd.DataFrame, entity: str, columns: tuple[str, ...] = ("x", "y")
) -> np.ndarray:
    """One episode's entities of a kind from the trajectories table, by index and step:
    (N, T, len(columns)); (0, 0, len(columns)) where the episode has none."""
    e = episode[episode.entity == entity].sort_values(["index", "step"])
    if e.empty:
        return np.zeros((0, 0, len(columns)))
    n = e["index"].nunique()
    return e[list(columns)].to_numpy().reshape(n, -1, len(columns))


def draw_circles(ax: Axes, centres: np.ndarray, radius: float, color: str, zorder: float) -> None:
    """Filled circles of true radius ``radius`` (km) at ``centres`` (N, 2)."""
    for x, y in np.asarray(centres).reshape(-1, 2):
        ax.add_patch(
            Circle(
                (x, y), radius, facecolor=color, edgecolor=PALETTE["edge"], lw=0.7, zorder=zorder
            )
        )


def draw_sites(ax: Axes, sites: np.ndarray, size: float = 11.0) -> None:
    """Cellular sites (N, 2) as five-pointed stars."""
    ax.plot(
        sites[:, 0],
        sites[:, 1],
        ls="none",
        marker="*",
        ms=size,
        mfc=PALETTE["site"],
        mec=PALETTE["edge"],
        mew=0.7,
        zorder=6,
    )


def arena_axes(ax: Axes, half: float, margin: float = 0.0) -> None:
    """Equal-aspect axes over the arena ``[-half, half]^2`` with five ticks a side."""
    lim = half + margin
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ticks = np.linspace(-half, half, 5)
    ax.set_xticks(ticks)
    ax.set_yticks(ticks)
    ax.set_xticklabels([num(t, "g") for t in ticks])
    ax.set_yticklabels([num(t, "g") for t in ticks])


def num(value: float, spec: str = ".2f") -> str:
    """``value`` formatted with a true minus sign and no negative zero."""
    text = format(float(value), spec)
    if float(text) == 0.0:
        text = text.lstrip("-")
    return text.replace("-", "\u2212")


def legend_marker(color: str, marker: str = "o", size: float = 7.0, label: str = "") -> Line2D:
    """A marker-only legend handle."""
    return Line2D(
        [], [], ls="none", marker=marker, ms=size, mfc=color, mec="0.4", mew=0.5, label=label
    )


def panel_label(k: int) -> str:
    """Panel letters a, b, ..., z, aa, ab, ..."""
    letters = string.ascii_lowercase
    return letters[k] if k < len(letters) else f"{letters[k // 26 - 1]}{letters[k % 26]}"
