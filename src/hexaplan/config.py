"""TOML configuration -> frozen dataclasses, every value checked and every error named.

The config speaks the interface units (mm, degrees, s, kg, N; inertias in kg m^2). A bad value
raises :class:`~hexaplan.errors.UserError` with the file, the key's dotted path, what was
expected and what was found, for example::

    pap.toml: limits.velocity must be a positive number, got -15

An unknown key is an error that names the closest valid key. The embedded default
(``data/pap.toml``) is the paper's machine and task; ``hexaplan config`` prints it.
"""

from __future__ import annotations

import difflib
import json
import math
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any, Callable

from .errors import UserError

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
    "default_config_text",
    "config_to_toml",
    "config_digest",
    "load_config",
    "parse_config",
    "EULER_SEQUENCES",
    "ENERGY_DEFINITIONS",
    "ALGORITHMS",
]

ENERGY_DEFINITIONS = ("absolute", "net", "regenerative")
ALGORITHMS = ("aia", "nsga2")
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
    name: str
    euler: str
    gravity: tuple[float, float, float]
    base_joints: tuple[tuple[float, float, float], ...]
    platform_joints: tuple[tuple[float, float, float], ...]
    platform: BodyConfig
    lower_segment: SegmentConfig
    upper_segment: SegmentConfig
    payload: BodyConfig | None = None
    external_force: tuple[float, float, float] = (0.0, 0.0, 0.0)
    external_moment: tuple[float, float, float] = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Limits:
    """Actuator limits (mm, mm/s, mm/s^2, mm/s^3, N), paper Table II."""

    stroke: float
    velocity: float
    acceleration: float
    jerk: float
    force: float


@dataclass(frozen=True)
class Task:
    """Home, start and goal poses (x, y, z in mm; alpha, beta, gamma in degrees)."""

    home: tuple[float, ...]
    start: tuple[float, ...]
    goal: tuple[float, ...]


@dataclass(frozen=True)
class TrajectorySettings:
    degree: int = 5
    free_control_points: int = 5
    time_bounds: tuple[float, float] = (0.1, 60.0)
    control_margin: float = 0.0
    samples_per_interval: int = 9


@dataclass(frozen=True)
class Objectives:
    energy: str = "absolute"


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
    source: str = field(default="pap.toml", compare=False)
    text: str = field(default="", compare=False, repr=False)

    def with_optimizer(self, **changes: Any) -> "Config":
        """A copy with some optimiser settings replaced (values already validated)."""
        return replace(self, optimizer=replace(self.optimizer, **changes))


# ---------------------------------------------------------------------------------------------
# Value checks: each takes (value, path, source) and returns the clean value or raises.


def _fail(source: str, path: str, expected: str, value: Any) -> UserError:
    return UserError(f"{source}: {path} must be {expected}, got {_show(value)}")


