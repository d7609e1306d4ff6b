"""Property-based tests (hypothesis) of the config loader and of decision-vector decoding.

* **Config loader.** Random valid edits of the default config (positive limits, poses near the
  default, valid trajectory, objective and optimiser values, ...) parse to a
  :class:`~hexaplan.config.Config` holding exactly those values, and
  :func:`~hexaplan.config.config_to_toml` of it parses back to an equal Config. Random invalid
  values (negative, zero, NaN, infinite, of the wrong type or length, out of range) injected
  into a random key raise :class:`~hexaplan.errors.UserError` naming that key's dotted path, and
  never any other exception.
* **Decoding.** Any ``x`` within ``problem.layout``'s bounds (exact bounds and repeated time
  values included) decodes to a clamped rest-to-rest spline -- knots non-decreasing, six zeros,
  six copies of ``t_f``; first three control points the start, last three the goal; free
  control points inside the box -- and ``problem.evaluate`` scores it without raising: finite
  objectives and utilisations, except an infinite jerk exactly when ``Spline.smooth`` is False.

The TOML text fed to the loader is written by a small emitter here, independent of
``config_to_toml``.
"""

from __future__ import annotations

import copy
import dataclasses
import functools
import math
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from hexaplan.config import (ENERGY_DEFINITIONS, EULER_SEQUENCES, Config,
                             config_to_toml, default_config_text, parse_config)
from hexaplan.errors import UserError
from hexaplan.optimize.algorithms import algorithm_names
from hexaplan.trajectory import REST_POINTS, decode, spaced_knots

DEFAULT = tomllib.loads(default_config_text())
PAYLOAD = {"mass": 1200.0, "center_of_mass": [0.0, 500.0, 0.0], "inertia": [300.0, 250.0, 300.0]}

# ---------------------------------------------------------------------------------------------
# a TOML emitter (independent of config_to_toml)


def _toml_string(text: str) -> str:
    out = []
    for ch in text:
        if ch in '"\\':
            out.append("\\" + ch)
        elif ord(ch) < 0x20 or ord(ch) == 0x7F:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(ch)
    return '"' + "".join(out) + '"'


def toml_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        return repr(value)                       # 'inf', '-inf', '1e-05', '1e+16' are TOML
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(type(value))


def to_toml(data: dict) -> str:
    lines: list[str] = []

    def table(prefix: str, values: dict) -> None:
        lines.append(f"[{prefix}]")
        nested = {}
        for key, value in values.items():
            if isinstance(value, dict) and key in ("platform", "lower_segment", "upper_segment",
                                                    "payload") and prefix == "mechanism":
                nested[key] = value
            else:
                lines.append(f"{key} = {toml_value(value)}")
        lines.append("")
        for key, value in nested.items():
            table(f"{prefix}.{key}", value)

    for name, values in data.items():
        table(name, values)
    return "\n".join(lines)


def test_the_emitter_writes_the_default_config():
    assert parse_config(to_toml(DEFAULT), "emitted.toml") == parse_config(default_config_text())


# ---------------------------------------------------------------------------------------------
# the keys, by kind

