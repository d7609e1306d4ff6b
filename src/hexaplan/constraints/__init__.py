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


PER = ("leg", "pair", "pose")
"""What a constraint's components are (:attr:`Constraint.per`)."""


def _check_types(types: tuple[type[Constraint], ...]) -> None:
    """Refuse, naming the class, a constraint type that breaks the contract of
    :class:`Constraint` (an own constraint added to ``CONSTRAINT_TYPES``): its key empty or
    taken, its kind or ``per`` unknown, a method left to the base class."""
    from ..errors import UserError

    seen: dict[str, str] = {}
    for cls in types:
        where = f"constraint {getattr(cls, '__name__', cls)!s}"
        if not (isinstance(cls, type) and issubclass(cls, Constraint)):
            raise UserError(f"{where}: CONSTRAINT_TYPES holds classes derived from "
                            "hexaplan.constraints.Constraint")
        if not isinstance(cls.key, str) or not cls.key.isidentifier():
            raise UserError(f"{where}: its key {cls.key!r} must be a name such as 'platform_tilt' "
                            "(its [limits] key and its column util_<key>)")
        if cls.key in seen:
            raise UserError(f"{where}: its key {cls.key!r} is already the key of {seen[cls.key]}; "
                            "give it a key of its own")
        seen[cls.key] = cls.__name__
        if cls.kind not in LIMIT_KINDS:
            raise UserError(f"{where}: its kind {cls.kind!r} is not one of "
                            + ", ".join(LIMIT_KINDS))
        if cls.per not in PER:
            raise UserError(f"{where}: its per {cls.per!r} is not one of " + ", ".join(PER))
        missing = [m for m in ("ratio", "values", "rate_bound")
                   if getattr(cls, m) is getattr(Constraint, m)]
        if missing:
            raise UserError(f"{where}: it does not define " + ", ".join(missing)
                            + (" (the certification's proof)" if "rate_bound" in missing else ""))


def limit_specs() -> dict[str, tuple[str, str]]:
    """``{key: (kind, unit)}`` of every ``[limits]`` key, for the config loader."""
    _check_types(CONSTRAINT_TYPES)
    return {c.key: (c.kind, c.unit) for c in CONSTRAINT_TYPES}


def constraint_type(key: str) -> type[Constraint]:
    for c in CONSTRAINT_TYPES:
        if c.key == key:
            return c
    raise KeyError(key)


def build_constraints(config: Any, mechanism: Any) -> tuple[Constraint, ...]:
    """The active constraints of a resolved config, in :data:`CONSTRAINT_TYPES` order."""
    _check_types(CONSTRAINT_TYPES)
    built = tuple(c for c in (cls.from_config(config, mechanism) for cls in CONSTRAINT_TYPES)
                  if c is not None)
    for c in built:
        if type(c) not in _SHIPPED:
            _probe(c, mechanism)
    return built


_SHIPPED = frozenset(CONSTRAINT_TYPES)


def _probe(constraint: Constraint, mechanism: Any) -> None:
    """Refuse an own constraint whose ratio or values at the home pose are not one per sample
    and component (``(1, 1, k)``, ``k`` of its ``per``): a wrong shape would fail far from
    its cause, or be read as another leg's."""
    from ..errors import UserError
    from ..task import static_profile
    import numpy as np

    prof = static_profile(mechanism, np.asarray(mechanism.home, dtype=float)[None])
    want = (1, 1, constraint.n_components)
    for method in ("ratio", "values"):
        with np.errstate(all="ignore"):
            got = np.shape(getattr(constraint, method)(prof))
        if got != want:
            raise UserError(f"constraint {constraint.key!r}: {method} gave shape {got} for one "
                            f"pose; it must give (motions, samples, {want[2]}), one column per "
                            f"{constraint.per}")
