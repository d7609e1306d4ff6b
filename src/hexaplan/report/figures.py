"""The report's figures (matplotlib, Agg), each written as PNG and SVG.

- ``pareto``: the front in 3-D with its three 2-D projections, coloured by the third
  objective (jerk on a log axis), the extremes and the config's reference points (the paper's
  Table III on the default) marked.
- ``pose``: platform position and orientation over time for the three extremes (paper Figs. 4-6).
- ``legs_<extreme>``: leg displacement (stroke from the home pose) and leg jerk (Figs. 7-9).
- ``limits_<extreme>``: leg velocity, acceleration and force against their limits.
- ``safety_<extreme>``: joint angles, the smallest clearance between legs and the condition
  number against their limits (where set).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .data import EXTREMES, RunData, Trajectory
from .style import (COORD_STYLES, FRONT_CMAP, LEG_COLOURS, PAPER_STYLE, SOLUTION_COLOURS,
                    SOLUTION_LABELS, SOLUTION_MARKERS, rc, save_figure)

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure

__all__ = ["Figure", "make_figures", "pareto_figure", "pose_figure", "legs_figure",
           "limits_figure", "safety_figure"]

LIMIT_STYLE = {"color": "#222222", "linestyle": (0, (6, 3)), "linewidth": 1.2}
OFF_SCALE = 0.25
"""A limit line is drawn only when the peak reaches this fraction of it (else it is noted)."""


@dataclass
class Figure:
    """A written figure: its stem, title, caption and files (PNG first)."""

    stem: str
    title: str
    caption: str
    paths: list[Path]


def _new_figure(figsize: tuple[float, float]) -> "MplFigure":
    """A figure on its own Agg canvas: no pyplot, so no global backend switch, no figure
    manager, nothing to show or close (safe inside notebooks and servers)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure as MplFigure

    fig = MplFigure(figsize=figsize)
    FigureCanvasAgg(fig)
    return fig


def _solution_title(run: RunData, name: str) -> str:
    from ..text import sig

    t, e, j = run.F[run.extremes[name]]
    return f"{SOLUTION_LABELS[name]}: t_f = {sig(t, 5)} s, E = {sig(e, 4)} J, max jerk = {sig(j, 4)} mm/s³"


# ---------------------------------------------------------------------------------------------
# Pareto front


def _log_ticks(ax, axis: str, lo: float, hi: float) -> None:
    """Decade ticks labelled 10^k on a log10-valued axis of a 3-D plot."""
    from matplotlib.ticker import FixedLocator, FuncFormatter

    ticks = np.arange(np.floor(lo), np.ceil(hi) + 1)
    getattr(ax, f"{axis}axis").set_major_locator(FixedLocator(ticks))
    getattr(ax, f"{axis}axis").set_major_formatter(FuncFormatter(lambda v, _: f"$10^{{{int(round(v))}}}$"))


def _ref_style(run: RunData) -> dict:
    return PAPER_STYLE | {"label": run.reference_label}


def _halo():
    from matplotlib import patheffects

    return [patheffects.withStroke(linewidth=3, foreground="white")]


def _mark_extremes_2d(ax, run: RunData, i: int, j: int) -> None:
    xs = np.concatenate([run.F[:, i], run.reference[:, i]])
    mid = 0.5 * (xs.min() + xs.max())
    for name, k in run.extremes.items():
        x, y = run.F[k, i], run.F[k, j]
        ax.scatter([x], [y], s=140, marker=SOLUTION_MARKERS[name], c=SOLUTION_COLOURS[name],
                   edgecolors="black", linewidths=1.0, zorder=6, label=SOLUTION_LABELS[name])
        right = x > mid
        ax.annotate(SOLUTION_LABELS[name], (x, y), xytext=(-9 if right else 9, 7),
                    textcoords="offset points", ha="right" if right else "left", fontsize=9,
                    color=SOLUTION_COLOURS[name], fontweight="bold", zorder=7,
                    path_effects=_halo(), gid="extreme-label")


def _separate_labels(fig: "MplFigure") -> None:
    """Nudge the extremes' labels of each 2-D panel apart when they would overlap.

    Works in display coordinates once the layout is fixed, without drawing the figure: a label
    within 14 pt (vertically) and 90 pt (horizontally) of one already placed moves down (then
    up) in steps of 14 pt.
    """
    pt = fig.dpi / 72.0
    for ax in fig.axes:
        notes = [a for a in ax.texts if a.get_gid() == "extreme-label"]
        placed: list[tuple[float, float]] = []
        for note in sorted(notes, key=lambda a: -ax.transData.transform(a.xy)[1]):
            x, y = ax.transData.transform(note.xy)
            dx, dy0 = note.xyann
            for dy in (dy0, dy0 - 14, dy0 + 14, dy0 - 28, dy0 + 28, dy0 - 42):
                ly = y + dy * pt
                if not any(abs(ly - py) < 14 * pt and abs(x - px) < 90 * pt for px, py in placed):
                    break
            note.xyann = (dx, dy)
            placed.append((x, y + dy * pt))


