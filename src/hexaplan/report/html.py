"""``report.html``: one self-contained page (no network: no CDN, no external JS, CSS or fonts).

The run's data travel as JSON in a ``<script type="application/json">`` tag, the figures as
base64 PNG data URIs, and the interactive 3-D front and trajectory plots are drawn by the two
plain JavaScript files next to this module (``model.js``, ``viewer.js``), inlined.
"""

from __future__ import annotations

import base64
import html
import json
import re
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ..io import atomic_write
from ..paper import TABLE_III
from .data import UTILISATION_KEYS, RunData
from .figures import Figure
from .style import (COORD_STYLES, LEG_COLOURS, SOLUTION_COLOURS, SOLUTION_LABELS,
                    SOLUTION_MARKERS)

__all__ = ["render_html", "write_html", "report_data"]

CHECK_SAMPLES = 25
"""Samples per extreme with which the page checks its own spline and kinematics."""
LIMIT_UNITS = {"stroke": "mm", "velocity": "mm/s", "acceleration": "mm/s²", "jerk": "mm/s³",
               "force": "N"}
_DASHES = {"-": [], "--": [7, 4], "-.": [8, 3, 2, 3]}


def _asset(name: str) -> str:
    return (resources.files("hexaplan.report") / name).read_text(encoding="utf-8")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(v: Any, digits: int = 4) -> str:
    """A number for a table cell, ``-`` when absent."""
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        return "–"
    if v != 0 and (abs(v) < 1e-3 or abs(v) >= 1e6):
        return f"{v:.{digits - 1}e}"
    return f"{v:.{digits}g}"


def _pct(u: float) -> str:
    """A utilisation as a percentage: one decimal, or two significant digits below 1 %."""
    return f"{100 * u:.1f} %" if 100 * u >= 1 else f"{100 * u:.2g} %"


def _fixed(v: Any, decimals: int) -> str:
    return "–" if not isinstance(v, (int, float)) else f"{v:.{decimals}f}"


# ---------------------------------------------------------------------------------------------
# data for the script


def _check(run: RunData) -> dict:
    out = {}
    for name, tr in run.trajectories.items():
        idx = np.unique(np.linspace(0, len(tr.t) - 1, CHECK_SAMPLES).round().astype(int))
        out[name] = {"index": run.extremes[name], "t": tr.t[idx].tolist(),
                     "pose": tr.pose[idx].tolist(), "len": tr.legs["len"][idx].tolist()}
    return out


def report_data(run: RunData) -> dict:
    """Everything ``viewer.js`` reads, in interface units (mm, deg, s, J, N)."""
    cfg = run.config
    front = [{"o": [float(v) for v in run.F[i]], "u": [float(v) for v in run.U[i]],
              "e": [float(sol.get("energies_J", {}).get(k, float("nan")))
                    for k in ("absolute", "net", "regenerative")] if "energies_J" in sol else [],
              "control_points": sol["control_points"], "knots": sol["knots"],
              "duration": sol["duration"]} for i, sol in enumerate(run.front)]
    table3 = [{"index": (row.get("matched_by") or {}).get("index")}
              for row in run.summary.get("paper_table_iii") or []]
    return {
        "front": front,
        "extremes": run.extremes,
        "paper": TABLE_III.tolist(),
        "table3": table3,
        "labels": SOLUTION_LABELS,
        "markers": SOLUTION_MARKERS,
        "colours": {"legs": list(LEG_COLOURS), "solutions": SOLUTION_COLOURS,
                    "coords": [[c, _DASHES[d]] for c, d in COORD_STYLES]},
        "limits": run.limits,
        "limit_units": LIMIT_UNITS,
        "mechanism": {"degree": cfg.trajectory.degree, "rest_points": 3,
                      "euler": cfg.mechanism.euler, "start": list(cfg.task.start),
                      "goal": list(cfg.task.goal), "home": list(cfg.task.home),
                      "base_joints": [list(a) for a in cfg.mechanism.base_joints],
                      "platform_joints": [list(b) for b in cfg.mechanism.platform_joints],
                      "stroke_zero": run.stroke_zero_mm.tolist()},
        "check": _check(run),
    }


def _script_json(obj: Any) -> str:
    """JSON safe inside a <script> element: NaN as null, no '<' (so no '</script>')."""
    text = json.dumps(_nan_to_none(obj), separators=(",", ":"), allow_nan=False)
    return text.replace("<", "\\u003c").replace("\u2028", "\\u2028").replace("\u2029", "\\u2029")


