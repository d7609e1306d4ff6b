"""TOML configuration -> frozen dataclasses, every value checked and every error named.

The config speaks the interface units (mm, degrees, s, kg, N; inertias in kg m^2). A bad value
raises :class:`~hexaplan.errors.UserError` with the file, the key's dotted path, what was
expected and what was found, for example::

    pap.toml: limits.velocity must be a positive number, got -15

An unknown key is an error that names the closest valid key. Numbers must be finite and of a
physical size (magnitudes at most 1e12, positive values at least 1e-9), so that a typo such as
``jerk = 1e308`` is refused here rather than breaking a computation later.

The ``[limits]`` keys are those of the constraints (:mod:`hexaplan.constraints`): the five
actuator limits are required, the mechanism-safety limits optional. Shipped configs
(``data/*.toml``: the paper's machine and example machines) are known by name:
:func:`shipped_configs`, :func:`load_config` accepts a name or a path.
"""

from __future__ import annotations

import difflib
import json
import math
import os
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from .errors import UserError, option
from .text import expected_number, printable, shortened

__all__ = [
    "Config",
    "MechanismConfig",
    "BodyConfig",
    "SegmentConfig",
    "Limits",
    "Task",
    "TrajectorySettings",
    "Objectives",
    "OptimizerSettings",
    "Reference",
    "Stage",
    "Machine",
    "Body",
    "Segment",
    "stage_configs",
    "default_config_text",
    "shipped_configs",
    "shipped_config_text",
    "config_dict",
    "config_to_toml",
    "config_digest",
    "load_config",
    "parse_config",
    "EULER_SEQUENCES",
    "ENERGY_DEFINITIONS",
]

ENERGY_DEFINITIONS = ("absolute", "net", "regenerative")

_AXES = "xyz"
EULER_SEQUENCES = tuple(
    a + b + c for a in _AXES for b in _AXES for c in _AXES if a != b and b != c
) + tuple((a + b + c).upper() for a in _AXES for b in _AXES for c in _AXES if a != b and b != c)
"""Accepted Euler conventions, as scipy names them: lower case fixed axes, upper case moving."""


# ---------------------------------------------------------------------------------------------
# Records (interface units)


@dataclass(frozen=True)
class BodyConfig:
    """A rigid body given in the platform frame {M}: mass (kg), COM (mm), principal inertia."""

    mass: float
    center_of_mass: tuple[float, float, float]
    inertia: tuple[float, float, float]


@dataclass(frozen=True)
class SegmentConfig:
    """One leg segment: mass (kg), COM distance along the leg from its joint (mm), inertia."""

    mass: float
    center_of_mass: float
    inertia: float


@dataclass(frozen=True)
class MechanismConfig:
    """A 6-6 parallel manipulator, in interface units: joint centres ``base_joints`` (``A_i``
    in {S}) and ``platform_joints`` (``B_i`` in {M}) in mm, masses in kg, centres of mass in mm,
    inertias in kg m^2, gravity in m/s^2, forces in N and moments in N m. Build one in Python
    (``hexaplan.Machine(...)``) or from the ``[mechanism]`` section of a TOML file; both are
    checked the same way by :func:`make_config`."""

    name: str
    base_joints: tuple[tuple[float, float, float], ...]
    platform_joints: tuple[tuple[float, float, float], ...]
    platform: BodyConfig
    lower_segment: SegmentConfig
    upper_segment: SegmentConfig
    euler: str = "xyz"
    gravity: tuple[float, float, float] = (0.0, -9.81, 0.0)
    payload: BodyConfig | None = None
    external_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    external_moment: tuple[float, float, float] = (0.0, 0.0, 0.0)
    leg_diameter: float = 0.0
    """Diameter of a leg (mm), for the leg-clearance constraint."""
    base_joint_axes: tuple[tuple[float, float, float], ...] | None = None
    """Neutral axes of the base joints (unit vectors in {S}); default: the legs at home."""
    platform_joint_axes: tuple[tuple[float, float, float], ...] | None = None
    """Neutral axes of the platform joints (unit vectors in {M}); default: the legs at home."""
    characteristic_length: float | None = None
    """Length (mm) that scales the Jacobian's angular part; default: the RMS distance of the
    platform joints from their centroid."""


Machine = MechanismConfig
"""A machine described in Python (interface units): ``hexaplan.Machine(name=..., base_joints=...,
platform_joints=..., platform=hexaplan.Body(...), lower_segment=hexaplan.Segment(...),
upper_segment=hexaplan.Segment(...))``."""
Body = BodyConfig
Segment = SegmentConfig


@dataclass(frozen=True)
class Limits:
    """Actuator limits (mm, mm/s, mm/s^2, mm/s^3, N), paper Table II, and the optional
    mechanism-safety limits of the constraints (``optional``: ``(key, value)`` pairs in the
    constraints' order; :meth:`get` reads any key)."""

    stroke: float
    velocity: float
    acceleration: float
    jerk: float
    force: float
    optional: tuple[tuple[str, Any], ...] = ()

    def get(self, key: str, default: Any = None) -> Any:
        """The value of ``[limits] key`` in interface units, or ``default`` when not set."""
        if key in _ACTUATOR_LIMITS:
            return getattr(self, key)
        return dict(self.optional).get(key, default)

    def __getitem__(self, key: str) -> Any:
        """``limits["velocity"]``: the value of a set limit (KeyError naming the set ones)."""
        value = self.get(key)
        if value is None:
            raise KeyError(f"{key!r} is not a set limit; set: "
                           + ", ".join(k for k, _ in self.items()))
        return value

    def __contains__(self, key: object) -> bool:
        return isinstance(key, str) and self.get(key) is not None

    def items(self) -> list[tuple[str, Any]]:
        """Every set limit, required ones first."""
        return [(k, getattr(self, k)) for k in _ACTUATOR_LIMITS] + list(self.optional)

    def keys(self) -> list[str]:
        """The set limits' keys, in :meth:`items` order (``dict(limits)`` works)."""
        return [k for k, _ in self.items()]

    def values(self) -> list[Any]:
        return [v for _, v in self.items()]

    def __iter__(self):
        """The set limits' keys, as a mapping's (``list(limits)``)."""
        return iter(self.keys())

    def __len__(self) -> int:
        return len(self.items())

    def replaced(self, **changes: Any) -> "Limits":
        """A copy with some limits set (None: removed); values must already be valid."""
        values = dict(self.items()) | changes
        return _make_limits({k: v for k, v in values.items() if v is not None})