def _label_extremes_3d(ax3, run: RunData) -> None:
    """Label the extremes of the 3-D panel as 2-D annotations at their projected positions
    (the view is fixed once the limits are), so that they can be nudged apart like the rest."""
    from mpl_toolkits.mplot3d import proj3d

    M = ax3.get_proj()
    for name, k in run.extremes.items():
        x, y, _ = proj3d.proj_transform(run.F[k, 0], run.F[k, 1], np.log10(run.F[k, 2]), M)
        ax3.annotate(SOLUTION_LABELS[name], (x, y), xytext=(9, 5), textcoords="offset points",
                     fontsize=9, color=SOLUTION_COLOURS[name], fontweight="bold", zorder=10,
                     path_effects=_halo(), gid="extreme-label")


def _projection(fig, ax, run: RunData, i: int, j: int, c: int, norm, cmap, labels) -> None:
    from matplotlib.cm import ScalarMappable

    F = run.F
    if len(F):
        ax.scatter(F[:, i], F[:, j], c=F[:, c], cmap=cmap, norm=norm, s=22,
                   edgecolors="none", alpha=0.9, zorder=3, label="hexaplan front")
    if len(run.reference):
        ax.scatter(run.reference[:, i], run.reference[:, j], **_ref_style(run))
    _mark_extremes_2d(ax, run, i, j)
    lb = run.summary.get("lower_bounds") or {}
    bounds = {0: lb.get("time_s"), 2: lb.get("max_jerk_mm_s3")}
    if bounds.get(i) is not None:
        ax.axvline(bounds[i], color="#555555", linestyle=":", linewidth=1.2, zorder=2,
                   label="lower bound")
    if bounds.get(j) is not None:
        ax.axhline(bounds[j], color="#555555", linestyle=":", linewidth=1.2, zorder=2,
                   label="lower bound" if bounds.get(i) is None else None)
    if j == 2:
        ax.set_yscale("log")
    ax.set_xlabel(labels[i])
    ax.set_ylabel(labels[j])
    ax.set_title(f"{labels[j].split(' (')[0]} vs {labels[i].split(' (')[0].lower()}, "
                 f"coloured by {labels[c].split(' (')[0].lower()}")
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, pad=0.02, label=labels[c])


