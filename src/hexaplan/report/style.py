"""One visual language for every figure and for report.html.

A leg always has the same colour, and so does each extreme solution, in every figure and in
the interactive page (which reads these same values from the embedded data).
"""

from __future__ import annotations

import contextlib
import io
import warnings
from pathlib import Path

from ..io import atomic_write

__all__ = ["LEG_COLOURS", "SOLUTION_COLOURS", "SOLUTION_LABELS", "SOLUTION_MARKERS",
           "SELECTED_COLOUR", "UTIL_STOPS", "PAPER_STYLE", "COORD_STYLES", "FRONT_CMAP", "DPI",
           "rc", "save_figure", "utilisation_cmap", "new_figure", "fit_header", "overflow"]

LEG_COLOURS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#17becf", "#bcbd22")
"""Legs 1..6 (blue, green, purple, brown, cyan, olive): none of them is a solution colour."""

class _ByExtreme(dict):
    """The style of each extreme by name; an extreme of an objective added later (``min_<short>``
    of :mod:`hexaplan.objectives`) gets ``fallback(name)``."""

    def __init__(self, known: dict, fallback):
        super().__init__(known)
        self._fallback = fallback

    def __missing__(self, name: str):
        return self._fallback(name)


def _pick(choices: tuple, name: str):
    """One of ``choices`` for an extreme's name, the same in every run and process (a digest
    of the name, not Python's salted ``hash``), so that two added objectives seldom share it."""
    import zlib

    return choices[zlib.crc32(name.encode()) % len(choices)]


OTHER_COLOURS = ("#7f7f7f", "#e377c2", "#1b3a6b", "#5b8c00", "#6a3d9a", "#b15928")
OTHER_MARKERS = ("v", ">", "*", "h", "p", "<")
"""Colours and markers of the extremes of objectives added later: none is a known extreme's,
a leg's or the reference crosses'."""

SOLUTION_COLOURS = _ByExtreme({"min_time": "#d62728", "min_energy": "#ff7f0e",
                               "min_jerk": "#c51b8a", "min_force": "#8c564b"},
                              lambda name: _pick(OTHER_COLOURS, name))
SOLUTION_LABELS = _ByExtreme({"min_time": "min time", "min_energy": "min energy",
                              "min_jerk": "min jerk", "min_force": "min force"},
                             lambda name: name.replace("_", " "))
SOLUTION_MARKERS = _ByExtreme({"min_time": "^", "min_energy": "s", "min_jerk": "o",
                               "min_force": "D"}, lambda name: _pick(OTHER_MARKERS, name))
SELECTED_COLOUR = "#2c5d8f"
"""Titles of a solution that is not an extreme (chosen with ``hexaplan select``, or plotted)."""

UTIL_STOPS = ((0.0, "#3b6fb6"), (0.5, "#55a868"), (0.8, "#e6b000"), (0.95, "#f07c00"),
              (1.0, "#c62828"), (1.25, "#6d0000"))
"""Colour of a leg's utilisation (its largest ratio to a limit at one instant), the same in
the page's machine view and in ``hexaplan animate``: calm blue, green, amber near the limits,
red at them, dark red past them (clipped at the last stop)."""

PAPER_STYLE = {"marker": "X", "s": 70, "c": "black", "edgecolors": "white", "linewidths": 0.8,
               "label": "paper Table III", "zorder": 5}
"""The paper's ten solutions: black crosses, never confused with the coloured front."""

COORD_STYLES = (("#111111", "-"), ("#666666", "--"), ("#999999", "-."))
"""x/alpha, y/beta, z/gamma in single-solution pose plots (neutral, told apart by dashes)."""

FRONT_CMAP = "viridis"
DPI = 100
"""Figures are drawn at 100 dpi and sized to stay legible at it."""


def rc() -> dict:
    """matplotlib rcParams for the report figures."""
    return {
        "font.size": 10, "axes.titlesize": 11, "axes.labelsize": 10, "legend.fontsize": 9,
        "xtick.labelsize": 9, "ytick.labelsize": 9, "figure.titlesize": 13,
        "axes.grid": True, "grid.alpha": 0.3, "grid.linewidth": 0.6,
        "axes.spines.top": False, "axes.spines.right": False, "lines.linewidth": 1.5,
        "svg.fonttype": "none", "svg.hashsalt": "hexaplan", "figure.dpi": DPI,
        "path.simplify": True,
        # tick labels that say the values themselves: an offset ("+1e1" above the axis) read
        # as 10 N being 0.01 N on a micrometre stage's figures
        "axes.formatter.useoffset": False,
        # a fixed title position: matplotlib then skips its (slow) search for overlapping ticks
        "axes.titley": 1.0, "axes.titlepad": 6.0,
    }


def new_figure(figsize: tuple[float, float]):
    """A figure on its own Agg canvas: no pyplot, so no global backend switch, no figure
    manager, nothing to show or close (safe inside notebooks and servers)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


HEADER_MARGIN_PX = 8.0
"""Least distance between a figure's title lines and its left and right edges."""