KINDS: dict[str, str] = {
    "mechanism.name": "string",
    "mechanism.euler": "euler",
    "mechanism.gravity": "vec3",
    "mechanism.base_joints": "points",
    "mechanism.platform_joints": "points",
    "mechanism.external_force": "vec3",
    "mechanism.external_moment": "vec3",
    "mechanism.leg_diameter": "nonnegative",
    "mechanism.base_joint_axes": "axes",
    "mechanism.platform_joint_axes": "axes",
    "mechanism.characteristic_length": "positive",
    "limits.stroke": "positive",
    "limits.velocity": "positive",
    "limits.acceleration": "positive",
    "limits.jerk": "positive",
    "limits.force": "positive",
    "limits.leg_length": "range",
    "limits.base_joint_angle": "angle",
    "limits.platform_joint_angle": "angle",
    "limits.leg_clearance": "nonnegative",
    "limits.condition_number": "above_one",
    "task.home": "pose",
    "task.start": "pose",
    "task.goal": "pose",
    "task.stages": "stages",
    "trajectory.degree": "int:3:9",
    "trajectory.free_control_points": "int:1:30",
    "trajectory.time_bounds": "time_bounds",
    "trajectory.control_margin": "fraction:0:100",
    "trajectory.samples_per_interval": "odd:3:1001",
    "trajectory.min_knot_spacing": "fraction:1e-6:0.01",
    "objectives.energy": "energy",
    "objectives.extra": "extra_objectives",
    "optimizer.algorithm": "algorithm",
    "optimizer.population": "int:4:5000",
    "optimizer.generations": "int:0:10000000",
    "optimizer.crossover": "probability",
    "optimizer.mutation": "probability",
    "optimizer.similarity_threshold": "probability",
    "optimizer.screening_threshold": "fraction:0:10",
    "optimizer.seed": "int:0:",
    "optimizer.bits": "int:4:52",
    "optimizer.refine": "bool",
    "optimizer.refine_iterations": "int:1:100000",
    "optimizer.checkpoint_every": "int:1:",
    "reference.label": "string",
    "reference.points": "ref_points",
    "reference.made_for": "made_for",
}
for _body in ("platform", "payload"):
    KINDS[f"mechanism.{_body}.mass"] = "nonnegative"
    KINDS[f"mechanism.{_body}.center_of_mass"] = "vec3"
    KINDS[f"mechanism.{_body}.inertia"] = "inertia"
for _seg in ("lower_segment", "upper_segment"):
    for _key in ("mass", "center_of_mass", "inertia"):
        KINDS[f"mechanism.{_seg}.{_key}"] = "nonnegative"


def _leaf_paths() -> list[str]:
    """Every leaf of the Config dataclasses, as a dotted path."""
    import hexaplan.config as hc
    from hexaplan.constraints import limit_specs

    nested = {"platform": hc.BodyConfig, "payload": hc.BodyConfig,
              "lower_segment": hc.SegmentConfig, "upper_segment": hc.SegmentConfig}
    sections = {"mechanism": hc.MechanismConfig, "task": hc.Task,
                "trajectory": hc.TrajectorySettings, "objectives": hc.Objectives,
                "optimizer": hc.OptimizerSettings, "reference": hc.Reference}
    assert {f.name for f in dataclasses.fields(Config)} == set(sections) | {"source", "text", "limits"}
    out = [f"limits.{key}" for key in limit_specs()]
    for name, cls in sections.items():
        for f in dataclasses.fields(cls):
            if name == "mechanism" and f.name in nested:
                out += [f"mechanism.{f.name}.{g.name}" for g in dataclasses.fields(nested[f.name])]
            else:
                out.append(f"{name}.{f.name}")
    return out


def test_the_key_catalogue_covers_every_config_field():
    """If this fails, a config key was added or renamed: give it a kind in KINDS."""
    assert sorted(_leaf_paths()) == sorted(KINDS)


# ---------------------------------------------------------------------------------------------
# strategies: valid values

finite = st.floats(allow_nan=False, allow_infinity=False, min_value=-1e12, max_value=1e12)
positive = st.one_of(st.floats(min_value=1e-9, max_value=1e12),
                     st.integers(min_value=1, max_value=10**9))
nonnegative = st.one_of(st.floats(min_value=0.0, max_value=1e12),
                        st.integers(min_value=0, max_value=10**9))
probability = st.one_of(st.floats(min_value=0.0, max_value=1.0), st.sampled_from([0, 1]))
INT63 = 2**63 - 1


def near(base, spread):
    return st.tuples(*[st.floats(-s, s) for s in spread]).map(
        lambda d: [float(b) + float(x) for b, x in zip(base, d)])


_VALID_VALUES: dict = {}


DEPENDS = {"trajectory.free_control_points": "degree", "trajectory.degree": "free_control_points"}
"""Paths whose valid values depend on another value of ``data`` (its ``[trajectory]`` key):
their strategies are built once per value of it. (Built once per path, a degree-7 edit met a
free_control_points strategy made for degree 5, and the "valid" edits did not parse.)"""


