"""The reachable region around a task: ``hexaplan check --workspace``.

Four slices through the goal pose are sampled on a grid: positions in the (x, z) and the
(x, y) planes of {S} at the goal's orientation (with the paper's Y up, the horizontal and a
vertical plane; the axes are {S}'s whatever the gravity), and orientations (alpha,
beta) and (beta, gamma) at the goal's position. At every pose, the machine standing still
there is judged on every limit that does not depend on timing: the stroke, the leg-length
range, the joint cones, the clearance between legs, the conditioning and the static actuator
force. A pose is *reachable* when every one of them is within its limit; otherwise the limit
with the largest utilisation is the one that ends the region there. The figure shows each
slice coloured by that limit, with the task's start, goal and straight path on it.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import Config
from .constraints import build_constraints
from .errors import UserError
from .mechanism import Mechanism
from .task import static_profile, straight_path
from .units import pose_to_si

__all__ = ["WorkspaceSlice", "workspace_slices", "workspace_figure", "workspace_report"]

GRID = 61
"""Points per axis of each slice."""
LABELS = ("x", "y", "z", "alpha", "beta", "gamma")
UNITS = ("mm", "mm", "mm", "deg", "deg", "deg")


@dataclass(frozen=True)
class WorkspaceSlice:
    """One 2-D slice of the pose space around the goal (interface units)."""

    axes: tuple[int, int]
    """Pose coordinates varied (indices into x, y, z, alpha, beta, gamma)."""
    u: np.ndarray
    v: np.ndarray
    """(GRID,) the two coordinates' values."""
    limiting: np.ndarray
    """(GRID, GRID) index into :attr:`names` of the limit that ends the region (-1: reachable)."""
    utilisation: np.ndarray
    """(GRID, GRID) the largest utilisation there."""
    names: tuple[str, ...]
    limits: tuple[str, ...] = ()
    """Each of :attr:`names`' limit in words, interface units (``"leg velocity <= 15 mm/s"``)."""


def _judges(config: Config, mech: Mechanism):
    """The pose-only limits: geometric constraints and the force (static)."""
    return [c for c in build_constraints(config, mech) if c.time_exponent == 0 or c.key == "force"]


def _evaluate(config: Config, mech: Mechanism, poses: np.ndarray):
    judges = _judges(config, mech)
    prof = static_profile(mech, poses)
    util = []
    for c in judges:
        r = np.abs(c.ratio(prof)[0])
        r = np.where(np.isnan(r), np.inf, r)
        util.append(r.max(axis=-1))
    util = np.stack(util, axis=-1)                   # (n, n_judges)
    worst = np.argmax(util, axis=-1)
    top = util[np.arange(len(util)), worst]
    return (np.where(top > 1.0, worst, -1), top, tuple(c.key for c in judges),
            tuple(c.describe().split(" (")[0] for c in judges))


MAX_SPAN_MM = 1e6
"""Largest half-width of the workspace map's position grid (mm: a kilometre)."""
MAX_SPAN_DEG = 180.0
"""Largest half-width of its orientation grid (deg)."""


def check_spans(span_mm: float | None, span_deg: float | None) -> None:
    """Refuse (one-line :class:`UserError`) half-widths of the map's grids that are not above
    0 and at most :data:`MAX_SPAN_MM` and :data:`MAX_SPAN_DEG` (None: the default)."""
    for value, most, name, unit in ((span_mm, MAX_SPAN_MM, "--workspace-span", "mm"),
                                    (span_deg, MAX_SPAN_DEG, "--workspace-angle-span", "deg")):
        if value is not None and not 0.0 < value <= most:
            # a grid of 1e308 mm overflowed to infinities and stopped the figure
            raise UserError(f"{name} must be a half-width above 0 and at most {most:g} {unit}"
                            + (" (the angles turn full circle there)" if unit == "deg" else "")
                            + f", got {value:g}")


