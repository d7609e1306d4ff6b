"""Actuator setpoints at a controller's fixed rate, and the certification that goes with them.

A servo controller plays leg setpoints at its own rate: sample ``k`` is at ``t_k = k / rate``
for ``k = 0 .. ceil(t_f * rate)`` (a last sample past ``t_f`` holds the goal at rest). Each row
gives, for every leg, the length, the stroke displacement from the home pose, the velocity and
acceleration feed-forward, and the force. Before anything is written the motion is certified
(:mod:`hexaplan.certify`: every instant, not only the samples, within every limit); a motion
that fails is not written. Rows are computed and written block by block, so memory stays
bounded whatever the duration and rate.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .certify import Certificate, certify_spline
from .config import Config, config_digest, config_to_toml
from .errors import UserError, option
from .io import atomic_writer, format_trajectory
from .problem import Problem
from .profile import profile_blocks
from .trajectory import Spline, repeated_knot_words, samples_at
from .units import MM

__all__ = ["setpoints", "export_columns", "write_setpoints", "certify_or_refuse", "file_format",
           "setpoint_count", "estimated_size", "check_room", "MAX_SETPOINTS", "ROW_BYTES"]

MAX_SETPOINTS = 10_000_000
"""Most rows an export may hold."""
HEADER_BYTES = 16_384
"""Room kept for the file's header (the export's record and the config: about 4.3 kB on the
default machine; a trial's export that fitted its rows but not the header failed writing)."""
ROW_BYTES = {"csv": 520, "json": 640}
"""Bytes of one setpoint row, a little above those of the default machine's exports (496 in
CSV, with the leg lengths and strokes exact; 615 in JSON): a disk that has less room is
refused before anything is written."""


def export_columns(n_legs: int = 6) -> list[str]:
    cols = ["t_s"]
    for i in range(1, n_legs + 1):
        cols += [f"len{i}_mm", f"stroke{i}_mm", f"vel{i}_mm_s", f"acc{i}_mm_s2", f"force{i}_N"]
    return cols


def setpoint_count(duration: float, rate: float) -> int:
    """Rows of an export: ``ceil(t_f * rate) + 1``."""
    return int(np.ceil(duration * rate - 1e-9)) + 1


MIN_PERIODS = 50
"""A motion of fewer control periods than this gets a warning (``export`` and ``simulate``):
a controller that interpolates between so few setpoints does not follow the planned shape."""


def shortest_stage_warning(durations: list[float], rate: float, names=None) -> str | None:
    """:func:`few_periods_warning` of the shortest of ``durations`` (a sequence's stages,
    named by ``names``: its motion decides), prefixed with its stage; or None."""
    from .text import printable

    k = durations.index(min(durations))
    warning = few_periods_warning(durations[k], rate)
    if warning and names is not None:
        return f"stage {k + 1} ({printable(names[k])}): {warning}"
    return warning


def few_periods_warning(duration: float, rate: float) -> str | None:
    """The warning for a motion of fewer than :data:`MIN_PERIODS` periods at ``rate``, or None."""
    periods = duration * rate
    if periods >= MIN_PERIODS:
        return None
    return (f"the motion lasts {duration:.4g} s, {periods:.3g} setpoint periods at {rate:g} Hz: "
            "a controller interpolating between so few setpoints does not follow the planned "
            f"velocity, acceleration and jerk between them; at least {MIN_PERIODS / duration:.4g} "
            f"Hz gives {MIN_PERIODS} periods")


def estimated_size(rows: int, fmt: str) -> int:
    """Bytes of an export of ``rows`` setpoints, about (:data:`ROW_BYTES`)."""
    return int(rows * ROW_BYTES[fmt])


def check_room(path: str | Path, rows: int, fmt: str) -> int:
    """The estimated size of an export of ``rows`` into ``path``, refused (one-line UserError,
    nothing written) when it exceeds the free space of the folder's disk."""
    import shutil

    from .io import ensure_writable
    from .text import file_size

    # a folder that cannot be made (under /proc) or written first: its "0 B free" was
    # blamed on the disk's space
    ensure_writable(path)
    size = estimated_size(rows, fmt) + HEADER_BYTES
    folder = Path(os.path.realpath(path)).parent          # a link loop: no RuntimeError
    while not folder.exists() and folder != folder.parent:
        folder = folder.parent
    free = shutil.disk_usage(folder).free
    if size > free:
        raise UserError(f"{path}: {rows} setpoints would take about {file_size(size)}, and "
                        f"{file_size(free)} is free on its disk; nothing written (a lower "
                        f"{option('--rate', 'rate')} or another disk)")
    return size


def check_setpoint_rate(duration: float, rate: float, source: str, path=None,
                        fmt: str = "csv") -> int:
    """The rows of an export of ``duration`` s at ``rate`` Hz, refused (one-line UserError)
    when its period is longer than the motion (the second setpoint would come after the
    motion's end: at 1e-9 Hz, 1e9 s after its start), when there are too many, or, given the
    file's ``path``, when they would not fit on its disk (:func:`check_room`)."""
    given = f"{option('--rate', 'rate')} {rate:g} Hz"
    if not duration * rate < MAX_SETPOINTS:           # counted before it is an integer (1e308 Hz)
        raise UserError(f"{source}: {duration:g} s at {given} would be {duration * rate + 1:.3g} "
                        f"setpoints; at most {MAX_SETPOINTS:.0e} are allowed")
    n = setpoint_count(duration, rate)
    if n < 2 or not 1.0 / rate <= duration:
        raise UserError(f"{given}: a setpoint period of {1.0 / rate:g} s is longer than the "
                        f"motion ({duration:g} s); a controller needs at least two setpoints "
                        "within it")
    if n > MAX_SETPOINTS:
        raise UserError(f"{source}: {duration:g} s at {given} would be {n:.3g} setpoints; at "
                        f"most {MAX_SETPOINTS:.0e} are allowed")
    if path is not None:
        check_room(path, n, fmt)
    return n


