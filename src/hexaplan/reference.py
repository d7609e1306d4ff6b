"""Reference solutions to compare a front with: a config's optional ``[reference]`` points.

The embedded default carries the paper's Table III (ten solutions: time, energy, max leg jerk);
any config may carry its own. Nothing paper-specific is printed or plotted for a config
without references, nor for one whose references were made for another problem: the
``made_for`` entries record the digests of the sections the points depend on (the shipped
paper config has them), and a config that changed one of them (a copy of the paper's config
with another goal or machine) is not compared with them; ``check`` and ``plan`` say so. A
reference point is *matched* by the front member that is at least as fast and at least as
smooth (time and jerk; energies depend on mass properties a reference may not share), the one
of least energy among them.
"""

from __future__ import annotations

import numpy as np

from .config import Config, reference_mismatch

__all__ = ["reference_points", "dominating_members", "comparison"]


def reference_points(config: Config) -> np.ndarray:
    """``(k, 3)`` reference points (s, J, mm/s^3) of a config (``(0, 3)`` without any, and when
    they were made for another machine, limits, task or energy: :func:`reference_mismatch`)."""
    ref = config.reference
    if not ref or reference_mismatch(config):
        return np.zeros((0, 3))
    return np.array(ref.points, dtype=float).reshape(-1, 3)


def _three(front_out) -> np.ndarray:
    """Time, energy and jerk of a front ``(n, k)`` (the references' three objectives; the
    problem's extra objectives come after them)."""
    F = np.asarray(front_out, dtype=float)
    return F.reshape(-1, F.shape[-1] if F.ndim > 1 else 3)[:, :3]


def dominating_members(front_out: np.ndarray, table: np.ndarray) -> list[int | None]:
    """For each row of ``table``, the index of a front member (interface units; time, energy and
    jerk first, then any extra objective) that matches or beats it on both time and jerk (the
    one of least energy among them), or None."""
    out: list[int | None] = []
    front_out = _three(front_out)
    for t, _, j in np.asarray(table).reshape(-1, 3):
        ok = np.flatnonzero((front_out[:, 0] <= t) & (front_out[:, 2] <= j))
        out.append(int(ok[np.argmin(front_out[ok, 1])]) if len(ok) else None)
    return out


def comparison(config: Config, front_out: np.ndarray) -> dict | None:
    """The comparison of a front with the config's references, for ``summary.json``: label
    and one entry per point with the member that matches it (None without references)."""
    table = reference_points(config)
    if len(table) == 0:
        return None
    keys = ("time_s", "energy_J", "max_jerk_mm_s3")
    front_out = _three(front_out)
    matches = dominating_members(front_out, table) if len(front_out) else [None] * len(table)
    rows = [{"reference": dict(zip(keys, map(float, row))),
             "matched_by": None if m is None else {"index": m, **dict(zip(keys, map(float, front_out[m])))}}
            for row, m in zip(table, matches)]
    return {"label": config.reference.label, "points": rows,
            "matched": int(sum(m is not None for m in matches))}
