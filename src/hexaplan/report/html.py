"""``report.html``: one self-contained page (no network: no CDN, no external JS, CSS or fonts).

The run's data travel as JSON in a ``<script type="application/json">`` tag, the figures as
base64 PNG data URIs, and the interactive 3-D front, trajectory plots and machine view are
drawn by the plain JavaScript files next to this module (``model.js``: the spline and leg
model; ``machine.js``: the machine moving; ``viewer.js``: the front and the selection), inlined.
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

from ..errors import UserError
from ..text import percent
from ..text import sig
from ..io import atomic_write
from .data import RunData
from .figures import Figure
from .motion import up_axis, view_basis
from .records import downsample
from .style import (COORD_STYLES, LEG_COLOURS, SELECTED_COLOUR, SOLUTION_COLOURS,
                    SOLUTION_LABELS, SOLUTION_MARKERS, UTIL_STOPS)

__all__ = ["render_html", "write_html", "report_data"]

CHECK_SAMPLES = 25
"""Samples per extreme with which the page checks its own spline and kinematics."""
FORCE_SAMPLES = 400
"""Samples of the actuator forces embedded per extreme (and selected solution) for the
machine view's colours (the browser has no dynamics model)."""
SPEEDS = (0.25, 0.5, 1, 2, 5, 10)
"""Playback speeds offered by the machine view."""


def _unit(unit: str) -> str:
    return unit.replace("^2", "²").replace("^3", "³")


_DASHES = {"-": [], "--": [7, 4], "-.": [8, 3, 2, 3]}


def _asset(name: str) -> str:
    return (resources.files("hexaplan.report") / name).read_text(encoding="utf-8")


def _e(value: Any) -> str:
    return html.escape(str(value), quote=True)


def _num(v: Any, digits: int = 4) -> str:
    """A number for a table cell, ``-`` when absent."""
    if v is None or isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        return "–"
    return sig(v, digits)        # no exponent from 1e-4 to 1e9: a simulator's 34720 J, not 3.472e+04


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


def _forces(run: RunData) -> dict:
    """Sampled actuator forces (N) of the front members the folder has trajectories of."""
    out = {}
    for tr in list(run.trajectories.values()) + list(run.selected.values()):
        if tr.front_index is None or str(tr.front_index) in out:
            continue
        idx = downsample(len(tr.t), FORCE_SAMPLES)
        out[str(tr.front_index)] = {"t": [round(float(v), 6) for v in tr.t[idx]],
                                    "force": [[float(f"{v:.6g}") for v in row]
                                              for row in tr.legs["force"][idx]]}
    return out


def _limit_settings(run: RunData) -> dict:
    """The limits the machine view colours by (interface units)."""
    keys = ("stroke", "velocity", "acceleration", "jerk", "force", "leg_length")
    return {k: (list(map(float, v.setting)) if isinstance(v.setting, (list, tuple)) else float(v.setting))
            for k, v in run.limit_info.items() if k in keys}


def _certified(sol: dict, keys) -> list | None:
    """A member's certified utilisations (the bound over every instant) in ``keys``' order,
    or None for a front written without them."""
    cert = sol.get("certified_utilisation")
    try:
        values = [float(cert[k]) for k in keys]
    except (TypeError, KeyError, ValueError):
        return None
    return values if all(np.isfinite(values)) else None