def valid_value(path: str, data: dict):
    """A strategy of valid values for ``path`` (the stages' depend on the rest of ``data``;
    the others are built once, or once per value of what they depend on (:data:`DEPENDS`):
    building strategies per example was most of the time)."""
    if KINDS[path] == "stages":
        return _valid_value(path, data)
    key = (path, data["trajectory"].get(DEPENDS[path]) if path in DEPENDS else None)
    if key not in _VALID_VALUES:
        _VALID_VALUES[key] = _valid_value(path, data)
    return _VALID_VALUES[key]


def _valid_value(path: str, data: dict):
    kind = KINDS[path]
    section, _, key = path.rpartition(".")
    default = _get(DEFAULT, path) if _has(DEFAULT, path) else None
    if kind == "string":
        return st.text(alphabet=st.characters(blacklist_categories=("Cs", "Cc")), max_size=40)
    if kind == "euler":
        return st.sampled_from(EULER_SEQUENCES)
    if kind == "vec3":
        return st.lists(finite, min_size=3, max_size=3)
    if kind == "points":
        return st.tuples(*[near(p, [10.0] * 3) for p in default]).map(list)
    if kind == "pose":
        return near(default, [50.0, 50.0, 50.0, 5.0, 5.0, 5.0])
    if kind == "positive":
        return positive
    if kind == "nonnegative":
        return nonnegative
    if kind == "axes":
        unit = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).filter(
            lambda v: sum(c * c for c in v) > 0.01).map(
            lambda v: [c / math.sqrt(sum(x * x for x in v)) for c in v])
        return st.lists(unit, min_size=6, max_size=6)
    if kind == "range":
        return st.tuples(st.floats(1.0, 1e4), st.floats(1.0, 1e4)).filter(
            lambda b: b[0] < b[1]).map(list)
    if kind == "angle":
        return st.floats(0.01, 179.9)
    if kind == "above_one":
        return st.floats(1.001, 1e9)
    if kind.startswith("fraction:"):
        lo, hi = (float(v) for v in kind.split(":")[1:])
        return st.floats(lo, hi)
    if kind == "ref_points":
        return st.lists(st.lists(st.floats(1e-3, 1e6), min_size=3, max_size=3), min_size=1,
                        max_size=12)
    if kind == "made_for":
        from hexaplan.config import MADE_FOR_SECTIONS

        entry = st.tuples(st.sampled_from(MADE_FOR_SECTIONS), st.text("0123456789abcdef",
                                                                      min_size=12, max_size=12))
        return st.lists(entry, max_size=4, unique_by=lambda e: e[0]).map(
            lambda rows: [f"{name}:{digest}" for name, digest in rows])
    if kind == "stages":          # the last stage's pose must be the goal
        goal = list(data["task"]["goal"])
        stage = st.fixed_dictionaries({"pose": near(goal, [20.0, 20.0, 20.0, 2.0, 2.0, 2.0]),
                                       "dwell": st.floats(0.0, 100.0)})
        return st.lists(stage, min_size=0, max_size=3).map(
            lambda rows: rows + [{"pose": goal, "dwell": 0.0}])
    if kind == "inertia":
        return st.lists(st.floats(min_value=0.0, max_value=1e6), min_size=3, max_size=3)
    if kind == "probability":
        return probability
    if kind == "bool":
        return st.booleans()
    if kind == "energy":
        return st.sampled_from(ENERGY_DEFINITIONS)
    if kind == "extra_objectives":
        # empty only: a sequence (task.stages, also drawn) refuses extra objectives; the
        # extra ones are tests/test_objectives.py's
        return st.just([])
    if kind == "algorithm":
        return st.sampled_from(algorithm_names())
    if kind == "time_bounds":
        return st.tuples(st.floats(min_value=1e-3, max_value=100.0),
                         st.floats(min_value=1e-3, max_value=1000.0)).filter(
            lambda b: b[0] < b[1]).map(list)
    if kind.startswith("odd:"):
        return st.integers(1, 499).map(lambda n: 2 * n + 1)
    if kind.startswith("int:"):
        lo, hi = kind.split(":")[1:]
        lo = int(lo)
        hi = int(hi) if hi else INT63
        if path == "trajectory.free_control_points":     # at least degree - 5
            lo = max(lo, int(data["trajectory"].get("degree", 5)) - 5)
        if path == "trajectory.degree":                  # at most free_control_points + 5
            hi = min(hi, int(data["trajectory"].get("free_control_points", 5)) + 5)
        return st.integers(lo, hi)
    raise AssertionError(kind)