def _nan_to_none(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if np.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: _nan_to_none(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_nan_to_none(v) for v in obj]
    return obj


# ---------------------------------------------------------------------------------------------
# HTML fragments


def _meta_card(title: str, rows: list[tuple[str, str]]) -> str:
    body = "".join(f"<tr><th>{_e(k)}</th><td>{v}</td></tr>" for k, v in rows)
    return f'<div class="card"><h3>{_e(title)}</h3><table class="meta">{body}</table></div>'


def _metadata(run: RunData) -> str:
    s = run.summary
    tm = s.get("timings_s") or {}
    lb = s.get("lower_bounds") or {}
    hvs = s.get("hypervolume_space") or {}
    search = [("algorithm", _e(s.get("algorithm", "–"))), ("seed", _e(s.get("seed", "–"))),
              ("population", _e(s.get("population", "–"))),
              ("generations", _e(s.get("generations", "–"))),
              ("evaluations", _e(s.get("evaluations", "–"))),
              ("refinement", _e({True: "on", False: "off"}.get(s.get("refine"), "–"))
               + (f" ({_e(s['refinement_subproblems'])} subproblems)"
                  if s.get("refinement_subproblems") is not None else "")),
              ("wall time", (f"{_fixed(tm['total'], 1)} s total" if "total" in tm else "–")
               + (" (" + ", ".join(f"{_e(k)} {_fixed(v, 1)} s" for k, v in tm.items()
                                   if k != "total") + ")" if len(tm) > 1 else ""))]
    hv_note = ""
    if hvs:
        hv_note = (f'<br><span class="muted">in [{_num(hvs.get("time_s", [None])[0])}, '
                   f'{_num(hvs.get("time_s", [None, None])[-1])}] s × '
                   f'[{_num(hvs.get("energy_J", [None])[0])}, '
                   f'{_num(hvs.get("energy_J", [None, None])[-1])}] J × log₁₀ jerk, normalised</span>')
    result = [("front", f"{len(run.front)} certified solutions"
               + (f" (search front {_e(s['search_front_size'])})" if "search_front_size" in s else "")),
              ("hypervolume", _num(s.get("hypervolume"), 5) + hv_note),
              ("time lower bound", f"{_fixed(lb.get('time_s'), 3)} s"
               + (f" (leg {_e(lb['time_leg'])})" if "time_leg" in lb else "")),
              ("jerk lower bound", f"{_num(lb.get('max_jerk_mm_s3'), 4)} mm/s³"),
              ("mechanism", _e(run.config.mechanism.name)),
              ("config source", _e(s.get("config_source", "config.toml")))]
    versions = [(k, _e(v if v is not None else "not installed"))
                for k, v in (s.get("versions") or {}).items()]
    return "\n".join([_meta_card("Search", search), _meta_card("Result", result),
                      _meta_card("Versions", versions)])


def _select_buttons(run: RunData) -> str:
    return "".join(
        f'<button type="button" data-select="{i}"><span class="swatch" '
        f'style="background:{SOLUTION_COLOURS[n]}"></span>{SOLUTION_LABELS[n]}</button>'
        for n, i in run.extremes.items())


def _table3(run: RunData) -> str:
    rows = run.summary.get("paper_table_iii") or []
    head = ("<tr><th rowspan=2>paper #</th><th colspan=3>paper Table III</th>"
            "<th colspan=4>matched front member</th><th colspan=2>ours vs paper</th></tr>"
            "<tr><th>time (s)</th><th>energy (J)</th><th>max jerk (mm/s³)</th><th>#</th>"
            "<th>time (s)</th><th>energy (J)</th><th>max jerk (mm/s³)</th><th>Δ time (s)<br>"
            "<span class=muted>− : ours faster</span></th><th>jerk ratio<br>"
            "<span class=muted>ours / paper</span></th></tr>")
    body = []
    for k, row in enumerate(rows):
        p, m = row.get("paper") or {}, row.get("matched_by")
        cells = [f"{k + 1}", _fixed(p.get("time_s"), 3), _fixed(p.get("energy_J"), 1),
                 _num(p.get("max_jerk_mm_s3"), 4)]
        if m:
            cells += [str(m["index"]), _fixed(m.get("time_s"), 3), _fixed(m.get("energy_J"), 1),
                      _num(m.get("max_jerk_mm_s3"), 4),
                      f"{m['time_s'] - p['time_s']:+.3f}",
                      f"{m['max_jerk_mm_s3'] / p['max_jerk_mm_s3']:.3g}"]
            attr = f' data-index="{int(m["index"])}"'
        else:
            cells += ["none"] + ["–"] * 5
            attr = ""
        body.append(f"<tr{attr}>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    if not body:
        return '<p class="note">summary.json has no Table III comparison.</p>'
    return f'<div class="scroll"><table id="table3">{head}{"".join(body)}</table></div>'


def _extremes(run: RunData) -> str:
    if not run.extremes:
        return '<p class="note">The front is empty: no feasible trajectory was found.</p>'
    head = ("<tr><th class=l>solution</th><th>#</th><th>time (s)</th><th>energy (J)</th>"
            "<th>max jerk (mm/s³)</th>"
            + "".join(f"<th>{u}<br><span class=muted>of {run.limits[u]:g} {LIMIT_UNITS[u]}</span></th>"
                      for u in UTILISATION_KEYS)
            + "<th class=l>binding limit</th><th>samples<br><span class=muted>at 1 kHz</span></th></tr>")
    body = []
    for name, i in run.extremes.items():
        t, e, j = run.F[i]
        util = run.U[i]
        cells = "".join(f'<td class="{"hot" if u > 0.98 else ""}">{_pct(u)}</td>' for u in util)
        tr = run.trajectories.get(name)
        binding = UTILISATION_KEYS[int(np.argmax(util))]
        body.append(
            f'<tr data-index="{i}"><td class=l><span class="swatch" style="background:'
            f'{SOLUTION_COLOURS[name]}"></span>{SOLUTION_LABELS[name]}</td><td>{i}</td>'
            f"<td>{t:.3f}</td><td>{e:.1f}</td><td>{_num(j, 4)}</td>{cells}"
            f"<td class=l>{binding} ({_pct(util.max())})</td>"
            f"<td>{tr.samples if tr else '–'}</td></tr>")
    return f'<div class="scroll"><table id="extremes">{head}{"".join(body)}</table></div>'


def _figures(figures: list[Figure], run_dir: Path) -> str:
    out = []
    for fig in figures:
        png, svg = fig.paths[0], fig.paths[1]
        data = base64.b64encode(png.read_bytes()).decode("ascii")
        rel = svg.relative_to(run_dir).as_posix() if svg.is_relative_to(run_dir) else svg.name
        out.append(f'<figure id="fig-{_e(fig.stem)}"><img src="data:image/png;base64,{data}" '
                   f'alt="{_e(fig.title)}"><figcaption><b>{_e(fig.title)}.</b> {_e(fig.caption)} '
                   f'<a href="{_e(rel)}">SVG</a></figcaption></figure>')
    return "\n".join(out) or '<p class="note">No figures.</p>'


def render_html(run: RunData, figures: list[Figure]) -> str:
    """The report page as one string.

    Parameters
    ----------
    run : RunData
    figures : list of Figure
        As written by :func:`hexaplan.report.figures.make_figures`; their PNGs are embedded.

    Returns
    -------
    str
    """
    s = run.summary
    version = (s.get("versions") or {}).get("hexaplan") or ""
    parts = {
        "title": _e(f"hexaplan run report — {run.config.mechanism.name}"),
        "version": _e(version),
        "subtitle": _e(f"Run folder {run.run_dir.resolve().name}: multi-objective trajectory "
                       f"planning (time, energy, max actuator jerk), {s.get('algorithm', '?')} "
                       f"seed {s.get('seed', '?')}; units mm, deg, s, J, N."),
        "metadata": _metadata(run),
        "degree": str(run.config.trajectory.degree),
        "euler": _e(run.config.mechanism.euler),
        "select_buttons": _select_buttons(run),
        "table3": _table3(run),
        "extremes": _extremes(run),
        "figures": _figures(figures, run.run_dir),
        "config": _e(run.config_text),
        "data": _script_json(report_data(run)),
        "model_js": _asset("model.js"),
        "viewer_js": _asset("viewer.js"),
    }
    return re.sub(r"\{\{(\w+)\}\}", lambda m: parts[m.group(1)], _asset("template.html"))


def write_html(run: RunData, figures: list[Figure]) -> Path:
    """Write ``run_dir/report.html`` atomically; returns its path."""
    return atomic_write(run.run_dir / "report.html", render_html(run, figures))
