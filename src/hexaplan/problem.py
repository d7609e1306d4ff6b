"""Objectives and constraints of the trajectory-planning problem, for a whole population.

For each decision vector (SPEC):

* ``f1 = t_f`` (s);
* ``f2`` = energy (J): ``"absolute"`` ``sum_i int |tau_i l_i'| dt`` (each drive spends energy
  whether it drives or brakes), ``"net"`` ``int |sum_i tau_i l_i'| dt`` (the paper's literal
  formula), ``"regenerative"`` ``sum_i int max(tau_i l_i', 0) dt``;
* ``f3`` = the largest ``|l_i'''|`` over legs and time (m/s^3 inside, mm/s^3 outside);

and five utilisations ``max |value| / limit`` for stroke, velocity, acceleration, jerk and force.
A motion is feasible when every utilisation is at most 1; the constraint vector handed to an
optimiser is ``G = utilisation - 1`` (``G <= 0`` feasible). Infeasibility is data, never an
exception.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .config import Config
from .dynamics import _forces_t
from .kinematics import _leg_motion_t
from .mechanism import Mechanism, build_mechanism
from .trajectory import (Layout, Samples, Spline, _evaluate_t, decode, interval_samples, make_layout,
                         uniform_samples)
from .units import MM

__all__ = ["Problem", "Profile", "Evaluation", "make_problem", "profile", "score", "energy_integrals",
           "UTILISATIONS", "OBJECTIVES", "ENERGIES"]

UTILISATIONS = ("stroke", "velocity", "acceleration", "jerk", "force")
OBJECTIVES = ("time_s", "energy_J", "max_jerk_mm_s3")
ENERGIES = ("absolute", "net", "regenerative")


@dataclass(frozen=True, eq=False)
class Problem:
    """The constant data of one planning problem (SI)."""

    mechanism: Mechanism
    layout: Layout
    limits: np.ndarray
    """(5,) stroke (m), velocity (m/s), acceleration (m/s^2), jerk (m/s^3), force (N)."""
    energy: str
    samples_per_interval: int

    @property
    def n_var(self) -> int:
        return self.layout.n_var

    def evaluate(self, X) -> "Evaluation":
        """Objectives and utilisations of decision vectors ``X (n, n_var)`` on the coarse grid."""
        spline = decode(self.layout, X)
        return score(self, profile(self, spline, interval_samples(spline, self.samples_per_interval)),
                     spline)

    def evaluate_dense(self, x, rate: float = 1000.0, min_samples: int = 2000) -> "Evaluation":
        """Objectives and utilisations of one decision vector on a uniform grid at ``rate`` Hz
        (at least ``min_samples`` samples)."""
        spline = decode(self.layout, x)
        return score(self, profile(self, spline, uniform_samples(spline, rate, min_samples)), spline)


def make_problem(config: Config, mechanism: Mechanism | None = None) -> Problem:
    """The problem of a validated config."""
    lim = config.limits
    limits = np.array([lim.stroke * MM, lim.velocity * MM, lim.acceleration * MM, lim.jerk * MM,
                       lim.force])
    limits.setflags(write=False)
    return Problem(mechanism=mechanism or build_mechanism(config), layout=make_layout(config),
                   limits=limits, energy=config.objectives.energy,
                   samples_per_interval=config.trajectory.samples_per_interval)


@dataclass(frozen=True)
class Profile:
    """Everything along a batch of sampled motions: ``n`` motions, ``s`` samples each (SI)."""

    samples: Samples
    pose: np.ndarray
    """(n, s, 4, 6) pose and its first three time derivatives."""
    lengths: np.ndarray
    """(n, s, 4, 6) leg length, velocity, acceleration and jerk."""
    force: np.ndarray
    """(n, s, 6) actuator forces (N, positive extending)."""

    @property
    def power(self) -> np.ndarray:
        """(n, s, 6) actuator power ``tau_i l_i'`` (W)."""
        return self.force * self.lengths[..., 1, :]


