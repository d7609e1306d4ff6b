"""The report's figures (matplotlib, Agg), each written as PNG and SVG.

- ``pareto``: the front in 3-D with its three 2-D projections, coloured by the third
  objective (jerk on a log axis), the extremes and the config's reference points (the paper's
  Table III on the default) marked.
- ``pose``: platform position and orientation over time for the three extremes (paper Figs. 4-6).
- ``legs_<name>``, ``limits_<name>``, ``safety_<name>``: the time histories of each extreme and
  of each solution saved by ``hexaplan select`` (:mod:`hexaplan.report.histories`, which
  ``hexaplan plot`` draws too); a selected solution also gets ``pose_<name>``.
- ``simulation_<name>``: a simulation's tracking figure, as it was saved (PNG only).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .data import RunData
from .histories import (legs_figure, limits_figure, pose_figure, pose_job, safety_figure,
                        solution_jobs)
from .style import (FRONT_CMAP, PAPER_STYLE, SOLUTION_COLOURS, SOLUTION_LABELS,
                    SOLUTION_MARKERS, new_figure, rc, save_figure)

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure

__all__ = ["Figure", "make_figures", "render_jobs", "pareto_figure", "pose_figure",
           "legs_figure", "limits_figure", "safety_figure", "extra_objectives_figure",
           "simulation_caption"]


@dataclass
class Figure:
    """A figure of the report: its stem, title, caption and files (PNG first).

    ``external`` figures were not drawn by the report (a simulation's own PNG): they are shown
    but not among the files it writes.
    """

    stem: str
    title: str
    caption: str
    paths: list[Path]
    external: bool = field(default=False)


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


def _reference(run: RunData, *columns: int) -> np.ndarray:
    """The reference points, or none where one of ``columns`` is an objective they do not
    give (the references give time, energy and jerk only)."""
    ref = run.reference
    return ref if len(ref) and max(columns) < ref.shape[1] else np.zeros((0, 3))


def _mark_extremes_2d(ax, run: RunData, i: int, j: int) -> None:
    xs = np.concatenate([run.F[:, i], _reference(run, i, j)[:, i]])
    mid = 0.5 * (xs.min() + xs.max()) if len(xs) else 0.0     # an empty front, no reference
    for name, k in run.extremes.items():
        x, y = run.F[k, i], run.F[k, j]
        ax.scatter([x], [y], s=140, marker=SOLUTION_MARKERS[name], c=SOLUTION_COLOURS[name],
                   edgecolors="black", linewidths=1.0, zorder=6, label=SOLUTION_LABELS[name])
        right = x > mid
        ax.annotate(SOLUTION_LABELS[name], (x, y), xytext=(-9 if right else 9, 7),
                    textcoords="offset points", ha="right" if right else "left", fontsize=9,
                    color=SOLUTION_COLOURS[name], fontweight="bold", zorder=7,
                    path_effects=_halo(), gid="extreme-label")


LABEL_HEIGHT = 10.0
"""Height (pt) of an extreme's label above its baseline (9 pt bold text)."""


def _separate_labels(fig: "MplFigure") -> None:
    """Nudge the extremes' labels of each 2-D panel apart when they would overlap.

    Works in display coordinates once the layout is fixed, without drawing the figure: a label
    within 14 pt (vertically) and 90 pt (horizontally) of one already placed moves down (then
    up) in steps of 14 pt, to a place inside its panel where there is one (an extreme at the
    top of a panel had its label over the panel's title).
    """
    pt = fig.dpi / 72.0
    for ax in fig.axes:
        notes = [a for a in ax.texts if a.get_gid() == "extreme-label"]
        placed: list[tuple[float, float]] = []
        top, bottom = ax.bbox.y1 - LABEL_HEIGHT * pt, ax.bbox.y0
        for note in sorted(notes, key=lambda a: -ax.transData.transform(a.xy)[1]):
            x, y = ax.transData.transform(note.xy)
            dx, dy0 = note.xyann
            steps = (dy0, dy0 - 14, dy0 + 14, dy0 - 28, dy0 + 28, dy0 - 42)
            free = [dy for dy in steps if not any(
                abs(y + dy * pt - py) < 14 * pt and abs(x - px) < 90 * pt for px, py in placed)]
            inside = [dy for dy in free if bottom <= y + dy * pt <= top]
            dy = (inside or free or [steps[-1]])[0]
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
    """Objective ``j`` against objective ``i`` (columns of ``run.F``, named by ``labels``),
    coloured by objective ``c``; the jerk (column 2) on a log scale."""
    from matplotlib.cm import ScalarMappable

    F = run.F
    if len(F):
        ax.scatter(F[:, i], F[:, j], c=F[:, c], cmap=cmap, norm=norm, s=22,
                   edgecolors="none", alpha=0.9, zorder=3, label="hexaplan front")
    ref = _reference(run, i, j)
    if len(ref):
        ax.scatter(ref[:, i], ref[:, j], **_ref_style(run))
    _mark_extremes_2d(ax, run, i, j)
    lb = run.summary.get("lower_bounds") or {}
    bounds = {0: lb.get("time_s"), 2: lb.get("max_jerk_mm_s3")}
    if bounds.get(i) is not None:
        ax.axvline(bounds[i], color="#555555", linestyle=":", linewidth=1.2, zorder=2,
                   label="lower bound")
    if bounds.get(j) is not None:
        ax.axhline(bounds[j], color="#555555", linestyle=":", linewidth=1.2, zorder=2,
                   label="lower bound" if bounds.get(i) is None else None)
    if i == 2:
        ax.set_xscale("log")
    if j == 2:
        ax.set_yscale("log")
    ax.set_xlabel(labels[i])
    ax.set_ylabel(labels[j])
    ax.set_title(f"{labels[j].split(' (')[0]} vs {labels[i].split(' (')[0].lower()}, "
                 f"coloured by {labels[c].split(' (')[0].lower()}")
    fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), ax=ax, pad=0.02, label=labels[c])