def _show(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    if isinstance(value, bool):
        text = "true" if value else "false"
    return text if len(text) <= 60 else text[:57] + "..."


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _number(value, path, source, *, positive=False, nonnegative=False, lo=None, hi=None):
    if positive:
        expected = "a positive number"
    elif nonnegative:
        expected = "a non-negative number"
    elif lo is not None and hi is not None:
        expected = f"a number in [{lo:g}, {hi:g}]"
    else:
        expected = "a finite number"
    if not _is_number(value):
        raise _fail(source, path, expected, value)
    value = float(value)
    if (positive and value <= 0) or (nonnegative and value < 0):
        raise _fail(source, path, expected, _tidy(value))
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        raise _fail(source, path, expected, _tidy(value))
    return value


def _tidy(value: float) -> float | int:
    return int(value) if float(value).is_integer() else value


def _integer(value, path, source, *, lo=1, hi=None):
    expected = f"an integer >= {lo}" if hi is None else f"an integer in [{lo}, {hi}]"
    if isinstance(value, bool) or not isinstance(value, int) or value < lo or (hi and value > hi):
        raise _fail(source, path, expected, value)
    return int(value)


def _vector(value, path, source, n, *, positive=False):
    expected = f"a list of {n} {'positive' if positive else 'finite'} numbers"
    if not isinstance(value, list) or len(value) != n or not all(_is_number(v) for v in value):
        raise _fail(source, path, expected, value)
    if positive and any(v <= 0 for v in value):
        raise _fail(source, path, expected, value)
    return tuple(float(v) for v in value)


def _inertia3(value, path, source):
    expected = "a list of 3 non-negative numbers (kg m^2)"
    if not isinstance(value, list) or len(value) != 3 or not all(_is_number(v) and v >= 0 for v in value):
        raise _fail(source, path, expected, value)
    return tuple(float(v) for v in value)


def _points(value, path, source, n):
    if not isinstance(value, list) or len(value) != n:
        raise _fail(source, path, f"a list of {n} points [x, y, z]", value)
    return tuple(_vector(p, f"{path}[{i}]", source, 3) for i, p in enumerate(value))


def _choice(value, path, source, options):
    if value not in options:
        raise _fail(source, path, "one of " + ", ".join(repr(o) for o in options), value)
    return value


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


def _time_bounds(value, path, source):
    lo, hi = _vector(value, path, source, 2)
    if not 0 < lo < hi:
        raise _fail(source, path, "[lo, hi] with 0 < lo < hi (s)", value)
    return (lo, hi)


def _samples(value, path, source):
    n = _integer(value, path, source, lo=3, hi=1001)
    if n % 2 == 0:
        raise _fail(source, path, "an odd integer >= 3 (Simpson's rule)", value)
    return n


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


def _body_schema() -> dict[str, tuple[Check, bool]]:
    return {
        "mass": (_nonneg, True),
        "center_of_mass": (_vec3, True),
        "inertia": (_inertia3, True),
    }


def _segment_schema() -> dict[str, tuple[Check, bool]]:
    return {"mass": (_nonneg, True), "center_of_mass": (_nonneg, True), "inertia": (_nonneg, True)}


_SCHEMA: dict[str, dict[str, tuple[Check, bool]]] = {
    "mechanism": {
        "name": (_string, True),
        "euler": (lambda v, p, s: _choice(v, p, s, EULER_SEQUENCES), True),
        "gravity": (_vec3, True),
        "base_joints": (lambda v, p, s: _points(v, p, s, 6), True),
        "platform_joints": (lambda v, p, s: _points(v, p, s, 6), True),
        "external_force": (_vec3, False),
        "external_moment": (_vec3, False),
    },
    "mechanism.platform": _body_schema(),
    "mechanism.lower_segment": _segment_schema(),
    "mechanism.upper_segment": _segment_schema(),
    "mechanism.payload": _body_schema(),
    "limits": {name: (_pos, True) for name in ("stroke", "velocity", "acceleration", "jerk", "force")},
    "task": {name: (_pose, True) for name in ("home", "start", "goal")},
    "trajectory": {
        "degree": (lambda v, p, s: _integer(v, p, s, lo=3, hi=9), False),
        "free_control_points": (lambda v, p, s: _integer(v, p, s, lo=1, hi=30), False),
        "time_bounds": (_time_bounds, False),
        "control_margin": (_nonneg, False),
        "samples_per_interval": (_samples, False),
    },
    "objectives": {"energy": (lambda v, p, s: _choice(v, p, s, ENERGY_DEFINITIONS), False)},
    "optimizer": {
        "algorithm": (lambda v, p, s: _choice(v, p, s, ALGORITHMS), False),
        "population": (lambda v, p, s: _integer(v, p, s, lo=4), False),
        "generations": (lambda v, p, s: _integer(v, p, s, lo=0), False),
        "crossover": (_probability, False),
        "mutation": (_probability, False),
        "similarity_threshold": (_probability, False),
        "screening_threshold": (_nonneg, False),
        "seed": (lambda v, p, s: _integer(v, p, s, lo=0), False),
        "bits": (lambda v, p, s: _integer(v, p, s, lo=4, hi=52), False),
        "refine": (_boolean, False),
        "refine_iterations": (lambda v, p, s: _integer(v, p, s, lo=1), False),
        "checkpoint_every": (lambda v, p, s: _integer(v, p, s, lo=1), False),
    },
}
_REQUIRED_SECTIONS = ("mechanism", "mechanism.platform", "mechanism.lower_segment",
                      "mechanism.upper_segment", "limits", "task")
_ALL_PATHS = [f"{sec}.{key}" for sec, keys in _SCHEMA.items() for key in keys] + list(_SCHEMA)


def _unknown(source: str, path: str) -> UserError:
    close = difflib.get_close_matches(path, _ALL_PATHS, n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]}?)" if close else ""
    return UserError(f"{source}: unknown key {path}{hint}")


