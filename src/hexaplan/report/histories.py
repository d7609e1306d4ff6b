"""Figures of single solutions over time, each a function of trajectory records alone.

- ``pose``: platform position and orientation over time, one row per record (paper Figs. 4-6).
- ``legs``: leg displacement (stroke from the home pose) and leg jerk (Figs. 7-9).
- ``limits``: leg velocity, acceleration and force against their limits.
- ``safety``: joint angles, the smallest clearance between legs and the condition number
  against their limits (where set).

A record (:class:`~hexaplan.report.records.Trajectory`) carries its limits, its task's start
pose and its Euler convention, so the report (a run's extremes and selected solutions) and
``hexaplan plot`` (any solution file) draw with the same functions. :func:`solution_jobs`
lists the figures of one record; :func:`pose_job` the pose figure of several.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Callable

import numpy as np

from ..text import percent, sig
from .records import Trajectory
from .style import COORD_STYLES, LEG_COLOURS, fit_header, new_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure as MplFigure

__all__ = ["pose_figure", "legs_figure", "limits_figure", "safety_figure", "solution_title",
           "objectives_text",
           "solution_jobs", "pose_job", "euler_text", "SAFETY_PANELS", "LIMIT_STYLE"]

LIMIT_STYLE = {"color": "#222222", "linestyle": (0, (6, 3)), "linewidth": 1.2}
OFF_SCALE = 0.25
"""A limit line is drawn only when the peak reaches this fraction of it (else it is noted)."""
SAFETY_OFF_SCALE = 0.02
"""The same for the safety figure's limits, whose margins a reviewer reads from the line (a
joint at a quarter of its cone is seen well beside it); below this share the signal would be
a flat line at the limit's scale."""
Job = tuple[str, str, str, Callable[[], "MplFigure"]]
"""A figure to draw: ``(stem, title, caption, draw)``."""


def objectives_text(objectives, extra=(), jerk_limit: float | None = None) -> str:
    """``"t_f = 9.9745 s, E = 655.2 J, max leg jerk = 127.2 mm/s³"``, then each of ``extra``
    (``(label, value, unit)`` of an ``[objectives] extra`` objective); with ``jerk_limit``
    (mm/s^3) the jerk gets the digits it takes to read on its side of the limit."""
    t, e, j = objectives
    return (f"t_f = {sig(t, 5)} s, E = {sig(e, 4)} J, "
            f"max leg jerk = {sig(j, 4, jerk_limit)} mm/s³"
            + "".join(f", {label} = {sig(value, 5)} {unit}" for label, value, unit in extra))


def _jerk_limit(tr: Trajectory) -> float | None:
    """The leg jerk limit (mm/s^3) the motion is judged on, if known."""
    info = (tr.limit_info or {}).get("jerk")
    return float(info.setting) if info is not None else None


def solution_title(tr: Trajectory) -> str:
    """``"min time: t_f = 9.9745 s, E = 655.2 J, max leg jerk = 127.2 mm/s³"``."""
    return (tr.label if tr.objectives is None
            else f"{tr.label}: {objectives_text(tr.objectives, tr.extra_objectives, _jerk_limit(tr))}")


def euler_text(euler: str) -> str:
    """The rotation of a convention in words: ``R = Rz(γ) Ry(β) Rx(α)`` for ``"xyz"``
    (lower case: fixed axes, the first rotation rightmost; upper case: moving axes)."""
    names = "αβγ"
    factors = [f"R{ch.lower()}({names[k]})" for k, ch in enumerate(euler)]
    if euler == euler.lower():
        factors.reverse()
    return "R = " + " ".join(factors)


def _legend_handles(extra: list | None = None) -> list:
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=c, lw=2, label=f"leg {i + 1}") for i, c in enumerate(LEG_COLOURS)]
    return handles + (extra or [])