def _has(data: dict, path: str) -> bool:
    node = data
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            return False
        node = node[part]
    return True


def _get(data: dict, path: str):
    node = data
    for part in path.split("."):
        node = node[part]
    return node


def _set(data: dict, path: str, value) -> None:
    *parents, last = path.split(".")
    node = data
    for part in parents:
        node = node.setdefault(part, {})
    node[last] = value


def config_value(config: Config, path: str):
    if path == "task.stages":
        return [{"pose": list(s.pose), "dwell": s.dwell} for s in config.task.stages]
    if path.startswith("limits."):
        return config.limits.get(path.split(".", 1)[1])
    node = config
    for part in path.split("."):
        node = getattr(node, part)
    return node


def normalised(value):
    if isinstance(value, (list, tuple)):
        return tuple(normalised(v) for v in value)
    return value


@st.composite
def valid_edits(draw):
    data = copy.deepcopy(DEFAULT)
    if draw(st.booleans()):
        data["mechanism"]["payload"] = copy.deepcopy(PAYLOAD)
    paths = [p for p in KINDS if ".payload." not in p or "payload" in data["mechanism"]]
    chosen = draw(st.lists(st.sampled_from(paths), min_size=1, max_size=12, unique=True))
    edits = {}
    for path in chosen:
        value = draw(valid_value(path, data))
        _set(data, path, value)
        edits[path] = value
    if "stages" in data["task"]:           # the goal may have been edited after the stages
        data["task"]["stages"][-1]["pose"] = list(data["task"]["goal"])
    return data, edits


