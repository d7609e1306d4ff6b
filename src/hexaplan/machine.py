"""The interface between a mechanism and the planning problem.

The problem never reaches into a mechanism's internals: it asks a :class:`MechanismModel` for the
actuator motion along sampled pose derivatives and for the actuator forces of that motion
(:class:`MechanismModel`).
:class:`Hexapod` is the machine of a 6-6 parallel manipulator (Stewart-Gough, 6-UPU, 6-UPS),
built on :mod:`hexaplan.kinematics` and :mod:`hexaplan.dynamics`; another mechanism type is
another class with the same three members (and, optionally, a ``sample`` method that
computes a whole sampled motion at once, faster).

Arrays are in the batch-last layout of the hot path (components first, ``M`` samples last):
poses ``(6, K+1, M)``, leg lengths ``(K+1, n_actuators, M)``, forces ``(n_actuators, M)``; SI.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .dynamics import actuator_forces
from .kinematics import Motion, motion
from .mechanism import Mechanism

__all__ = ["MechanismModel", "Hexapod"]


@runtime_checkable
class MechanismModel(Protocol):
    """What the planning problem needs of a mechanism."""

    name: str
    home_lengths: np.ndarray
    """(n_actuators,) actuator lengths at the home pose (m): the stroke is measured from them."""

    def actuator_motion(self, pose: np.ndarray) -> Motion:
        """Actuator lengths and their time derivatives from pose derivatives ``(6, K+1, M)``."""
        ...

    def actuator_forces(self, m: Motion) -> np.ndarray:
        """Actuator forces ``(n_actuators, M)`` (N, positive extending) along a motion with at
        least two pose derivatives; ``inf`` where the mechanism is singular."""
        ...


@dataclass(frozen=True, eq=False)
class Hexapod:
    """A 6-6 parallel manipulator as a :class:`MechanismModel` (virtual-work dynamics)."""

    mechanism: Mechanism

    @property
    def name(self) -> str:
        return self.mechanism.name

    @property
    def home_lengths(self) -> np.ndarray:
        return self.mechanism.stroke_zero

    def actuator_motion(self, pose: np.ndarray) -> Motion:
        return motion(self.mechanism, pose)

    def actuator_forces(self, m: Motion) -> np.ndarray:
        return actuator_forces(self.mechanism, m)

    def sample(self, spline, t: np.ndarray, span: np.ndarray):
        """The whole sampled motion at once (compiled, :mod:`hexaplan.kernels`): pose, leg
        lengths, forces, leg vectors and rotations in the batch-first layout of
        :class:`hexaplan.profile.Profile`; None when the compiled path is switched off."""
        from . import kernels

        if not kernels.enabled():
            return None
        return kernels.sample_profile_arrays(self.mechanism, spline, t, span)