_ACTUATOR_LIMITS = ("stroke", "velocity", "acceleration", "jerk", "force")


def _make_limits(values: dict[str, Any]) -> "Limits":
    from .constraints import limit_specs

    order = list(limit_specs())
    for key in values:
        if key not in order:        # a misspelt limit must not vanish: it guards the machine
            raise _unknown("hexaplan.limits", f"limits.{key}")
    optional = tuple((k, values[k]) for k in order if k in values and k not in _ACTUATOR_LIMITS)
    return Limits(**{k: values[k] for k in _ACTUATOR_LIMITS}, optional=optional)


@dataclass(frozen=True)
class Stage:
    """One rest-to-rest motion of a sequence: to ``pose``, then at rest for ``dwell`` seconds;
    ``limits`` overrides some ``[limits]`` for this stage (for example a slower insertion),
    ``time_bounds`` the trajectory's time bounds."""

    pose: tuple[float, ...]
    name: str = ""
    dwell: float = 0.0
    limits: tuple[tuple[str, Any], ...] = ()
    time_bounds: tuple[float, float] | None = None


@dataclass(frozen=True)
class Task:
    """Start, goal and home poses (x, y, z in mm; alpha, beta, gamma in degrees; the home, from
    which the stroke is measured, defaults to the start), and the optional stages of a
    sequence (way-poses; the goal is the last stage's pose)."""

    start: tuple[float, ...]
    goal: tuple[float, ...]
    home: tuple[float, ...] | None = None
    stages: tuple[Stage, ...] = ()


@dataclass(frozen=True)
class TrajectorySettings:
    degree: int = 5
    free_control_points: int = 5
    time_bounds: tuple[float, float] = (0.1, 60.0)
    control_margin: float = 0.0
    samples_per_interval: int = 9
    min_knot_spacing: float = 1e-3
    """Smallest knot interval, as a fraction of the duration (the decoding rule)."""


@dataclass(frozen=True)
class Reference:
    """Reference solutions to compare a front with (the paper's Table III on the default):
    ``points`` rows of (time s, energy J, max leg jerk mm/s^3)."""

    label: str = "reference"
    points: tuple[tuple[float, float, float], ...] = ()
    made_for: tuple[str, ...] = ()
    """``"section:digest"`` entries (:func:`made_for`): the points are compared only with a
    config whose those sections have the same digests (none: always compared)."""


@dataclass(frozen=True)
class Objectives:
    energy: str = "absolute"
    extra: tuple[str, ...] = ()
    """Objectives minimised besides time, energy and jerk, by name
    (:data:`hexaplan.objectives.EXTRA_OBJECTIVES`)."""


@dataclass(frozen=True)
class OptimizerSettings:
    algorithm: str = "aia"
    population: int = 180
    generations: int = 500
    crossover: float = 0.8
    mutation: float = 0.2
    similarity_threshold: float = 0.6
    screening_threshold: float = 0.1
    seed: int = 1
    bits: int = 16
    refine: bool = True
    refine_iterations: int = 60
    checkpoint_every: int = 25


@dataclass(frozen=True)
class Config:
    """The whole resolved configuration; ``source`` names where it came from."""

    mechanism: MechanismConfig
    limits: Limits
    task: Task
    trajectory: TrajectorySettings
    objectives: Objectives
    optimizer: OptimizerSettings
    reference: Reference | None = None
    source: str = field(default="pap.toml", compare=False)
    text: str = field(default="", compare=False, repr=False)

    @property
    def is_sequence(self) -> bool:
        """True when the task is a sequence of stages."""
        return bool(self.task.stages)

    def with_optimizer(self, **changes: Any) -> "Config":
        """A copy with some optimiser settings replaced (values already validated)."""
        return replace(self, optimizer=replace(self.optimizer, **changes))


# ---------------------------------------------------------------------------------------------
# Value checks: each takes (value, path, source) and returns the clean value or raises.

MAX_MAGNITUDE = 1e12
"""Largest magnitude of any number in a config (interface units: 1e12 mm is 1e6 km)."""
MIN_POSITIVE = 1e-9
"""Smallest positive value of a quantity that must be positive."""


def _fail(source: str, path: str, expected: str, value: Any) -> UserError:
    return UserError(f"{source}: {path} must be {expected}, got {_show(value)}")


def _show(value: Any) -> str:
    if isinstance(value, dict):          # a [section.key] header or an inline table
        return "a table"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int) and abs(value) > 10**18:
        return f"an integer of {len(str(abs(value)))} digits"
    text = repr(value) if isinstance(value, str) else str(value)
    return shortened(printable(text))


def _is_number(value: Any) -> bool:
    return _is_real(value) and abs(value) < 1e300


def _is_real(value: Any) -> bool:
    """A finite int or float, of any size (a huge int too), not a bool."""
    return (isinstance(value, int) and not isinstance(value, bool)) or (
        isinstance(value, float) and math.isfinite(value))