def profile(problem: Problem, spline: Spline, samples: Samples, block: int = 8192) -> Profile:
    """Sample the splines and compute leg motion and actuator forces at every sample.

    Work proceeds in blocks of about ``block`` samples so that the temporaries stay in cache
    (a 60 s motion at 1 kHz is 60,000 samples).
    """
    n, s = samples.t.shape
    step = max(1, block // n)
    lengths = np.empty((n, s, 4, 6))
    force = np.empty((n, s, 6))
    pose = np.empty((n, s, 4, 6))
    for a in range(0, s, step):
        b = min(s, a + step)
        p = _evaluate_t(spline, samples.t[:, a:b], samples.span[:, a:b], order=3)  # (6, 4, n*m)
        motion = _leg_motion_t(problem.mechanism, p)
        f = _forces_t(problem.mechanism, motion)                                   # (6, n*m)
        pose[:, a:b] = p.transpose(2, 1, 0).reshape(n, b - a, 4, 6)
        lengths[:, a:b] = np.moveaxis(motion.lengths, -1, 0).reshape(n, b - a, 4, 6)
        force[:, a:b] = f.T.reshape(n, b - a, 6)
    return Profile(samples=samples, pose=pose, lengths=lengths, force=force)


@dataclass(frozen=True)
class Evaluation:
    """Scores of a batch of motions (SI inside; see ``objectives_out`` for interface units)."""

    F: np.ndarray
    """(n, 3) objectives: t_f (s), energy (J, the problem's definition), max |jerk| (m/s^3)."""
    utilisation: np.ndarray
    """(n, 5) ``max |value| / limit`` for stroke, velocity, acceleration, jerk, force."""
    energies: np.ndarray
    """(n, 3) energy under the absolute, net and regenerative definitions (J)."""

    @property
    def G(self) -> np.ndarray:
        """(n, 5) constraints, ``<= 0`` when satisfied."""
        return self.utilisation - 1.0

    @property
    def feasible(self) -> np.ndarray:
        return np.all(self.utilisation <= 1.0, axis=1)

    @property
    def violation(self) -> np.ndarray:
        """(n,) total constraint violation ``sum max(G, 0)``."""
        return np.maximum(self.G, 0.0).sum(axis=1)

    @property
    def objectives_out(self) -> np.ndarray:
        """(n, 3) objectives in interface units: s, J, mm/s^3."""
        return self.F / np.array([1.0, 1.0, MM])

    def binding(self) -> list[str]:
        """The utilisation nearest its limit, by name, for each motion."""
        return [UTILISATIONS[i] for i in np.argmax(self.utilisation, axis=1)]


def energy_integrals(power: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Energy ``(n, 3)`` under the absolute, net and regenerative definitions (J), from actuator
    power ``(n, s, 6)`` (W) and quadrature weights ``(n, s)`` (s)."""
    return np.stack([
        np.einsum("ns,nsi->n", weights, np.abs(power)),
        np.einsum("ns,ns->n", weights, np.abs(power.sum(-1))),
        np.einsum("ns,nsi->n", weights, np.maximum(power, 0.0)),
    ], axis=1)


def score(problem: Problem, prof: Profile, spline: Spline) -> Evaluation:
    """Objectives and utilisations from a profile; masked samples (zero-length intervals) are
    ignored, and a spline whose jerk is unbounded (see :attr:`Spline.smooth`) scores ``inf``."""
    valid = prof.samples.valid[..., None]
    w = prof.samples.weights
    lengths = np.where(valid[..., None, :], prof.lengths, 0.0)
    force = np.where(valid, prof.force, 0.0)
    power = force * lengths[..., 1, :]
    energies = energy_integrals(power, w)
    stroke = np.where(valid, prof.lengths[..., 0, :] - problem.mechanism.stroke_zero, 0.0)
    peaks = np.stack([
        np.abs(stroke).max(axis=(1, 2)),
        np.abs(lengths[..., 1, :]).max(axis=(1, 2)),
        np.abs(lengths[..., 2, :]).max(axis=(1, 2)),
        np.abs(lengths[..., 3, :]).max(axis=(1, 2)),
        np.abs(force).max(axis=(1, 2)),
    ], axis=1)
    peaks[~spline.smooth, 3] = np.inf
    peaks[~np.isfinite(peaks)] = np.inf
    utilisation = peaks / problem.limits
    F = np.stack([spline.duration, energies[:, ENERGIES.index(problem.energy)], peaks[:, 3]], axis=1)
    return Evaluation(F=F, utilisation=utilisation, energies=energies)
