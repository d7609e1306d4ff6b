"""The objectives of a motion, as data: time, energy and the largest actuator jerk.

Each :class:`Objective` reduces a sampled motion (:class:`~hexaplan.profile.Profile`) to one
number per motion (SI), names it and gives its interface unit:

* ``time_s``: the duration ``t_f``;
* ``energy_J``: ``"absolute"`` ``sum_i int |tau_i l_i'| dt`` (each drive spends energy whether
  it drives or brakes), ``"net"`` ``int |sum_i tau_i l_i'| dt`` (the paper's literal formula) or
  ``"regenerative"`` ``sum_i int max(tau_i l_i', 0) dt``;
* ``max_jerk_mm_s3``: the largest ``|l_i'''|`` over legs and time, compared on a log scale
  (a front spans several decades of it).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import MM

__all__ = ["Objective", "Duration", "Energy", "MaxJerk", "ENERGIES", "energy_integrals", "make_objectives", "OBJECTIVE_NAMES"]

ENERGIES = ("absolute", "net", "regenerative")
OBJECTIVE_NAMES = ("time_s", "energy_J", "max_jerk_mm_s3")


def energy_integrals(power: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Energy ``(n, 3)`` under the absolute, net and regenerative definitions (J), from actuator
    power ``(n, s, k)`` (W) and quadrature weights ``(n, s)`` (s)."""
    return np.stack([
        np.einsum("ns,nsi->n", weights, np.abs(power)),
        np.einsum("ns,ns->n", weights, np.abs(power.sum(-1))),
        np.einsum("ns,nsi->n", weights, np.maximum(power, 0.0)),
    ], axis=1)


@dataclass(frozen=True)
class Objective:
    """One objective (minimised).

    Attributes
    ----------
    name : str
        Column name in files (``time_s``).
    label : str
        For people (``time``).
    unit : str
        Interface unit.
    scale : float
        Interface units per SI unit (1000 for mm/s^3 from m/s^3).
    log : bool
        Searched, normalised and plotted on a log10 scale.
    reduction : str
        How the values of consecutive pieces of one motion combine: ``"max"``, ``"sum"`` or
        ``"same"`` (the certification evaluates long motions piece by piece).
    """

    name: str
    label: str
    unit: str
    scale: float = 1.0
    log: bool = False
    reduction: str = "same"

    def combine(self, values: np.ndarray) -> float:
        """One motion's value from the values ``(pieces,)`` of its consecutive pieces."""
        values = np.asarray(values, dtype=float)
        if self.reduction == "max":
            return float(values.max())
        if self.reduction == "sum":
            return float(values.sum())
        return float(values[0])

    def to_interface(self, value):
        return np.asarray(value, dtype=float) * self.scale

    def value(self, prof, duration: np.ndarray, energies: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """``(n,)`` the objective (SI) of ``n`` sampled motions: ``duration (n,)``, the three
        energies ``(n, 3)`` and the valid-sample mask ``(n, s)`` are computed once for all."""
        raise NotImplementedError


@dataclass(frozen=True)
class Duration(Objective):
    def value(self, prof, duration, energies, valid):
        return np.asarray(duration, dtype=float)


@dataclass(frozen=True)
class Energy(Objective):
    definition: str = "absolute"

    def value(self, prof, duration, energies, valid):
        return energies[:, ENERGIES.index(self.definition)]


@dataclass(frozen=True)
class MaxJerk(Objective):
    def value(self, prof, duration, energies, valid):
        jerk = np.abs(prof.lengths[..., 3, :])
        if not valid.all():
            jerk = np.where(valid[..., None], jerk, 0.0)
        out = jerk.max(axis=(1, 2))
        return np.where(np.isfinite(out), out, np.inf)


def make_objectives(energy: str = "absolute") -> tuple[Objective, ...]:
    """The three objectives, energy under the given definition."""
    if energy not in ENERGIES:
        raise ValueError(energy)
    return (Duration("time_s", "time", "s"),
            Energy("energy_J", "energy", "J", reduction="sum", definition=energy),
            MaxJerk("max_jerk_mm_s3", "max leg jerk", "mm/s^3", scale=1.0 / MM, log=True,
                    reduction="max"))
