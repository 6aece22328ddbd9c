"""Pictures of a CommNav state: the vehicles over the mean-SIR map, as an RGB array.

:class:`FrameDrawer` draws one state (UGVs each in its own colour with its trail and its SIR,
the mobile BSs, targets, obstacles, the fixed sites) over the mean SIR of eq. 1-4 with the
mobile BS where it is, and returns the picture as an ``(H, W, 3)`` uint8 array. The PettingZoo
environment's ``render_mode="rgb_array"`` and ``ugvbench render episode`` both use it, so an
episode looks the same in a user's recorder and in the project's GIFs. Matplotlib's Agg canvas
is used directly (no pyplot, no display).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ugvbench.env.config import CommNavConfig
from ugvbench.env.radio import RadioModel, grid_points

__all__ = [
    "ENTITY_COLOURS",
    "UGV_COLOURS",
    "FrameDrawer",
    "close_window",
    "has_display",
    "show_frame",
    "sir_image_style",
]

#: One colour per kind of entity; the report's figures draw them alike (``style.PALETTE``).
ENTITY_COLOURS: dict[str, str] = {
    "ugv": "#1f5fbf",  # blue circles
    "mobile_bs": "#8c510a",  # brown
    "obstacle": "#111111",  # black circles
    "target": "#d7191c",  # red circles
    "site": "#0b2e6f",  # dark blue five-pointed stars
}
#: One colour per UGV where vehicles are told apart (the frames here, the report's Fig. 8):
#: dark, saturated hues that stand out on the SIR map and from the BS's brown.
UGV_COLOURS: tuple[str, ...] = (
    ENTITY_COLOURS["ugv"],
    "#009E73",
    "#CC79A7",
    "#E69F00",
    "#56B4E9",
    "#000000",
)


def sir_image_style(config: CommNavConfig) -> dict[str, Any]:
    """``imshow`` arguments of a mean-SIR map behind vehicles (the frames here, Fig. 8): the
    clip range of eq. 5 on a red-blue scale, faded so that the vehicles stand out."""
    return {
        "cmap": "RdBu_r",
        "vmin": config.sir_clip_low_db,
        "vmax": config.sir_clip_high_db,
        "alpha": 0.55,
        "interpolation": "bilinear",
    }


class FrameDrawer:
    """Draws CommNav states of one config; ``size`` pixels a side, the SIR map on a
    ``grid`` x ``grid`` lattice (recomputed each frame: the mobile BS moves)."""

    def __init__(self, config: CommNavConfig, size: int = 480, grid: int = 90) -> None:
        self.config = config
        self.size, self.grid = int(size), int(grid)
        self.model = RadioModel(config)
        self._points = grid_points(self.grid, config.arena_half)

    def sir_map(self, bs: np.ndarray) -> np.ndarray:
        """Mean SIR (dB) on the lattice with the mobile BSs at ``bs`` (W, 2)."""
        sites = self.model.site_positions(np.asarray(bs, dtype=np.float64).reshape(-1, 2))
        power = self.model.mean_power_mw(self._points, sites)
        return self.model.sir_db(power).reshape(self.grid, self.grid)

    def draw(
        self,
        ugvs: np.ndarray,
        bs: np.ndarray,
        targets: np.ndarray,
        obstacles: np.ndarray,
        sir_db: Sequence[float] | np.ndarray,
        trails: Sequence[np.ndarray] = (),
        title: str = "",
    ) -> np.ndarray:
        """One frame: positions (N, 2) km of each kind, each UGV's SIR (dB), its path so far
        (``trails[i]``, (T, 2)) and a title; an (H, W, 3) uint8 array."""
        from matplotlib import patheffects
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
        from matplotlib.patches import Circle, Rectangle

        c = self.config
        half, margin = c.arena_half, 0.12 * c.arena_half
        dpi = 100
        fig = Figure(figsize=(self.size / dpi, self.size / dpi), dpi=dpi)
        canvas = FigureCanvasAgg(fig)
        ax = fig.add_axes((0.0, 0.0, 1.0, 0.93))
        bs = np.asarray(bs).reshape(-1, 2)
        ax.imshow(
            self.sir_map(bs),
            extent=(-half, half, -half, half),
            origin="lower",
            **sir_image_style(c),
        )
        ax.add_patch(Rectangle((-half, -half), 2 * half, 2 * half, fill=False, lw=0.8))
        sites = self.model.fixed_sites
        colours = ENTITY_COLOURS
        ax.plot(sites[:, 0], sites[:, 1], "*", ms=9, mfc=colours["site"], mec="white", mew=0.6)

        def circles(xy: np.ndarray, r: float, colour: str, z: float) -> None:
            for x, y in np.asarray(xy).reshape(-1, 2):
                ax.add_patch(Circle((x, y), r, fc=colour, ec="white", lw=0.7, zorder=z))

        def label(text: str, xy: tuple[float, float], colour: str, dy: float) -> None:
            ax.annotate(
                text,
                xy,
                xytext=(5, dy),
                textcoords="offset points",
                color=colour,
                fontsize=8,
                fontweight="bold",
                zorder=6,
                path_effects=[patheffects.withStroke(linewidth=2.5, foreground="white")],
            )

        circles(obstacles, c.obstacle_radius, colours["obstacle"], 3)
        circles(targets, c.target_radius, colours["target"], 3)
        for i, (x, y) in enumerate(np.asarray(ugvs).reshape(-1, 2)):
            colour = UGV_COLOURS[i % len(UGV_COLOURS)]
            if i < len(trails) and len(trails[i]) > 1:
                ax.plot(trails[i][:, 0], trails[i][:, 1], color=colour, lw=1.4, zorder=4)
            circles(np.array([x, y]), c.ugv_radius, colour, 5)
            label(f"{i + 1}: {float(sir_db[i]):.0f} dB", (x, y), colour, 5)
        side, brown = 2 * c.bs_radius, colours["mobile_bs"]
        for x, y in bs:  # the mobile BS: a square, labelled, apart from the round targets
            corner = (x - side / 2, y - side / 2)
            ax.add_patch(Rectangle(corner, side, side, fc=brown, ec="white", lw=0.9, zorder=5))
            label("BS", (x, y), brown, -11)
        lim = half + margin
        ax.set_xlim(-lim, lim)
        ax.set_ylim(-lim, lim)
        ax.set_aspect("equal")
        ax.set_axis_off()
        fig.text(0.5, 0.965, title, ha="center", va="center", fontsize=9)
        canvas.draw()
        frame = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        return frame


def has_display() -> bool:
    """Whether a window can be opened (an X or Wayland display, or not Linux)."""
    import os
    import sys

    if not sys.platform.startswith("linux"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


_WINDOW: dict[str, object] = {}


def show_frame(frame: np.ndarray, fps: float) -> None:
    """Show ``frame`` in a matplotlib window (``render_mode="human"``); nothing on a machine
    without a display."""
    if not has_display():
        return
    import matplotlib.pyplot as plt

    if "image" not in _WINDOW:
        fig, ax = plt.subplots(figsize=(frame.shape[1] / 100, frame.shape[0] / 100))
        ax.set_axis_off()
        _WINDOW.update(figure=fig, image=ax.imshow(frame))
        plt.show(block=False)
    else:
        _WINDOW["image"].set_data(frame)  # type: ignore[attr-defined]
    plt.pause(1.0 / fps)


def close_window() -> None:
    """Close the human-mode window, if one is open."""
    if "figure" in _WINDOW:
        import matplotlib.pyplot as plt

        plt.close(_WINDOW.pop("figure"))  # type: ignore[arg-type]
        _WINDOW.clear()