def _limit(ax, limit: float, peak: float, unit: str, what: str) -> bool:
    """Dashed +-limit lines, or a note when the signal is too small to share the scale;
    returns whether the lines were drawn.

    The peak is taken from the full-rate motion, so it is the certified value, not the
    downsampled one; the note sits above the axes, clear of the curves.
    """
    share = peak / limit if limit > 0 else float("inf")
    if share >= OFF_SCALE:
        for s in (1, -1):
            ax.axhline(s * limit, **LIMIT_STYLE, zorder=2)
        # the limit and the whole signal in view (a motion judged on tighter limits than
        # it was planned for goes beyond them)
        top = max(1.12 * limit, 1.05 * peak)
        ax.set_ylim(-top, top)
        note = "dashed"
    else:
        note = "off scale"
    ax.text(1.0, 1.02, f"peak |{what}| {sig(peak, 4, limit)} {unit} = {percent(share)} of the limit "
            f"±{limit:g} {unit} ({note})", transform=ax.transAxes, ha="right", va="bottom",
            fontsize=9, color="#b00000" if share > 0.98 else "#333333")
    return note == "dashed"


def _leg_length_stops(ax, tr: Trajectory, stops) -> bool:
    """The ``leg_length = [lo, hi]`` stops as strokes, each leg's in its colour (legs of other
    home lengths have them at other strokes), those near the view only, the view widened to
    show them; returns whether any was near (a micrometre motion beside stops 15 mm away was
    a flat line on their scale)."""
    home = tr.legs["len"][0] - tr.legs["stroke"][0]
    levels = np.array([[float(b) - h for b in stops] for h in home])
    lo, hi = ax.get_ylim()
    reach = 1.5 * max(abs(lo), abs(hi))
    near = np.abs(levels) <= reach
    for i, c in enumerate(LEG_COLOURS):
        for level in levels[i][near[i]]:
            ax.axhline(level, color=c, lw=1.0, ls=(0, (1, 2)), zorder=1)
    if not near.any():
        ax.set_ylim(lo, hi)
        return False
    shown = levels[near]
    pad = 0.04 * (max(hi, shown.max()) - min(lo, shown.min()))
    ax.set_ylim(min(lo, shown.min() - pad), max(hi, shown.max() + pad))
    return True


def _legs(ax, tr: Trajectory, key: str) -> None:
    for i, c in enumerate(LEG_COLOURS):
        ax.plot(tr.t, tr.legs[key][:, i], color=c, lw=1.4)
    ax.set_xlim(tr.t[0], tr.t[-1])


def _history_axes(rows: int, height: float) -> tuple["MplFigure", list]:
    # not sharex: shared axes make every draw measure the tick labels of all siblings
    fig = new_figure((11, height))
    axes = fig.subplots(rows, 1, squeeze=False)
    return fig, axes[:, 0]


def pose_figure(records: list[Trajectory]) -> "MplFigure":
    """Platform position and orientation over time, one row per record (paper Figs. 4-6).

    Positions are drawn relative to the start pose (its value is in the legend) so that a
    20 mm motion of y is not flattened by its 1000 mm offset.

    Parameters
    ----------
    records : list of Trajectory
        All of one task (they share the start pose and the Euler convention of the first).
    """
    fig = new_figure((14, 3.3 * len(records) + 1.0))
    axes = fig.subplots(len(records), 2, squeeze=False)
    start = np.asarray(records[0].start if records[0].start is not None else records[0].pose[0],
                       dtype=float)
    for r, tr in enumerate(records):
        for c, (lo, coords) in enumerate(((0, "xyz"), (3, "αβγ"))):
            ax = axes[r, c]
            for k, ch in enumerate(coords):
                colour, ls = COORD_STYLES[k]
                values = tr.pose[:, lo + k] - (start[k] if c == 0 else 0.0)
                shift = start[k]
                label = (f"{ch} {'−' if shift > 0 else '+'} {abs(shift):g} mm"
                         if c == 0 and shift else f"{ch}")
                ax.plot(tr.t, values, color=colour, linestyle=ls, lw=1.8, label=label)
            ax.set_xlim(tr.t[0], tr.t[-1])
            ax.set_ylabel("position from start (mm)" if c == 0 else "orientation (deg)")
            ax.set_xlabel("time (s)")
            ax.legend(loc="upper left", ncol=3, fontsize=8.5)
            kind = "position" if c == 0 else "orientation"
            ax.set_title(f"{tr.label}: platform {kind}", color=tr.colour, fontweight="bold")
        axes[r, 0].annotate(solution_title(tr), (0, 1.2), xycoords="axes fraction",
                            fontsize=9, color="#333333")
    what = (f": {records[0].label}" if len(records) == 1 else
            " for the three extremes" if len(records) == 3 else f" for {len(records)} solutions")
    fig.suptitle(f"Platform pose over time{what} (x, y, z of {{M}} in {{S}}; "
                 f"{euler_text(records[0].euler)})")
    height = fig.get_figheight()                       # margins in inches: the same for any n
    fig.subplots_adjust(left=0.06, right=0.98, bottom=0.65 / height, top=1 - 1.09 / height,
                        wspace=0.18, hspace=0.62)
    fit_header(fig)
    return fig


