"""Leg clearance: no two legs come closer than a required clearance.

Each leg is the segment ``A_i B_i`` between its joint centres, a cylinder of diameter
``[mechanism] leg_diameter``. The clearance of legs ``i`` and ``j`` is the shortest distance
between their segments minus the diameter (SPEC "Mechanism safety"), for all 15 pairs,
computed exactly by the closest points of two segments (Ericson, *Real-Time Collision
Detection*, 2005, section 5.1.9, with the parallel and degenerate cases).

The ratio is ``(diameter + clearance) / distance``: 1 exactly at the required clearance, above
1 closer, infinite when the axes touch. A segment moves no faster than its platform end
``B_i``, so the distance of two segments changes at most at ``|B_i'| + |B_j'|`` (the Hausdorff
distance between a segment's positions is at most its endpoints' displacement).
"""

from __future__ import annotations

import numpy as np

from ..units import MM
from .base import Constraint, pair_indices

__all__ = ["LegClearance", "segment_distance", "point_segment_distance", "pair_distances"]


def _dot(a, b):
    return (a * b).sum(-1)


def point_segment_distance(x, p, q) -> np.ndarray:
    """Distance from points ``x`` to the segments ``p q`` (arrays ``(..., 3)``)."""
    d = q - p
    dd = np.maximum(_dot(d, d), 1e-300)
    s = np.clip(_dot(x - p, d) / dd, 0.0, 1.0)
    gap = x - (p + d * s[..., None])
    return np.sqrt(_dot(gap, gap))


def segment_distance(p1, q1, p2, q2) -> np.ndarray:
    """Shortest distance between the segments ``p1 q1`` and ``p2 q2`` (arrays ``(..., 3)``).

    The closest points are either interior to both segments (then the general solution below
    gives them) or at an end of one of them (then an end-to-segment distance does); the
    result is the smallest of these candidates, each a distance between two real points of
    the segments, so nearly parallel segments (where the general solution is ill-conditioned)
    are measured as exactly as parallel ones, in either order."""
    d1, d2, r = q1 - p1, q2 - p2, p1 - p2
    tiny = 1e-300
    a, e = _dot(d1, d1), _dot(d2, d2)
    b, c, f = _dot(d1, d2), _dot(d1, r), _dot(d2, r)
    denom = a * e - b * b
    # closest point on the infinite line 1 to line 2, clamped to the segment (s = 0 for
    # parallel lines: any s gives the same distance once t is clamped and s recomputed)
    general = denom > 1e-14 * np.maximum(a * e, tiny)
    s = np.where(general, np.clip((b * f - c * e) / np.where(general, denom, 1.0), 0.0, 1.0), 0.0)
    e_safe = np.maximum(e, tiny)
    a_safe = np.maximum(a, tiny)
    t = (b * s + f) / e_safe
    below, above = t < 0.0, t > 1.0
    s = np.where(below, np.clip(-c / a_safe, 0.0, 1.0), np.where(above, np.clip((b - c) / a_safe, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    gap = (p1 + d1 * s[..., None]) - (p2 + d2 * t[..., None])
    best = np.sqrt(_dot(gap, gap))
    for point, a, b in ((p1, p2, q2), (q1, p2, q2), (p2, p1, q1), (q2, p1, q1)):
        best = np.minimum(best, point_segment_distance(point, a, b))
    return best


def pair_distances(prof, mechanism) -> np.ndarray:
    """``(n, s, 15)`` shortest distance (m) between the axes of every pair of legs."""
    def compute():
        from .. import profile

        i, j = pair_indices(len(mechanism.base))
        a = np.asarray(mechanism.base)
        b = a + prof.legs                   # platform joints B_i in {S}, (n, s, 6, 3)
        if profile.compiled(prof):
            from .. import kernels

            return kernels.segment_distances(a, b, i, j).reshape(b.shape[:-2] + (len(i),))
        return segment_distance(a[i], b[..., i, :], a[j], b[..., j, :])
    return prof.cached("pair_distances", compute)


class LegClearance(Constraint):
    key, kind, unit, label, per, time_exponent = ("leg_clearance", "nonnegative", "mm",
                                                 "leg clearance", "pair", 0)
    coarse = True

    def __init__(self, setting, mechanism):
        super().__init__(setting, mechanism)
        self.mechanism = mechanism
        self.required = float(mechanism.leg_diameter) + float(setting) * MM

    def ratio(self, prof):
        d = pair_distances(prof, self.mechanism)
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(d > 0, self.required / np.where(d > 0, d, 1.0), np.inf)

    def values(self, prof):
        return (pair_distances(prof, self.mechanism) - self.mechanism.leg_diameter) / MM

    def rate_bound(self, prof, ib):
        i, j = pair_indices(len(self.mechanism.base))
        speed = ib.joint_speed[:, i] + ib.joint_speed[:, j]           # (s-1, 15)
        d = pair_distances(prof, self.mechanism)[0]                   # (s, 15)
        low = np.minimum(d[:-1], d[1:]) - 0.5 * ib.h[:, None] * speed
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(low > 0, self.required * speed / np.where(low > 0, low, 1.0) ** 2, np.inf)

    def limit_lines(self):
        return (self.setting,)

    def describe(self) -> str:
        return f"clearance between legs >= {self.setting:g} mm (leg diameter " \
               f"{self.mechanism.leg_diameter / MM:g} mm)"
