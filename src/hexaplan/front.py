"""Choosing one solution from a Pareto front.

Objectives are taken in interface units ``(time_s, energy_J, max_jerk_mm_s3)``; jerk, which
spans several decades along a front, is compared on a log10 scale.

* ``min-time``, ``min-energy``, ``min-jerk``: the extreme of that objective (ties broken by the
  next objectives).
* ``knee``: the member nearest the ideal point once each objective is normalised to ``[0, 1]``
  over the front (time, energy, log10 jerk): the compromise solution of Zeleny's
  compromise programming, a common practical reading of the knee of a front.
* ``weights=W1,W2,W3``: the member minimising ``sum_k W_k f_k`` over the same normalised
  objectives (weights are non-negative and need not sum to 1).
"""

from __future__ import annotations

import numpy as np

from .errors import UserError

__all__ = ["normalised", "choose", "parse_choice", "CHOICES"]

CHOICES = ("min-time", "min-energy", "min-jerk", "knee")


def normalised(F_out: np.ndarray) -> np.ndarray:
    """``(n, 3)`` objectives -> each column scaled to [0, 1] over the rows (jerk in log10)."""
    F = np.asarray(F_out, dtype=float).copy()
    F[:, 2] = np.log10(np.maximum(F[:, 2], 1e-300))
    lo, hi = F.min(axis=0), F.max(axis=0)
    return (F - lo) / np.where(hi > lo, hi - lo, 1.0)


def parse_choice(text: str, name: str = "--by") -> tuple[str, np.ndarray | None]:
    """``"min-time"`` ... ``"knee"`` or ``"weights=W1,W2,W3"`` -> (kind, weights); ``name`` is
    what a refusal calls the choice (the option, or the Python argument). The extremes' names
    as the run files spell them (``min_time``, the keys of ``summary.json``'s extremes) are
    taken too."""
    if text in CHOICES:
        return text, None
    if text.replace("_", "-") in CHOICES:
        return text.replace("_", "-"), None
    if text.startswith("weights="):
        return "weights", check_weights(text[len("weights="):].split(","), text,
                                        f"{name} weights= needs three non-negative numbers, not "
                                        "all zero")
    raise UserError(f"{name} must be one of {', '.join(CHOICES)} or weights=W1,W2,W3, got {text!r}")


def choice_stem(kind: str, weights: np.ndarray | None = None) -> str:
    """The name of a choice in file names: ``knee``, or ``weights-0.2-1-0.5`` with the weights
    as scaled by :func:`check_weights` (two sets of weights are two files; 2,2,2 and 1,1,1 are
    the same choice, one file)."""
    if kind != "weights" or weights is None:
        return kind
    return "weights-" + "-".join(f"{float(w):.6g}" for w in weights)


def check_weights(values, shown, message: str) -> np.ndarray:
    """Three non-negative weights, not all zero, scaled to a largest of 1 (the same choice; no
    overflow at 1e308); else a UserError ``"{message}, got {shown!r}"``."""
    try:
        w = np.asarray([float(v) for v in values], dtype=float)
    except (TypeError, ValueError):
        w = None
    if w is None or w.shape != (3,) or not np.all(np.isfinite(w)) or np.any(w < 0) \
            or not np.any(w > 0):
        raise UserError(f"{message}, got {shown!r}")
    return w / w.max()


def choose(F_out: np.ndarray, kind: str, weights: np.ndarray | None = None) -> int:
    """Index of the chosen member of a front with objectives ``F_out (n, 3)``."""
    F = np.asarray(F_out, dtype=float)
    if len(F) == 0:
        raise UserError("the front is empty: there is nothing to choose from")
    if kind in ("min-time", "min-energy", "min-jerk"):
        k = ("min-time", "min-energy", "min-jerk").index(kind)
        keys = [F[:, j] for j in reversed([k] + [j for j in range(3) if j != k])]
        return int(np.lexsort(keys)[0])
    N = normalised(F)
    if kind == "knee":
        return int(np.argmin(np.linalg.norm(N, axis=1)))
    if kind == "weights":
        return int(np.argmin(N @ np.asarray(weights, dtype=float)))
    raise ValueError(kind)