def pareto_figure(run: RunData, members: str = "certified solutions") -> "MplFigure":
    """The front in 3-D (time, energy, log jerk) and its three projections.

    Parameters
    ----------
    run : RunData
    members : str
        What the title calls the front's members ("certified sequences" for a sequence's
        front of whole sequences).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize

    F = run.F[:, :3]                       # time, energy, jerk (extra objectives: the tables)
    ref = run.reference
    allF = np.vstack([F, ref]) if len(F) else (ref if len(ref) else np.ones((1, 3)))
    labels = ("time (s)", "energy (J)", "max leg jerk (mm/s³)")
    cmap = matplotlib.colormaps[FRONT_CMAP]
    norms = (Normalize(allF[:, 0].min(), allF[:, 0].max()),
             Normalize(allF[:, 1].min(), allF[:, 1].max()),
             LogNorm(allF[:, 2].min(), allF[:, 2].max()))
    fig = new_figure((15, 11.5))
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
    fig.suptitle(f"Pareto front: {len(F)} {members}"
                 + (f", hypervolume {hv:.4f}" if isinstance(hv, (int, float)) else "")
                 + (f" — crosses: {run.reference_label}" if len(ref) else ""))
    fig.subplots_adjust(left=0.06, right=0.96, bottom=0.09, top=0.93, wspace=0.28, hspace=0.3)
    ax3.set_position((0.0, 0.49, 0.47, 0.43))
    _label_extremes_3d(ax3, run)
    _separate_labels(fig)
    return fig


def extra_objectives_figure(run: RunData) -> "MplFigure":
    """Each objective beyond the three (``[objectives] extra``) against time, energy and
    jerk: one row of three panels per extra objective, coloured as the Pareto figure's
    projections, the extremes marked.

    Parameters
    ----------
    run : RunData
        A run whose front has more than three objectives.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib
    from matplotlib.colors import LogNorm, Normalize

    from ..objectives import make_objectives

    extra = make_objectives(extra=run.config.objectives.extra)[3:]
    F = run.F
    labels = ("time (s)", "energy (J)", "max leg jerk (mm/s³)",
              *(f"{o.label} ({o.unit})" for o in extra))
    cmap = matplotlib.colormaps[FRONT_CMAP]
    norms = {0: Normalize(F[:, 0].min(), F[:, 0].max()),
             2: LogNorm(F[:, 2].min(), F[:, 2].max())}
    fig = new_figure((15, 0.8 + 4.6 * len(extra)))
    for row in range(len(extra)):
        k = 3 + row
        for col, (i, c) in enumerate(((0, 2), (1, 2), (2, 0))):
            ax = fig.add_subplot(len(extra), 3, 3 * row + col + 1)
            _projection(fig, ax, run, i, k, c, norms[c], cmap, labels)
    fig.suptitle(f"The extra objective{'s' if len(extra) > 1 else ''} of the front: "
                 f"{len(F)} certified solutions")
    fig.subplots_adjust(left=0.06, right=0.97, bottom=0.1, top=0.86 if len(extra) == 1 else 0.92,
                        wspace=0.35, hspace=0.4)
    _separate_labels(fig)
    return fig