def workspace_slices(config: Config, mech: Mechanism, span_mm: float | None = None,
                     span_deg: float | None = None, grid: int = GRID) -> list[WorkspaceSlice]:
    """The four slices through the goal (see the module docstring).

    ``span_mm`` and ``span_deg`` are the half-widths of the position and orientation grids;
    by default three times the task's own motion, and at least 1.5 times the stroke limit and
    1.25 times the machine's tilt reach from the goal (:func:`angle_reach`; at most 90
    degrees from it, at least 10).
    """
    start, goal = np.asarray(config.task.start, float), np.asarray(config.task.goal, float)
    move = np.abs(goal - start)
    check_spans(span_mm, span_deg)
    if span_mm is None:
        span_mm = max(3.0 * move[:3].max(), 1.5 * config.limits.stroke)
    if span_deg is None:
        span_deg = max(3.0 * move[3:].max(), min(1.25 * angle_reach(config, mech), 90.0), 10.0)
    out = []
    for axes in ((0, 2), (0, 1), (3, 4), (4, 5)):
        half = span_mm if axes[0] < 3 else span_deg
        u = goal[axes[0]] + np.linspace(-half, half, grid)
        v = goal[axes[1]] + np.linspace(-half, half, grid)
        uu, vv = np.meshgrid(u, v, indexing="ij")
        poses = np.tile(goal, (grid * grid, 1))
        poses[:, axes[0]] = uu.ravel()
        poses[:, axes[1]] = vv.ravel()
        limiting, top, names, limits = _evaluate(config, mech, pose_to_si(poses))
        out.append(WorkspaceSlice(axes=axes, u=u, v=v, limiting=limiting.reshape(grid, grid),
                                  utilisation=top.reshape(grid, grid), names=names,
                                  limits=limits))
    return out


REACH_STEP = 0.5
"""Angle step (degrees) of :func:`angle_reach`'s search."""


def angle_reach(config: Config, mech: Mechanism, limit_deg: float = 90.0) -> float:
    """The largest angle (degrees, at most ``limit_deg``) that any one of alpha, beta and gamma
    turns from the goal, either way, before a pose-only limit ends the region: what the
    orientation slices must span to show their edge."""
    goal = np.asarray(config.task.goal, float)
    steps = np.arange(REACH_STEP, limit_deg + REACH_STEP / 2, REACH_STEP)
    poses = []
    for k in (3, 4, 5):
        for sign in (-1.0, 1.0):
            p = np.tile(goal, (len(steps), 1))
            p[:, k] += sign * steps
            poses.append(p)
    limiting, _, _, _ = _evaluate(config, mech, pose_to_si(np.vstack(poses)))
    out = limiting.reshape(6, len(steps)) >= 0
    first = np.where(out.any(axis=1), steps[np.argmax(out, axis=1)] - REACH_STEP, limit_deg)
    return float(first.max())


def workspace_figure(config: Config, slices: list[WorkspaceSlice], path: str | Path) -> Path:
    """Draw the slices (PNG, atomically) with the task's start, goal and straight path."""
    import io

    from .io import atomic_write

    buf = io.BytesIO()
    draw_workspace(config, slices).savefig(buf, format="png", dpi=90)
    return atomic_write(path, buf.getvalue())


