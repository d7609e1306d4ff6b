"""Unit conversion between the interface (mm, degrees) and the inside (SI: m, rad).

Files, the command line and plots speak mm, degrees, s, N and J; every computation inside
hexaplan is SI. This module is the only place that converts between the two.
"""

import numpy as np

__all__ = ["MM", "DEG", "pose_to_si", "pose_from_si", "POSE_SCALE"]

MM = 1e-3
"""Metres per millimetre."""
DEG = np.pi / 180.0
"""Radians per degree."""
POSE_SCALE = np.array([MM, MM, MM, DEG, DEG, DEG])
"""Per-coordinate factor from an interface pose (mm, deg) to SI (m, rad)."""


def pose_to_si(pose_mm_deg):
    """Convert poses ``(..., 6)`` from (mm, deg) to (m, rad)."""
    return _poses(pose_mm_deg) * POSE_SCALE


def pose_from_si(pose_si):
    """Convert poses ``(..., 6)`` from (m, rad) to (mm, deg)."""
    return _poses(pose_si) / POSE_SCALE


def _poses(values) -> np.ndarray:
    out = np.asarray(values, dtype=float)
    if out.ndim == 0 or out.shape[-1] != 6:
        raise ValueError(f"a pose has 6 values (x, y, z and three angles), got shape {out.shape}")
    return out
