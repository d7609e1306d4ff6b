"""The actuator limits of the paper's Table II: stroke, velocity, acceleration, jerk, force.

Each is per leg and symmetric: ``|q_i(t)| <= limit``, with ``q`` the stroke ``l_i - l_i(home)``,
the leg rates ``l_i'``, ``l_i''``, ``l_i'''`` (exact derivatives of the leg length) or the
actuator force ``tau_i``. Their ratios are ``q_i / limit``.
"""

from __future__ import annotations

import numpy as np

from ..units import MM
from .base import Constraint

__all__ = ["Stroke", "Velocity", "Acceleration", "Jerk", "Force"]


class _LegRate(Constraint):
    """``|d^order l_i / dt^order| <= limit`` (order 0: the stroke from the home pose)."""

    order = 0

    def __init__(self, setting, mechanism):
        super().__init__(setting, mechanism)
        self.limit = float(setting) * MM
        self.zero = np.asarray(mechanism.stroke_zero) if self.order == 0 else 0.0

    def _si(self, prof):
        return prof.lengths[..., self.order, :] - self.zero

    def ratio(self, prof):
        return self._si(prof) / self.limit

    def values(self, prof):
        return self._si(prof) / MM

    def rate_bound(self, prof, ib):
        # d/dt of the order-k leg rate is the order-(k+1) one
        return ib.leg_rate(self.order + 1) / self.limit

    def curvature_bound(self, prof, ib):
        return ib.leg_rate(self.order + 2) / self.limit


class Stroke(_LegRate):
    key, unit, label, order, time_exponent = "stroke", "mm", "leg stroke", 0, 0

    def describe(self) -> str:
        return f"|leg stroke from home| <= {self.setting:g} mm"


class Velocity(_LegRate):
    key, unit, label, order, time_exponent = "velocity", "mm/s", "leg velocity", 1, 1


class Acceleration(_LegRate):
    key, unit, label, order, time_exponent = "acceleration", "mm/s^2", "leg acceleration", 2, 2


class Jerk(_LegRate):
    key, unit, label, order, time_exponent = "jerk", "mm/s^3", "leg jerk", 3, 3


class Force(Constraint):
    """``|tau_i| <= limit``: the axial actuator force of the virtual-work dynamics."""

    key, unit, label, time_exponent = "force", "N", "actuator force", None

    def __init__(self, setting, mechanism):
        super().__init__(setting, mechanism)
        self.limit = float(setting)

    def ratio(self, prof):
        return prof.force / self.limit

    def values(self, prof):
        return prof.force

    def rate_bound(self, prof, ib):
        return ib.force_rate() / self.limit

    def curvature_bound(self, prof, ib):
        return ib.force_curvature() / self.limit
