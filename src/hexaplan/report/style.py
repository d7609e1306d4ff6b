"""One visual language for every figure and for report.html.

A leg always has the same colour, and so does each extreme solution, in every figure and in
the interactive page (which reads these same values from the embedded data).
"""

from __future__ import annotations

import io
from pathlib import Path

from ..io import atomic_write

__all__ = ["LEG_COLOURS", "SOLUTION_COLOURS", "SOLUTION_LABELS", "SOLUTION_MARKERS",
           "PAPER_STYLE", "COORD_STYLES", "FRONT_CMAP", "DPI", "rc", "save_figure"]

LEG_COLOURS = ("#1f77b4", "#2ca02c", "#9467bd", "#8c564b", "#17becf", "#bcbd22")
"""Legs 1..6 (blue, green, purple, brown, cyan, olive): none of them is a solution colour."""

SOLUTION_COLOURS = {"min_time": "#d62728", "min_energy": "#ff7f0e", "min_jerk": "#c51b8a"}
SOLUTION_LABELS = {"min_time": "min time", "min_energy": "min energy", "min_jerk": "min jerk"}
SOLUTION_MARKERS = {"min_time": "^", "min_energy": "s", "min_jerk": "o"}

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
        # a fixed title position: matplotlib then skips its (slow) search for overlapping ticks
        "axes.titley": 1.0, "axes.titlepad": 6.0,
    }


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
    out = []
    for fmt in ("png", "svg"):
        buf = io.BytesIO()
        meta = {"Software": "hexaplan"} if fmt == "png" else {"Date": None, "Creator": "hexaplan"}
        fig.savefig(buf, format=fmt, dpi=DPI, metadata=meta)
        out.append(atomic_write(folder / f"{stem}.{fmt}", buf.getvalue()))
    return out
