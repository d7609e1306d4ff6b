"""The trajectory-planning problem: objectives and constraints for a whole population.

A :class:`Problem` holds a machine (:class:`~hexaplan.machine.MechanismModel`), the decision-vector
layout of its task (:class:`~hexaplan.trajectory.Layout`), a tuple of constraint objects
(:mod:`hexaplan.constraints`) and a tuple of objective objects (:mod:`hexaplan.objectives`).
For each decision vector it gives the objectives (SPEC: ``f1 = t_f``, ``f2`` = energy,
``f3`` = the largest ``|l_i'''|``) and one utilisation per constraint, ``max |ratio|`` over
the motion; a motion is feasible when every utilisation is at most 1, and the constraint
vector handed to an optimiser is ``G = utilisation - 1`` (``G <= 0`` feasible). Infeasibility
is data, never an exception: a singular pose scores an infinite force.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .config import Config
from .errors import UserError
from .constraints import Constraint, build_constraints
from .machine import Hexapod, MechanismModel
from .mechanism import Mechanism, build_mechanism
from .objectives import ENERGIES, Objective, energy_integrals, make_objectives
from .profile import Profile, sample_profile
from .trajectory import (Layout, Samples, Spline, coarse_subset, decode, interval_samples,
                         make_layout, uniform_samples)

__all__ = ["Problem", "Profile", "Evaluation", "make_problem", "score", "energy_integrals",
           "ENERGIES", "BINDING", "UTILISATIONS", "OBJECTIVES"]

UTILISATIONS = ("stroke", "velocity", "acceleration", "jerk", "force")
"""The paper's five actuator limits (always constraints, in this order, first)."""
OBJECTIVES = ("time_s", "energy_J", "max_jerk_mm_s3")
BINDING = 0.98
"""A limit *binds* a motion when its utilisation is at least this (else no limit binds)."""


def binding_order(utilisation, threshold: float = BINDING) -> list[int]:
    """Indices of the limits one motion's ``utilisation (k,)`` binds (at least
    ``threshold``), the closest first; ties keep the limits' order."""
    row = np.asarray(utilisation, dtype=float)
    return [int(k) for k in np.argsort(-row, kind="stable") if row[k] >= threshold]


@dataclass(frozen=True)
class Evaluation:
    """Scores of a batch of motions (SI inside; ``objectives_out`` in interface units)."""

    F: np.ndarray
    """(n, n_obj) objectives: t_f (s), energy (J, the problem's definition), max ``|jerk|`` (m/s^3)."""
    utilisation: np.ndarray
    """(n, n_con) ``max |ratio|`` of each constraint, in :attr:`names` order."""
    energies: np.ndarray
    """(n, 3) energy under the absolute, net and regenerative definitions (J)."""
    names: tuple[str, ...] = UTILISATIONS
    """The constraints' keys, one per utilisation column."""
    scale: tuple[float, ...] = (1.0, 1.0, 1000.0)
    """Interface units per SI unit of each objective."""

    @property
    def G(self) -> np.ndarray:
        """(n, n_con) constraints, ``<= 0`` when satisfied."""
        return self.utilisation - 1.0

    @property
    def feasible(self) -> np.ndarray:
        return np.all(self.utilisation <= 1.0, axis=1)

    @property
    def violation(self) -> np.ndarray:
        """(n,) total constraint violation ``sum max(G, 0)`` (infinite stays infinite)."""
        return np.maximum(self.G, 0.0).sum(axis=1)

    @property
    def objectives_out(self) -> np.ndarray:
        """(n, n_obj) objectives in interface units: s, J, mm/s^3."""
        return self.F * np.asarray(self.scale)

    def binding_all(self, threshold: float = BINDING) -> list[list[str]]:
        """The limits each motion is pressed against (utilisation >= ``threshold``), the
        closest first (a fast motion often holds its velocity and its acceleration limit)."""
        return [[self.names[k] for k in binding_order(row, threshold)]
                for row in self.utilisation]

    def binding(self, threshold: float = BINDING) -> list[str | None]:
        """The limit each motion is pressed against most closely (the first of
        :meth:`binding_all`), or None."""
        return [names[0] if names else None for names in self.binding_all(threshold)]

    def worst(self) -> list[tuple[str, float]]:
        """``(name, utilisation)`` of the largest utilisation of each motion."""
        return [(self.names[int(np.argmax(r))], float(np.max(r))) for r in self.utilisation]

    def take(self, idx) -> "Evaluation":
        return Evaluation(F=self.F[idx], utilisation=self.utilisation[idx],
                          energies=self.energies[idx], names=self.names, scale=self.scale)

    def utilisation_dict(self, row: int = 0) -> dict[str, float]:
        return dict(zip(self.names, map(float, self.utilisation[row])))