def _number(value, path, source, *, positive=False, nonnegative=False, lo=None, hi=None):
    expected = expected_number("positive" if positive else "nonnegative" if nonnegative
                               else "finite", value if isinstance(value, float) else None)
    if not _is_number(value):
        if _is_real(value):                                # a number, only far too large
            raise _fail(source, path, f"{expected} of at most {MAX_MAGNITUDE:g} in magnitude",
                        value)
        raise _fail(source, path, expected, value)
    value = float(value)
    if (positive and value <= 0) or (nonnegative and value < 0):
        raise _fail(source, path, expected, _tidy(value))
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        bound = (f"a number in [{lo:g}, {hi:g}]" if lo is not None and hi is not None else
                 f"{expected} of at most {hi:g}" if hi is not None else f"a number >= {lo:g}")
        raise _fail(source, path, bound, _tidy(value))
    if abs(value) > MAX_MAGNITUDE:
        raise _fail(source, path, f"{expected} of at most {MAX_MAGNITUDE:g} in magnitude", value)
    if positive and value < MIN_POSITIVE:
        raise _fail(source, path, f"{expected} of at least {MIN_POSITIVE:g}", value)
    return value


def _tidy(value: float) -> float | int:
    return int(value) if float(value).is_integer() and abs(value) < 1e18 else value


def _integer(value, path, source, *, lo=1, hi=None):
    expected = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
    if (isinstance(value, bool) or not isinstance(value, int) or value < lo
            or (hi is not None and value > hi)):
        raise _fail(source, path, expected, value)
    if value >= 2**63:
        raise _fail(source, path, "an integer below 2^63", value)
    return int(value)


def _vector(value, path, source, n, *, positive=False):
    expected = f"a list of {n} {'positive' if positive else 'finite'} numbers"
    if not isinstance(value, list) or len(value) != n or not all(_is_real(v) for v in value):
        raise _fail(source, path, expected, value)
    if not all(abs(v) <= MAX_MAGNITUDE for v in value):
        # 1e300 is finite: say the rule it breaks
        raise _fail(source, path, f"{expected} of at most {MAX_MAGNITUDE:g} in magnitude", value)
    if positive and any(v <= 0 for v in value):
        raise _fail(source, path, expected, value)
    return tuple(float(v) for v in value)


def _inertia3(value, path, source):
    expected = "a list of 3 non-negative numbers (kg m^2)"
    if not isinstance(value, list) or len(value) != 3 or not all(
            _is_real(v) and 0 <= v for v in value):
        raise _fail(source, path, expected, value)
    if not all(v <= MAX_MAGNITUDE for v in value):
        raise _fail(source, path, f"{expected} of at most {MAX_MAGNITUDE:g}", value)
    return tuple(float(v) for v in value)


def _points(value, path, source, n, what="points"):
    """``n`` vectors ``[x, y, z]``, one per joint: an entry's refusal names its index in the
    list (from 0, as TOML's arrays count) and the joint (leg) it is, counted from 1."""
    if not isinstance(value, list) or len(value) != n:
        raise _fail(source, path, f"a list of {n} {what} [x, y, z], one per joint", value)
    return tuple(_vector(p, f"{path}[{i}] (joint {i + 1})", source, 3)
                 for i, p in enumerate(value))


def _axes(value, path, source):
    """Six direction vectors of any non-zero length (a zero vector is refused; the mechanism
    normalises them)."""
    points = _points(value, path, source, 6, "directions")
    for i, p in enumerate(points):
        if math.sqrt(sum(c * c for c in p)) < 1e-9:
            raise _fail(source, f"{path}[{i}] (joint {i + 1})",
                        "a non-zero direction (of any length: it is normalised)", list(p))
    return points


def _choice(value, path, source, options):
    if value not in options:
        raise _fail(source, path, "one of " + ", ".join(repr(o) for o in options), value)
    return value


def _algorithm_names() -> tuple[str, ...]:
    from .optimize.algorithms import algorithm_names

    return algorithm_names()


def _extra_objectives(value, path, source) -> tuple[str, ...]:
    from .objectives import EXTRA_OBJECTIVES

    one = "one of " + ", ".join(repr(o) for o in EXTRA_OBJECTIVES)
    if not isinstance(value, list):
        raise _fail(source, path, f"a list of names, each {one}", value)
    for i, name in enumerate(value):
        if name not in EXTRA_OBJECTIVES:
            raise _fail(source, f"{path}[{i}]", one, name)
        if name in value[:i]:
            raise UserError(f"{source}: {path}[{i}]: objective {name} appears twice")
    return tuple(value)


def _string(value, path, source):
    if not isinstance(value, str):
        raise _fail(source, path, "a string", value)
    return value


def _boolean(value, path, source):
    if not isinstance(value, bool):
        raise _fail(source, path, "true or false", value)
    return value


def _probability(value, path, source):
    return _number(value, path, source, lo=0.0, hi=1.0)


MAX_DURATION = 1e4
"""The longest motion (s) a config may let the search consider: its evaluation at 1 kHz (the
report's, ``evaluate``'s) or its export at 1 kHz is then at :data:`hexaplan.certify.MAX_SAMPLES`
(10 million samples; a run folder's trajectory table of it has 200,000 rows,
:data:`hexaplan.output.MAX_TRAJECTORY_ROWS`)."""


def _time_bounds(value, path, source):
    lo, hi = _vector(value, path, source, 2)
    if not 0 < lo < hi:
        raise _fail(source, path, "[lo, hi] with 0 < lo < hi (s)", value)
    if lo < 1e-6 or hi > MAX_DURATION:
        raise _fail(source, path, f"[lo, hi] within [1e-06, {MAX_DURATION:g}] s (a run's "
                    "report evaluates its extremes at 1 kHz, and 1e7 samples is the most an "
                    "evaluation or an export may have)", value)
    return (lo, hi)