@settings(max_examples=250, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(valid_edits())
def test_valid_edits_parse_to_those_values_and_round_trip(case):
    data, edits = case
    text = to_toml(data)
    config = parse_config(text, "edited.toml")
    for path, value in edits.items():
        got = config_value(config, path)
        assert normalised(got) == normalised(value), (path, got, value)
        if KINDS[path] in ("positive", "nonnegative", "probability"):
            assert type(got) is float, (path, got)
        if KINDS[path].startswith(("int:", "odd:")):
            assert type(got) is int, (path, got)
    again = parse_config(config_to_toml(config), "resolved.toml")
    assert again == config


@settings(max_examples=100, deadline=None)
@given(st.text(max_size=30))
def test_any_mechanism_name_round_trips(name):
    """Any string is a valid name (TOML escapes can spell every character), so the resolved
    config must write it back readably."""
    data = copy.deepcopy(DEFAULT)
    data["mechanism"]["name"] = name
    config = parse_config(to_toml(data), "named.toml")
    assert config.mechanism.name == name
    assert parse_config(config_to_toml(config), "resolved.toml") == config


# ---------------------------------------------------------------------------------------------
# strategies: invalid values

nan = st.just(float("nan"))
infinite = st.sampled_from([float("inf"), float("-inf")])
a_string = st.text(max_size=8)
not_a_number = st.one_of(a_string, st.booleans(), st.lists(st.integers(), max_size=3),
                         st.just({"a": 1}))
negative = st.one_of(st.floats(max_value=-1e-300, min_value=-1e300),
                     st.integers(min_value=-10**9, max_value=-1))


def bad_vector(n: int):
    good = st.floats(-1e3, 1e3)
    wrong_length = st.integers(0, 8).filter(lambda m: m != n).flatmap(
        lambda m: st.lists(good, min_size=m, max_size=m))
    poisoned = st.tuples(st.lists(good, min_size=n, max_size=n), st.integers(0, n - 1),
                         st.one_of(nan, infinite, a_string, st.booleans(),
                                   st.lists(good, max_size=2))).map(
        lambda t: t[0][:t[1]] + [t[2]] + t[0][t[1] + 1:])
    return st.one_of(wrong_length, poisoned, good, a_string, st.booleans(), nan)


def bad_points():
    point = st.lists(st.floats(-1e3, 1e3), min_size=3, max_size=3)
    wrong_count = st.integers(0, 9).filter(lambda m: m != 6).flatmap(
        lambda m: st.lists(point, min_size=m, max_size=m))
    bad_point = st.tuples(st.lists(point, min_size=6, max_size=6), st.integers(0, 5),
                          bad_vector(3)).map(lambda t: t[0][:t[1]] + [t[2]] + t[0][t[1] + 1:])
    return st.one_of(wrong_count, bad_point, a_string, st.floats(-1e3, 1e3), nan)


@functools.lru_cache(maxsize=None)
def invalid_value(path: str):
    """A strategy of invalid values for ``path`` (built once per path)."""
    kind = KINDS[path]
    if kind == "string":
        return st.one_of(st.floats(allow_nan=True), st.integers(), st.booleans(),
                         st.lists(a_string, max_size=3))
    if kind in ("euler", "energy", "algorithm"):
        options = {"euler": EULER_SEQUENCES, "energy": ENERGY_DEFINITIONS,
                   "algorithm": algorithm_names()}[kind]
        return st.one_of(a_string.filter(lambda s: s not in options), st.integers(),
                         st.booleans(), nan, st.lists(st.sampled_from(options), max_size=2))
    if kind == "extra_objectives":
        from hexaplan.objectives import EXTRA_OBJECTIVES

        names = list(EXTRA_OBJECTIVES)
        return st.one_of(st.sampled_from(names), a_string, st.integers(), nan,
                         st.lists(a_string.filter(lambda s: s not in names), min_size=1,
                                  max_size=2),
                         st.sampled_from(names).map(lambda n: [n, n]))
    if kind in ("vec3", "inertia"):
        return bad_vector(3)
    if kind == "pose":
        return bad_vector(6)
    if kind == "points":
        return bad_points()
    if kind == "positive":
        return st.one_of(negative, st.just(0), st.just(0.0), st.just(-0.0), nan, infinite,
                         not_a_number, st.just(1e308), st.just(1e-300), st.just(1e13))
    if kind == "nonnegative":
        return st.one_of(negative, nan, infinite, not_a_number, st.just(1e13))
    if kind == "axes":
        return st.one_of(bad_points(), st.just([[0.0, 0.0, 0.0]] * 6))
    if kind == "range":
        return st.one_of(st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)).filter(
            lambda b: not 0 < b[0] < b[1]).map(list), bad_vector(2))
    if kind == "angle":
        return st.one_of(st.floats(180.0, 1e6), negative, st.just(0), nan, infinite, not_a_number)
    if kind == "above_one":
        return st.one_of(st.floats(-1e3, 1.0), nan, infinite, not_a_number)
    if kind.startswith("fraction:"):
        lo, hi = (float(v) for v in kind.split(":")[1:])
        return st.one_of(st.floats(hi, 1e9, exclude_min=True), st.floats(-1e9, lo, exclude_max=True),
                         nan, infinite, not_a_number)
    if kind == "stages":
        return st.one_of(st.just([]), st.just([{"pose": [1.0, 2.0]}]), st.just([{"dwell": 1.0}]),
                         st.just([{"pose": [0.0] * 6, "dwel": 1.0}]),
                         st.just([{"pose": [0.0] * 6, "dwell": -1.0}]), a_string,
                         st.just([{"pose": [0.0] * 6, "limits": {"velocity": -1.0}}]))
    if kind == "made_for":
        return st.one_of(a_string, st.integers(), st.lists(st.integers(), min_size=1, max_size=2),
                         st.just(["task:0123"]), st.just(["optimizer:0123456789ab"]),
                         st.just(["task:0123456789AB"]),
                         st.just(["task:0123456789ab", "task:0123456789ab"]))
    if kind == "ref_points":
        return st.one_of(st.just([]), st.lists(bad_vector(3), min_size=1, max_size=3),
                         st.lists(st.lists(st.floats(-1e3, 0.0), min_size=3, max_size=3),
                                  min_size=1, max_size=2), a_string)
    if kind == "probability":
        return st.one_of(st.floats(min_value=1.0, exclude_min=True, max_value=1e9),
                         st.floats(max_value=0.0, exclude_max=True, min_value=-1e9),
                         nan, infinite, not_a_number)
    if kind == "bool":
        return st.one_of(st.integers(), st.floats(allow_nan=True), a_string,
                         st.lists(st.booleans(), max_size=2))
    if kind == "time_bounds":
        ordered = st.tuples(st.floats(-10.0, 100.0), st.floats(-10.0, 100.0))
        return st.one_of(ordered.filter(lambda b: not 0 < b[0] < b[1]).map(list),
                         bad_vector(2))
    if kind.startswith(("int:", "odd:")):
        lo, hi = (int(v) if v else None for v in kind.split(":")[1:])
        outside = [st.integers(min_value=-10**6, max_value=lo - 1)]
        if hi is not None:
            outside.append(st.integers(min_value=hi + 1, max_value=max(10**6, 2 * hi)))
        if kind.startswith("odd:"):
            outside.append(st.integers(lo // 2 + 1, hi // 2).map(lambda n: 2 * n))
        return st.one_of(*outside, st.floats(allow_nan=True), st.booleans(), a_string,
                         st.lists(st.integers(), max_size=2))
    raise AssertionError(kind)


@st.composite
def invalid_edits(draw):
    data = copy.deepcopy(DEFAULT)
    path = draw(st.sampled_from(sorted(KINDS)))
    if ".payload." in path:
        data["mechanism"]["payload"] = copy.deepcopy(PAYLOAD)
    value = draw(invalid_value(path))
    _set(data, path, value)
    return data, path, value


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(invalid_edits())
def test_an_invalid_value_is_refused_naming_its_key(case):
    data, path, value = case
    text = to_toml(data)
    with pytest.raises(UserError) as info:
        parse_config(text, "broken.toml")
    message = str(info.value)
    assert message.startswith("broken.toml: "), message
    assert path in message, (path, value, message)
    assert "\n" not in message


@settings(max_examples=100, deadline=None)
@given(st.sampled_from(sorted(KINDS)), st.text(min_size=1, max_size=6,
                                               alphabet="abcdefghijklmnopqrstuvwxyz_"))
def test_an_unknown_key_is_refused_naming_it(path, suffix):
    """A key next to a valid one, with a suffix added, is unknown; the message names it."""
    data = copy.deepcopy(DEFAULT)
    if ".payload." in path:
        data["mechanism"]["payload"] = copy.deepcopy(PAYLOAD)
    section, _, key = path.rpartition(".")
    bad = f"{section}.{key}{suffix}"
    assume(bad not in KINDS)
    _set(data, bad, 1)
    with pytest.raises(UserError) as info:
        parse_config(to_toml(data), "typo.toml")
    assert f"unknown key {bad}" in str(info.value)


# ---------------------------------------------------------------------------------------------
# decoding


_CONTROL_STRATEGIES: dict = {}


def _control_points(layout):
    """Every free control coordinate at its lower bound, its upper bound or between: one
    strategy per layout, built once (building hypothesis strategies per example was most of
    this file's time)."""
    key = (layout.lower[:6 * layout.n_free].tobytes(), layout.upper[:6 * layout.n_free].tobytes())
    if key not in _CONTROL_STRATEGIES:
        lo, hi = layout.lower, layout.upper
        _CONTROL_STRATEGIES[key] = st.tuples(*(
            st.one_of(st.just(float(lo[i])), st.just(float(hi[i])),
                      st.floats(float(lo[i]), float(hi[i])))
            for i in range(6 * layout.n_free)))
    return _CONTROL_STRATEGIES[key]


@st.composite
def decision_vectors(draw, layout):
    lo, hi = layout.lower, layout.upper
    n_ctrl = 6 * layout.n_free
    ctrl = list(draw(_control_points(layout)))
    t_lo, t_hi = float(lo[n_ctrl]), float(hi[n_ctrl])
    value = st.one_of(st.just(t_lo), st.just(t_hi), st.floats(t_lo, t_hi))
    if draw(st.booleans()):          # independent values: mostly distinct
        times = draw(st.lists(st.floats(t_lo, t_hi), min_size=layout.n_times,
                              max_size=layout.n_times, unique=draw(st.booleans())))
    else:                            # drawn from a small pool: repeated values
        pool = draw(st.lists(value, min_size=1, max_size=layout.n_times))
        times = draw(st.lists(st.sampled_from(pool), min_size=layout.n_times,
                              max_size=layout.n_times))
    return np.array(ctrl + times)


def _expected_smooth(times: np.ndarray, degree: int) -> bool:
    """Jerk bounded: every interior knot of multiplicity <= degree - 2 and below t_f."""
    interior, tf = times[:-1], times[-1]
    if len(interior) == 0:
        return True
    if interior[-1] >= tf:
        return False
    _, counts = np.unique(interior, return_counts=True)
    return bool(counts.max() <= degree - 2)


def test_the_default_layout_is_the_papers(problem):
    lay = problem.layout
    assert (lay.degree, lay.n_free, lay.n_times, lay.n_var) == (5, 5, 6, 36)


@settings(max_examples=300, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
@given(data=st.data())
def test_any_x_in_the_bounds_decodes_to_a_rest_to_rest_spline(problem, data):
    lay = problem.layout
    x = data.draw(decision_vectors(lay))
    k, n_free, nt = lay.degree, lay.n_free, lay.n_times
    assert np.all(x >= lay.lower) and np.all(x <= lay.upper)

    spline = decode(lay, x)
    knots = spline.knots[0]
    times = np.sort(x[6 * n_free:])
    tf = times[-1]
    assert len(knots) == 2 * (k + 1) + nt - 1
    assert np.all(np.diff(knots) >= 0), knots
    assert np.all(knots[:k + 1] == 0.0)
    assert np.all(knots[-(k + 1):] == tf)
    np.testing.assert_array_equal(knots[k + 1:-(k + 1)], spaced_knots(times[None], lay.min_gap)[0])
    # the decoding rule: every knot interval lasts at least min_gap * t_f
    assert np.all(np.diff(knots[k:-k]) >= lay.min_gap * tf * (1 - 1e-12)), knots
    assert spline.duration[0] == tf

    control = spline.control[0]
    assert control.shape == (n_free + 2 * REST_POINTS, 6)
    np.testing.assert_array_equal(control[:REST_POINTS], np.broadcast_to(lay.start, (3, 6)))
    np.testing.assert_array_equal(control[-REST_POINTS:], np.broadcast_to(lay.goal, (3, 6)))
    free = control[REST_POINTS:-REST_POINTS]
    np.testing.assert_array_equal(free, x[:6 * n_free].reshape(n_free, 6))
    box_lo = lay.lower[:6 * n_free].reshape(n_free, 6)
    box_hi = lay.upper[:6 * n_free].reshape(n_free, 6)
    assert np.all(free >= box_lo) and np.all(free <= box_hi)
    # the box is the one SPEC gives: between start and goal, coordinate by coordinate
    np.testing.assert_allclose(box_lo[0], np.minimum(lay.start, lay.goal))
    np.testing.assert_allclose(box_hi[0], np.maximum(lay.start, lay.goal))

    # every decoded spline is smooth (ties are spaced by the rule); with the times taken as
    # knots exactly, it would not always be
    assert bool(spline.smooth[0])
    event("raw knots smooth" if _expected_smooth(times, k) else "raw knots not smooth")
    event(f"{len(np.unique(times))} distinct time values")

    ev = problem.evaluate(x[None])
    F, U, E = ev.F[0], ev.utilisation[0], ev.energies[0]
    assert F[0] == tf
    assert np.all(np.isfinite(F)) and np.all(np.isfinite(E)), (x.tolist(), F, E)
    assert np.all(np.isfinite(U)), (x.tolist(), U)
    assert np.all(U >= 0) and F[1] >= 0 and F[2] >= 0