@dataclass(frozen=True, eq=False)
class Problem:
    """The constant data of one planning problem (SI)."""

    machine: MechanismModel
    layout: Layout
    constraints: tuple[Constraint, ...]
    objectives: tuple[Objective, ...]
    samples_per_interval: int = 9

    # -- vocabulary ------------------------------------------------------------------------
    @property
    def mechanism(self) -> Mechanism:
        """The mechanism of a :class:`~hexaplan.machine.Hexapod` machine."""
        return self.machine.mechanism

    @property
    def n_var(self) -> int:
        return self.layout.n_var

    @property
    def names(self) -> tuple[str, ...]:
        """Constraint keys, in utilisation-column order."""
        return tuple(c.key for c in self.constraints)

    @property
    def objective_names(self) -> tuple[str, ...]:
        return tuple(o.name for o in self.objectives)

    def constraint(self, key: str) -> Constraint | None:
        for c in self.constraints:
            if c.key == key:
                return c
        return None

    @property
    def log_objectives(self) -> tuple[bool, ...]:
        """Which objectives the search and the plots see on a log10 scale."""
        return tuple(o.log for o in self.objectives)

    def objective_index(self, name: str) -> int:
        return self.objective_names.index(name)

    def evaluation(self, F, utilisation, energies) -> Evaluation:
        """An :class:`Evaluation` of this problem's vocabulary from its arrays."""
        return Evaluation(F=np.asarray(F, dtype=float).reshape(-1, len(self.objectives)),
                          utilisation=np.asarray(utilisation, dtype=float).reshape(-1, len(self.constraints)),
                          energies=np.asarray(energies, dtype=float).reshape(-1, 3),
                          names=self.names, scale=tuple(o.scale for o in self.objectives))

    def empty(self) -> Evaluation:
        return self.evaluation(np.zeros((0, len(self.objectives))),
                               np.zeros((0, len(self.constraints))), np.zeros((0, 3)))

    # -- scoring ---------------------------------------------------------------------------
    def profile(self, spline: Spline, samples: Samples) -> Profile:
        return sample_profile(self.machine, spline, samples)

    def evaluate(self, X) -> Evaluation:
        """Objectives and utilisations of decision vectors ``X (n, n_var)`` on the coarse grid
        (``samples_per_interval`` samples in every knot interval); no rows, no scores."""
        X = np.asarray(X, dtype=float)
        if X.ndim == 2 and X.shape == (0, self.layout.n_var):
            return self.evaluation(np.zeros((0, len(self.objectives))),
                                   np.zeros((0, len(self.constraints))), np.zeros((0, 3)))
        spline = decode(self.layout, X)
        prof = self.profile(spline, interval_samples(spline, self.samples_per_interval))
        return self.score(prof, spline, coarse_subset(self.layout.n_intervals,
                                                      self.samples_per_interval))

    def evaluate_dense(self, x, rate: float = 1000.0, min_samples: int = 2000) -> Evaluation:
        """Objectives and utilisations of one decision vector on a uniform grid at ``rate`` Hz
        (at least ``min_samples`` samples): sampled values, not a certificate
        (:mod:`hexaplan.certify`)."""
        spline = decode(self.layout, x)
        return self.score(self.profile(spline, uniform_samples(spline, rate, min_samples)), spline)

    def score(self, prof: Profile, spline: Spline, coarse: np.ndarray | None = None) -> Evaluation:
        """Objectives and utilisations from a profile; samples in zero-length intervals are
        ignored, a spline whose jerk is unbounded (:attr:`Spline.smooth`) scores ``inf``
        jerk, and anything non-finite scores ``inf``. With ``coarse`` (sample indices), the
        costly pose-only constraints (:attr:`Constraint.coarse`) are judged there only."""
        return self.score_motion(prof, spline.duration, ~spline.smooth, coarse)

    def score_motion(self, prof: Profile, duration, rough=None,
                     coarse: np.ndarray | None = None) -> Evaluation:
        """:meth:`score` of motions given by their profile and durations ``(n,)`` alone (a
        measured motion); ``rough (n,)`` marks motions whose jerk is unbounded."""
        duration = np.atleast_1d(np.asarray(duration, dtype=float))
        rough = np.zeros(len(duration), bool) if rough is None else np.asarray(rough)
        valid = prof.samples.valid
        sub = prof.take(coarse) if coarse is not None else prof
        with np.errstate(invalid="ignore", over="ignore"):
            power = prof.power if valid.all() else np.where(valid[..., None], prof.power, 0.0)
            energies = energy_integrals(power, prof.samples.weights)
            util = np.stack([_peak(c.ratio(sub), sub.samples.valid) if c.coarse else
                             _peak(c.ratio(prof), valid) for c in self.constraints], axis=1)
        if rough.any():
            for k, c in enumerate(self.constraints):
                if c.time_exponent is not None and c.time_exponent >= 3:
                    util[rough, k] = np.inf
        energies[~np.isfinite(energies)] = np.inf
        F = np.stack([o.value(prof, duration, energies, valid) for o in self.objectives], axis=1)
        if rough.any():
            F[rough, self.objective_index("max_jerk_mm_s3")] = np.inf
        F[~np.isfinite(F)] = np.inf
        return self.evaluation(F, util, energies)