def _times(spline: Spline, rate: float):
    tf = float(spline.duration[0])
    n = setpoint_count(tf, rate)
    t = np.arange(n) / rate
    return t, samples_at(spline, np.minimum(t, tf))


def _rows(problem: Problem, prof, t) -> np.ndarray:
    L = prof.lengths[0]
    stroke = L[:, 0] - problem.machine.home_lengths
    per_leg = np.stack([L[:, 0] / MM, stroke / MM, L[:, 1] / MM, L[:, 2] / MM, prof.force[0]], axis=-1)
    return np.column_stack([t, per_leg.reshape(len(t), -1)])


def setpoints(problem: Problem, spline: Spline, rate: float) -> np.ndarray:
    """Setpoint table ``(n, 31)`` of one spline at ``rate`` Hz (interface units), in memory."""
    t, samples = _times(spline, rate)
    return _rows(problem, problem.profile(spline, samples), t)


def certify_or_refuse(problem: Problem, spline: Spline, what: str) -> Certificate:
    """Certify a motion (:mod:`hexaplan.certify`) or raise a one-line UserError."""
    cert = certify_spline(problem, spline, what=what)
    if not cert.passed:
        peaks = cert.evaluation.utilisation[0]
        if float(peaks.max()) > 1.0:             # a sample itself is past a limit
            name, peak = cert.evaluation.worst()[0]
            why = repeated_knot_words(spline) if not np.isfinite(peak) else None
            raise UserError(f"{what} is infeasible: {name} reaches {peak:.4f} of its limit "
                            f"(at a sample{'; ' + why if why else ''}); nothing written")
        name, bound = cert.worst()              # only the bound between samples is past it
        sampled = float(peaks[problem.names.index(name)])
        raise UserError(f"{what} is not certified: between samples {name} may reach "
                        f"{bound:.4f} of its limit (sampled peak {sampled:.4f}); nothing "
                        "written")
    return cert


def file_format(path: str | Path | None, fmt: str | None = None) -> str:
    """The setpoint file format: ``fmt`` when given, else JSON for a path ending in ``.json``
    (any case) and CSV otherwise (the command line and the library decide alike). A format
    that the file's own ``.csv`` or ``.json`` ending contradicts is refused (JSON written
    into ``x.csv`` would mislead every reader of it)."""
    if fmt:
        suffix = Path(str(path)).suffix.lower() if path is not None else ""
        other = {".csv": "csv", ".json": "json"}.get(suffix)
        if other is not None and other != fmt.lower():
            given = option(f"--format {fmt.lower()}", f"fmt={fmt!r}")
            raise UserError(f"{path}: {given} contradicts the file's {suffix} ending; name the "
                            f"file .{fmt.lower()} or leave {option('--format', 'fmt')} out")
        return fmt.lower()
    return "json" if path is not None and str(path).lower().endswith(".json") else "csv"


def write_setpoints(path: str | Path, problem: Problem, config: Config, spline: Spline,
                    rate: float, fmt: str, source: str) -> tuple[int, Certificate]:
    """Certify, then write the setpoints of one spline as CSV (``#`` header lines) or JSON."""
    duration = float(spline.duration[0])
    n = check_setpoint_rate(duration, rate, source, path, fmt)
    cert = certify_or_refuse(problem, spline, source)
    meta = {
        "hexaplan": "export", "solution": source, "rate_hz": rate, "samples": n,
        "duration_s": duration,
        "limits": {c.key: {"value": c.setting, "unit": c.unit} for c in problem.constraints},
        "home_leg_lengths_mm": (problem.machine.home_lengths / MM).tolist(),
        "certification": cert.to_dict(),
        "config_source": config.source,
        "config_digest": config_digest(config),
    }
    cols = export_columns()
    t, samples = _times(spline, rate)
    with atomic_writer(path) as fh:
        if fmt == "json":
            meta["config"] = config_to_toml(config)
            fh.write('{"metadata": ' + json.dumps(meta, allow_nan=False) + ', "columns": '
                     + json.dumps(cols) + ', "samples": [')
        else:
            fh.write("# " + json.dumps(meta, allow_nan=False) + "\n")
            fh.write("".join("# config: " + line + "\n" for line in config_to_toml(config).splitlines() if line))
            fh.write(",".join(cols) + "\n")
        first = True
        for part, prof in profile_blocks(problem.machine, spline, samples):
            rows = _rows(problem, prof, t[part])
            if part.start > 0:
                rows = rows[1:]
            if fmt == "json":
                text = ",".join(json.dumps(r) for r in rows.tolist())
                fh.write(("" if first else ",") + text)
            else:
                fh.write(format_trajectory(rows, cols))
            first = False
        if fmt == "json":
            fh.write("]}\n")
    return n, cert
