"""What a constraint is: a limit of the machine, checked at every instant of a motion.

A :class:`Constraint` turns a sampled motion (a :class:`~hexaplan.profile.Profile`) into a
*ratio* per sample and per component (a leg, a pair of legs, or the whole pose): the motion
satisfies the constraint at that instant when ``|ratio| <= 1``, and its *utilisation* is the
largest ``|ratio|`` over the motion. Everything that judges a motion goes through this one
interface, in the order of :func:`hexaplan.constraints.build_constraints`:

* the population scoring (the optimisers see ``G = utilisation - 1``);
* the refinement's smooth inequalities ``1 - (ratio / (1 - margin))^2 >= 0``;
* the certification, which also asks each constraint for a rigorous bound on the time
  derivative of its ratio between two samples (:meth:`Constraint.rate_bound`);
* the time-stretch repair (:attr:`Constraint.time_exponent`);
* the file headers (``util_<key>``), ``evaluate``'s summary, the figures and the report.

A constraint is built from the resolved config and the mechanism by :meth:`from_config`; it
returns ``None`` when its config key is absent (the limit is then not enforced).

Adding a constraint is one module: subclass :class:`Constraint`, fill in the class
attributes and the three methods, and name the class in ``CONSTRAINT_TYPES`` of
``hexaplan/constraints/__init__.py``; its config key is then accepted under ``[limits]`` and
validated by its :attr:`kind`. See the docs ("Adding a constraint") for a worked example.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

if TYPE_CHECKING:  # pragma: no cover
    from ..certify.bounds import IntervalBounds
    from ..profile import Profile

__all__ = ["Constraint", "LIMIT_KINDS", "pair_indices", "component_labels"]

LIMIT_KINDS = {
    "positive": "a positive number",
    "range": "a pair [min, max] with 0 < min < max",
    "angle": "an angle in (0, 180) degrees",
    "nonnegative": "a non-negative number",
    "above_one": "a number greater than 1",
}
"""How a constraint's config value is checked (see :mod:`hexaplan.config`)."""


def pair_indices(n: int = 6) -> tuple[np.ndarray, np.ndarray]:
    """The ``n (n - 1) / 2`` pairs ``(i, j)``, ``i < j``, in row order (1-2, 1-3, ..., 5-6)."""
    i, j = np.triu_indices(n, k=1)
    return i, j


def component_labels(per: str, n_legs: int = 6) -> list[str]:
    """Human labels of a constraint's components: ``leg 3``, ``legs 1-6`` or ``pose``."""
    if per == "leg":
        return [f"leg {i + 1}" for i in range(n_legs)]
    if per == "pair":
        i, j = pair_indices(n_legs)
        return [f"legs {a + 1}-{b + 1}" for a, b in zip(i, j)]
    return ["pose"]


class Constraint:
    """A limit of the machine (abstract base class); each subclass sets the class
    attributes below.

    Attributes
    ----------
    key : str
        Config key under ``[limits]``; also the constraint's name in files (``util_<key>``).
    kind : str
        How the config value is validated: one of :data:`LIMIT_KINDS`.
    unit : str
        Interface unit of the config value and of :meth:`values` (``"mm/s"``).
    label : str
        What is limited, for people (``"leg velocity"``).
    per : str
        ``"leg"`` (6 components), ``"pair"`` (15) or ``"pose"`` (1).
    time_exponent : int or None
        How the ratio changes when the motion is stretched in time by ``lambda``: divided by
        ``lambda ** time_exponent`` (0: geometric, unchanged); ``None`` when it is not a power
        of ``lambda`` (the force: gravity does not scale), so a stretch cannot repair it.
    """

    key: ClassVar[str] = ""
    coarse: ClassVar[bool] = False
    """True for a costly constraint of the pose alone: the search and the refinement evaluate
    it at the two ends and the middle of every knot interval only (it varies slowly along a
    motion); the certification evaluates it everywhere, with its rigorous bounds."""
    kind: ClassVar[str] = "positive"
    unit: ClassVar[str] = ""
    label: ClassVar[str] = ""
    per: ClassVar[str] = "leg"
    time_exponent: ClassVar[int | None] = 0

    def __init__(self, setting: Any, mechanism: Any):
        self.setting = setting
        """The config value, in interface units."""

    # -- construction ------------------------------------------------------------------------
    @classmethod
    def from_config(cls, config: Any, mechanism: Any) -> "Constraint | None":
        """The constraint of a resolved config, or None when its key is not set."""
        value = config.limits.get(cls.key)
        return None if value is None else cls(value, mechanism)

    # -- what every constraint computes ------------------------------------------------------
    def ratio(self, prof: "Profile") -> np.ndarray:
        """``(n, s, k)`` ratio at every sample and component; ``|ratio| <= 1`` is feasible.

        Non-finite values (a singular pose) are read as infinitely infeasible.
        """
        raise NotImplementedError

    def values(self, prof: "Profile") -> np.ndarray:
        """``(n, s, k)`` the limited quantity in interface units (for plots and files)."""
        raise NotImplementedError

    def rate_bound(self, prof: "Profile", ib: "IntervalBounds") -> np.ndarray:
        """``(s - 1, k)`` rigorous upper bound of ``|d ratio / dt|`` on each sub-interval
        between consecutive samples of a one-motion profile (the certification's proof)."""
        raise NotImplementedError

    def curvature_bound(self, prof: "Profile", ib: "IntervalBounds") -> np.ndarray | None:
        """``(s - 1, k)`` rigorous upper bound of ``|d^2 ratio / dt^2|`` on each sub-interval,
        or None. Where given, the certification also uses the linear-interpolation bound
        ``max(|r_j|, |r_{j+1}|) + h^2 / 8 * bound``, much tighter on a fine grid."""
        return None

    def time_floor(self, start: np.ndarray, goal: np.ndarray) -> float | None:
        """A rigorous lower bound (s) on the duration of every rest-to-rest motion from pose
        ``start`` to pose ``goal`` (SI, ``(6,)``) under this limit alone, or None (the
        default) when it gives none.

        ``hexaplan check`` reports the largest of the task's floors as its lower bound on
        time, the task is refused when the longest allowed duration is below one, and the
        hypervolume box and the refinement's durations start there. A limit on a rate (one
        with a ``time_exponent`` other than 0) that gives no floor is listed by ``check`` as
        judged only along a planned motion. The leg velocity, acceleration and jerk limits
        give none of their own: :func:`hexaplan.task.analyse_task` computes their joint
        floor (ruckig, each leg's travel)."""
        return None

    def limit_lines(self) -> tuple[float, ...]:
        """Values (interface units) where :meth:`values` meets the limit, for plots."""
        return (self.setting, -self.setting)

    # -- derived -----------------------------------------------------------------------------
    @property
    def n_components(self) -> int:
        return len(self.component_labels())

    def component_labels(self) -> list[str]:
        return component_labels(self.per)

    def describe(self) -> str:
        """The limit in words, interface units (``"leg velocity <= 15 mm/s"``)."""
        return f"{self.label} <= {self.setting:g} {self.unit}".rstrip()

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.setting!r})"
