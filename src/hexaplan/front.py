"""Choosing one solution from a Pareto front.

Objectives are taken in interface units, in the problem's order (``time_s, energy_J,
max_jerk_mm_s3``, then any ``[objectives] extra``); those searched on a log scale (jerk, which
spans several decades along a front) are compared on a log10 scale.

* ``min-time``, ``min-energy``, ``min-jerk`` (``min-<short>`` of each objective,
  :attr:`hexaplan.objectives.Objective.short`): the extreme of that objective (ties broken by
  the next objectives).
* ``knee``: the member nearest the ideal point once each objective is normalised to ``[0, 1]``
  over the front (time, energy, log10 jerk): the compromise solution of Zeleny's
  compromise programming, a common practical reading of the knee of a front.
* ``weights=W1,W2,W3`` (one weight per objective): the member minimising ``sum_k W_k f_k``
  over the same normalised objectives (weights are non-negative and need not sum to 1).

Each function takes the problem's ``objectives`` (:mod:`hexaplan.objectives`); without them,
the default three.
"""

from __future__ import annotations

import numpy as np

from .errors import UserError

__all__ = ["normalised", "choose", "parse_choice", "choices", "CHOICES"]

CHOICES = ("min-time", "min-energy", "min-jerk", "knee")
"""The choices on the default three objectives (:func:`choices` of others)."""


def _objectives(objectives):
    from .objectives import make_objectives

    return tuple(objectives) if objectives else make_objectives()


def choices(objectives=None) -> tuple[str, ...]:
    """``min-<short>`` of each objective, then ``knee``."""
    return tuple(o.extreme.replace("_", "-") for o in _objectives(objectives)) + ("knee",)


def _weights_form(objectives) -> str:
    return "weights=" + ",".join(f"W{k + 1}" for k in range(len(objectives)))


def normalised(F_out: np.ndarray, objectives=None) -> np.ndarray:
    """``(n, k)`` objectives -> each column scaled to [0, 1] over the rows (the log ones, such
    as jerk, in log10)."""
    F = np.asarray(F_out, dtype=float).copy()
    for j, o in enumerate(_objectives(objectives)):
        if o.log:
            F[:, j] = np.log10(np.maximum(F[:, j], 1e-300))
    lo, hi = F.min(axis=0), F.max(axis=0)
    return (F - lo) / np.where(hi > lo, hi - lo, 1.0)


def parse_choice(text: str, name: str = "--by", objectives=None) -> tuple[str, np.ndarray | None]:
    """``"min-time"`` ... ``"knee"`` or ``"weights=W1,W2,W3"`` -> (kind, weights); ``name`` is
    what a refusal calls the choice (the option, or the Python argument). The extremes' names
    as the run files spell them (``min_time``, the keys of ``summary.json``'s extremes) are
    taken too."""
    objs = _objectives(objectives)
    options = choices(objs)
    if text in options:
        return text, None
    if text.replace("_", "-") in options:
        return text.replace("_", "-"), None
    if text.startswith("weights="):
        return "weights", check_weights(text[len("weights="):].split(","), text,
                                        f"{name} weights= needs {number_word(len(objs))} "
                                        "non-negative numbers, not all zero", len(objs))
    import difflib

    close = difflib.get_close_matches(text, options, n=1, cutoff=0.6)
    raise UserError(f"{name} must be one of {', '.join(options)} or {_weights_form(objs)}, "
                    f"got {text!r}" + (f" (did you mean {close[0]}?)" if close else ""))


def number_word(n: int) -> str:
    """``three`` for 3 (up to six; digits above)."""
    return {2: "two", 3: "three", 4: "four", 5: "five", 6: "six"}.get(n, str(n))


def choice_stem(kind: str, weights: np.ndarray | None = None) -> str:
    """The name of a choice in file names: ``knee``, or ``weights-0.2-1-0.5`` with the weights
    as scaled by :func:`check_weights` (two sets of weights are two files; 2,2,2 and 1,1,1 are
    the same choice, one file)."""
    if kind != "weights" or weights is None:
        return kind
    return "weights-" + "-".join(f"{float(w):.6g}" for w in weights)


def check_weights(values, shown, message: str, count: int = 3) -> np.ndarray:
    """``count`` non-negative weights, not all zero, scaled to a largest of 1 (the same choice;
    no overflow at 1e308); else a UserError ``"{message}, got {shown!r}"``."""
    try:
        w = np.asarray([float(v) for v in values], dtype=float)
    except (TypeError, ValueError):
        w = None
    if w is None or w.shape != (count,) or not np.all(np.isfinite(w)) or np.any(w < 0) \
            or not np.any(w > 0):
        raise UserError(f"{message}, got {shown!r}")
    return w / w.max()


def choose(F_out: np.ndarray, kind: str, weights: np.ndarray | None = None,
           objectives=None) -> int:
    """Index of the chosen member of a front with objectives ``F_out (n, k)``."""
    objs = _objectives(objectives)
    F = np.asarray(F_out, dtype=float)
    if len(F) == 0:
        raise UserError("the front is empty: there is nothing to choose from")
    extremes = choices(objs)[:-1]
    if kind in extremes:
        # the best in objective k; values within its tie of the best are equal (energies
        # within 1e-6, as the final front has them), and the next objectives decide
        k = extremes.index(kind)
        col = F[:, k]
        finite = np.isfinite(col)
        best = float(col[finite].min()) if finite.any() else np.inf
        tie = float(getattr(objs[k], "tie", 0.0))
        near = (np.flatnonzero(finite & (col <= best + tie * abs(best))) if finite.any()
                else np.arange(len(F)))
        rest = [j for j in range(len(objs)) if j != k]
        keys = [F[near, j] for j in reversed(rest + [k])]
        return int(near[np.lexsort(keys)[0]])
    N = normalised(F, objs)
    if kind == "knee":
        return int(np.argmin(np.linalg.norm(N, axis=1)))
    if kind == "weights":
        return int(np.argmin(N @ np.asarray(weights, dtype=float)))
    raise ValueError(kind)
