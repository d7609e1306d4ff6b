"""Files of a simulated run: ``simulation.csv``, ``simulation.json``, ``tracking.png``.

All three are made in memory and then written, each atomically (:mod:`hexaplan.io`), the
figure last: a folder holds a simulation only with its ``tracking.png``. Interface units (mm,
deg, N, J, s).

``simulation.csv``, one row per control instant: ``t_s``; the planned pose
``plan_x_mm .. plan_gamma_deg``; the simulated pose ``sim_x_mm .. sim_gamma_deg``; for each
leg ``plan_len{i}_mm, sim_len{i}_mm, ff{i}_N, fb{i}_N, force{i}_N`` (feed-forward, feedback,
applied force); then ``position_error_mm, angle_error_deg, loop_gap_mm``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..errors import UserError
from ..io import atomic_write, format_rows, new_files_removed_on_failure
from ..units import DEG, MM, POSE_SCALE
from .run import SimulationResult

__all__ = ["simulation_columns", "simulation_rows", "write_simulation", "tracking_figure", "tracking_png",
           "FILES"]

FILES = ("simulation.csv", "simulation.json", "tracking.png")
"""The files :func:`write_simulation` writes into its folder."""

_POSE = ("x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")


def simulation_columns() -> list[str]:
    """The header of ``simulation.csv``."""
    legs = [f"{q}{i}_{u}" for i in range(1, 7)
            for q, u in (("plan_len", "mm"), ("sim_len", "mm"), ("ff", "N"), ("fb", "N"),
                         ("force", "N"))]
    return (["t_s"] + [f"plan_{c}" for c in _POSE] + [f"sim_{c}" for c in _POSE] + legs
            + ["position_error_mm", "angle_error_deg", "loop_gap_mm"])


def simulation_rows(result: SimulationResult) -> np.ndarray:
    """Rows ``(n, 51)`` of ``simulation.csv`` (interface units)."""
    per_leg = np.stack([result.plan_lengths / MM, result.sim_lengths / MM, result.feedforward,
                        result.feedback, result.force], axis=-1)          # (n, 6, 5)
    n = len(result.t)
    return np.concatenate([result.t[:, None], result.plan_pose / POSE_SCALE,
                           result.sim_pose / POSE_SCALE, per_leg.reshape(n, -1),
                           (result.position_error / MM)[:, None],
                           (result.angle_error / DEG)[:, None], (result.loop_gap / MM)[:, None]],
                          axis=1)


def tracking_figure(result: SimulationResult, path: str | Path) -> Path:
    """Draw the tracking error and the forces over time to ``path`` (PNG)."""
    return atomic_write(path, tracking_png(result))


def tracking_png(result: SimulationResult) -> bytes:
    """The tracking error and the forces over time, drawn: the PNG file's bytes."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..report.style import rc

    # the report's style: no offset text ("+1e1" over the title, and 10 N read as 0.01 N)
    with matplotlib.rc_context(rc()):
        fig, axes = plt.subplots(4, 1, figsize=(9, 10), sharex=True, constrained_layout=True)
        _draw_tracking(result, fig, axes)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    plt.close(fig)
    return buffer.getvalue()


_SMALLER = {"mm": (("mm", 1.0), ("µm", 1e3), ("nm", 1e6)),
            "deg": (("deg", 1.0), ("mdeg", 1e3), ("µdeg", 1e6))}
"""The units an error is drawn in, largest first, with their factor from the first."""


def _in_readable_unit(values: np.ndarray, unit: str) -> tuple[np.ndarray, str]:
    """``values`` (in ``unit``) in the largest of :data:`_SMALLER` in which the largest of them
    is at least 0.1: a precision stage's errors of 4.6e-5 mm are drawn as 46 nm, not as ticks
    under a "1e-5" multiplier that the title overlaps."""
    top = float(np.nanmax(np.abs(values), initial=0.0)) if np.size(values) else 0.0
    for name, factor in _SMALLER[unit]:
        if top * factor >= 0.1 or not np.isfinite(top) or top == 0.0:
            return values * factor, name
    return values * factor, name


