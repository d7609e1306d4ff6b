"""Actuator setpoints at a controller's fixed rate, and the certification that goes with them.

A servo controller plays leg setpoints at its own rate: sample ``k`` is at ``t_k = k / rate``
for ``k = 0 .. ceil(t_f * rate)`` (a last sample past ``t_f`` holds the goal at rest). Each row
gives, for every leg, the length, the stroke displacement from the home pose, the velocity and
acceleration feed-forward, and the force. Before anything is written the motion is certified
on a grid of at least 1 kHz and 2,000 samples, whatever the export rate
(:func:`hexaplan.optimize.certify.certificate`); a motion that fails is not written.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .config import Config, config_to_toml
from .errors import UserError
from .io import atomic_write, format_rows
from .optimize.certify import Certificate, certificate
from .problem import Problem, profile
from .trajectory import decode, samples_at
from .units import MM

__all__ = ["setpoints", "export_columns", "write_setpoints", "certify_or_refuse"]


def export_columns() -> list[str]:
    cols = ["t_s"]
    for i in range(1, 7):
        cols += [f"len{i}_mm", f"stroke{i}_mm", f"vel{i}_mm_s", f"acc{i}_mm_s2", f"force{i}_N"]
    return cols


def setpoints(problem: Problem, x, rate: float) -> np.ndarray:
    """Setpoint table ``(n, 31)`` of decision vector ``x`` at ``rate`` Hz (interface units)."""
    spline = decode(problem.layout, x)
    tf = float(spline.duration[0])
    n = int(np.ceil(tf * rate - 1e-9)) + 1
    t = np.arange(n) / rate
    prof = profile(problem, spline, samples_at(spline, np.minimum(t, tf)))
    L = prof.lengths[0]
    stroke = L[:, 0] - problem.mechanism.stroke_zero
    per_leg = np.stack([L[:, 0] / MM, stroke / MM, L[:, 1] / MM, L[:, 2] / MM, prof.force[0]], axis=-1)
    return np.column_stack([t, per_leg.reshape(n, -1)])


def certify_or_refuse(problem: Problem, x, what: str, rate: float = 1000.0) -> Certificate:
    """Certify ``x`` on a dense grid (at least ``rate`` Hz and 2,000 samples) or raise."""
    cert = certificate(problem, x, rate=max(rate, 1000.0), min_samples=2000)
    if not cert.passed:
        from .problem import UTILISATIONS

        worst = int(np.argmax(cert.bound))
        raise UserError(f"{what} fails the dense check: {UTILISATIONS[worst]} reaches "
                        f"{cert.bound[worst]:.4f} of its limit (certified bound); nothing written")
    return cert


def write_setpoints(path: str | Path, problem: Problem, config: Config, x, rate: float,
                    fmt: str, source: str) -> tuple[int, Certificate]:
    """Certify, then write the setpoints of ``x`` as CSV (``#`` header lines) or JSON."""
    cert = certify_or_refuse(problem, x, source, rate)
    table = setpoints(problem, x, rate)
    lim = config.limits
    meta = {
        "hexaplan": "export", "solution": source, "rate_hz": rate, "samples": int(len(table)),
        "duration_s": float(decode(problem.layout, x).duration[0]),
        "limits": {"stroke_mm": lim.stroke, "velocity_mm_s": lim.velocity,
                   "acceleration_mm_s2": lim.acceleration, "jerk_mm_s3": lim.jerk,
                   "force_N": lim.force},
        "home_leg_lengths_mm": (problem.mechanism.stroke_zero / MM).tolist(),
        "certification": cert.to_dict(),
        "config_source": config.source,
    }
    cols = export_columns()
    if fmt == "json":
        meta["config"] = config_to_toml(config)
        body = json.dumps({"metadata": meta, "columns": cols, "samples": table.tolist()},
                          allow_nan=False) + "\n"
    else:
        lines = ["# " + json.dumps(meta, allow_nan=False)]
        lines += ["# config: " + line for line in config_to_toml(config).splitlines() if line]
        body = "\n".join(lines) + "\n" + ",".join(cols) + "\n" + format_rows(table, "%.9g")
    atomic_write(path, body)
    return len(table), cert