def _samples(value, path, source):
    n = _integer(value, path, source, lo=3, hi=1001)
    if n % 2 == 0:
        raise _fail(source, path, "an odd integer >= 3 (Simpson's rule)", value)
    return n


def _range(value, path, source):
    lo, hi = _vector(value, path, source, 2)
    if not 0 < lo < hi:
        raise _fail(source, path, "a pair [min, max] with 0 < min < max", value)
    return (lo, hi)


def _angle(value, path, source):
    v = _number(value, path, source, positive=True)
    if v >= 180.0:
        raise _fail(source, path, "an angle in (0, 180) degrees", _tidy(v))
    return v


def _above_one(value, path, source):
    v = _number(value, path, source, positive=True)
    if v <= 1.0:
        raise _fail(source, path, "a number greater than 1", _tidy(v))
    return v


def _stages(value, path, source):
    """``[[task.stages]]``: a list of tables with ``pose`` and optional ``name``, ``dwell``,
    ``limits`` (a table of [limits] overrides) and ``time_bounds``."""
    if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
        raise _fail(source, path, "a list of [[task.stages]] tables", value)
    if len(value) > 50:
        raise _fail(source, path, "at most 50 stages", len(value))
    limits_schema = _schema()["limits"]
    out = []
    for k, raw in enumerate(value):
        try:
            out.append(_stage(raw, k, f"{path}[{k}]", source, limits_schema))
        except UserError as exc:
            # the path counts from 0, as TOML arrays do; check, plan and the guide count the
            # stages from 1
            raise UserError(f"{exc} ({path}[{k}] is stage {k + 1})") from None
    return tuple(out)


def _stage(raw: dict, k: int, where: str, source: str, limits_schema: dict) -> "Stage":
    """One ``[[task.stages]]`` table (the ``k``-th, from 0) at ``where``."""
    for key in raw:
        if key not in ("pose", "name", "dwell", "limits", "time_bounds"):
            close = difflib.get_close_matches(key, ["pose", "name", "dwell", "limits",
                                                    "time_bounds"], n=1)
            hint = f" (did you mean {where}.{close[0]}?)" if close else ""
            raise UserError(f"{source}: unknown key {where}.{printable(key)}{hint}")
    if "pose" not in raw:
        raise UserError(f"{source}: missing key {where}.pose")
    limits = raw.get("limits", {})
    if not isinstance(limits, dict):
        raise _fail(source, f"{where}.limits", "a table of [limits] values", limits)
    clean = []
    for key, v in limits.items():
        if key not in limits_schema:
            close = difflib.get_close_matches(key, list(limits_schema), n=1, cutoff=0.6)
            hint = f" (did you mean {where}.limits.{close[0]}?)" if close else ""
            raise UserError(f"{source}: unknown key {where}.limits.{printable(key)}{hint}")
        clean.append((key, limits_schema[key][0](v, f"{where}.limits.{key}", source)))
    return Stage(
        pose=_pose(raw["pose"], f"{where}.pose", source),
        # an empty name is no name: "stage N" (a trial's name = "" printed "stage 1 ()")
        name=_stage_name(_string(raw.get("name", ""), f"{where}.name", source), k),
        dwell=_number(raw.get("dwell", 0.0), f"{where}.dwell", source, nonnegative=True,
                      hi=1e6),
        limits=tuple(clean),
        time_bounds=(_time_bounds(raw["time_bounds"], f"{where}.time_bounds", source)
                     if "time_bounds" in raw else None))


def _stage_name(name: str, k: int) -> str:
    """A stage's name, or ``"stage N"`` when it has none (an empty or blank one too)."""
    return name if name.strip() else f"stage {k + 1}"


def _reference_points(value, path, source):
    expected = "a list of [time_s, energy_J, max_jerk_mm_s3] rows of positive numbers"
    if not isinstance(value, list) or not value:
        raise _fail(source, path, expected, value)
    rows = []
    for i, row in enumerate(value):
        rows.append(_vector(row, f"{path}[{i}]", source, 3, positive=True))
    return tuple(rows)


MADE_FOR_SECTIONS = ("mechanism", "limits", "task", "objectives")
"""The sections reference solutions depend on: the machine, its limits, the task and the
energy's definition (not the trajectory's parameters or the optimiser, which any front of the
same problem may differ in)."""


def _made_for(value, path, source):
    import re

    one = (f"\"section:digest\", a section of {', '.join(MADE_FOR_SECTIONS)} and 12 hex digits "
           "(as the shipped configs have them)")
    if not isinstance(value, list):
        raise _fail(source, path, f"a list of strings {one}", value)
    seen = set()
    for i, entry in enumerate(value):
        match = re.fullmatch(r"([a-z]+):([0-9a-f]{12})", entry) if isinstance(entry, str) else None
        if match is None or match.group(1) not in MADE_FOR_SECTIONS:
            raise _fail(source, f"{path}[{i}]", one, entry)
        if match.group(1) in seen:
            raise UserError(f"{source}: {path}[{i}]: section {match.group(1)} appears twice")
        seen.add(match.group(1))
    return tuple(value)


def section_digests(config: "Config") -> dict[str, str]:
    """12 hex digits of the SHA-256 of each of :data:`MADE_FOR_SECTIONS` of the resolved config."""
    import hashlib

    data = config_dict(config)
    data.get("objectives", {}).pop("extra", None)    # more objectives: the same time, energy, jerk
    return {name: hashlib.sha256(json.dumps(data.get(name), sort_keys=True).encode())
            .hexdigest()[:12] for name in MADE_FOR_SECTIONS}


def made_for(config: "Config") -> tuple[str, ...]:
    """The ``[reference] made_for`` entries of ``config`` (see :data:`MADE_FOR_SECTIONS`)."""
    return tuple(f"{name}:{digest}" for name, digest in section_digests(config).items())


