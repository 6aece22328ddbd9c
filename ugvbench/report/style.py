"""One shared figure style for every figure of the project (radio maps, layouts, curves).

- :data:`STYLE`: the rcParams of the house style; :func:`style_context` applies them inside a
  ``with`` block, :func:`apply_style` globally.
- :data:`PALETTE`: one colour per kind of entity, so that every figure draws a UGV, a mobile
  BS, an obstacle, a target and a fixed site alike; :data:`SERIES` for curves.
- :func:`new_figure`: a :class:`~matplotlib.figure.Figure` on the Agg canvas, outside pyplot
  (no global state, no GUI backend, nothing to leak).
- :func:`save_figure`: writes ``stem.<fmt>`` for each format, creates the folder, closes the
  figure; :func:`check_formats` validates the formats before any work is done.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib as mpl
from matplotlib.backend_bases import FigureCanvasBase
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ugvbench.env.render import ENTITY_COLOURS, UGV_COLOURS

__all__ = [
    "METHODS",
    "PALETTE",
    "PNG_DPI",
    "SERIES",
    "STYLE",
    "UGV_COLOURS",
    "apply_style",
    "check_formats",
    "method_colour",
    "method_label",
    "new_figure",
    "save_figure",
    "style_context",
    "ugv_colour",
]

#: Resolution of raster outputs (PNG, JPEG, TIFF, WebP) in dots per inch.
PNG_DPI = 150

#: Colours of the entities of the CommNav arena (paper Fig. 2 and Fig. 4 conventions).
PALETTE: dict[str, str] = {
    **ENTITY_COLOURS,  # the environment's own frames draw the entities alike
    "boundary": "#444444",  # arena edge
    "edge": "white",  # outline of markers drawn over colour maps
}


def ugv_colour(i: int) -> str:
    """UGV ``i``'s colour, as the environment's frames draw it (:data:`UGV_COLOURS`: dark,
    saturated hues that stand out on the SIR map and from the BS's brown; the cycle repeats
    beyond six)."""
    return UGV_COLOURS[i % len(UGV_COLOURS)]


#: Colour cycle for curves (methods, seeds): colour-blind-safe (Okabe-Ito).
SERIES: tuple[str, ...] = (
    "#0072B2",
    "#D55E00",
    "#009E73",
    "#CC79A7",
    "#E69F00",
    "#56B4E9",
    "#F0E442",
    "#000000",
)

#: Every method's label and colour in the figures and tables (GA-MADDPG drawn on top, bold).
METHODS: dict[str, tuple[str, str]] = {
    "ga-maddpg": ("GA-MADDPG", "#D62728"),
    "maddpg": ("MADDPG", "#1F77B4"),
    "r-maddpg": ("R-MADDPG", "#17BECF"),
    "mappo": ("MAPPO", "#2CA02C"),
    "rmappo": ("RMAPPO", "#98C379"),
    "mqmix": ("MQMIX", "#9467BD"),
    "masac": ("MASAC", "#FF7F0E"),
    "mad3pg": ("MAD3PG", "#8C564B"),
    "matd3": ("MATD3", "#E377C2"),
    "rmatd3": ("RMATD3", "#7F7F7F"),
    "random": ("random", "#BCBD22"),
    "zero": ("zero action", "#555555"),
    "scripted": ("scripted", "#000000"),
    "navigator-bs": ("navigator + BS", "#333333"),
    "comm-seeker": ("comm seeker", "#AA3377"),
    "bs-away": ("BS away", "#66CCEE"),
    "mobile-bs": ("mobile BS", PALETTE["mobile_bs"]),
    "fixed-bs": ("fixed BS", PALETTE["site"]),
}


def method_label(name: str) -> str:
    """The display name of a method (or ablation variant); unknown names as they are."""
    return METHODS.get(name, (name, ""))[0]


def method_colour(name: str, fallback: int = 0) -> str:
    """The colour of a method; an unknown one takes ``SERIES[fallback]``."""
    colour = METHODS.get(name, ("", ""))[1]
    return colour or SERIES[fallback % len(SERIES)]


#: The house style: small serif-free type sized for a two-column paper, vector-friendly fonts.
STYLE: dict[str, Any] = {
    "font.family": "sans-serif",
    "font.size": 9.0,
    "axes.titlesize": 9.0,
    "axes.labelsize": 9.0,
    "xtick.labelsize": 8.0,
    "ytick.labelsize": 8.0,
    "legend.fontsize": 8.0,
    "legend.frameon": False,
    "figure.titlesize": 10.0,
    "axes.linewidth": 0.8,
    "axes.spines.top": True,
    "axes.spines.right": True,
    "axes.prop_cycle": mpl.cycler(color=list(SERIES)),
    "lines.linewidth": 1.4,
    "xtick.direction": "out",
    "ytick.direction": "out",
    "xtick.major.width": 0.8,
    "ytick.major.width": 0.8,
    "image.origin": "lower",
    "savefig.dpi": PNG_DPI,
    "savefig.bbox": "tight",
    "savefig.pad_inches": 0.03,
    "pdf.fonttype": 42,  # TrueType in PDF/PS: editable text, accepted by publishers
    "ps.fonttype": 42,
    "svg.fonttype": "none",
    # SVG's element ids from a fixed salt: the same figure, the same file
    "svg.hashsalt": "ugvbench",
}


def apply_style() -> None:
    """Apply :data:`STYLE` to matplotlib's global rcParams."""
    mpl.rcParams.update(STYLE)


