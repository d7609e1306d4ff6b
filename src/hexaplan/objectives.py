"""The objectives of a motion, as data: time, energy and the largest actuator jerk.

Each :class:`Objective` reduces a sampled motion (:class:`~hexaplan.profile.Profile`) to one
number per motion (SI), names it and gives its interface unit:

* ``time_s``: the duration ``t_f``;
* ``energy_J``: ``"absolute"`` ``sum_i int |tau_i l_i'| dt`` (each drive spends energy whether
  it drives or brakes), ``"net"`` ``int |sum_i tau_i l_i'| dt`` (the paper's literal formula) or
  ``"regenerative"`` ``sum_i int max(tau_i l_i', 0) dt``;
* ``max_jerk_mm_s3``: the largest ``|l_i'''|`` over legs and time, compared on a log scale
  (a front spans several decades of it).

More objectives are data too: :data:`EXTRA_OBJECTIVES` maps a name to a function of no
arguments that makes the objective ``[objectives] extra = [name, ...]`` adds after these three
(shipped: ``max_force_N``, the largest actuator force, for sizing the drives). Adding one is a
subclass with its :meth:`Objective.value` (and, to count in the hypervolume, its
:meth:`Objective.box`) and one entry in that dict: :class:`PeakForce` is the example. Its
``value`` reads the sampled motion in SI units (the :class:`~hexaplan.profile.Profile`'s
``lengths``, ``force``, ``power`` ..., each ``(n, samples, 6)``: :func:`largest` takes the
largest magnitude over the valid samples), and ``scale`` turns it into the interface unit;
its ``box`` is in interface units, from the config (``config.limits`` is in mm, s and N).
The search, the refinement (one SLSQP sub-problem each, :func:`hexaplan.optimize.refine.
refine_min_objective`), the certification, ``select`` (``min-<short>``, ``weights=`` with one
weight each), the extremes, the files, the figures and the report take any number; so does a
sequence, whose value is its stages' combined by :meth:`Objective.across_stages`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .units import MM

__all__ = ["Objective", "Duration", "Energy", "MaxJerk", "PeakForce", "ENERGIES", "ENERGY_TIE",
           "energy_integrals", "make_objectives", "OBJECTIVE_NAMES", "EXTRA_OBJECTIVES",
           "extra_objectives", "largest", "extreme_names"]

ENERGIES = ("absolute", "net", "regenerative")
ENERGY_TIE = 1e-6
"""Energies of certified motions within this fraction of each other are a tie, in a final
front and in its least-energy extreme: the certification's fourth-order quadrature is good to
about 1e-7 of an energy (a few 1e-7 where a power changes sign often), and a difference below
that is not a trade-off (see :func:`hexaplan.optimize.pareto.final_front`)."""
NIL_WORK = 1e-9
"""The straight path's static work is nil below this fraction of the force limit's work over
the legs' travel: the energy's hypervolume box then ends at the latter."""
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
        ``"same"`` (the certification evaluates long motions piece by piece); a sequence
        combines its stages' values the same way (:meth:`across_stages`).
    short : str
        One word for choices and file names: the front's member best in this objective is
        ``min_<short>`` (``trajectories/min_time.csv``, ``select --by min-time``).
    tie : float
        Values within this fraction of each other are a tie: the final front keeps no member
        whose only advantage lies within it (:func:`~hexaplan.optimize.pareto.final_front`),
        and the best member is chosen among those within it of the best by the next
        objectives (the energy's :data:`ENERGY_TIE`; 0: exact).
    """

    name: str
    label: str
    unit: str
    scale: float = 1.0
    log: bool = False
    reduction: str = "same"
    short: str = ""
    tie: float = 0.0

    @property
    def extreme(self) -> str:
        """The name of the front member best in this objective (``min_time``)."""
        return f"min_{self.short or self.name}"

    def box(self, report, config) -> dict | None:
        """This objective's range in the task's hypervolume box (interface units, see
        :func:`hexaplan.task.hypervolume_box`): ``{"lo", "hi"}``, or None when it has no
        natural range (it then does not count in the hypervolume)."""
        return None

    def combine(self, values: np.ndarray) -> float:
        """One motion's value from the values ``(pieces,)`` of its consecutive pieces."""
        values = np.asarray(values, dtype=float)
        if self.reduction == "max":
            return float(values.max())
        if self.reduction == "sum":
            return float(values.sum())
        return float(values[0])

    def across_stages(self) -> str | None:
        """How a sequence's value follows from its stages' (:mod:`hexaplan.optimize.sequence`):
        ``"sum"`` or ``"max"``, this objective's :attr:`reduction`; None when the stages'
        values do not combine (``"same"``), and a sequence cannot minimise it."""
        return self.reduction if self.reduction in ("sum", "max") else None

    def to_interface(self, value):
        return np.asarray(value, dtype=float) * self.scale

    def value(self, prof, duration: np.ndarray, energies: np.ndarray, valid: np.ndarray) -> np.ndarray:
        """``(n,)`` the objective (SI) of ``n`` sampled motions: ``duration (n,)``, the three
        energies ``(n, 3)`` and the valid-sample mask ``(n, s)`` are computed once for all."""
        raise NotImplementedError