def _peak(ratio: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """``(n,)`` largest ``|ratio|`` over the valid samples; NaN counts as infinite."""
    a = np.abs(ratio)
    if not valid.all():
        a = np.where(valid[..., None], a, 0.0)
    out = a.max(axis=(1, 2))                  # a NaN sample makes its row's maximum NaN
    out[np.isnan(out)] = np.inf
    return out


def score(problem: Problem, prof: Profile, spline: Spline) -> Evaluation:
    """:meth:`Problem.score` as a function."""
    return problem.score(prof, spline)


def make_problem(config: Config, mechanism: Mechanism | None = None, machine: Any = None) -> Problem:
    """The problem of a validated config (a :class:`~hexaplan.machine.Hexapod` unless
    ``machine`` is given); a shipped config's name, a file or None is loaded first."""
    from .config import as_config

    config = as_config(config)
    mech = mechanism or (machine.mechanism if machine is not None else build_mechanism(config))
    if mech.name != config.mechanism.name:
        # a trial's make_problem(precision, pap_mechanism) judged one machine on the other's
        # task and limits without a word
        raise UserError(f"make_problem: the mechanism is {mech.name!r}, the config's machine is "
                        f"{config.mechanism.name!r}: build it from the same config "
                        "(hexaplan.build_mechanism(config)) or leave it out")
    machine = machine or Hexapod(mech)
    return Problem(machine=machine, layout=make_layout(config),
                   constraints=build_constraints(config, mech),
                   objectives=make_objectives(config.objectives.energy,
                                              config.objectives.extra),
                   samples_per_interval=config.trajectory.samples_per_interval)