def draw_workspace(config: Config, slices: list[WorkspaceSlice]):
    """The matplotlib figure of :func:`workspace_figure`: a panel per slice, coloured by the
    limit that ends the region, and a key of the limits that end it somewhere."""
    import matplotlib
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    names = slices[0].names
    palette = matplotlib.colormaps["tab10"].colors
    colours = ["#e8f5e9"] + [palette[k % 10] for k in range(len(names))]
    cmap = ListedColormap(colours)
    fig = Figure(figsize=(13, 11))
    FigureCanvasAgg(fig)
    start, goal = np.asarray(config.task.start, float), np.asarray(config.task.goal, float)
    path_poses = straight_path(start, goal, 50)
    for k, sl in enumerate(slices):
        ax = fig.add_subplot(2, 2, k + 1)
        i, j = sl.axes
        ax.pcolormesh(sl.u, sl.v, (sl.limiting + 1).T, cmap=cmap, vmin=-0.5,
                      vmax=len(names) + 0.5, shading="nearest")
        ax.contour(sl.u, sl.v, sl.utilisation.T, levels=[1.0], colors="#333333", linewidths=1.0)
        ax.plot(path_poses[:, i], path_poses[:, j], color="black", lw=1.6, label="straight path")
        ax.plot(*start[[i, j]], "o", color="white", mec="black", ms=8, label="start")
        ax.plot(*goal[[i, j]], "*", color="gold", mec="black", ms=13, label="goal")
        ax.set_xlabel(f"{LABELS[i]} ({UNITS[i]})")
        ax.set_ylabel(f"{LABELS[j]} ({UNITS[j]})")
        reach = 100.0 * float((sl.limiting < 0).mean())
        ax.set_title(f"{LABELS[i]}-{LABELS[j]} through the goal: {reach:.0f} % reachable",
                     fontsize=11)
    # the legend names the limits that end some slice somewhere (a colour of the key that is
    # nowhere in the figure only sends the reader looking for it), then the marks drawn
    limits = slices[0].limits or tuple(n.replace("_", " ") for n in names)
    seen = set(np.unique(np.concatenate([sl.limiting.ravel() for sl in slices])).tolist())
    handles = [Patch(color=colours[0], label="reachable")]
    handles += [Patch(color=colours[k + 1], label=f"outside the limit {text}")
                for k, text in enumerate(limits) if k in seen]
    handles += [Line2D([], [], color="#333333", lw=1.0, label="edge of the reachable region"),
                Line2D([], [], color="black", lw=1.6, label="straight path"),
                Line2D([], [], ls="none", marker="o", color="white", mec="black", ms=8,
                       label="start"),
                Line2D([], [], ls="none", marker="*", color="gold", mec="black", ms=13,
                       label="goal")]
    fig.legend(handles=handles, loc="lower center", ncol=3, frameon=False, fontsize=9)
    fig.suptitle(f"Workspace around the goal, standing still: {config.mechanism.name}")
    fig.subplots_adjust(left=0.07, right=0.98, top=0.93, bottom=0.13, hspace=0.3, wspace=0.22)
    return fig


def _percent(part: int, total: int) -> str:
    """``part / total`` as a percentage that says 0 % and 100 % only when it is: a few cells
    of a thousand are ``0.3%``, all but a few ``99.7%`` (``<0.1%`` / ``>99.9%`` beyond)."""
    if part <= 0 or part >= total:
        return "0%" if part <= 0 else "100%"
    value = 100.0 * part / total
    if round(value) not in (0, 100):
        return f"{value:.0f}%"
    if value < 0.1:
        return "<0.1%"
    return ">99.9%" if value > 99.9 else f"{value:.1f}%"


def workspace_report(config: Config, mech: Mechanism, args) -> list[str]:
    """Lines for ``hexaplan check --workspace``; writes the figure."""
    slices = workspace_slices(config, mech, span_mm=getattr(args, "workspace_span", None),
                              span_deg=getattr(args, "workspace_angle_span", None))
    out = workspace_figure(config, slices, getattr(args, "workspace_out", "workspace.png"))
    lines = ["workspace around the goal (standing still, every pose-only limit):"]
    names = slices[0].names
    for sl in slices:
        i, j = sl.axes
        counts = np.bincount(sl.limiting.ravel() + 1, minlength=len(names) + 1)
        total = counts.sum()
        ends = ", ".join(f"{names[k - 1]} {_percent(counts[k], total)}"
                         for k in np.argsort(-counts) if k > 0 and counts[k])
        lines.append(f"  {LABELS[i]}-{LABELS[j]} slice [{sl.u[0]:.4g}, {sl.u[-1]:.4g}] x "
                     f"[{sl.v[0]:.4g}, {sl.v[-1]:.4g}] {UNITS[i]}: {_percent(counts[0], total)} "
                     f"reachable" + (f"; ended by {ends}" if ends else ""))
    lines.append(f"  figure -> {out}")
    return lines
