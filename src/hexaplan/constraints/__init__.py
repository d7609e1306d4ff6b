"""The vocabulary of limits: every constraint that judges a motion, as data.

``CONSTRAINT_TYPES`` lists every constraint hexaplan knows, in the order their utilisations
appear in files, tables and figures: the five actuator limits of the paper's Table II, then
the mechanism-safety limits of SPEC. :func:`build_constraints` makes the active ones of a
config (a constraint whose ``[limits]`` key is absent is not enforced; the five actuator limits
are required keys).
"""

from __future__ import annotations

from typing import Any

from .actuator import Acceleration, Force, Jerk, Stroke, Velocity
from .base import LIMIT_KINDS, Constraint, component_labels, pair_indices
from .clearance import LegClearance
from .conditioning import Conditioning
from .joint_angles import BaseJointAngle, PlatformJointAngle
from .leg_length import LegLength

__all__ = ["Constraint", "CONSTRAINT_TYPES", "REQUIRED", "build_constraints", "limit_specs",
           "constraint_type", "LIMIT_KINDS", "component_labels", "pair_indices"]

CONSTRAINT_TYPES: tuple[type[Constraint], ...] = (
    Stroke, Velocity, Acceleration, Jerk, Force,
    LegLength, BaseJointAngle, PlatformJointAngle, LegClearance, Conditioning,
)
REQUIRED = ("stroke", "velocity", "acceleration", "jerk", "force")
"""``[limits]`` keys every config must give (the paper's Table II)."""


def limit_specs() -> dict[str, tuple[str, str]]:
    """``{key: (kind, unit)}`` of every ``[limits]`` key, for the config loader."""
    return {c.key: (c.kind, c.unit) for c in CONSTRAINT_TYPES}


def constraint_type(key: str) -> type[Constraint]:
    for c in CONSTRAINT_TYPES:
        if c.key == key:
            return c
    raise KeyError(key)


def build_constraints(config: Any, mechanism: Any) -> tuple[Constraint, ...]:
    """The active constraints of a resolved config, in :data:`CONSTRAINT_TYPES` order."""
    built = (cls.from_config(config, mechanism) for cls in CONSTRAINT_TYPES)
    return tuple(c for c in built if c is not None)
