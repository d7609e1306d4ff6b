"""Figures and a self-contained HTML report of a run folder, from its files alone.

``build_report(run_dir)`` reads ``front.json``, ``summary.json``, ``config.toml`` and
``trajectories/*.csv`` (the layout of :mod:`hexaplan.output`), then writes::

    run_dir/figures/pareto.{png,svg}            the front in 3-D and its three projections
    run_dir/figures/pose.{png,svg}              platform pose over time, three extremes
    run_dir/figures/legs_<extreme>.{png,svg}    leg stroke and jerk over time
    run_dir/figures/limits_<extreme>.{png,svg}  leg velocity, acceleration, force vs limits
    run_dir/figures/safety_<extreme>.{png,svg}  joint angles, clearance, conditioning vs limits
    run_dir/figures/{pose,legs,limits,safety}_selected-<kind>.{png,svg}
                                                the same for each solution saved into the folder
                                                by ``hexaplan select`` (evaluated at 1 kHz)
    run_dir/report.html                         one page, no network needed: the figures,
                                                each simulation's tracking.png (simulations/*/,
                                                and hexaplan simulate's trajectories/*.sim/ and
                                                selected-*.sim/), and an interactive front and
                                                machine view

Every file is written atomically (a temporary name in the same folder, then a rename). All
inputs are read and checked before the first file is written, so a bad folder raises one
:class:`~hexaplan.errors.UserError` and leaves nothing behind. ``hexaplan report DIR`` calls this.

The single-solution figures are functions of a trajectory record (:mod:`.records`,
:mod:`.histories`), which ``hexaplan plot SOLUTION.json`` (:mod:`.plot_command`) draws for any
solution file; ``hexaplan animate`` (:mod:`.animate_command`, :mod:`.motion`) renders the
machine moving to a GIF or MP4.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ["build_report", "build_sequence_report", "warm_up"]


def build_report(run_dir: str | Path, records: dict | None = None, progress=None) -> list[Path]:
    """Write the figures and ``report.html`` of a run folder.

    Parameters
    ----------
    run_dir : str or Path
        A folder written by ``hexaplan plan``.
    records : dict or None
        The extremes' records as :func:`hexaplan.output.write_run` reduced them while writing
        the folder (``records=`` there); without them they are evaluated again.
    progress : callable or None
        ``progress(done, total)`` as the figures are drawn.

    Returns
    -------
    list of Path
        The files written: each drawn figure's PNG and SVG, then ``report.html``.

    Raises
    ------
    hexaplan.errors.UserError
        When a file of the folder is missing or malformed (the message names it).
    """
    from .data import load_run
    from .figures import make_figures
    from .html import write_html

    from ..io import new_files_removed_on_failure

    run = load_run(run_dir, records)
    with new_files_removed_on_failure(run.run_dir):        # no figures without their page
        figures = make_figures(run, run.run_dir / "figures", progress)
        page = write_html(run, figures)
    return [p for fig in figures if not fig.external for p in fig.paths] + [page]


def build_sequence_report(seq_dir: str | Path, progress=None) -> list[Path]:
    """The figure and ``report.html`` of a sequence's run folder: the front of whole
    sequences (:func:`hexaplan.report.sequence.build_sequence_report`)."""
    from .sequence import build_sequence_report as build

    return build(seq_dir, progress)


def warm_up() -> None:
    """Import what :func:`build_report` draws with and load matplotlib's font list, so that a
    later report starts drawing at once (``hexaplan plan`` does this in a thread while its
    worker processes refine and certify, when its own process only waits)."""
    from . import data, html  # noqa: F401
    from .figures import warm_matplotlib

    warm_matplotlib()