def reference_mismatch(config: "Config") -> list[str]:
    """The sections whose digests differ from those the reference was made for (empty: its
    points apply, or it records none)."""
    ref = config.reference
    if ref is None or not ref.made_for:
        return []
    ours = section_digests(config)
    return [name for name, digest in (e.split(":") for e in ref.made_for) if ours[name] != digest]


# ---------------------------------------------------------------------------------------------
# The schema: section -> key -> (check, required). Nested tables are their own sections.

Check = Callable[[Any, str, str], Any]


def _pos(v, p, s):
    return _number(v, p, s, positive=True)


def _nonneg(v, p, s):
    return _number(v, p, s, nonnegative=True)


def _vec3(v, p, s):
    return _vector(v, p, s, 3)


def _pose(v, p, s):
    return _vector(v, p, s, 6)


LIMIT_CHECKS: dict[str, Check] = {"positive": _pos, "range": _range, "angle": _angle,
                                  "nonnegative": _nonneg, "above_one": _above_one}
"""The check of each constraint ``kind`` (:data:`hexaplan.constraints.LIMIT_KINDS`)."""


def _body_schema() -> dict[str, tuple[Check, bool]]:
    return {
        "mass": (_nonneg, True),
        "center_of_mass": (_vec3, True),
        "inertia": (_inertia3, True),
    }


def _segment_schema() -> dict[str, tuple[Check, bool]]:
    return {"mass": (_nonneg, True), "center_of_mass": (_nonneg, True), "inertia": (_nonneg, True)}


def _limits_schema() -> dict[str, tuple[Check, bool]]:
    """``[limits]``: one key per constraint (:mod:`hexaplan.constraints`), checked by kind."""
    from .constraints import REQUIRED, limit_specs

    return {key: (LIMIT_CHECKS[kind], key in REQUIRED) for key, (kind, _) in limit_specs().items()}


_SCHEMA: dict[str, dict[str, tuple[Check, bool]]] = {
    "mechanism": {
        "name": (_string, True),
        "euler": (lambda v, p, s: _choice(v, p, s, EULER_SEQUENCES), False),
        "gravity": (_vec3, False),
        "base_joints": (lambda v, p, s: _points(v, p, s, 6), True),
        "platform_joints": (lambda v, p, s: _points(v, p, s, 6), True),
        "external_force": (_vec3, False),
        "external_moment": (_vec3, False),
        "leg_diameter": (_nonneg, False),
        "base_joint_axes": (_axes, False),
        "platform_joint_axes": (_axes, False),
        "characteristic_length": (_pos, False),
    },
    "mechanism.platform": _body_schema(),
    "mechanism.lower_segment": _segment_schema(),
    "mechanism.upper_segment": _segment_schema(),
    "mechanism.payload": _body_schema(),
    "limits": {},          # filled from the constraints on first use, see _schema()
    "task": {"home": (_pose, False), "start": (_pose, True), "goal": (_pose, False),
             "stages": (lambda v, p, s: _stages(v, p, s), False)},
    "trajectory": {
        "degree": (lambda v, p, s: _integer(v, p, s, lo=3, hi=9), False),
        "free_control_points": (lambda v, p, s: _integer(v, p, s, lo=1, hi=30), False),
        "time_bounds": (_time_bounds, False),
        "control_margin": (lambda v, p, s: _number(v, p, s, nonnegative=True, hi=100.0), False),
        "samples_per_interval": (_samples, False),
        "min_knot_spacing": (lambda v, p, s: _number(v, p, s, lo=1e-6, hi=0.01), False),
    },
    "objectives": {"energy": (lambda v, p, s: _choice(v, p, s, ENERGY_DEFINITIONS), False),
                   "extra": (lambda v, p, s: _extra_objectives(v, p, s), False)},
    "optimizer": {
        "algorithm": (lambda v, p, s: _choice(v, p, s, _algorithm_names()), False),
        "population": (lambda v, p, s: _integer(v, p, s, lo=4, hi=MAX_POPULATION), False),
        "generations": (lambda v, p, s: _integer(v, p, s, lo=0, hi=10**7), False),
        "crossover": (_probability, False),
        "mutation": (_probability, False),
        "similarity_threshold": (_probability, False),
        "screening_threshold": (lambda v, p, s: _number(v, p, s, nonnegative=True, hi=10.0), False),
        "seed": (lambda v, p, s: _integer(v, p, s, lo=0), False),
        "bits": (lambda v, p, s: _integer(v, p, s, lo=4, hi=52), False),
        "refine": (_boolean, False),
        "refine_iterations": (lambda v, p, s: _integer(v, p, s, lo=1, hi=100_000), False),
        "checkpoint_every": (lambda v, p, s: _integer(v, p, s, lo=1), False),
    },
    "reference": {"label": (_string, False), "points": (_reference_points, True),
                  "made_for": (_made_for, False)},
}
_REQUIRED_SECTIONS = ("mechanism", "mechanism.platform", "mechanism.lower_segment",
                      "mechanism.upper_segment", "limits", "task")

MAX_POPULATION = 5_000
"""Largest population: the immune algorithm's similarity matrix of group and memory is
``(population + memory)^2`` numbers, about 230 MB at this size; the largest population
is refused before anything is allocated."""


def _schema() -> dict[str, dict[str, tuple[Check, bool]]]:
    """The whole schema, its ``[limits]`` keys read from :data:`CONSTRAINT_TYPES` each time
    (a constraint registered at run time, after a config was read, is a valid key at once)."""
    _SCHEMA["limits"] = _limits_schema()
    return _SCHEMA


def _all_paths() -> list[str]:
    schema = _schema()
    return [f"{sec}.{key}" for sec, keys in schema.items() for key in keys] + list(schema)