def _draw_tracking(result: SimulationResult, fig, axes) -> None:
    from ..report.style import LEG_COLOURS

    t = result.t
    s = result.summary()
    fig.suptitle(f"{result.machine.mechanism.name}: {result.controller}"
                 + (f", mass error {result.mass_error:+.0%}" if result.mass_error else "")
                 + (f", force noise {result.force_noise:g} N" if result.force_noise else "")
                 + f"\nmax position error {s['max_position_error_mm']:.3g} mm, "
                 f"angle {s['max_angle_error_deg']:.3g} deg, feedback ratio "
                 f"{s['feedback_ratio'] if s['feedback_ratio'] is not None else float('nan'):.3g}",
                 fontsize=10)
    ax = axes[0]
    pos, pos_unit = _in_readable_unit(result.position_error / MM, "mm")
    ang, ang_unit = _in_readable_unit(result.angle_error / DEG, "deg")
    ax.plot(t, pos, color="C0", label=f"position error ({pos_unit})")
    ax.set_ylabel(f"position error ({pos_unit})", color="C0")
    twin = ax.twinx()
    twin.plot(t, ang, color="C3", label=f"angle error ({ang_unit})")
    twin.set_ylabel(f"angle error ({ang_unit})", color="C3")
    # magnitudes, from 0: an axis from 7.27e-5 to 7.30e-5 made a steady error look like a trend
    ax.set_ylim(bottom=0.0)
    twin.set_ylim(bottom=0.0)
    ax.set_title("platform tracking error", fontsize=9)
    ax = axes[1]
    legs, leg_unit = _in_readable_unit(result.leg_error / MM, "mm")
    for i in range(6):
        ax.plot(t, legs[:, i], lw=1, color=LEG_COLOURS[i], label=f"leg {i + 1}")
    ax.set_ylabel(f"leg length error ({leg_unit})")
    ax.set_title("simulated minus planned leg length", fontsize=9, loc="left")
    # beside the title, above the axes: on the curves it hid the legs it names
    ax.legend(ncol=6, fontsize=7, loc="lower right", bbox_to_anchor=(1.0, 1.0), frameon=False,
              borderaxespad=0.1)
    ax = axes[2]
    for i in range(6):
        ax.plot(t, result.force[:, i], lw=1, color=LEG_COLOURS[i], label=f"leg {i + 1}")
    if result.force_limit and np.abs(result.force).max(initial=0.0) >= 0.8 * result.force_limit:
        for sign in (-1, 1):
            ax.axhline(sign * result.force_limit, color="k", ls=":", lw=0.8)
    ax.set_ylabel("applied force (N)")
    peak = np.abs(result.force).max(initial=0.0)
    limit_text = (f"; peak {peak:.4g} N, {peak / result.force_limit:.0%} of the "
                  f"{result.force_limit:g} N limit" if result.force_limit else "")
    parts = "feed-forward + feedback" + (" + noise" if result.force_noise else "")
    ax.set_title(f"actuator forces ({parts}){limit_text}", fontsize=9)
    ax = axes[3]
    floor = 1e-9 * max(np.abs(result.force).max(initial=0.0), 1e-30)
    for i in range(6):
        ax.plot(t, np.maximum(np.abs(result.feedback[:, i]), floor), lw=1, color=LEG_COLOURS[i],
                label=f"|fb {i + 1}|")
    # during the plan only: at rest after it (--hold) the dynamic part is zero, and its floor
    # stretched the log axis down nine decades (a trial)
    dynamic = np.maximum(np.abs(result.dynamic_force).max(axis=1), floor)
    ax.plot(t, np.where(t <= result.duration * (1 + 1e-9), dynamic, np.nan), color="k", lw=1.2,
            ls="--", label="largest |dynamic part| of the plan's force")
    ax.set_yscale("log")
    ax.set_ylabel("force (N)")
    ax.set_title("feedback force per leg against the plan's dynamic force (log scale)",
                 fontsize=9)
    ax.legend(fontsize=7, ncol=7, loc="upper center", bbox_to_anchor=(0.5, -0.32))
    ax.set_xlabel("time (s)")


def write_simulation(result: SimulationResult, out_dir: str | Path,
                     extra: dict | None = None) -> list[Path]:
    """Write ``simulation.csv``, ``simulation.json`` and ``tracking.png`` into ``out_dir``.

    Parameters
    ----------
    result : SimulationResult
    out_dir : path
        Folder (created if needed).
    extra : dict, optional
        More keys for ``simulation.json``.

    Returns
    -------
    list of Path
        The files written.
    """
    return write_simulation_files(out_dir, simulation_files(result, extra))


def simulation_files(result: SimulationResult, extra: dict | None = None) -> dict:
    """What :func:`write_simulation` writes, made and not yet written: ``{name: text or
    bytes}`` in the order they are written (the figure after the tables: a folder without it
    is not a simulation to the report). Everything is made first and written last: an
    interrupt while the figure was drawn left the tables of a new simulation beside no
    figure, or beside an earlier one's; and a sequence's stages are all drawn before any
    earlier simulation's files go (an interrupt in stage 2's figure left the folder empty)."""
    if not isinstance(result, SimulationResult):
        raise UserError(f"write_simulation: result must be what hexaplan.simulate returns, got "
                        f"{type(result).__name__}")
    table = ",".join(simulation_columns()) + "\n" + format_rows(simulation_rows(result))
    summary = json.dumps(result.summary() | (extra or {}), indent=2, allow_nan=False) + "\n"
    return {"simulation.csv": table, "simulation.json": summary,
            "tracking.png": tracking_png(result)}


def write_simulation_files(out_dir: str | Path, files: dict) -> list[Path]:
    """Write :func:`simulation_files` into ``out_dir`` (created if needed), all or none."""
    out = Path(out_dir)
    with new_files_removed_on_failure(out):
        (out / "tracking.png").unlink(missing_ok=True)
        return [atomic_write(out / name, data) for name, data in files.items()]
