"""Leg length range: each leg between its retracted and its extended hard stop.

Real actuators have two hard stops, not a symmetric stroke about the home pose. With
``leg_length = [l_min, l_max]`` (mm; the distance between the joint centres ``A_i`` and
``B_i``), the ratio is ``(l_i - l_mid) / ((l_max - l_min) / 2)`` with ``l_mid`` the middle of the
range: ``-1`` at the retracted stop, ``+1`` at the extended one (SPEC "Mechanism safety").
"""

from __future__ import annotations

from ..units import MM
from .base import Constraint

__all__ = ["LegLength"]


class LegLength(Constraint):
    key, kind, unit, label, time_exponent = "leg_length", "range", "mm", "leg length", 0

    def __init__(self, setting, mechanism):
        super().__init__(tuple(setting), mechanism)
        lo, hi = (float(v) * MM for v in setting)
        self.mid = 0.5 * (lo + hi)
        self.half = 0.5 * (hi - lo)

    def ratio(self, prof):
        return (prof.lengths[..., 0, :] - self.mid) / self.half

    def values(self, prof):
        return prof.lengths[..., 0, :] / MM

    def rate_bound(self, prof, ib):
        return ib.leg_rate(1) / self.half

    def curvature_bound(self, prof, ib):
        return ib.leg_rate(2) / self.half

    def limit_lines(self):
        return tuple(self.setting)

    def describe(self) -> str:
        lo, hi = self.setting
        return f"{lo:g} mm <= leg length <= {hi:g} mm"