@contextmanager
def style_context() -> Iterator[None]:
    """A ``with`` block in which :data:`STYLE` holds; the previous rcParams come back after."""
    with mpl.rc_context(STYLE):
        yield


def new_figure(**kwargs: Any) -> Figure:
    """A :class:`Figure` drawn by the Agg canvas (``kwargs`` go to ``Figure``).

    The figure is not registered with pyplot, so it needs no interactive backend and is freed
    with its last reference. Create it inside :func:`style_context` to get the house style.
    """
    fig = Figure(**kwargs)
    FigureCanvasAgg(fig)
    return fig


def check_formats(formats: Sequence[str]) -> tuple[str, ...]:
    """Validated, normalised (lower case, no leading dot) output formats.

    Raises :class:`ValueError` naming the bad format and listing those matplotlib can write.
    """
    if isinstance(formats, str):
        formats = (formats,)
    supported = FigureCanvasBase.get_supported_filetypes()
    out: list[str] = []
    for f in formats:
        fmt = str(f).strip().lower().lstrip(".")
        if fmt not in supported:
            raise ValueError(
                f"formats: unsupported figure format {f!r}; "
                f"choose from {', '.join(sorted(supported))}"
            )
        if fmt not in out:
            out.append(fmt)
    if not out:
        raise ValueError("formats: give at least one figure format, e.g. ('png', 'pdf')")
    return tuple(out)


#: The metadata that would stamp a file with the time it was written: left out, so that the same
#: results give the same files in every format (PNG records none).
UNDATED: dict[str, dict[str, None]] = {
    "pdf": {"CreationDate": None},
    "svg": {"Date": None},
    "ps": {"CreationDate": None},
    "eps": {"CreationDate": None},
}


def save_figure(
    fig: Figure,
    out_dir: Path,
    stem: str,
    formats: tuple[str, ...] = ("png", "pdf"),
    dpi: int = PNG_DPI,
) -> list[Path]:
    """Write ``fig`` as ``out_dir/stem.<fmt>`` for each format, then close it.

    Creates ``out_dir`` if needed; raster formats are written at ``dpi``. Returns the paths in
    the order of ``formats``; no file records when it was written (:data:`UNDATED`). Raises
    :class:`ValueError` for an unknown format before writing.
    Each file is drawn into a new temporary file and renamed into place
    (:func:`~ugvbench.experiment.run_files.atomic_write`): a symbolic or hard link planted at
    a figure's name is replaced, never written through, and an ``out_dir`` that is a symbolic
    link is refused (:class:`~ugvbench.experiment.run_files.WriteError`).
    """
    from ugvbench.experiment.run_files import atomic_write

    fmts = check_formats(formats)
    out_dir = Path(out_dir)
    paths: list[Path] = []
    try:
        with style_context():
            for fmt in fmts:
                path = out_dir / f"{stem}.{fmt}"
                meta = UNDATED.get(fmt)
                atomic_write(
                    path, lambda tmp, f=fmt, m=meta: fig.savefig(tmp, format=f, dpi=dpi, metadata=m)
                )
                paths.append(path)
    finally:
        _close(fig)
    return paths


def _close(fig: Figure) -> None:
    """Release ``fig`` from pyplot if pyplot manages it (a no-op for :func:`new_figure`)."""
    pyplot = sys.modules.get("matplotlib.pyplot")
    if pyplot is not None:
        pyplot.close(fig)