def fit_header(fig, min_size: float = 7.0) -> None:
    """Shrink the figure-level texts (its title, subtitle ...) until each fits the figure's
    width, so that no label or number is cut off at its edge.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    min_size : float
        Smallest font size (pt) a title may shrink to.
    """
    renderer = fig.canvas.get_renderer()
    room = fig.bbox.width - 2 * HEADER_MARGIN_PX * fig.dpi / 100.0
    for text in fig.texts:                  # fig.suptitle is one of them
        size = text.get_fontsize()
        width = text.get_window_extent(renderer).width
        if width > room:
            text.set_fontsize(max(min_size, size * room / width * 0.99))
            if text.get_window_extent(renderer).width > room:
                text.set_wrap(True)         # the last resort: more lines, none cut off


def overflow(fig) -> dict[str, float]:
    """How far (px) what the figure draws reaches past each edge: ``{"left": ..., "right":
    ..., "bottom": ..., "top": ...}``, 0 where nothing is cut off. Draws the figure once."""
    renderer = fig.canvas.get_renderer()
    fig.canvas.draw()
    box = fig.get_tightbbox(renderer).transformed(fig.dpi_scale_trans)
    full = fig.bbox
    return {"left": max(0.0, float(full.x0 - box.x0)), "right": max(0.0, float(box.x1 - full.x1)),
            "bottom": max(0.0, float(full.y0 - box.y0)), "top": max(0.0, float(box.y1 - full.y1))}


def utilisation_cmap():
    """:data:`UTIL_STOPS` as a matplotlib colormap over ``[0, UTIL_STOPS[-1][0]]`` (with its
    ``Normalize``): ``(cmap, norm)``."""
    from matplotlib.colors import LinearSegmentedColormap, Normalize

    top = UTIL_STOPS[-1][0]
    cmap = LinearSegmentedColormap.from_list("hexaplan_util", [(u / top, c) for u, c in UTIL_STOPS])
    return cmap, Normalize(0.0, top, clip=True)


FLAT = 1e-9
"""An axis whose data span less than this fraction of their size, or less than this many of
its units (mm, deg, J, N: far below anything a machine does), is drawn as flat."""


NARROW = 1e-3
"""An x axis whose data span less than this fraction of their size gets at most four ticks:
their labels need five or more digits each."""


def steady_axes(fig) -> None:
    """Give every linear axis of ``fig`` whose data are constant to rounding (a pure rotation's
    positions, a constant clearance, a lift's energies: see :data:`FLAT`) a span of its own,
    5 % of the value either side (1 unit about zero), so that it is not scaled to the rounding
    noise (ticks of 1e-13 and an offset text over the title); an x axis whose data span less
    than :data:`NARROW` of their size gets at most four ticks."""
    import numpy as np
    from matplotlib.ticker import MaxNLocator

    for ax in fig.axes:
        if getattr(ax, "name", "") != "rectilinear":
            continue
        lim = ax.dataLim
        for lo, hi, scale, setter, axis in (
                (lim.x0, lim.x1, ax.get_xscale(), ax.set_xlim, ax.xaxis),
                (lim.y0, lim.y1, ax.get_yscale(), ax.set_ylim, ax.yaxis)):
            if scale != "linear" or not (np.isfinite(lo) and np.isfinite(hi)):
                continue
            size = max(abs(lo), abs(hi))
            if hi - lo <= FLAT * max(size, 1.0):
                centre = 0.5 * (lo + hi)
                pad = 0.05 * abs(centre) if abs(centre) >= 1e-6 else 1.0     # noise about 0
                setter(centre - pad, centre + pad)
            elif axis is ax.xaxis and hi - lo < NARROW * size:
                # values that differ in their fifth digit or later take long tick labels (no
                # offset, see rc): five of them side by side ran into one another
                axis.set_major_locator(MaxNLocator(nbins=3))


def save_figure(fig, folder: Path, stem: str) -> list[Path]:
    """Write ``fig`` as ``stem.png`` and ``stem.svg`` in ``folder``, each atomically.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
    folder : Path
    stem : str

    Returns
    -------
    list of Path
        The PNG and the SVG.
    """
    steady_axes(fig)
    out = []
    for fmt in ("png", "svg"):
        buf = io.BytesIO()
        meta = {"Software": "hexaplan"} if fmt == "png" else {"Date": None, "Creator": "hexaplan"}
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=meta)
        out.append(atomic_write(folder / f"{stem}.{fmt}", buf.getvalue()))
    return out


@contextlib.contextmanager
def missing_glyphs_unsaid():
    """Matplotlib's warnings of characters its fonts lack (a stage named in Chinese or with an
    emoji, drawn as boxes) are not printed within: a trial's report printed 33 lines of them
    with their source paths, one per character and figure."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"Glyph \d+ .*missing from",
                                category=UserWarning)
        warnings.filterwarnings("ignore", message=r"Matplotlib currently does not support",
                                category=UserWarning)
        yield