def _unknown(source: str, path: str) -> UserError:
    """An unknown key, with the closest key allowed in the same table (its keys and its
    sub-tables; at the top level the sections) suggested, none when nothing is close."""
    table, _, key = path.rpartition(".")
    candidates = [p.rpartition(".")[2] for p in _all_paths() if p.rpartition(".")[0] == table]
    close = difflib.get_close_matches(key, [c for c in candidates if c != key], n=1, cutoff=0.6)
    hint = f" (did you mean {f'{table}.' if table else ''}{close[0]}?)" if close else ""
    return UserError(f"{source}: unknown key {printable(path)}{hint}")


def _split_sections(data: dict, source: str) -> dict[str, dict]:
    """Flatten ``{"mechanism": {"platform": {...}}}`` into ``{"mechanism.platform": {...}}``."""
    schema = _schema()
    out: dict[str, dict] = {}
    for name, value in data.items():
        if name not in schema:
            raise _unknown(source, name)
        if not isinstance(value, dict):
            raise _fail(source, name, "a table", value)
        out[name] = {}
        for key, item in value.items():
            sub = f"{name}.{key}"
            if isinstance(item, dict) and (sub in schema or key not in schema[name]):
                if sub not in schema:
                    raise _unknown(source, sub)
                out[sub] = item
            else:            # a value (a table where a value belongs: its check refuses it)
                out[name][key] = item
    return out


def _section(sections: dict[str, dict], name: str, source: str) -> dict[str, Any]:
    raw = sections.get(name)
    if raw is None:
        if name in _REQUIRED_SECTIONS:
            raise UserError(f"{source}: missing section [{name}]")
        return {}
    schema = _schema()[name]
    clean = {}
    for key, value in raw.items():
        if key not in schema:
            if f"{name}.{key}" in _schema():
                raise _fail(source, f"{name}.{key}", "a table", value)
            raise _unknown(source, f"{name}.{key}")
        clean[key] = schema[key][0](value, f"{name}.{key}", source)
    for key, (_, required) in schema.items():
        if required and key not in clean:
            raise UserError(f"{source}: missing key {name}.{key}")
    return clean


def _loads(text: str, source: str) -> dict:
    """TOML text -> data, every failure of the parser a one-line :class:`UserError`; a key or
    a table given twice is named, with the line it is given again on."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        try:
            named = _given_twice(text, str(exc))
        except RecursionError:
            named = None
        raise UserError(f"{source}: not valid TOML: {named or exc}") from None
    except RecursionError:
        raise UserError(f"{source}: not valid TOML: nested too deeply") from None
    except ValueError as exc:          # e.g. an integer of more than 4300 digits
        raise UserError(f"{source}: not valid TOML: {str(exc).split(':')[0]}") from None


_KEY_PART = r"""(?:[A-Za-z0-9_-]+|"(?:[^"\\\n]|\\.)*"|'[^'\n]*')"""
_KEY = rf"{_KEY_PART}(?:[ \t]*\.[ \t]*{_KEY_PART})*"
_KEY_LINE = re.compile(rf"[ \t]*({_KEY})[ \t]*=")
_HEADER_LINE = re.compile(rf"[ \t]*\[\[?[ \t]*({_KEY})[ \t]*\]")
_PROBE = "__hexaplan_where__"


def _given_twice(text: str, error: str) -> str | None:
    """``line N: key K is given twice`` (or what else keeps a key from being given) for
    tomllib's "Cannot overwrite a value" and "Cannot declare ... twice", which do not name
    the key; None for any other error, or when the statement is not found.

    The error's position is where the parser stopped (after a key's value, which may span
    lines): the statement is the last line at or before it that starts a key or a table and
    after all of whose predecessors the text is valid TOML."""
    match = re.search(r"\(at (?:line (\d+), column \d+|end of document)\)$", error)
    twice = error.startswith("Cannot declare ")
    if match is None or not (twice or error.startswith("Cannot overwrite a value")):
        return None
    lines = text.split("\n")
    end = min(int(match.group(1) or len(lines)), len(lines))
    tries = 20                          # each try parses the text before the line
    for start in range(end - 1, max(end - 500, 0) - 1, -1):
        header = _HEADER_LINE.match(lines[start])
        pair = None if header else _KEY_LINE.match(lines[start])
        key = _key_path((header or pair).group(1)) if header or pair else None
        if not key:
            continue
        tries -= 1
        if tries < 0:
            return None
        prefix = "\n".join(lines[:start])
        try:
            before = tomllib.loads(prefix)
            table = [] if header else _find_probe(tomllib.loads(f"{prefix}\n{_PROBE} = 0"))
        except (tomllib.TOMLDecodeError, ValueError, RecursionError):
            continue
        if table is None:
            continue
        where = f"line {start + 1}: "
        full = table + list(key)
        name = _dotted(full)
        if header and twice:
            return f"{where}table [{name}] is given twice"
        node: Any = before
        for depth, part in enumerate(full):
            if isinstance(node, list) and isinstance(part, int):
                node = node[part]
                continue
            if isinstance(node, list) and node:
                node = node[-1]
            if not isinstance(node, dict) or part not in node:
                break
            node = node[part]
            given = f"table [{name}]" if header else f"key {name}"
            if depth == len(full) - 1:
                return (f"{where}{given}: {name} already has a value, not a table"
                        if header and not isinstance(node, (dict, list)) else
                        f"{where}{given} is given twice")
            if not isinstance(node, (dict, list)):
                return (f"{where}{given}: {_dotted(full[:depth + 1])} already has a value, "
                        "not a table")
        return None
    return None