def pareto_figure(run: RunData) -> "MplFigure":
    """The front in 3-D (time, energy, log jerk) and its three projections.

    Parameters
    ----------
    run : RunData

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize

    F = run.F
    ref = run.reference
    allF = np.vstack([F, ref]) if len(F) else (ref if len(ref) else np.ones((1, 3)))
    labels = ("time (s)", "energy (J)", "max leg jerk (mm/s³)")
    cmap = matplotlib.colormaps[FRONT_CMAP]
    norms = (Normalize(allF[:, 0].min(), allF[:, 0].max()),
             Normalize(allF[:, 1].min(), allF[:, 1].max()),
             LogNorm(allF[:, 2].min(), allF[:, 2].max()))
    fig = _new_figure((15, 11.5))
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    logj = np.log10(F[:, 2]) if len(F) else np.zeros(0)
    if len(F):
        ax3.scatter(F[:, 0], F[:, 1], logj, c=F[:, 2], cmap=cmap, norm=norms[2], s=16,
                    depthshade=False, alpha=0.9, label="hexaplan front")
    if len(ref):
        ax3.scatter(ref[:, 0], ref[:, 1], np.log10(ref[:, 2]),
                    **{k: v for k, v in _ref_style(run).items() if k != "zorder"}, depthshade=False)
    for name, k in run.extremes.items():
        p = (F[k, 0], F[k, 1], np.log10(F[k, 2]))
        ax3.scatter(*[[v] for v in p], s=150, marker=SOLUTION_MARKERS[name],
                    c=SOLUTION_COLOURS[name], edgecolors="black", linewidths=1.0,
                    depthshade=False, label=SOLUTION_LABELS[name])
    zl = np.log10(allF[:, 2])
    _log_ticks(ax3, "z", zl.min(), zl.max())
    ax3.set_xlabel(labels[0], labelpad=8)
    ax3.set_ylabel(labels[1], labelpad=10)
    ax3.set_zlabel(labels[2], labelpad=8)
    ax3.set_title("Pareto front in objective space, coloured by jerk")
    ax3.view_init(elev=22, azim=-52)
    for axis, k in (("x", 0), ("y", 1)):
        pad = 0.04 * (np.ptp(allF[:, k]) or 1.0)
        getattr(ax3, f"set_{axis}lim")(allF[:, k].min() - pad, allF[:, k].max() + pad)
    ax3.set_zlim(zl.min() - 0.1, zl.max() + 0.1)
    _projection(fig, fig.add_subplot(2, 2, 2), run, 0, 1, 2, norms[2], cmap, labels)
    _projection(fig, fig.add_subplot(2, 2, 3), run, 0, 2, 1, norms[1], cmap, labels)
    ax = fig.add_subplot(2, 2, 4)
    _projection(fig, ax, run, 1, 2, 0, norms[0], cmap, labels)
    handles, names = ax.get_legend_handles_labels()
    seen = dict(zip(names, handles))
    if "hexaplan front" in seen:
        from matplotlib.lines import Line2D

        seen["hexaplan front"] = Line2D([], [], marker="o", ls="", color="#3b528b", ms=6,
                                        label="hexaplan front (colour: third objective)")
    fig.legend(seen.values(), seen.keys(), loc="lower center", ncol=len(seen), frameon=False,
               bbox_to_anchor=(0.5, 0.0))
    hv = run.summary.get("hypervolume")
    fig.suptitle(f"Pareto front: {len(F)} certified solutions"
                 + (f", hypervolume {hv:.4f}" if isinstance(hv, (int, float)) else "")
                 + (f" — crosses: {run.reference_label}" if len(ref) else ""))
    fig.subplots_adjust(left=0.06, right=0.96, bottom=0.09, top=0.93, wspace=0.28, hspace=0.3)
    ax3.set_position((0.0, 0.49, 0.47, 0.43))
    _label_extremes_3d(ax3, run)
    _separate_labels(fig)
    return fig


# ---------------------------------------------------------------------------------------------
# Time histories


def _legend_legs(fig, extra: list | None = None) -> None:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, lw=2, label=f"leg {i + 1}") for i, c in enumerate(LEG_COLOURS)]
    handles += extra or []
    fig.legend(handles=handles, loc="upper center", ncol=len(handles), frameon=False,
               bbox_to_anchor=(0.5, 0.955))


def _limit(ax, limit: float, peak: float, unit: str, what: str) -> None:
    """Dashed +-limit lines, or a note when the signal is too small to share the scale.

    The peak is taken from the full-rate file, so it is the certified value, not the
    downsampled one; the note sits above the axes, clear of the curves.
    """
    share = peak / limit if limit > 0 else float("inf")
    if share >= OFF_SCALE:
        for s in (1, -1):
            ax.axhline(s * limit, **LIMIT_STYLE, zorder=2)
        ax.set_ylim(-1.12 * limit, 1.12 * limit)
        note = "dashed"
    else:
        note = "off scale"
    ax.text(1.0, 1.02, f"peak |{what}| {peak:.4g} {unit} = {100 * share:.3g} % of the limit "
            f"±{limit:g} {unit} ({note})", transform=ax.transAxes, ha="right", va="bottom",
            fontsize=9, color="#b00000" if share > 0.98 else "#333333")


def _legs(ax, traj: Trajectory, key: str) -> None:
    for i, c in enumerate(LEG_COLOURS):
        ax.plot(traj.t, traj.legs[key][:, i], color=c, lw=1.4)
    ax.set_xlim(traj.t[0], traj.t[-1])


def _history_axes(rows: int, height: float) -> tuple["MplFigure", list]:
    # not sharex: shared axes make every draw measure the tick labels of all siblings
    fig = _new_figure((11, height))
    axes = fig.subplots(rows, 1, squeeze=False)
    return fig, axes[:, 0]


def pose_figure(run: RunData) -> "MplFigure":
    """Platform position and orientation over time, one row per extreme (paper Figs. 4-6).

    Positions are drawn relative to the start pose (its value is in the legend) so that a
    20 mm motion of y is not flattened by its 1000 mm offset.
    """
    names = [n for n in EXTREMES if n in run.trajectories]
    fig = _new_figure((14, 3.3 * len(names) + 1.0))
    axes = fig.subplots(len(names), 2, squeeze=False)
    start = np.asarray(run.config.task.start, dtype=float)
    for r, name in enumerate(names):
        tr = run.trajectories[name]
        for c, (lo, unit, coords) in enumerate(((0, "mm", "xyz"), (3, "deg", "αβγ"))):
            ax = axes[r, c]
            for k, ch in enumerate(coords):
                colour, ls = COORD_STYLES[k]
                values = tr.pose[:, lo + k] - (start[k] if c == 0 else 0.0)
                label = (f"{ch} − {start[k]:g} mm" if c == 0 and start[k] else f"{ch}")
                ax.plot(tr.t, values, color=colour, linestyle=ls, lw=1.8, label=label)
            ax.set_xlim(tr.t[0], tr.t[-1])
            ax.set_ylabel("position from start (mm)" if c == 0 else "orientation (deg)")
            ax.set_xlabel("time (s)")
            ax.legend(loc="upper left", ncol=3, fontsize=8.5)
            kind = "position" if c == 0 else "orientation"
            ax.set_title(f"{SOLUTION_LABELS[name]}: platform {kind}", color=SOLUTION_COLOURS[name],
                         fontweight="bold")
        axes[r, 0].annotate(_solution_title(run, name), (0, 1.2), xycoords="axes fraction",
                            fontsize=9, color="#333333")
    fig.suptitle("Platform pose over time for the three extremes (x, y, z of {M} in {S}; "
                 "R = Rz(γ) Ry(β) Rx(α))" if run.config.mechanism.euler == "xyz" else
                 f"Platform pose over time (Euler '{run.config.mechanism.euler}')")
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.06, top=0.9, wspace=0.18, hspace=0.62)
    return fig


def legs_figure(run: RunData, name: str) -> "MplFigure":
    """Leg displacement from the home pose and leg jerk over time (paper Figs. 7-9)."""
    tr = run.trajectories[name]
    lim = run.limits
    fig, (a1, a2) = _history_axes(2, 7.5)
    _legs(a1, tr, "stroke")
    _limit(a1, lim["stroke"], tr.peaks["stroke"].max(), "mm", "stroke")
    a1.set_ylabel("leg displacement d_i (mm)")
    a1.set_title("stroke: d_i = l_i − l_i(home)", loc="left")
    _legs(a2, tr, "jerk")
    _limit(a2, lim["jerk"], tr.peaks["jerk"].max(), "mm/s³", "jerk")
    a2.set_ylabel("leg jerk d³l_i/dt³ (mm/s³)")
    a2.set_xlabel("time (s)")
    a2.set_title("actuator jerk d³l_i/dt³", loc="left")
    _legend_legs(fig)
    fig.suptitle(f"Leg displacement and jerk — {_solution_title(run, name)}",
                 color=SOLUTION_COLOURS[name], fontweight="bold")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=0.86, hspace=0.3)
    return fig


def limits_figure(run: RunData, name: str) -> "MplFigure":
    """Leg velocity, acceleration and force against their limits (dashed)."""
    tr = run.trajectories[name]
    lim = run.limits
    fig, axes = _history_axes(3, 9.5)
    rows = (("vel", "velocity", "leg velocity (mm/s)", "mm/s"),
            ("acc", "acceleration", "leg acceleration (mm/s²)", "mm/s²"),
            ("force", "force", "actuator force τ_i (N)", "N"))
    for ax, (key, lkey, ylabel, unit) in zip(axes, rows):
        _legs(ax, tr, key)
        _limit(ax, lim[lkey], tr.peaks[key].max(), unit, lkey)
        ax.set_ylabel(ylabel)
        ax.set_title(f"actuator {lkey}", loc="left")
    axes[-1].set_xlabel("time (s)")
    from matplotlib.lines import Line2D

    _legend_legs(fig, [Line2D([], [], **LIMIT_STYLE, label="±limit")])
    fig.suptitle(f"Actuator velocity, acceleration and force — {_solution_title(run, name)}",
                 color=SOLUTION_COLOURS[name], fontweight="bold")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.06, top=0.89, hspace=0.3)
    return fig


SAFETY_PANELS = (
    ("base_angle", "base_joint_angle", "base joint angle (deg)", "deg", "angle between leg and base joint axis"),
    ("platform_angle", "platform_joint_angle", "platform joint angle (deg)", "deg",
     "angle between leg and platform joint axis"),
    ("clearance", "leg_clearance", "smallest leg clearance (mm)", "mm", "closest pair of legs"),
    ("condition", "condition_number", "condition number", "", "scaled Jacobian"),
)


def safety_figure(run: RunData, name: str) -> "MplFigure":
    """Joint angles, the smallest clearance between legs and the condition number along the
    motion, each against its limit where one is set (SPEC "Mechanism safety")."""
    tr = run.trajectories[name]
    fig, axes = _history_axes(len(SAFETY_PANELS), 12.0)
    for ax, (key, lkey, ylabel, unit, what) in zip(axes, SAFETY_PANELS):
        data = tr.legs[key]
        if data.shape[1] == 6:
            _legs(ax, tr, key)
        else:
            ax.plot(tr.t, data[:, 0], color="#333333", lw=1.6)
            ax.set_xlim(tr.t[0], tr.t[-1])
        info = run.limit_info.get(lkey)
        if info is not None:
            limit = float(info.setting)
            ax.axhline(limit, **LIMIT_STYLE, zorder=2)
            worst = tr.peaks[key].max() if key != "clearance" else tr.legs[key].min()
            use = (worst / limit if key != "clearance" else
                   (limit / worst if worst > 0 else float("inf")))
            ax.text(1.0, 1.02, f"{what}: limit {limit:g} {unit}".rstrip() +
                    f"; {'peak' if key != 'clearance' else 'least'} {worst:.4g} {unit}".rstrip(),
                    transform=ax.transAxes, ha="right", va="bottom", fontsize=9,
                    color="#b00000" if use > 0.98 else "#333333")
        else:
            ax.text(1.0, 1.02, f"{what}: no limit set", transform=ax.transAxes, ha="right",
                    va="bottom", fontsize=9, color="#777777")
        ax.set_ylabel(ylabel)
    axes[-1].set_xlabel("time (s)")
    from matplotlib.lines import Line2D

    _legend_legs(fig, [Line2D([], [], **LIMIT_STYLE, label="limit")])
    fig.suptitle(f"Mechanism safety — {_solution_title(run, name)}", color=SOLUTION_COLOURS[name],
                 fontweight="bold")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.05, top=0.9, hspace=0.35)
    return fig


# ---------------------------------------------------------------------------------------------


def make_figures(run: RunData, folder: Path) -> list[Figure]:
    """Draw and write every figure of a run into ``folder``.

    Parameters
    ----------
    run : RunData
    folder : Path
        Usually ``run_dir / "figures"``.

    Returns
    -------
    list of Figure
    """
    jobs = [("pareto", "Pareto front",
             "The certified front in objective space and its three projections, each coloured "
             "by the third objective (jerk on a log scale); the extremes are marked"
             + (f" and the {run.reference_label} solutions shown as black crosses" if len(run.reference) else "")
             + "; dotted lines: lower bounds.",
             lambda: pareto_figure(run))]
    if run.trajectories:
        jobs.append(("pose", "Platform pose over time",
                     "Position (relative to the start pose) and orientation of the platform for "
                     "the three extremes (paper Figs. 4-6).", lambda: pose_figure(run)))
    for name in EXTREMES:
        if name not in run.trajectories:
            continue
        label = SOLUTION_LABELS[name]
        jobs.append((f"legs_{name}", f"Leg displacement and jerk: {label}",
                     f"Stroke from the home pose and actuator jerk of the six legs, {label} "
                     "solution (paper Figs. 7-9), from the 1 kHz certified trajectory.",
                     lambda n=name: legs_figure(run, n)))
        jobs.append((f"limits_{name}", f"Velocity, acceleration, force: {label}",
                     f"Each actuator's velocity, acceleration and force against its limit, "
                     f"{label} solution.", lambda n=name: limits_figure(run, n)))
        jobs.append((f"safety_{name}", f"Joint angles, clearance, conditioning: {label}",
                     f"Base and platform joint angles, the smallest clearance between two legs "
                     f"and the condition number of the scaled Jacobian against their limits, "
                     f"{label} solution.", lambda n=name: safety_figure(run, n)))
    global _JOBS
    _JOBS = [(stem, draw, folder) for stem, _, _, draw in jobs]
    try:
        if len(jobs) > 1 and _workers() > 1:
            # matplotlib draws one figure per process at a time: use both cores (forked
            # children inherit the jobs, so nothing needs pickling but the index)
            from ..optimize.parallel import fork_pool, stop_pool

            pool = fork_pool(_workers())
            try:
                paths = list(pool.map(_render, range(len(jobs))))
            finally:
                stop_pool(pool)
        else:
            paths = [_render(i) for i in range(len(jobs))]
    finally:
        _JOBS = []
    return [Figure(stem, title, caption, p) for (stem, title, caption, _), p in zip(jobs, paths)]


_JOBS: list = []


def _workers() -> int:
    from ..optimize.parallel import default_workers

    return default_workers()


def _render(i: int):
    import matplotlib

    stem, draw, folder = _JOBS[i]
    with matplotlib.rc_context(rc()):
        return save_figure(draw(), folder, stem)
