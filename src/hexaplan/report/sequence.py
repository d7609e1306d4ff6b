"""The report of a sequence's run folder: the front of whole sequences, beside its stages'.

A sequence's stages are ordinary runs, each with its own figures and ``report.html`` (see
:func:`hexaplan.report.build_report`). What a design review of the whole move needs on top
is the front of whole sequences (time and energy summed over the stages and their dwells,
jerk the largest of any stage: ``hexaplan.sequences``) and which stage motions make each of
its extremes. :func:`build_sequence_report` draws that front as the Pareto figure of a run
(``figures/pareto.png`` and ``.svg``) and writes a self-contained ``report.html`` with it, a
table of the extremes and links to the stage reports.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["build_sequence_report"]


@dataclass(frozen=True)
class SequenceFront:
    """What :func:`~hexaplan.report.figures.pareto_figure` draws of a run
    (:class:`~hexaplan.report.data.RunData`), for a sequence's front: no reference
    solutions (the [reference] table is of one move)."""

    F: np.ndarray
    """(n, 3) objectives of the whole sequences: time, energy, jerk."""
    extremes: dict[str, int]
    """Front index of each extreme."""
    summary: dict
    """The sequence's ``summary.json`` (its lower bounds)."""
    reference: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    reference_label: str = "reference"


def _front(folder: Path) -> tuple[np.ndarray, list[dict]]:
    """The whole sequences' objectives ``(n, 3)`` (time, energy, jerk) and their records."""
    from ..errors import UserError
    from ..io import read_json

    front = read_json(folder / "front.json", "missing (not a complete hexaplan run folder)")
    if not isinstance(front, list):
        raise UserError(f"{folder}/front.json: must be a list of sequences")
    rows = []
    for k, member in enumerate(front):
        obj = member.get("objectives") if isinstance(member, dict) else None
        try:
            rows.append([float(obj[n]) for n in ("time_s", "energy_J", "max_jerk_mm_s3")])
        except (TypeError, KeyError, ValueError):
            raise UserError(f"{folder}/front.json: sequence {k} has no time_s, energy_J and "
                            "max_jerk_mm_s3 objectives") from None
    F = np.array(rows, dtype=float).reshape(-1, 3)
    if not np.all(np.isfinite(F)) or (len(F) and F[:, 2].min() <= 0):
        raise UserError(f"{folder}/front.json: the objectives must be finite, the jerks positive")
    return F, front


def build_sequence_report(folder: str | Path, progress=None) -> list[Path]:
    """Write ``figures/pareto.png``, ``.svg`` and ``report.html`` of a sequence's run folder
    (its stages' reports are :func:`hexaplan.report.build_report`'s).

    Parameters
    ----------
    folder : str or Path
        A sequence's run folder written by ``hexaplan plan``.
    progress : callable or None
        ``progress(done, total)`` as the figures are drawn.

    Returns
    -------
    list of Path
        The figure's PNG and SVG (none for an empty front), then ``report.html``.
    """
    from ..errors import UserError
    from ..io import atomic_write, new_files_removed_on_failure, read_json
    from .figures import pareto_figure, render_jobs

    folder = Path(folder)
    summary = read_json(folder / "summary.json", "missing (not a complete hexaplan run folder)")
    if not isinstance(summary, dict) or summary.get("kind") != "sequence":
        raise UserError(f"{folder}/summary.json: not the summary of a sequence's run")
    F, front = _front(folder)
    extremes = {name: int(e["index"]) for name, e in (summary.get("extremes") or {}).items()
                if isinstance(e, dict) and isinstance(e.get("index"), int)
                and 0 <= e["index"] < len(F)}
    run = SequenceFront(F, extremes, summary)
    with new_files_removed_on_failure(folder):
        figures = []
        if len(F):
            figures = render_jobs([("pareto", "Front of whole sequences",
                                    "Every certified sequence: time and energy summed over the "
                                    "stages and their dwells, the jerk the largest of any stage; "
                                    "coloured by the third objective, the extremes marked; dotted "
                                    "lines: lower bounds.",
                                    lambda: pareto_figure(run, "certified sequences"))],
                                  folder / "figures", progress)
        page = atomic_write(folder / "report.html", _page(folder, summary, front, F, extremes,
                                                          figures))
    return [p for fig in figures for p in fig.paths] + [page]


def _page(folder: Path, summary: dict, front: list, F: np.ndarray, extremes: dict,
          figures: list) -> str:
    from ..text import exact
    from .html import _e, _figures, _num, fill

    stages = [s for s in summary.get("stages", []) if isinstance(s, dict)]
    names = [str(s.get("name", "")) for s in stages]
    links = "".join(
        f'<li><a href="{_e(str(s.get("folder", "")))}/report.html">stage {k + 1}: '
        f'{_e(str(s.get("name", "")))}</a> ({_e(str(s.get("front_size", "?")))} certified '
        f'motions)</li>' for k, s in enumerate(stages))
    rows = []
    for name, i in extremes.items():
        members = front[i].get("members") if isinstance(front[i], dict) else None
        chosen = (", ".join(f"{_e(n)} #{_e(str(m))}" for n, m in zip(names, members))
                  if isinstance(members, list) else "–")
        rows.append(f"<tr><td class=\"l\">{_e(name)}</td><td>{_num(F[i, 0], 5)}</td><td>{_num(F[i, 1], 4)}"
                    f"</td><td>{_num(F[i, 2], 4)}</td><td class=\"l\">{chosen}</td></tr>")
    table = ("<table><tr><th class=\"l\">extreme</th><th>t (s)</th><th>E (J)</th><th>max jerk "
             "(mm/s³)</th><th class=\"l\">stage motions (front index)</th></tr>" + "".join(rows)
             + "</table>") if rows else '<p class="note">The front is empty: no feasible ' \
        'sequence was found (see each stage\'s report).</p>'
    hv = summary.get("hypervolume")
    dwell = summary.get("dwell_s") or []
    head = (f"{len(F)} certified sequences of {len(stages)} stages"
            + (f", hypervolume {hv:.4f}" if isinstance(hv, (int, float)) else "")
            # the settings as given: "1, 0.5, 0 s", not "1.000, 0.5000, 0 s"
            + (f"; dwells {', '.join(exact(float(d)) for d in dwell)} s" if dwell else ""))
    title = f"{summary.get('mechanism', '')}: sequence report"
    version = (summary.get("versions") or {}).get("hexaplan") or ""
    return fill("sequence.html", {"version": _e(version), "title": _e(title),
                                  "subtitle": _e(head), "extremes": table, "stages": links,
                                  "figures": _figures(figures, folder)})