def report_data(run: RunData) -> dict:
    """Everything ``viewer.js`` reads, in interface units (mm, deg, s, J, N)."""
    cfg = run.config
    front = [{"o": [float(v) for v in run.F[i]], "u": [float(v) for v in run.U[i]],
              "c": _certified(sol, run.util_keys),
              "e": [float(sol.get("energies_J", {}).get(k, float("nan")))
                    for k in ("absolute", "net", "regenerative")] if "energies_J" in sol else [],
              "control_points": sol["control_points"], "knots": sol["knots"],
              "duration": sol["duration"]} for i, sol in enumerate(run.front)]
    ref = run.summary.get("reference") or {}
    matches = [{"index": (row.get("matched_by") or {}).get("index")} for row in ref.get("points") or []]
    from ..objectives import make_objectives

    extra = make_objectives(extra=cfg.objectives.extra)[3:]

    def styles(table: dict) -> dict:            # the known extremes' and this run's own
        return {**table, **{name: table[name] for name in run.extremes}}

    return {
        "front": front,
        "extremes": run.extremes,
        "reference": run.reference.tolist(),
        "reference_label": run.reference_label,
        "reference_matches": matches,
        "util_keys": list(run.util_keys),
        "limit_text": {k: f"{_limit_value(v.setting)} {_unit(v.unit)}".strip()
                       for k, v in run.limit_info.items()},
        "labels": styles(SOLUTION_LABELS),
        "markers": styles(SOLUTION_MARKERS),
        "extra_objectives": [{"label": o.label, "unit": o.unit} for o in extra],
        "colours": {"legs": list(LEG_COLOURS), "solutions": styles(SOLUTION_COLOURS),
                    "coords": [[c, _DASHES[d]] for c, d in COORD_STYLES]},
        "mechanism": {"degree": cfg.trajectory.degree, "rest_points": 3,
                      "euler": cfg.mechanism.euler, "start": list(cfg.task.start),
                      "goal": list(cfg.task.goal), "home": list(cfg.task.home),
                      "base_joints": [list(a) for a in cfg.mechanism.base_joints],
                      "platform_joints": [list(b) for b in cfg.mechanism.platform_joints],
                      "stroke_zero": run.stroke_zero_mm.tolist(),
                      "view": view_basis(up_axis(cfg.mechanism.gravity,
                                                 cfg.mechanism.base_joints,
                                                 cfg.task.start)).tolist()},
        "check": _check(run),
        "limits": _limit_settings(run),
        "util_stops": [list(stop) for stop in UTIL_STOPS],
        "force": _forces(run),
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
    search = [("algorithm", _e(s.get("algorithm", "–"))), ("seed", _e(s.get("seed", "–"))),
              ("population", _e(s.get("population", "–"))),
              ("generations", _e(s.get("generations", "–"))),
              ("evaluations", _e(s.get("evaluations", "–"))),
              ("refinement", _e({True: "on", False: "off"}.get(s.get("refine"), "–"))
               + (f" ({_e(s['refinement_subproblems'])} subproblems)"
                  if s.get("refinement_subproblems") is not None else "")),
              ("wall time", (f"{_fixed(tm['total'], 1)} s total" if "total" in tm else "–")
               + (" (" + ", ".join(f"{_e(k)} {_fixed(v, 1)} s" for k, v in tm.items()
                                   if k != "total") + ")" if len(tm) > 1 else "")
               + (f"; resumed at generation {_e(s['resumed_at_generation'])}, the time before "
                  "is not counted" if s.get("resumed_at_generation") is not None else ""))]
    hv_note = ""
    box = s.get("hypervolume_box") or []
    if box:
        parts = [f"{_e(b.get('name', ''))} in [{_num(b.get('lo'))}, {_num(b.get('hi'))}]"
                 + (" on a log scale" if b.get("log") else "") for b in box]
        hv_note = f'<br><span class="muted">normalised in the task box: {"; ".join(parts)}</span>'
    result = [("front", f"{len(run.front)} certified solutions"
               + (f" (search front {_e(s['search_front_size'])})" if "search_front_size" in s else "")),
              # as the command line prints it: four decimals of a number in [0, 1]
              ("hypervolume", _fixed(s.get("hypervolume"), 4) + hv_note),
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
    """A button per extreme and per selected solution that is a member of this front."""
    buttons = [(i, SOLUTION_COLOURS[n], SOLUTION_LABELS[n]) for n, i in run.extremes.items()]
    buttons += [(tr.front_index, SELECTED_COLOUR, tr.label) for tr in run.selected.values()
                if tr.front_index is not None]
    return "".join(f'<button type="button" data-select="{i}"><span class="swatch" '
                   f'style="background:{c}"></span>{_e(label)}</button>' for i, c, label in buttons)


def _machine(run: RunData) -> str:
    """The machine view: a canvas, its controls and a table of the legs at the instant shown."""
    if not run.front:
        return ""
    speeds = "".join(f'<option value="{v:g}"{" selected" if v == 1 else ""}>{v:g}×</option>'
                     for v in SPEEDS)
    return (
        '<div class="card machine"><h3>The machine moving</h3>'
        '<canvas id="machine" data-w="730" data-h="500" tabindex="0" '
        'aria-label="3-D view of the base, the platform and the six legs"></canvas>'
        '<div class="toolbar"><button id="mv-play" type="button">▶ play</button>'
        '<input id="mv-time" type="range" min="0" max="1000" step="1" value="0" '
        'aria-label="time in the motion">'
        '<span id="mv-clock"></span><label>speed <select id="mv-speed">'
        f'{speeds}</select></label></div>'
        '<p class="note" id="mv-note"></p><div class="scroll"><table id="mv-legs"></table></div>'
        '<p class="note">The selected front member, computed in this page from its spline. Drag '
        'to turn the view, double-click to reset it; with the view focused, space plays or '
        'pauses and the arrow keys step. Everything is to scale (mm): the motion is often '
        'small beside the machine.</p></div>')


def _limit_value(setting) -> str:
    if isinstance(setting, (list, tuple)):
        return "[" + ", ".join(f"{v:g}" for v in setting) + "]"
    return f"{setting:g}"


def _reference_section(run: RunData) -> str:
    """The reference comparison (the paper's Table III on the default), or nothing."""
    rows = (run.summary.get("reference") or {}).get("points") or []
    if not rows:
        return ""
    label = _e(run.reference_label)
    return (f"<h2>{label} beside this front</h2>\n<p class=\"note\">For each reference solution, "
            "the front member that matches or beats it on both time and jerk (the one of least "
            "energy among them). Energies depend on mass properties a reference may not share, "
            "so compare energies loosely and times and jerks exactly.</p>\n" + _table3(run, rows))


def _table3(run: RunData, rows: list) -> str:
    head = ("<tr><th rowspan=2>ref #</th><th colspan=3>reference</th>"
            "<th colspan=4>matched front member</th><th colspan=2>ours vs reference</th></tr>"
            "<tr><th>time (s)</th><th>energy (J)</th><th>max jerk (mm/s³)</th><th>#</th>"
            "<th>time (s)</th><th>energy (J)</th><th>max jerk (mm/s³)</th><th>Δ time (s)<br>"
            "<span class=muted>− : ours faster</span></th><th>jerk ratio<br>"
            "<span class=muted>ours / reference</span></th></tr>")
    body = []
    for k, row in enumerate(rows):
        p, m = row.get("reference") or {}, row.get("matched_by")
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
    return f'<div class="scroll"><table id="table3">{head}{"".join(body)}</table></div>'


def _objective_words(run: RunData) -> str:
    """``time, energy, max actuator jerk`` and the labels of any extra objective."""
    from ..objectives import make_objectives

    extra = make_objectives(extra=run.config.objectives.extra)[3:]
    return ", ".join(["time", "energy", "max actuator jerk"] + [o.label for o in extra])


def _unit_words(run: RunData) -> str:
    """``mm, deg, s, J, N``, then the unit of any extra objective not among them."""
    from ..objectives import make_objectives

    units = ["mm", "deg", "s", "J", "N"]
    for o in make_objectives(extra=run.config.objectives.extra)[3:]:
        if o.unit not in units:
            units.append(o.unit)
    return ", ".join(units)


def _extremes(run: RunData) -> str:
    from ..problem import BINDING, binding_order

    if not run.extremes:
        from ..output import nothing_found

        why = nothing_found(run.summary).removeprefix("no feasible motion found: ")
        return (f'<p class="note">The front is empty: no feasible trajectory was found '
                f'({_e(why)}).</p>')
    from ..objectives import make_objectives

    extra = make_objectives(extra=run.config.objectives.extra)[3:]
    head = ("<tr><th class=l>solution</th><th>#</th><th>time (s)</th><th>energy (J)</th>"
            "<th>max jerk (mm/s³)</th>"
            + "".join(f"<th>{_e(o.label)} ({_e(_unit(o.unit))})</th>" for o in extra)
            + "".join(f"<th>{_e(u.replace('_', ' '))}<br><span class=muted>limit "
                      f"{_e(_limit_value(run.limit_info[u].setting))} {_e(_unit(run.limit_info[u].unit))}</span></th>"
                      for u in run.util_keys)
            + "<th class=l>binding limit<br><span class=muted>sampled peak</span></th>"
            "<th>samples<br><span class=muted>1 kHz, at least 2000</span></th></tr>")
    body = []
    for name, i in run.extremes.items():
        t, e, j = run.F[i, :3]
        more = "".join(f"<td>{_num(v, 4)}</td>" for v in run.F[i, 3:])
        util = run.U[i]
        cells = "".join(f'<td class="{"hot" if u >= BINDING else ""}">{percent(u)}</td>'
                        for u in util)
        tr = run.trajectories.get(name)
        binds = binding_order(util)
        top = run.util_keys[int(np.argmax(util))] if len(util) else "-"
        binding_text = (", ".join(f"{run.util_keys[k]} ({percent(util[k])})" for k in binds)
                        if binds else f"none (largest: {top} {percent(util.max(initial=0.0))})")
        body.append(
            f'<tr data-index="{i}"><td class=l><span class="swatch" style="background:'
            f'{SOLUTION_COLOURS[name]}"></span>{SOLUTION_LABELS[name]}</td><td>{i}</td>'
            f"<td>{_num(t, 5)}</td><td>{_num(e, 4)}</td><td>{_num(j, 4)}</td>{more}{cells}"
            f"<td class=l>{binding_text}</td>"
            f"<td>{tr.samples if tr else '–'}</td></tr>")
    return f'<div class="scroll"><table id="extremes">{head}{"".join(body)}</table></div>'


def _figures(figures: list[Figure], run_dir: Path) -> str:
    out = []
    for fig in figures:
        png = fig.paths[0]
        try:
            data = base64.b64encode(png.read_bytes()).decode("ascii")
        except OSError as exc:
            raise UserError(f"{png}: cannot read: {exc.strerror or exc}") from None
        links = []
        for path in fig.paths[1:]:
            rel = path.relative_to(run_dir).as_posix() if path.is_relative_to(run_dir) else path.name
            links.append(f'<a href="{_e(rel)}">{_e(path.suffix[1:].upper())}</a>')
        out.append(f'<figure id="fig-{_e(fig.stem)}"><img src="data:image/png;base64,{data}" '
                   f'alt="{_e(fig.title)}"><figcaption><b>{_e(fig.title)}.</b> {_e(fig.caption)} '
                   f'{" ".join(links)}</figcaption></figure>')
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
        "title": _e(f"hexaplan run report — {run.config.mechanism.name}"
                    + (f", {run.stage}" if run.stage else "")),
        "version": _e(version),
        "subtitle": _e(f"Run folder {run.run_dir.resolve().name}: multi-objective trajectory "
                       f"planning ({_objective_words(run)}), {s.get('algorithm', '?')} "
                       f"seed {s.get('seed', '?')}; units {_unit_words(run)}."),
        "metadata": _metadata(run),
        "degree": str(run.config.trajectory.degree),
        "euler": _e(run.config.mechanism.euler),
        "select_buttons": _select_buttons(run),
        "reference": _reference_section(run),
        "extremes": _extremes(run),
        "extremes_title": "The " + ({3: "three", 4: "four", 5: "five"}.get(
            len(run.extremes) or 3, str(len(run.extremes))) + " extremes"),
        "figures": _figures(figures, run.run_dir),
        "config": _e(run.config_text),
        "data": _script_json(report_data(run)),
        "machine": _machine(run),
        "model_js": _asset("model.js"),
        "machine_js": _asset("machine.js"),
        "viewer_js": _asset("viewer.js"),
    }
    return fill("template.html", parts)


def fill(template: str, parts: dict[str, str]) -> str:
    """The page template ``template`` (a file of this package) with each ``{{name}}`` replaced
    by ``parts[name]`` (already HTML); ``{{page_head}}`` is the head the pages share
    (``head.html``: doctype, title, generator) and ``{{page_css}}`` their look (``page.css``)."""
    parts = {"page_css": _asset("page.css"), **parts}
    page = _asset(template).replace("{{page_head}}", _asset("head.html").rstrip("\n"))
    return re.sub(r"\{\{(\w+)\}\}", lambda m: parts[m.group(1)], page)


def write_html(run: RunData, figures: list[Figure]) -> Path:
    """Write ``run_dir/report.html`` atomically; returns its path."""
    return atomic_write(run.run_dir / "report.html", render_html(run, figures))