def _header(fig, tr: Trajectory, what: str, extra: list | None = None) -> float:
    """Title (the record's label and ``what``), its objectives below, the legend of the legs;
    returns the figure fraction where the axes may begin."""
    height = fig.get_figheight() * fig.dpi
    fig.suptitle(f"{what} — {tr.label}", color=tr.colour, fontweight="bold",
                 y=1 - 8 / height, va="top")
    if tr.objectives is not None:
        fig.text(0.5, 1 - 34 / height, objectives_text(tr.objectives, tr.extra_objectives,
                                                       _jerk_limit(tr)),
                 ha="center", va="top", fontsize=10, color="#333333", gid="subtitle")
    fig.legend(handles=_legend_handles(extra), loc="upper center", ncol=len(_legend_handles(extra)),
               frameon=False, bbox_to_anchor=(0.5, 1 - 52 / height))
    return 1 - 110 / height


def legs_figure(tr: Trajectory) -> "MplFigure":
    """Leg displacement from the home pose and leg jerk over time (paper Figs. 7-9)."""
    lim = tr.limits
    fig, (a1, a2) = _history_axes(2, 7.5)
    _legs(a1, tr, "stroke")
    _limit(a1, lim["stroke"], tr.peaks["stroke"].max(), "mm", "stroke")
    a1.set_ylabel("leg displacement d_i (mm)")
    title = "stroke: d_i = l_i − l_i(home)"
    if lim.get("leg_length") is not None and len(tr.t):
        title += ("; dotted: each leg's leg_length stops"
                  if _leg_length_stops(a1, tr, lim["leg_length"])
                  else "; leg_length stops off scale")
    a1.set_title(title, loc="left")
    _legs(a2, tr, "jerk")
    _limit(a2, lim["jerk"], tr.peaks["jerk"].max(), "mm/s³", "jerk")
    a2.set_ylabel("leg jerk d³l_i/dt³ (mm/s³)")
    a2.set_xlabel("time (s)")
    a2.set_title("actuator jerk d³l_i/dt³", loc="left")
    top = _header(fig, tr, "Leg displacement and jerk")
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.08, top=top, hspace=0.3)
    fit_header(fig)
    return fig


def limits_figure(tr: Trajectory) -> "MplFigure":
    """Leg velocity, acceleration and force against their limits (dashed)."""
    from matplotlib.lines import Line2D

    lim = tr.limits
    fig, axes = _history_axes(3, 9.5)
    rows = (("vel", "velocity", "leg velocity (mm/s)", "mm/s"),
            ("acc", "acceleration", "leg acceleration (mm/s²)", "mm/s²"),
            ("force", "force", "actuator force τ_i (N)", "N"))
    drawn = False
    for ax, (key, lkey, ylabel, unit) in zip(axes, rows):
        _legs(ax, tr, key)
        drawn |= _limit(ax, lim[lkey], tr.peaks[key].max(), unit, lkey)
        ax.set_ylabel(ylabel)
        ax.set_title(f"actuator {lkey}", loc="left")
    axes[-1].set_xlabel("time (s)")
    # the key names the limit lines only where some panel draws them
    top = _header(fig, tr, "Actuator velocity, acceleration and force",
                  [Line2D([], [], **LIMIT_STYLE, label="±limit")] if drawn else None)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.06, top=top, hspace=0.3)
    fit_header(fig)
    return fig


SAFETY_PANELS = (
    ("base_angle", "base_joint_angle", "base joint angle (deg)", "deg", "angle between leg and base joint axis"),
    ("platform_angle", "platform_joint_angle", "platform joint angle (deg)", "deg",
     "angle between leg and platform joint axis"),
    ("clearance", "leg_clearance", "smallest leg clearance (mm)", "mm", "closest pair of legs"),
    ("condition", "condition_number", "condition number", "", "scaled Jacobian"),
)