def simulation_caption(sim) -> str:
    """A simulation's caption from its ``simulation.json``: the controller, the largest
    position error, the feedback ratio, then any other plain values it records."""
    from ..text import printable, sig

    info = sim.info
    known = {"controller": None, "max_position_error_mm": ("largest position error", "mm"),
             "feedback_ratio": ("feedback ratio", "")}
    parts = []
    ctrl = info.get("controller")
    if isinstance(ctrl, dict):
        ctrl = ctrl.get("name") or ctrl.get("kind") or ", ".join(
            f"{k} {v}" for k, v in ctrl.items() if isinstance(v, (str, int, float)))
    if isinstance(ctrl, (str, int, float)) and not isinstance(ctrl, bool):
        parts.append(f"controller {ctrl}")
    for key, (what, unit) in ((k, v) for k, v in known.items() if v is not None):
        v = info.get(key)
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            parts.append(f"{what} {sig(v, 4)} {unit}".rstrip())
    if info.get("diverged") is True:
        parts.append("warning: the simulation went unstable and was stopped")
    elif info.get("lost_track") is True:
        parts.append("warning: the simulated platform left the plan (lost track)")
    if info.get("saturated") is True:
        parts.append("warning: the commanded force reached the force limit")
    stop = info.get("end_stop")
    if info.get("reached_end_stop") is True and isinstance(stop, dict):
        when = stop.get("t_s")
        when = f" at t = {when:.3f} s" if isinstance(when, (int, float)) else ""
        parts.append(f"warning: leg {stop.get('leg')} reached its {stop.get('stop')} end stop{when}")
    for key, v in info.items():
        if key in known or len(parts) >= 10:
            continue
        if isinstance(v, (int, float)) and not isinstance(v, bool):
            parts.append(f"{_words(key)} {sig(v, 4)}{_unit_of(key)}")
        elif isinstance(v, str) and len(v) <= 60:
            parts.append(f"{_words(key)} {v}")
    body = "; ".join(printable(p) for p in parts) if parts else "no simulation.json beside it"
    folder = getattr(sim, "folder", "") or f"simulations/{sim.name}"
    return f"Tracking of the simulation in {printable(folder)}/: {body}."


_UNITS = (("_mm_s2", " mm/s²"), ("_mm_s", " mm/s"), ("_mm", " mm"), ("_deg", " deg"),
          ("_hz", " Hz"), ("_s", " s"), ("_n", " N"), ("_j", " J"), ("_w", " W"))


def _unit_of(key: str) -> str:
    low = key.lower()
    return next((u for suffix, u in _UNITS if low.endswith(suffix)), "")


