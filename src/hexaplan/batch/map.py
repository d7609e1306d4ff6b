"""The workspace map of a grid batch (``OUT/map.png``).

Over the grid of goals (offsets from the config's goal, see :mod:`hexaplan.batch.tasks`) it
shows the fastest certified motion from the start to each goal, and what stops it there:

* two varying coordinates: a heat map of the fastest time, with markers where the task was
  refused (``x``), nothing feasible was found (``o``) or the task failed or has not run
  (``s``), and beside it a map of the binding limit of the fastest motion (or the status;
  a refused cell names its cause, such as ``stroke``, from the task's refusal);
* one varying coordinate (or none): the fastest time as a line over the offset, the same
  markers at the foot of the axes, and a strip of the binding limit below it;
* three or more: the first two varying coordinates, the others at their first value; the
  title says which values were kept and how many tasks the figure leaves out.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np

from ..io import atomic_write
from .tasks import POSE_NAMES, POSE_UNITS, Grid

__all__ = ["draw_map", "map_cells", "refusal_cause", "STATUS_COLOURS", "STATUS_MARKERS"]

STATUS_COLOURS = {"none": "#e8f5e9", "refused": "#4d4d4d", "nothing-feasible": "#f2a7a7",
                  "error": "#b0b0b0", "not run": "#ffffff"}
"""Colours of the binding-limit map for what is not a limit (``none``: no limit binds)."""
STATUS_MARKERS = {"refused": dict(marker="x", color="black", s=46, linewidths=1.6),
                  "nothing-feasible": dict(marker="o", facecolors="none", edgecolors="#c62828",
                                           s=50, linewidths=1.6),
                  "error": dict(marker="s", facecolors="none", edgecolors="#555555", s=46,
                                linewidths=1.2),
                  "not run": dict(marker="s", facecolors="none", edgecolors="#999999", s=46,
                                  linewidths=1.0)}
_LIMIT_COLOURS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                  "#bcbd22", "#7f7f7f", "#aec7e8")
ANNOTATE_CELLS = 144
"""Heat maps of at most this many cells carry the time of each cell as text (and a refused
cell its cause)."""
REFUSAL_CAUSES = (("time_bounds", "time bound"), ("stroke", "stroke"),
                  ("static force", "static force"), ("force limit", "static force"),
                  ("forces are not finite", "static force"), ("assembly mode", "assembly mode"),
                  ("singular", "singular"), ("base joint angle", "base joint"),
                  ("platform joint angle", "platform joint"), ("leg clearance", "clearance"),
                  ("condition number", "conditioning"), ("leg length", "leg length"),
                  ("zero length", "leg length"), ("coincide", "joint layout"),
                  ("no motion to plan", "no motion"), ("whole revolutions", "no motion"),
                  ("same leg lengths", "assembly mode"))
"""Words of a refusal (:func:`hexaplan.task.validate_task`'s message) and the cause the map
writes in its cell, the first found in the message winning."""


def refusal_cause(reason: str) -> str:
    """A refused task's cause in a word or two (``stroke``, ``time bound``, ``platform
    joint``), from its ``batch.csv`` reason; ``refused`` when none is recognised. The config's
    name before the first ``": "`` and notes appended (``; note: ...``) are not read."""
    text = str(reason or "").split("; note:")[0]
    text = text.split(": ", 1)[-1].lower()          # not the config's file name
    hits = [(text.find(word), cause) for word, cause in REFUSAL_CAUSES if word in text]
    return min(hits)[1] if hits else "refused"


def _label(k: int) -> str:
    return f"{POSE_NAMES[k]} offset from the goal ({POSE_UNITS[k]})"


def map_cells(grid: Grid, rows: dict[str, dict]) -> dict:
    """What the map shows: the axes, and per shown grid point its time and category.

    Returns
    -------
    dict
        ``axes`` (the one or two pose coordinates shown), ``values`` (their offsets),
        ``time`` (array over the shown axes, NaN where the task is not ``ok``), ``category``
        (array of str: the binding limit, ``none``, or the status / ``not run``), ``fixed``
        (``{coordinate: offset}`` of the varying coordinates held at their first value) and
        ``hidden`` (number of tasks not shown).
    """
    varying = grid.varying
    axes = varying[:2] if varying else (0,)
    fixed = {k: grid.offsets[k][0] for k in varying[2:]}
    shape = tuple(len(grid.offsets[k]) for k in axes)
    time_s = np.full(shape, np.nan)
    category = np.full(shape, "not run", dtype=object)
    cause = np.full(shape, "", dtype=object)
    shown = 0
    for task_id, (idx, _) in zip(grid.ids(), grid.points()):
        if any(idx[k] != 0 for k in fixed):
            continue
        shown += 1
        cell = tuple(idx[k] for k in axes)
        row = rows.get(task_id)
        if row is None:
            continue
        if row["status"] == "ok":
            time_s[cell] = row["time_s"]
            category[cell] = row.get("binding") or "none"
        else:
            category[cell] = row["status"]
            if row["status"] == "refused":
                cause[cell] = refusal_cause(row.get("reason", ""))
    return {"axes": axes, "values": [np.asarray(grid.offsets[k]) for k in axes], "time": time_s,
            "category": category, "cause": cause, "fixed": fixed, "hidden": grid.size - shown}


def _categories(category: np.ndarray) -> tuple[list[str], dict[str, str]]:
    present = set(category.ravel().tolist())
    limits = sorted(c for c in present if c not in STATUS_COLOURS)
    order = limits + [c for c in STATUS_COLOURS if c in present]
    colours = {c: _LIMIT_COLOURS[k % len(_LIMIT_COLOURS)] for k, c in enumerate(limits)}
    colours.update({c: STATUS_COLOURS[c] for c in STATUS_COLOURS})
    return order, colours


def _legend_label(name: str) -> str:
    if name == "none":
        return "no limit binds"
    if name == "refused":
        return "refused (the cell says why)"
    if name in STATUS_COLOURS:
        return name
    return f"binding: {name.replace('_', ' ')}"


def draw_map(grid: Grid, rows: dict[str, dict] | list[dict], path: str | Path,
             title: str = "") -> Path:
    """Draw the map of a grid batch (PNG, atomically).

    Parameters
    ----------
    grid : Grid
    rows : dict or list of dict
        The batch's rows (``{id: row}`` or a list of rows with ``id``); tasks without a row
        are drawn as not run.
    path : path
        The PNG to write.
    title : str
        Prefix of the figure's title (the machine's name, say).
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    if not isinstance(rows, dict):
        rows = {r["id"]: r for r in rows}
    cells = map_cells(grid, rows)
    axes, values, time_s, category = cells["axes"], cells["values"], cells["time"], cells["category"]
    order, colours = _categories(category)
    code = np.vectorize(order.index, otypes=[float])(category)
    cmap = ListedColormap([colours[c] for c in order])
    handles = [Patch(facecolor=colours[c], edgecolor="#666666", label=_legend_label(c))
               for c in order]
    statuses = [s for s in STATUS_MARKERS if (category == s).any()]
    goal = ", ".join(f"{v:g}" for v in grid.goal)
    head = f"{title}: " if title else ""
    notes = [f"goal [{goal}] (mm, deg); offsets are relative to it"]
    if cells["fixed"]:
        kept = ", ".join(f"{POSE_NAMES[k]} offset {v:g} {POSE_UNITS[k]}"
                         for k, v in cells["fixed"].items())
        notes.append(f"showing the first two varying coordinates, with {kept} (the first "
                     f"value); {cells['hidden']} of {grid.size} tasks not shown")

    if len(axes) == 2:
        fig = Figure(figsize=(13.5, 5.8))
        FigureCanvasAgg(fig)
        ax_t, ax_b = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
        u, v = values
        finite = np.isfinite(time_s)
        mesh = ax_t.pcolormesh(u, v, np.ma.masked_invalid(time_s).T, cmap="viridis",
                               shading="nearest")
        ax_t.set_facecolor("#f4f4f4")
        if finite.any():
            fig.colorbar(mesh, ax=ax_t, label="fastest certified time (s)")
        if finite.sum() and time_s.size <= ANNOTATE_CELLS:
            lo, hi = np.nanmin(time_s), np.nanmax(time_s)
            # one format for every cell: three significant digits of the largest time ("39"
            # beside "41.9" read as two precisions)
            places = max(0, 2 - int(np.floor(np.log10(hi)))) if hi > 0 else 2
            for i, j in zip(*np.nonzero(finite)):
                light = hi > lo and (time_s[i, j] - lo) / (hi - lo) < 0.5
                ax_t.text(u[i], v[j], f"{time_s[i, j]:.{places}f}", ha="center", va="center",
                          fontsize=7, color="white" if light else "black")
        for status in statuses:
            i, j = np.nonzero(category == status)
            ax_t.scatter(u[i], v[j], label=status, zorder=4, **STATUS_MARKERS[status])
        if statuses:
            ax_t.legend(loc="upper right", fontsize=8, framealpha=0.85)
        ax_b.pcolormesh(u, v, code.T, cmap=cmap, vmin=-0.5, vmax=len(order) - 0.5,
                        shading="nearest", edgecolors="white", linewidth=0.5)
        if category.size <= ANNOTATE_CELLS:
            for i, j in zip(*np.nonzero(cells["cause"] != "")):
                ax_b.text(u[i], v[j], cells["cause"][i, j].replace(" ", "\n"), ha="center",
                          va="center", fontsize=6.5, color="white")
        for ax in (ax_t, ax_b):
            ax.set_xlabel(_label(axes[0]))
            ax.set_ylabel(_label(axes[1]))
        ax_t.set_title("fastest certified motion to each goal")
        ax_b.set_title("binding limit of the fastest motion, or the status")
        ax_b.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=8,
                    frameon=False)
        fig.subplots_adjust(left=0.06, right=0.84, bottom=0.12, top=0.80, wspace=0.25)
    else:
        fig = Figure(figsize=(10, 6.2))
        FigureCanvasAgg(fig)
        ax_t = fig.add_axes((0.09, 0.36, 0.66, 0.48))
        ax_b = fig.add_axes((0.09, 0.17, 0.66, 0.07), sharex=ax_t)
        (u,) = values
        finite = np.isfinite(time_s)
        ax_t.plot(u, time_s, "-o", color="#1f77b4", ms=4, label="ok")      # gaps break the line
        ax_t.margins(y=0.2)
        trans = ax_t.get_xaxis_transform()
        for status in statuses:
            (i,) = np.nonzero(category == status)
            ax_t.scatter(u[i], np.full(len(i), 0.04), transform=trans, label=status, zorder=4,
                         clip_on=False, **STATUS_MARKERS[status])
        ax_t.set_ylabel("fastest certified time (s)")
        ax_t.set_title("fastest certified motion to each goal")
        ax_t.grid(alpha=0.3)
        ax_t.legend(loc="best", fontsize=8)
        ax_t.tick_params(labelbottom=False)
        step = float(np.min(np.diff(u))) if len(u) > 1 else 1.0
        edges = np.concatenate([u - step / 2, [u[-1] + step / 2]]) if len(u) > 1 else \
            np.array([u[0] - 0.5, u[0] + 0.5])
        ax_b.pcolormesh(edges, [0, 1], code[None, :], cmap=cmap, vmin=-0.5,
                        vmax=len(order) - 0.5, edgecolors="white", linewidth=0.5)
        if category.size <= ANNOTATE_CELLS:
            for (i,) in zip(*np.nonzero(cells["cause"] != "")):
                ax_b.text(u[i], 0.5, cells["cause"][i].replace(" ", "\n"), ha="center",
                          va="center", fontsize=6, color="white")
        ax_b.set_yticks([])
        ax_b.set_xlabel(_label(axes[0]))
        ax_b.set_title("binding limit of the fastest motion, or the status", fontsize=10)
        if len(u) == 1:
            ax_t.set_xlim(edges)
        ax_b.legend(handles=handles, loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8,
                    frameon=False)
    fig.suptitle(head + "workspace map of the batch\n" + "\n".join(notes), fontsize=10.5)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=90)
    return atomic_write(path, buf.getvalue())