def largest(values: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``(n,)`` the largest ``|value|`` of ``(n, s, k)`` over the valid samples (``inf`` when
    not finite)."""
    a = np.abs(values)
    if not valid.all():
        a = np.where(valid[..., None], a, 0.0)
    out = a.max(axis=(1, 2))
    return np.where(np.isfinite(out), out, np.inf)


@dataclass(frozen=True)
class Duration(Objective):
    def value(self, prof, duration, energies, valid):
        return np.asarray(duration, dtype=float)

    def across_stages(self):
        """A sequence lasts its stages' durations together (its dwells are added apart)."""
        return "sum"

    def box(self, report, config):
        """From the task's lower bound on time to its largest duration."""
        return {"lo": report.min_time, "hi": report.max_duration}


@dataclass(frozen=True)
class Energy(Objective):
    definition: str = "absolute"
    tie: float = ENERGY_TIE

    def value(self, prof, duration, energies, valid):
        return energies[:, ENERGIES.index(self.definition)]

    def box(self, report, config):
        """From 0 to twice the quasi-static work of the straight path; where that is nil (no
        gravity, or nothing with mass that it lifts), to the work of the force limit over
        each leg's travel instead (a zero-gravity machine's box ended at 1e-9 J, below every
        motion's energy, and its hypervolume was 0)."""
        hi = 2.0 * report.energy_scale if np.isfinite(report.energy_scale) else 1.0
        reach = float(config.limits.force) * float(np.sum(report.travel))
        if hi <= NIL_WORK * reach:
            hi = reach
        return {"lo": 0.0, "hi": max(hi, 1e-9)}


@dataclass(frozen=True)
class MaxJerk(Objective):
    def value(self, prof, duration, energies, valid):
        return largest(prof.lengths[..., 3, :], valid)

    def box(self, report, config):
        """From the jerk floor to the jerk limit (compared on a log10 scale)."""
        hi = config.limits.jerk
        return {"lo": min(max(report.min_jerk / MM, hi * 1e-9), 0.5 * hi), "hi": hi}


@dataclass(frozen=True)
class PeakForce(Objective):
    """The largest ``|tau_i|`` over legs and time: the size of the drives, which the force
    limit only bounds."""

    def value(self, prof, duration, energies, valid):
        return largest(prof.force, valid)

    def box(self, report, config):
        """From 0 to the force limit."""
        return {"lo": 0.0, "hi": float(config.limits.force)}


EXTRA_OBJECTIVES = {
    "max_force_N": lambda: PeakForce("max_force_N", "peak leg force", "N",
                                     reduction="max", short="force"),
}
"""The objectives ``[objectives] extra`` may add, by the name of their column in files: each
value makes the objective (a class with its fields, as ``PeakForce(...)`` here)."""


def extra_objectives() -> list[Objective]:
    """One of each objective ``[objectives] extra`` may add (:data:`EXTRA_OBJECTIVES`): what
    reads a run's files looks for their columns."""
    return [make() for make in EXTRA_OBJECTIVES.values()]


def make_objectives(energy: str = "absolute", extra=()) -> tuple[Objective, ...]:
    """The three objectives, energy under the given definition, then those named in
    ``extra`` (:data:`EXTRA_OBJECTIVES`), in that order."""
    if energy not in ENERGIES:
        raise ValueError(energy)
    return (Duration("time_s", "time", "s", short="time"),
            Energy("energy_J", "energy", "J", reduction="sum", definition=energy,
                   short="energy"),
            MaxJerk("max_jerk_mm_s3", "max leg jerk", "mm/s^3", scale=1.0 / MM, log=True,
                    reduction="max", short="jerk"),
            *(EXTRA_OBJECTIVES[name]() for name in extra))


def extreme_names(objectives=None) -> tuple[str, ...]:
    """``min_time``, ``min_energy``, ``min_jerk`` (then one per extra objective): the front's
    extremes, in the objectives' order."""
    return tuple(o.extreme for o in (objectives or make_objectives()))