def _key_path(key: str) -> tuple[str, ...]:
    """The parts of a TOML key as written (bare, quoted, dotted); () when it is none."""
    try:
        data: Any = tomllib.loads(f"{key} = 0")
    except tomllib.TOMLDecodeError:
        return ()
    parts = []
    while isinstance(data, dict) and len(data) == 1:
        (part, data), = data.items()
        parts.append(part)
    return tuple(parts)


def _find_probe(data: Any, path: list | None = None) -> list | None:
    """The path (keys; list indices) of the table that holds :data:`_PROBE`."""
    path = path or []
    if isinstance(data, dict):
        if _PROBE in data:
            return path
        items: Any = data.items()
    elif isinstance(data, list):
        items = enumerate(data)
    else:
        return None
    for key, value in items:
        found = _find_probe(value, path + [key])
        if found is not None:
            return found
    return None


def _dotted(path: list) -> str:
    """``task.stages[1].limits``: a path of keys and list indices, printable."""
    return printable("".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path)[1:])


def parse_config(text: str, source: str = "config") -> Config:
    """Parse and validate TOML text; ``source`` names it in error messages."""
    if not isinstance(text, str):
        raise UserError(f"{source}: a config is TOML text (a str; hexaplan.load_config reads "
                        f"a file), got {type(text).__name__}")
    sections = _split_sections(_loads(text, source), source)
    mech = _section(sections, "mechanism", source)
    payload = _section(sections, "mechanism.payload", source)
    if payload and len(payload) != 3:
        missing = sorted({f.name for f in fields(BodyConfig)} - set(payload))
        raise UserError(f"{source}: missing key mechanism.payload.{missing[0]}")
    mechanism = MechanismConfig(
        platform=BodyConfig(**_section(sections, "mechanism.platform", source)),
        lower_segment=SegmentConfig(**_section(sections, "mechanism.lower_segment", source)),
        upper_segment=SegmentConfig(**_section(sections, "mechanism.upper_segment", source)),
        payload=BodyConfig(**payload) if payload else None,
        **mech,
    )
    trajectory = TrajectorySettings(**_section(sections, "trajectory", source))
    if trajectory.free_control_points + 6 < trajectory.degree + 1:
        raise UserError(
            f"{source}: trajectory.free_control_points must be at least {trajectory.degree - 5} "
            f"for degree {trajectory.degree}, got {trajectory.free_control_points}"
        )
    task = _section(sections, "task", source)
    task.setdefault("home", task["start"])
    stages = task.get("stages", ())
    if stages:
        last = stages[-1].pose
        if "goal" in task and tuple(task["goal"]) != tuple(last):
            raise UserError(f"{source}: task.goal must equal the last stage's pose "
                            f"(task.stages[{len(stages) - 1}].pose) or be left out")
        task["goal"] = last
    elif "goal" not in task:
        raise UserError(f"{source}: missing key task.goal")
    ref = _section(sections, "reference", source)
    config = Config(
        mechanism=mechanism,
        limits=_make_limits(_section(sections, "limits", source)),
        task=Task(**task),
        trajectory=trajectory,
        objectives=Objectives(**_section(sections, "objectives", source)),
        optimizer=OptimizerSettings(**_section(sections, "optimizer", source)),
        reference=Reference(**ref) if ref else None,
        source=source,
        text=text,
    )
    if config.task.stages and config.objectives.extra:
        from .objectives import EXTRA_OBJECTIVES

        for name in config.objectives.extra:
            if EXTRA_OBJECTIVES[name]().across_stages() is None:
                raise UserError(f"{source}: objectives.extra: {name} cannot be minimised over a "
                                "sequence (task.stages): its stages' values neither add up nor "
                                "take the largest (its reduction is \"same\")")
    return config


def _toml_value(value: Any) -> str:
    """TOML text of a value; numpy scalars and arrays are written as the numbers they hold."""
    import numbers

    if isinstance(value, bool) or type(value).__name__ == "bool_":
        return "true" if value else "false"
    if isinstance(value, numbers.Integral):
        return repr(int(value))
    if isinstance(value, numbers.Real):
        return repr(float(value))
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if hasattr(value, "tolist") and hasattr(value, "shape"):          # a numpy array
        return _toml_value(value.tolist())
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def config_dict(config: Config) -> dict[str, Any]:
    """The resolved config as plain data (the TOML layout; unset optional values left out)."""
    from dataclasses import asdict

    data = asdict(config)
    data.pop("source"), data.pop("text")
    limits = data.pop("limits")
    optional = limits.pop("optional")
    data["limits"] = limits | {k: v for k, v in optional}
    if data.get("reference") is None:
        data.pop("reference", None)
    elif not data["reference"].get("made_for"):
        data["reference"].pop("made_for", None)      # as before it existed: the same digests
    if not data["task"].get("stages"):
        data["task"].pop("stages", None)
    if not data["objectives"].get("extra"):
        data["objectives"].pop("extra", None)    # as before it existed: the same digests
    mech = data["mechanism"]
    for key in [k for k, v in mech.items() if v is None]:
        mech.pop(key)
    order = ["mechanism", "limits", "task", "trajectory", "objectives", "optimizer", "reference"]
    return {k: data[k] for k in order if k in data}


def config_to_toml(config: Config) -> str:
    """The resolved config as TOML text that :func:`parse_config` reads back to an equal
    :class:`Config` (comments are not kept)."""
    data = config_dict(config)
    mech = data.pop("mechanism")
    lines: list[str] = []

    def table(name: str, values: dict) -> None:
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in values.items() if v is not None)
        lines.append("")

    nested = {k: mech.pop(k) for k in ("platform", "lower_segment", "upper_segment", "payload")
              if k in mech}
    table("mechanism", mech)
    for key, values in nested.items():
        if values is not None:
            table(f"mechanism.{key}", values)
    for section, values in data.items():
        stages = values.pop("stages", None) if section == "task" else None
        table(section, values)
        for n, stage in enumerate(stages or ()):
            lines.append("[[task.stages]]")
            for k, v in stage.items():
                if v is None or (k == "limits" and not v):
                    continue
                if k == "limits":
                    body = ", ".join(f"{key} = {_toml_value(val)}"
                                     for key, val in _limit_pairs(v, f"task.stages[{n}].limits"))
                    lines.append(f"limits = {{{body}}}")
                else:
                    lines.append(f"{k} = {_toml_value(v)}")
            lines.append("")
    return "\n".join(lines)