def safety_figure(tr: Trajectory) -> "MplFigure":
    """Joint angles, the smallest clearance between legs and the condition number along the
    motion, each against its limit where one is set (SPEC "Mechanism safety")."""
    from matplotlib.lines import Line2D

    fig, axes = _history_axes(len(SAFETY_PANELS), 12.0)
    drawn = False
    for ax, (key, lkey, ylabel, unit, what) in zip(axes, SAFETY_PANELS):
        data = tr.legs[key]
        if data.shape[1] == 6:
            _legs(ax, tr, key)
        else:
            ax.plot(tr.t, data[:, 0], color="#333333", lw=1.6)
            ax.set_xlim(tr.t[0], tr.t[-1])
        info = tr.limit_info.get(lkey)
        least = key == "clearance"
        worst = float(tr.lows[key].min() if least and key in tr.lows else
                      data.min() if least else tr.peaks[key].max())
        if info is not None:
            limit = float(info.setting)
            use = (limit / worst if worst > 0 else float("inf")) if least else worst / limit
            # as the limits figure: the line only when the signal is near enough to share
            # its scale (a joint turning 0.01 deg was a flat line on a 0-30 deg axis)
            on_scale = use >= SAFETY_OFF_SCALE
            if on_scale:
                ax.axhline(limit, **LIMIT_STYLE, zorder=2)
                drawn = True
            ax.text(1.0, 1.02, f"{what}: limit {limit:g} {unit}".rstrip() +
                    f"; {'least' if least else 'peak'} {sig(worst, 4, limit)} {unit}".rstrip()
                    + (f" ({tr.closest_pair})" if least and tr.closest_pair else "")
                    + ("" if on_scale else " (limit off scale)"),
                    transform=ax.transAxes, ha="right", va="bottom", fontsize=9,
                    color="#b00000" if use > 0.98 else "#333333")
        else:
            ax.text(1.0, 1.02, f"{what}: no limit set; {'least' if least else 'peak'} "
                    f"{worst:.4g} {unit}".rstrip()
                    + (f" ({tr.closest_pair})" if least and tr.closest_pair else ""),
                    transform=ax.transAxes, ha="right",
                    va="bottom", fontsize=9, color="#777777")
        ax.set_ylabel(ylabel)
    axes[-1].set_xlabel("time (s)")
    top = _header(fig, tr, "Mechanism safety",
                  [Line2D([], [], **LIMIT_STYLE, label="limit")] if drawn else None)
    fig.subplots_adjust(left=0.08, right=0.98, bottom=0.05, top=top, hspace=0.35)
    fit_header(fig)
    return fig


# ---------------------------------------------------------------------------------------------


def pose_job(records: list[Trajectory], stem: str = "pose") -> Job:
    """The pose figure of several records (the run's extremes: paper Figs. 4-6)."""
    labels = ", ".join(tr.label for tr in records)
    return (stem, "Platform pose over time" + (f": {records[0].label}" if len(records) == 1 else ""),
            f"Position (relative to the start pose) and orientation of the platform ({labels}).",
            lambda: pose_figure(records))


def solution_jobs(tr: Trajectory, suffix: str | None = None, pose: bool = False) -> list[Job]:
    """The figures of one record: its pose (when ``pose``), legs, limits and safety.

    Parameters
    ----------
    tr : Trajectory
    suffix : str or None
        Stems are ``legs_<suffix>`` ...; None: ``legs``, ``limits``, ``safety``, ``pose``.
    pose : bool
        Include the pose figure of this record alone.
    """
    name = f"_{suffix}" if suffix else ""
    label = tr.label
    rate = (f"evaluated at 1 kHz (at least 2000 samples) from {tr.source}"
            if tr.source.endswith(".json") else
            "from the certified trajectory at 1 kHz (at least 2000 samples)")
    jobs = [pose_job([tr], f"pose{name}")] if pose else []
    jobs += [
        (f"legs{name}", f"Leg displacement and jerk: {label}",
         f"Stroke from the home pose and actuator jerk of the six legs, {label} solution, "
         f"{rate}.", lambda: legs_figure(tr)),
        (f"limits{name}", f"Velocity, acceleration, force: {label}",
         f"Each actuator's velocity, acceleration and force against its limit, {label} "
         "solution.", lambda: limits_figure(tr)),
        (f"safety{name}", f"Joint angles, clearance, conditioning: {label}",
         "Base and platform joint angles, the smallest clearance between two legs and the "
         f"condition number of the scaled Jacobian against their limits, {label} solution.",
         lambda: safety_figure(tr)),
    ]
    return jobs
