"""The environment's two radio figures: the SIR map as the mobile BS moves, and the site layout.

- :func:`plot_radio_map`: analogue of the paper's Fig. 2 ("The results of changing
  communication in the environment as the mobile BS moves"): panels of the mean SIR of eq. 1
  (powers of eq. 2-4, no fading) over the arena while the mobile BS travels from the centre
  towards the lower right corner, with the UGVs, obstacles and targets of one seeded reset.
- :func:`plot_site_layout`: analogue of the paper's Fig. 4 ("Plan view of base station model
  distribution"): the seven three-sector sites (21 cells), the boresight of every sector and
  the best-server (serving cell) regions of the association rule of SPEC 3.
- :func:`draw_episode_paths`: one panel of the paper's Fig. 8 (an evaluation episode's UGV and
  BS paths over the radio map, with the BS where the episode ended), drawn as Fig. 2's panels
  are; the figure itself is the main comparison's
  (:mod:`ugvbench.report.studies.main_comparison`), with :func:`paths_legend`.
- :func:`write_radio_figures`: both figures, as ``fig02-radio-map.<fmt>`` and
  ``fig04-site-layout.<fmt>`` (``ugvbench render radio-map`` calls it).

The data behind the pictures are plain functions, so that tests and later reports can check
them: :func:`grid_axis`, :func:`sir_grid`, :func:`serving_cell_grid`, :func:`bs_path` and
:func:`scenario_layout`. Grids are indexed ``[row, col] = [y, x]``, both along
:func:`grid_axis` (cell centres; the grid covers the arena ``[-a, a]^2`` exactly).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.colors import to_rgb
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Rectangle

from ugvbench.env import CommNavConfig, CommNavCore, scenario_config
from ugvbench.env.radio import RadioModel, grid_axis, grid_points
from ugvbench.env.render import sir_image_style
from ugvbench.report.arena import (
    arena_axes,
    draw_circles,
    draw_sites,
    entity_paths,
    legend_marker,
    num,
    panel_label,
)
from ugvbench.report.style import (
    PALETTE,
    check_formats,
    new_figure,
    save_figure,
    style_context,
    ugv_colour,
)

__all__ = [
    "FIG_RADIO_MAP",
    "FIG_SITE_LAYOUT",
    "ScenarioLayout",
    "bs_path",
    "draw_episode_paths",
    "grid_axis",
    "paths_legend",
    "plot_radio_map",
    "plot_site_layout",
    "scenario_layout",
    "serving_cell_grid",
    "sir_grid",
    "write_radio_figures",
]

#: File stems of the two figures.
FIG_RADIO_MAP = "fig02-radio-map"
FIG_SITE_LAYOUT = "fig04-site-layout"

#: End of the mobile BS's path in Fig. 2: towards the lower right corner (paper section 2.5).
BS_PATH_END = (0.6, -0.6)

#: Cell borders of Fig. 4 are not drawn this close to a site (km): see plot_site_layout.
_MAST_MASK_KM = 0.05

#: Hues of the seven sites in the serving-cell map of Fig. 4 (light, colour-blind-safe).
_SITE_HUES = ("#8c510a", "#0072B2", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#D55E00")


# --- data ------------------------------------------------------------------------------------
#: The radio map's default colour scale (dB): the range the map spans between outage-deep cells
#: and the sites (version 1's reward clip); the reward's own clip does not change the figure.
SIR_RANGE_DB = (-10.0, 20.0)


def _config(config: CommNavConfig | None) -> CommNavConfig:
    return scenario_config("main") if config is None else config


def _bs_array(bs_pos: Sequence[float] | np.ndarray, config: CommNavConfig) -> np.ndarray:
    """Mobile BS positions as (W, 2); a single (x, y) pair is accepted for W = 1."""
    bs = np.asarray(bs_pos, dtype=np.float64)
    bs = bs.reshape(1, 2) if bs.shape == (2,) else bs
    if bs.ndim != 2 or bs.shape[-1] != 2 or bs.shape[0] != config.n_bs:
        raise ValueError(
            f"bs_pos: expected {config.n_bs} mobile BS position(s) shaped ({config.n_bs}, 2), "
            f"got shape {np.shape(bs_pos)}"
        )
    return bs


def _cell_powers(
    bs_pos: Sequence[float] | np.ndarray, n: int, config: CommNavConfig
) -> tuple[RadioModel, np.ndarray]:
    model = RadioModel(config)
    sites = model.site_positions(_bs_array(bs_pos, config))
    return model, model.mean_power_mw(grid_points(n, config.arena_half), sites)


def sir_grid(
    bs_pos: Sequence[float] | np.ndarray = (0.0, 0.0),
    n: int = 200,
    config: CommNavConfig | None = None,
) -> np.ndarray:
    """Mean SIR (dB; eq. 1 with the powers of eq. 2-4, no fading) on an n x n arena grid.

    ``bs_pos``: the mobile BS position(s), (x, y) or (W, 2) km. Returns (n, n) with
    ``sir[i, j]`` at ``(x[j], y[i])``, ``x = y = grid_axis(n, arena_half)``; one vectorised
    call of the radio model. With ``noise_dbm`` set in ``config`` it is the SINR.
    """
    cfg = _config(config)
    model, power = _cell_powers(bs_pos, n, cfg)
    return model.sir_db(power).reshape(int(n), int(n))


def serving_cell_grid(
    bs_pos: Sequence[float] | np.ndarray = (0.0, 0.0),
    n: int = 200,
    config: CommNavConfig | None = None,
) -> np.ndarray:
    """Index of the serving cell (largest mean power, SPEC 3) on an n x n arena grid.

    Cells are numbered site-major, mobile BS first: cell ``c`` is sector ``c % 3`` of site
    ``c // 3``. Indexed like :func:`sir_grid`; returns an int array (n, n).
    """
    cfg = _config(config)
    _, power = _cell_powers(bs_pos, n, cfg)
    return np.argmax(power, axis=-1).reshape(int(n), int(n))


def bs_path(
    n_steps: int = 12,
    start: Sequence[float] = (0.0, 0.0),
    end: Sequence[float] = BS_PATH_END,
) -> np.ndarray:
    """``n_steps`` mobile BS positions evenly spaced from ``start`` to ``end``, shaped (T, 2)."""
    if int(n_steps) < 1:
        raise ValueError(f"n_steps: need at least one BS position, got {n_steps}")
    s = np.linspace(0.0, 1.0, int(n_steps))[:, None] if n_steps > 1 else np.zeros((1, 1))
    return (1.0 - s) * np.asarray(start, dtype=np.float64) + s * np.asarray(end, dtype=np.float64)


@dataclass(frozen=True)
class ScenarioLayout:
    """Positions (km) of the entities after one seeded reset of a scenario."""

    ugvs: np.ndarray  # (M, 2)
    mobile_bs: np.ndarray  # (W, 2)
    obstacles: np.ndarray  # (O, 2)
    targets: np.ndarray  # (K, 2)


def scenario_layout(config: CommNavConfig | None = None, seed: int = 0) -> ScenarioLayout:
    """The UGVs, mobile BSs, obstacles and targets of ``CommNavCore.reset(seed)``."""
    cfg = _config(config)
    core = CommNavCore(cfg, num_envs=1)
    core.reset(seed=seed)
    pos = np.array(core.pos[0])
    m, v = cfg.n_ugvs, cfg.n_vehicles
    return ScenarioLayout(
        ugvs=pos[:m], mobile_bs=pos[m:v], obstacles=pos[v:], targets=np.array(core.targets[0])
    )


# --- Fig. 2 ----------------------------------------------------------------------------------
def plot_radio_map(
    config: CommNavConfig | None = None,
    seed: int = 0,
    bs_positions: np.ndarray | None = None,
    n: int = 200,
    ncols: int = 4,
    clim: tuple[float, float] | None = None,
) -> Figure:
    """Fig. 2 analogue: the mean SIR map (eq. 1-4, no fading) as the mobile BS moves.

    One panel per mobile BS position in ``bs_positions`` (T, 2) or (T, W, 2), by default 12
    positions from the start (the centre) to (0.6, -0.6), as the paper's panels (a)-(l). Red
    is good and blue poor communication on a shared colour scale ``clim`` (dB; by default
    :data:`SIR_RANGE_DB`, -10 to 20 dB, whatever the reward's clip); a dashed line marks the
    outage threshold. Fixed
    sites are stars, the mobile BS a brown circle with its path so far; the UGVs (blue),
    obstacles (black) and targets (red) of ``reset(seed)`` are drawn with their true radii.
    """
    cfg = _config(config)
    if cfg.n_bs < 1:
        raise ValueError("config: the radio map needs a mobile BS (n_bs >= 1)")
    half = cfg.arena_half
    if bs_positions is None:
        bs_positions = bs_path(12, start=cfg.bs_start[0])
    path = np.asarray(bs_positions, dtype=np.float64)
    path = path[:, None, :] if path.ndim == 2 else path
    if path.ndim != 3 or path.shape[1:] != (cfg.n_bs, 2):
        raise ValueError(
            f"bs_positions: expected shape (T, 2) or (T, {cfg.n_bs}, 2), "
            f"got {np.shape(bs_positions)}"
        )
    lo, hi = SIR_RANGE_DB if clim is None else clim
    layout = scenario_layout(cfg, seed)
    fixed = RadioModel(cfg).fixed_sites
    maps = [sir_grid(bs, n, cfg) for bs in path]
    vmin = min(float(m.min()) for m in maps)
    vmax = max(float(m.max()) for m in maps)
    extend = {(False, False): "neither", (True, False): "min", (False, True): "max"}.get(
        (vmin < lo, vmax > hi), "both"
    )

    t = len(path)
    ncols = max(1, min(int(ncols), t))
    nrows = -(-t // ncols)
    with style_context():
        fig = new_figure(figsize=(2.25 * ncols + 0.9, 2.3 * nrows + 0.45), layout="constrained")
        axes = fig.subplots(nrows, ncols, sharex=True, sharey=True, squeeze=False)
        xs = grid_axis(n, half)
        image = None
        for k, ax in enumerate(axes.flat):
            if k >= t:
                ax.set_axis_off()
                continue
            sir = maps[k]
            image = ax.imshow(
                sir,
                extent=(-half, half, -half, half),
                origin="lower",
                cmap="RdBu_r",
                vmin=lo,
                vmax=hi,
                interpolation="bilinear",
                zorder=0,
            )
            if sir.min() < cfg.outage_db < sir.max():
                ax.contour(
                    xs,
                    xs,
                    sir,
                    levels=[cfg.outage_db],
                    colors="k",
                    linewidths=0.5,
                    linestyles="--",
                    zorder=1,
                )
            trail = path[: k + 1, :, :]
            for w in range(cfg.n_bs):
                ax.plot(
                    trail[:, w, 0],
                    trail[:, w, 1],
                    color=PALETTE["mobile_bs"],
                    lw=1.0,
                    ls=":",
                    zorder=3,
                )
            draw_sites(ax, fixed, size=9.0)
            draw_circles(ax, layout.obstacles, cfg.obstacle_radius, PALETTE["obstacle"], 4)
            draw_circles(ax, layout.targets, cfg.target_radius, PALETTE["target"], 4)
            draw_circles(ax, layout.ugvs, cfg.ugv_radius, PALETTE["ugv"], 5)
            draw_circles(ax, path[k], cfg.bs_radius, PALETTE["mobile_bs"], 5)
            ax.add_patch(
                Rectangle((-half, -half), 2 * half, 2 * half, fill=False, lw=0.8, zorder=2)
            )
            arena_axes(ax, half)
            bs = path[k, 0]
            ax.set_title(f"({panel_label(k)}) step {k}: BS ({num(bs[0])}, {num(bs[1])})", pad=3)
            if k % ncols == 0:
                ax.set_ylabel("y (km)")
            if k // ncols == nrows - 1 or k + ncols >= t:
                ax.set_xlabel("x (km)")
                ax.xaxis.set_tick_params(labelbottom=True)
        assert image is not None
        cbar = fig.colorbar(
            image,
            ax=axes,
            location="right",
            shrink=0.85 if nrows > 1 else 1.0,
            extend=extend,
            aspect=10 * nrows + 5,
            pad=0.02,
        )
        cbar.set_label("SIR (dB)")
        handles = [
            legend_marker(PALETTE["ugv"], label="UGV"),
            legend_marker(PALETTE["mobile_bs"], label="mobile BS"),
            Line2D([], [], color=PALETTE["mobile_bs"], ls=":", lw=1.0, label="BS path"),
            legend_marker(PALETTE["obstacle"], size=9.0, label="obstacle"),
            legend_marker(PALETTE["target"], label="target"),
            legend_marker(PALETTE["site"], marker="*", size=10.0, label="fixed site"),
            Line2D([], [], color="k", ls="--", lw=0.6, label=f"{cfg.outage_db:g} dB (outage)"),
        ]
        fig.legend(handles=handles, loc="outside lower center", ncols=len(handles))
    return fig


# --- Fig. 4 ----------------------------------------------------------------------------------
def _cell_colours(n_sites: int, n_sectors: int) -> np.ndarray:
    """(n_sites * n_sectors, 3) faint RGB colours: one hue per site, one tint per sector."""
    tints = np.linspace(0.62, 0.84, n_sectors)  # share of white mixed in
    out = np.empty((n_sites * n_sectors, 3))
    for s in range(n_sites):
        hue = np.array(to_rgb(_SITE_HUES[s % len(_SITE_HUES)]))
        for q in range(n_sectors):
            out[s * n_sectors + q] = tints[q] + (1.0 - tints[q]) * hue
    return out


def plot_site_layout(
    config: CommNavConfig | None = None,
    bs_pos: Sequence[float] | np.ndarray | None = None,
    n: int = 400,
    show_cells: bool = True,
) -> Figure:
    """Fig. 4 analogue: plan view of the seven three-sector sites (SPEC 3; paper eq. 4).

    Every site is a dark blue five-pointed star with its index; site 0, the mobile BS (at
    ``bs_pos``, by default its start), also shows its vehicle as a brown circle. Arrows give
    the sector boresights (-120, 0, +120 degrees from +x), each tipped with its cell index
    (site-major, ``3 * site + sector``). With ``show_cells`` the arena is tinted by serving
    cell (largest mean power, eq. 2-4): one hue per site, one tint per sector, thin lines at
    the cell borders. Within 50 m of a site the map is hidden under a white disc (the brown
    vehicle for site 0): there the steep zenith angle puts a UGV in the nulls of the
    8-element array and specks of other cells win, real model behaviour too small to draw.
    """
    cfg = _config(config)
    half = cfg.arena_half
    model = RadioModel(cfg)
    bs = _bs_array(cfg.bs_start if bs_pos is None else bs_pos, cfg)
    sites = model.site_positions(bs)
    n_sec = model.n_sectors
    with style_context():
        fig = new_figure(figsize=(5.0, 5.5), layout="constrained")
        ax = fig.add_subplot()
        if show_cells:
            _, power = _cell_powers(bs, n, cfg)
            power_db = 10.0 * np.log10(power)  # (n * n, C)
            cells = np.argmax(power_db, axis=-1)
            ax.imshow(
                _cell_colours(len(sites), n_sec)[cells.reshape(n, n)],
                extent=(-half, half, -half, half),
                origin="lower",
                interpolation="nearest",
                zorder=0,
            )
            # Cell borders: the zero level of each cell's margin over its strongest rival,
            # left out under the masts, where the array nulls make specks no larger than a star.
            top2 = np.sort(power_db, axis=-1)[:, -2:]
            xs = grid_axis(n, half)
            pts = grid_points(n, half)
            near = np.min(np.linalg.norm(pts[:, None, :] - sites[None], axis=-1), axis=-1)
            under_mast = (near < _MAST_MASK_KM).reshape(n, n)
            for c in range(power_db.shape[-1]):
                rival = np.where(cells == c, top2[:, 0], top2[:, 1])
                margin = np.ma.masked_where(under_mast, (power_db[:, c] - rival).reshape(n, n))
                if margin.max() > 0.0:
                    ax.contour(
                        xs, xs, margin, levels=[0.0], colors="0.35", linewidths=0.6, zorder=1
                    )
        ax.add_patch(
            Rectangle(
                (-half, -half),
                2 * half,
                2 * half,
                fill=False,
                lw=1.0,
                ec=PALETTE["boundary"],
                zorder=2,
            )
        )
        arrow = 0.17 * half
        for s, (x, y) in enumerate(sites):
            for q, b in enumerate(model.boresights):
                tip = (x + arrow * np.cos(b), y + arrow * np.sin(b))
                ax.annotate(
                    "",
                    xy=tip,
                    xytext=(x, y),
                    arrowprops={
                        "arrowstyle": "-|>,head_length=0.35,head_width=0.18",
                        "color": PALETTE["site"],
                        "lw": 1.0,
                        "shrinkA": 4.0,
                        "shrinkB": 0.0,
                    },
                    zorder=4,
                )
                lx, ly = x + 1.28 * arrow * np.cos(b), y + 1.28 * arrow * np.sin(b)
                ax.text(
                    lx,
                    ly,
                    f"{s * n_sec + q}",
                    fontsize=6.5,
                    color="0.25",
                    ha="center",
                    va="center",
                    zorder=5,
                )
            ax.text(
                x - 0.075 * half,
                y,
                f"{s}",
                fontsize=9,
                fontweight="bold",
                color=PALETTE["site"],
                ha="right",
                va="center",
                zorder=7,
            )
        if show_cells:
            for x, y in sites[len(bs) :]:
                ax.add_patch(Circle((x, y), _MAST_MASK_KM, fc="white", ec="none", zorder=3))
        draw_circles(ax, bs, cfg.bs_radius, PALETTE["mobile_bs"], 5)
        draw_sites(ax, sites, size=14.0)
        arena_axes(ax, half, margin=0.04 * half)
        ax.set_xlabel("x (km)")
        ax.set_ylabel("y (km)")
        handles = [
            legend_marker(PALETTE["site"], marker="*", size=12.0, label="site (index)"),
            legend_marker(PALETTE["mobile_bs"], size=8.0, label="mobile BS vehicle (site 0)"),
            Line2D(
                [],
                [],
                color=PALETTE["site"],
                lw=1.0,
                marker=">",
                ms=5,
                markevery=[1],
                label="sector boresight (cell index)",
            ),
        ]
        if show_cells:
            handles.append(
                Rectangle(
                    (0, 0),
                    1,
                    1,
                    fc=_cell_colours(1, n_sec)[1],
                    ec="0.45",
                    lw=0.6,
                    label="serving-cell region",
                )
            )
        handles.append(
            Rectangle((0, 0), 1, 1, fill=False, ec=PALETTE["boundary"], lw=1.0, label="arena")
        )
        fig.legend(handles=handles, loc="outside lower center", ncols=3)
    return fig


# --- Fig. 8's panels ---------------------------------------------------------------------------
def draw_episode_paths(
    ax: Axes, episode: pd.DataFrame, cfg: CommNavConfig, sites: np.ndarray, n: int = 120
):
    """One evaluation episode of the trajectories table on ``ax``: the mean SIR (eq. 1-4, no
    fading) over an ``n`` x ``n`` grid with the mobile BS at its final position, the fixed
    ``sites``, obstacles and targets, each UGV's path (start, end, number) and the BS's path;
    returns the SIR image (for a colour bar)."""
    half = cfg.arena_half
    bs = entity_paths(episode, "bs")
    image = ax.imshow(
        sir_grid(bs[:, -1] if cfg.n_bs else (0.0, 0.0), n, cfg),
        extent=(-half, half, -half, half),
        origin="lower",
        zorder=0,
        **sir_image_style(cfg),
    )
    draw_sites(ax, sites, size=8.0)
    static = episode[episode.step == 0]
    draw_circles(
        ax,
        static[static.entity == "obstacle"][["x", "y"]].to_numpy(),
        cfg.obstacle_radius,
        PALETTE["obstacle"],
        4,
    )
    draw_circles(
        ax,
        static[static.entity == "target"][["x", "y"]].to_numpy(),
        cfg.target_radius,
        PALETTE["target"],
        4,
    )
    for i, path in enumerate(entity_paths(episode, "ugv")):
        colour = ugv_colour(i)
        ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.3, zorder=5)
        ax.plot(*path[0], "o", ms=5, mfc="white", mec=colour, mew=1.4, zorder=6)
        draw_circles(ax, path[-1:], cfg.ugv_radius, colour, 6)
        ax.annotate(
            str(i + 1),
            path[-1],
            xytext=(4, 4),
            textcoords="offset points",
            color=colour,
            fontsize=7,
            fontweight="bold",
            zorder=7,
        )
    for path in bs:
        ax.plot(path[:, 0], path[:, 1], color=PALETTE["mobile_bs"], lw=1.2, ls=":", zorder=5)
        draw_circles(ax, path[-1:], cfg.bs_radius, PALETTE["mobile_bs"], 6)
    ax.add_patch(Rectangle((-half, -half), 2 * half, 2 * half, fill=False, lw=0.8))
    arena_axes(ax, half)
    return image


def paths_legend(ugvs: int) -> list[Line2D]:
    """The legend handles of :func:`draw_episode_paths`'s panels with ``ugvs`` UGVs."""
    return [
        *(Line2D([], [], color=ugv_colour(i), lw=1.3, label=f"UGV {i + 1}") for i in range(ugvs)),
        Line2D([], [], ls="none", marker="o", ms=5, mfc="white", mec="0.3", label="start"),
        legend_marker("0.3", size=6.0, label="end"),
        Line2D([], [], color=PALETTE["mobile_bs"], lw=1.2, ls=":", label="mobile BS path"),
        legend_marker(PALETTE["obstacle"], size=8.0, label="obstacle"),
        legend_marker(PALETTE["target"], label="target"),
        legend_marker(PALETTE["site"], marker="*", size=9.0, label="fixed site"),
    ]


# --- both ------------------------------------------------------------------------------------
def write_radio_figures(
    out: Path,
    seed: int = 0,
    formats: tuple[str, ...] = ("png", "pdf"),
) -> list[Path]:
    """Write ``fig02-radio-map.<fmt>`` (Fig. 2 analogue) and ``fig04-site-layout.<fmt>``
    (Fig. 4 analogue) of the main scenario into ``out``; return the paths written.

    ``seed`` seeds the reset whose UGVs, obstacles and targets Fig. 2 shows. An unknown
    format raises :class:`ValueError` naming it, before anything is drawn or written.
    """
    fmts = check_formats(formats)
    cfg = scenario_config("main")
    out = Path(out)
    paths = save_figure(plot_radio_map(cfg, seed=seed), out, FIG_RADIO_MAP, fmts)
    paths += save_figure(plot_site_layout(cfg), out, FIG_SITE_LAYOUT, fmts)
    return paths