def _limit_pairs(value, where: str) -> list[tuple[str, Any]]:
    """A stage's limit overrides as ``(name, value)`` pairs, from a mapping (``{"velocity":
    5.0}``, as the TOML inline table reads) or from pairs; TypeError naming ``where`` else."""
    from collections.abc import Mapping

    if isinstance(value, Mapping):
        return [(str(k), v) for k, v in value.items()]
    try:
        pairs = [tuple(item) for item in value]
    except TypeError:
        pairs = None
    if (pairs is None or isinstance(value, str)
            or not all(len(p) == 2 and isinstance(p[0], str) for p in pairs)):
        raise TypeError(f"{where} must be a table of limits ({{'velocity': 5.0}}) or (name, value) "
                        f"pairs, got {value!r:.60}")
    return pairs


def config_digest(config: Config, ignore: tuple[str, ...] = ()) -> str:
    """SHA-256 of the resolved config, leaving out ``optimizer`` keys named in ``ignore``."""
    import hashlib

    data = config_dict(config)
    for key in ignore:
        data["optimizer"].pop(key, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def stage_configs(config: Config) -> list[Config]:
    """The single-move config of each stage of a sequence (the config itself without stages):
    the same machine and home, the stage's start (the previous pose) and goal, the limits
    with the stage's overrides, its time bounds, and the seed plus the stage's index."""
    if not config.task.stages:
        return [config]
    out = []
    start = config.task.start
    n = len(config.task.stages)
    for k, st in enumerate(config.task.stages):
        limits = config.limits.replaced(**dict(st.limits)) if st.limits else config.limits
        traj = (replace(config.trajectory, time_bounds=st.time_bounds)
                if st.time_bounds else config.trajectory)
        task = Task(start=start, goal=st.pose, home=config.task.home)
        out.append(replace(config, task=task, limits=limits, trajectory=traj,
                           optimizer=replace(config.optimizer, seed=config.optimizer.seed + k),
                           reference=None,
                           source=f"{config.source} [stage {k + 1} of {n}: {st.name}]"))
        start = st.pose
    return out


# ---------------------------------------------------------------------------------------------
# shipped configs

DEFAULT_NAME = "pap"


def shipped_configs() -> dict[str, str]:
    """``{name: first comment line}`` of every config shipped in ``hexaplan/data``."""
    out = {}
    for entry in sorted(resources.files("hexaplan").joinpath("data").iterdir(), key=lambda p: p.name):
        if entry.name.endswith(".toml"):
            first = entry.read_text(encoding="utf-8").splitlines()[0].lstrip("# ").strip()
            out[entry.name[:-5]] = first
    return out


def _shipped_like(name: str) -> str:
    """`` (did you mean precision?)`` for a name close to a shipped config's, else ``""``."""
    close = difflib.get_close_matches(name, list(shipped_configs()), n=1, cutoff=0.6)
    return f" (did you mean {close[0]}?)" if close else ""


def shipped_config_text(name: str = DEFAULT_NAME) -> str:
    """The text of a shipped config, by name (``pap``, ``simulator``, ``precision``)."""
    name = name[:-5] if name.endswith(".toml") else name
    if name not in shipped_configs():
        raise UserError(f"no shipped config named {printable(name)!r}{_shipped_like(name)}; "
                        "shipped: " + ", ".join(shipped_configs()))
    return resources.files("hexaplan").joinpath(f"data/{name}.toml").read_text(encoding="utf-8")


def default_config_text() -> str:
    """The embedded default config (the paper's machine and task), as TOML text."""
    return shipped_config_text(DEFAULT_NAME)


def as_config(config: "Config | str | Path | None") -> Config:
    """``config`` itself when it is a :class:`Config`; else the config it names, loaded by
    :func:`load_config` (a shipped config's name, a TOML file or None: the embedded default)."""
    return config if isinstance(config, Config) else load_config(config)


def load_config(path: str | Path | None = None) -> Config:
    """Load a config file, a shipped config by name, or the embedded default (None).

    A path that names an existing file is read; otherwise a name such as ``simulator`` (or
    ``simulator.toml``) is looked up among :func:`shipped_configs`.
    """
    if path is None:
        return parse_config(default_config_text(), f"{DEFAULT_NAME}.toml")
    if not isinstance(path, (str, os.PathLike)):
        raise UserError(f"a config is a file path or a shipped config name, got "
                        f"{type(path).__name__} {path!r}"[:200])
    text_path = str(path)
    if text_path == "":
        raise UserError(f"{option('--config needs', 'a config needs')} a file or a shipped config "
                        "name, got ''")
    path = Path(path)
    stem = text_path[:-5] if text_path.endswith(".toml") else text_path
    if not path.exists() and "/" not in text_path and stem in shipped_configs():
        return parse_config(shipped_config_text(stem), f"{stem}.toml")
    try:
        text = path.read_text(encoding="utf-8-sig")      # a BOM (some editors write one) is not TOML
    except FileNotFoundError:
        hint = (_shipped_like(text_path) + "; shipped configs: " + ", ".join(shipped_configs())
                if "/" not in text_path and not text_path.endswith(".toml") else "")
        raise UserError(f"{path}: no such config file{hint}") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, not a config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read config: {exc}") from None
    return parse_config(text, path.name)