def _split_sections(data: dict, source: str) -> dict[str, dict]:
    """Flatten ``{"mechanism": {"platform": {...}}}`` into ``{"mechanism.platform": {...}}``."""
    out: dict[str, dict] = {}
    for name, value in data.items():
        if name not in _SCHEMA:
            raise _unknown(source, name)
        if not isinstance(value, dict):
            raise _fail(source, name, "a table", value)
        out[name] = {}
        for key, item in value.items():
            sub = f"{name}.{key}"
            if isinstance(item, dict):
                if sub not in _SCHEMA:
                    raise _unknown(source, sub)
                out[sub] = item
            else:
                out[name][key] = item
    return out


def _section(sections: dict[str, dict], name: str, source: str) -> dict[str, Any]:
    raw = sections.get(name)
    if raw is None:
        if name in _REQUIRED_SECTIONS:
            raise UserError(f"{source}: missing section [{name}]")
        return {}
    schema = _SCHEMA[name]
    clean = {}
    for key, value in raw.items():
        if key not in schema:
            if f"{name}.{key}" in _SCHEMA:
                raise _fail(source, f"{name}.{key}", "a table", value)
            raise _unknown(source, f"{name}.{key}")
        clean[key] = schema[key][0](value, f"{name}.{key}", source)
    for key, (_, required) in schema.items():
        if required and key not in clean:
            raise UserError(f"{source}: missing key {name}.{key}")
    return clean


def parse_config(text: str, source: str = "config") -> Config:
    """Parse and validate TOML text; ``source`` names it in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{source}: not valid TOML: {exc}") from None
    sections = _split_sections(data, source)
    mech = _section(sections, "mechanism", source)
    payload = _section(sections, "mechanism.payload", source)
    mechanism = MechanismConfig(
        platform=BodyConfig(**_section(sections, "mechanism.platform", source)),
        lower_segment=SegmentConfig(**_section(sections, "mechanism.lower_segment", source)),
        upper_segment=SegmentConfig(**_section(sections, "mechanism.upper_segment", source)),
        payload=BodyConfig(**payload) if payload else None,
        **mech,
    )
    if payload and len(payload) != 3:
        missing = sorted({f.name for f in fields(BodyConfig)} - set(payload))
        raise UserError(f"{source}: missing key mechanism.payload.{missing[0]}")
    trajectory = TrajectorySettings(**_section(sections, "trajectory", source))
    if trajectory.free_control_points + 6 < trajectory.degree + 1:
        raise UserError(
            f"{source}: trajectory.free_control_points must be at least {trajectory.degree - 5} "
            f"for degree {trajectory.degree}, got {trajectory.free_control_points}"
        )
    config = Config(
        mechanism=mechanism,
        limits=Limits(**_section(sections, "limits", source)),
        task=Task(**_section(sections, "task", source)),
        trajectory=trajectory,
        objectives=Objectives(**_section(sections, "objectives", source)),
        optimizer=OptimizerSettings(**_section(sections, "optimizer", source)),
        source=source,
        text=text,
    )
    return config


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    raise TypeError(f"cannot write {type(value).__name__} to TOML")


def config_to_toml(config: Config) -> str:
    """The resolved config as TOML text that :func:`parse_config` reads back to an equal
    :class:`Config` (comments are not kept)."""
    from dataclasses import asdict

    data = asdict(config)
    data.pop("source"), data.pop("text")
    mech = data.pop("mechanism")
    lines: list[str] = []

    def table(name: str, values: dict) -> None:
        lines.append(f"[{name}]")
        lines.extend(f"{k} = {_toml_value(v)}" for k, v in values.items() if v is not None)
        lines.append("")

    nested = {k: mech.pop(k) for k in ("platform", "lower_segment", "upper_segment", "payload")}
    table("mechanism", mech)
    for key, values in nested.items():
        if values is not None:
            table(f"mechanism.{key}", values)
    for section, values in data.items():
        table(section, values)
    return "\n".join(lines)


def config_digest(config: Config, ignore: tuple[str, ...] = ()) -> str:
    """SHA-256 of the resolved config, leaving out ``optimizer`` keys named in ``ignore``."""
    import hashlib
    import json
    from dataclasses import asdict

    data = asdict(config)
    data.pop("source"), data.pop("text")
    for key in ignore:
        data["optimizer"].pop(key, None)
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def default_config_text() -> str:
    """The embedded default config (the paper's machine and task), as TOML text."""
    return resources.files("hexaplan").joinpath("data/pap.toml").read_text(encoding="utf-8")


def load_config(path: str | Path | None = None) -> Config:
    """Load a config file, or the embedded default when ``path`` is None."""
    if path is None:
        return parse_config(default_config_text(), "pap.toml")
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: no such config file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{path}: cannot read config: {exc}") from None
    return parse_config(text, path.name)