def _words(key: str) -> str:
    low = key.lower()
    for suffix, _ in _UNITS:
        if low.endswith(suffix):
            key = key[:-len(suffix)]
            break
    return key.replace("_", " ")


def make_figures(run: RunData, folder: Path, progress=None) -> list[Figure]:
    """Draw and write every figure of a run into ``folder``.

    Parameters
    ----------
    run : RunData
    folder : Path
        Usually ``run_dir / "figures"``.
    progress : callable or None
        ``progress(done, total)`` as the figures are drawn.

    Returns
    -------
    list of Figure
        The drawn figures, then the simulations' (``external``).
    """
    # an empty front with no reference solutions has no point to draw: four empty panels
    # only look like a drawing that failed (the page says why the front is empty)
    jobs = []
    if len(run.F) or len(run.reference):
        jobs.append(("pareto", "Pareto front",
                     "The certified front in objective space and its three projections, each "
                     "coloured by the third objective (jerk on a log scale); the extremes are "
                     "marked" + (f" and the {run.reference_label} solutions shown as black "
                                 "crosses" if len(run.reference) else "")
                     + "; dotted lines: lower bounds.", lambda: pareto_figure(run)))
    if run.F.ndim == 2 and run.F.shape[1] > 3 and len(run.F):
        jobs.append(("pareto_extra", "Pareto front: the extra objectives",
                     "Each objective beyond time, energy and jerk ([objectives] extra) against "
                     "those three, coloured by the jerk (by the time in the jerk's panel); the "
                     "extremes are marked.", lambda: extra_objectives_figure(run)))
    extremes = list(run.trajectories.values())        # in the objectives' order
    if extremes:
        jobs.append(pose_job(extremes))
    for tr in extremes:
        jobs += solution_jobs(tr, tr.name)
    for name, tr in run.selected.items():
        jobs += solution_jobs(tr, name, pose=True)
    figures = render_jobs(jobs, folder, progress, stamp=run.stage)
    figures += [Figure(f"simulation_{sim.name}", f"Simulation: {sim.name}", simulation_caption(sim),
                       [sim.png], external=True) for sim in run.simulations]
    return figures


def render_jobs(jobs: list, folder: Path, progress=None, stamp: str | None = None) -> list[Figure]:
    """Draw ``(stem, title, caption, draw)`` jobs and write each as PNG and SVG in ``folder``,
    on both cores when there are several (matplotlib draws one figure per process at a time);
    ``stamp`` (a sequence stage's name) is written in each figure's lower right corner, so a
    figure taken out of its folder still says which stage it shows.

    Parameters
    ----------
    jobs : list of tuple
        ``draw()`` returns a matplotlib figure.
    folder : Path
    progress : callable or None
        ``progress(done, total)`` as the figures are written.

    Returns
    -------
    list of Figure
    """
    from ..optimize.parallel import fork_map

    warm_matplotlib()
    paths = fork_map(lambda job: _render(job[0], job[3], folder, stamp), jobs, progress=progress)
    return [Figure(stem, title, caption, p) for (stem, title, caption, _), p in zip(jobs, paths)]


def warm_matplotlib() -> None:
    """Import what drawing needs and load the font list once, before the processes fork, so
    that each of them does not pay for it again."""
    from matplotlib import font_manager
    from matplotlib.backends import backend_agg, backend_svg  # noqa: F401
    from matplotlib.figure import Figure as _Figure  # noqa: F401

    font_manager.findfont(font_manager.FontProperties())


def _render(stem: str, draw, folder: Path, stamp: str | None = None):
    import matplotlib

    from .style import missing_glyphs_unsaid

    with matplotlib.rc_context(rc()), missing_glyphs_unsaid():
        fig = draw()
        if stamp:
            fig.text(0.995, 0.004, stamp, ha="right", va="bottom", fontsize=8, color="#555555",
                     gid="stage")
        return save_figure(fig, folder, stem)
