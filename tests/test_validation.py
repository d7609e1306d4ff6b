"""Malformed input, case by case: every one ends cleanly (SPEC "Command line").

Each row of the table below is one bad input -- a config, a solution file or a command-line
value -- together with the key parts of the one-line message it must produce (the file, the
key's dotted path, what was expected). Every case runs the real command line
(:func:`hexaplan.cli.main` in this process, or a subprocess for a few) and checks:

* exit status 2;
* exactly one line on stderr, starting ``hexaplan: error:``, that matches every expected part;
* no ``Traceback`` anywhere;
* nothing left behind: the folder holds exactly the files it held before, unchanged, so in
  particular the ``--out`` target does not exist and no ``.*.tmp`` temporary remains.

The cases that do not duplicate ``tests/test_cli_model.py``: that file already covers a missing
solution file, truncated JSON, 4 control-point rows, a NaN duration, unsorted knots, NaN in
``limits.velocity`` and ``task.goal``, ``limits.velocty``, ``[mechanism.platfrom]``, a negative
velocity, a zero jerk and ``evaluate --rate -5``.
"""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from hexaplan.cli import main
from hexaplan.config import default_config_text

START_MM = [0.0, 1005.07, 0.0, 0.0, 0.0, 0.0]
GOAL_MM = [103.26, 1028.47, -6.18, 4.36, -2.58, 3.24]
# paper Table I (mm), read here independently of the package
BASE = np.array([[-512.65, 0.0, 1408.31], [-963.58, 0.0, 1147.96], [-963.58, 0.0, -1147.96],
                 [-512.65, 0.0, -1408.31], [1475.69, 0.0, -260.35], [1475.69, 0.0, 260.35]])
PLATFORM = np.array([[239.78, -233.70, 658.12], [-689.86, -233.70, 121.42],
                     [-689.86, -233.70, -121.42], [239.78, -233.70, -658.12],
                     [450.08, -233.70, -536.70], [450.08, -233.70, 536.70]])


# ---------------------------------------------------------------------------------------------
# helpers


def leg_lengths_mm(pose) -> np.ndarray:
    """Leg lengths (mm) of a pose (mm, deg): |p + R B_i - A_i|, R = Rz Ry Rx (scipy "xyz")."""
    pose = np.asarray(pose, dtype=float)
    R = Rotation.from_euler("xyz", pose[3:], degrees=True).as_matrix()
    return np.linalg.norm(pose[:3] + PLATFORM @ R.T - BASE, axis=1)


def stroke_message(label: str, pose, limit: float = 250.0) -> str:
    """The regex of the stroke message for ``task.<label>`` at ``pose`` (home = START_MM)."""
    stroke = np.abs(leg_lengths_mm(pose) - leg_lengths_mm(START_MM))
    leg = int(np.argmax(stroke))
    assert stroke[leg] > limit, "the test pose does not exceed the stroke limit"
    return (rf"task\.{label} needs {stroke[leg]:.1f} mm of stroke on leg {leg + 1}; "
            rf"the limit is {limit:g} mm$")


def config_with(*edits: tuple[str, str]) -> str:
    """The default config with each ``(pattern, replacement)`` applied to exactly one match
    (multi-line regex; ``pattern`` may span lines with ``(?s)``)."""
    text = default_config_text()
    for pattern, replacement in edits:
        text, count = re.subn(pattern, replacement, text, count=0, flags=re.M)
        assert count == 1, f"pattern {pattern!r} matched {count} times"
    return text


def without_table(name: str) -> tuple[str, str]:
    """An edit that removes the table ``[name]`` and its lines (up to the next table)."""
    return (rf"^\[{re.escape(name)}\][^\n]*\n(?:(?!\[)[^\n]*\n)*", "")


def line(key: str, value: str, old: str = r"[^\n#]*?") -> tuple[str, str]:
    """An edit that sets ``key = value`` on the (unique) line that assigns ``key``."""
    return (rf"^{re.escape(key)} = {old}(?=\s*(#|$))", f"{key} = {value}")


def straight_line(duration: float = 30.0) -> dict:
    ctrl = np.linspace(START_MM, GOAL_MM, 7)[1:-1]
    return {"control_points": ctrl.tolist(), "knots": [duration * i / 6 for i in range(1, 6)],
            "duration": duration}


def solution_text(**changes) -> str:
    sol = straight_line()
    for key, value in changes.items():
        if value is _DROP:
            del sol[key]
        else:
            sol[key] = value
    return json.dumps(sol)


_DROP = object()
GOOD_SOLUTION = json.dumps(straight_line())


@dataclass
class Case:
    argv: list[str]
    expect: list[str]
    """Regexes the one stderr line must match (after ``hexaplan: error: ``)."""
    files: dict[str, str | bytes | None] = field(default_factory=dict)
    """Files to create first (relative to the folder); None makes a folder."""
    subprocess: bool = False


def cfg_case(command: str, text: str, expect: list[str], *, name: str = "bad.toml",
             subprocess: bool = False) -> Case:
    """A bad config given to ``command`` (check, evaluate, plan or export)."""
    files: dict[str, str | bytes | None] = {name: text}
    if command == "check":
        argv = ["check", "--config", name]
    elif command == "evaluate":
        files["sol.json"] = GOOD_SOLUTION
        argv = ["evaluate", "sol.json", "--config", name, "--out", "out.csv"]
    elif command == "export":
        files["sol.json"] = GOOD_SOLUTION
        argv = ["export", "sol.json", "--config", name, "--rate", "100", "--out", "sp.csv"]
    elif command == "plan":
        argv = ["plan", "--config", name, "--out", "run", "--quiet", "--generations", "1",
                "--population", "4"]
    else:
        raise ValueError(command)
    return Case(argv, [re.escape(name) + ": "] + expect, files, subprocess)


def sol_case(command: str, text: str | bytes | None, expect: list[str], *,
             name: str = "sol.json", subprocess: bool = False) -> Case:
    """A bad solution file given to ``evaluate`` or ``export``."""
    files = {} if text is _DROP else {name: text}
    if command == "evaluate":
        argv = ["evaluate", name, "--out", "out.csv"]
    else:
        argv = ["export", name, "--rate", "100", "--out", "sp.csv"]
    return Case(argv, [re.escape(name) + ": "] + expect, files, subprocess)


def fake_run(front: str) -> dict[str, str | None]:
    """A folder that looks like a complete run: front.json (given), the default config.toml,
    a summary.json and the manifest that lists them (so select reads front.json itself)."""
    import hashlib

    files = {"front.json": front, "config.toml": default_config_text(), "summary.json": "{}"}
    manifest = {"hexaplan": "test", "complete": True, "files": {
        name: {"bytes": len(text.encode()), "sha256": hashlib.sha256(text.encode()).hexdigest()}
        for name, text in files.items()}}
    return {"run": None, **{f"run/{k}": v for k, v in files.items()},
            "run/manifest.json": json.dumps(manifest)}


NUM = r"-?[\d.]+"
GOAL_FAR = [403.26, 1028.47, -6.18, 4.36, -2.58, 3.24]        # the goal moved 300 mm along x
START_HIGH = [0.0, 1405.07, 0.0, 0.0, 0.0, 0.0]               # the start moved 400 mm up
ZERO_LEG_GOAL = list(BASE[0] - PLATFORM[0]) + [0.0, 0.0, 0.0]  # B_1 on A_1: leg 1 has length 0
FLAT_GOAL = [0.0, 233.70, 0.0, 0.0, 0.0, 0.0]                 # platform joints in the base plane


def pose_text(pose) -> str:
    return "[" + ", ".join(repr(round(float(v), 6)) for v in pose) + "]"


# ---------------------------------------------------------------------------------------------
# the table

CASES: dict[str, Case] = {
    # --- configs: unknown keys, one in every section, with the closest valid key suggested
    "unknown key in [mechanism]": cfg_case("check", config_with(
        (r'^euler = "xyz"', 'eular = "xyz"')),
        [r"unknown key mechanism\.eular \(did you mean mechanism\.euler\?\)$"]),
    "unknown key in [mechanism.platform]": cfg_case("check", config_with(
        (r"^mass = 447\.92", "mas = 447.92")),
        [r"unknown key mechanism\.platform\.mas \(did you mean mechanism\.platform\.mass\?\)$"]),
    "unknown key in [mechanism.lower_segment]": cfg_case("evaluate", config_with(
        (r"^inertia = 6\.85", "inertai = 6.85")),
        [r"unknown key mechanism\.lower_segment\.inertai "
         r"\(did you mean mechanism\.lower_segment\.inertia\?\)$"]),
    "unknown key in [mechanism.upper_segment]": cfg_case("check", config_with(
        (r"^center_of_mass = 350\.0", "center_of_mas = 350.0")),
        [r"unknown key mechanism\.upper_segment\.center_of_mas "
         r"\(did you mean mechanism\.upper_segment\.center_of_mass\?\)$"]),
    "unknown key in [mechanism.payload]": cfg_case("check", default_config_text() + (
        "\n[mechanism.payload]\nmasss = 1200.0\ncenter_of_mass = [0.0, 500.0, 0.0]\n"
        "inertia = [300.0, 300.0, 300.0]\n"),
        [r"unknown key mechanism\.payload\.masss \(did you mean mechanism\.payload\.mass\?\)$"]),
    "unknown key in [limits]": cfg_case("plan", config_with(
        (r"^stroke = 250\.0", "strok = 250.0")),
        [r"unknown key limits\.strok \(did you mean limits\.stroke\?\)$"]),
    "unknown key in [task]": cfg_case("check", config_with((r"^goal = ", "gaol = ")),
        [r"unknown key task\.gaol \(did you mean task\.goal\?\)$"]),
    "unknown key in [trajectory]": cfg_case("export", config_with(
        (r"^samples_per_interval = 9", "sample_per_interval = 9")),
        [r"unknown key trajectory\.sample_per_interval "
         r"\(did you mean trajectory\.samples_per_interval\?\)$"]),
    "unknown key in [objectives]": cfg_case("check", config_with(
        (r'^energy = "absolute"', 'enrgy = "absolute"')),
        [r"unknown key objectives\.enrgy \(did you mean objectives\.energy\?\)$"]),
    "unknown key in [optimizer]": cfg_case("plan", config_with(
        (r"^population = 180", "populaton = 180")),
        [r"unknown key optimizer\.populaton \(did you mean optimizer\.population\?\)$"]),
    "unknown section [optimiser]": cfg_case("check", config_with(
        (r"^\[optimizer\]", "[optimiser]")),
        [r"unknown key optimiser \(did you mean optimizer\?\)$"]),
    "unknown section with no close match": cfg_case("check", default_config_text() +
        "\n[wibble]\nx = 1\n", [r"unknown key wibble$"]),
    "table given as a plain value": cfg_case("check", config_with(
        without_table("mechanism.platform"), (r"^\[mechanism\]\n", "[mechanism]\nplatform = 5\n")),
        [r"mechanism\.platform must be a table, got 5$"]),
    # --- configs: wrong types
    "limit as a string": cfg_case("check", config_with(line("force", '"3500"')),
        [r"limits\.force must be a positive number, got '3500'$"]),
    "limit as a boolean": cfg_case("evaluate", config_with(line("jerk", "true")),
        [r"limits\.jerk must be a positive number, got true$"]),
    "name not a string": cfg_case("check", config_with(line("name", "5")),
        [r"mechanism\.name must be a string, got 5$"]),
    "refine not a boolean": cfg_case("plan", config_with(line("refine", '"yes"')),
        [r"optimizer\.refine must be true or false, got 'yes'$"]),
    "degree a float": cfg_case("check", config_with(line("degree", "5.0")),
        [r"trajectory\.degree must be an integer in \[3, 9\], got 5\.0$"]),
    "gravity with a string": cfg_case("check", config_with(
        line("gravity", '[0.0, "down", 0.0]')),
        [r"mechanism\.gravity must be a list of 3 finite numbers, got \[0\.0, 'down', 0\.0\]$"]),
    "section given as a number": cfg_case("check", "limits = 5\n" + config_with(
        without_table("limits")), [r"limits must be a table, got 5$"]),
    "seed negative": cfg_case("plan", config_with(line("seed", "-1")),
        [r"optimizer\.seed must be an integer >= 0, got -1$"]),
    # --- configs: limits that are not positive numbers
    "negative stroke": cfg_case("check", config_with(line("stroke", "-250")),
        [r"limits\.stroke must be a positive number, got -250$"]),
    "zero acceleration": cfg_case("export", config_with(line("acceleration", "0.0")),
        [r"limits\.acceleration must be a positive number, got 0$"]),
    "NaN force": cfg_case("check", config_with(line("force", "nan")),
        [r"limits\.force must be a finite positive number, got nan$"]),
    "infinite jerk": cfg_case("plan", config_with(line("jerk", "inf")),
        [r"limits\.jerk must be a finite positive number, got inf$"]),
    "minus infinite velocity": cfg_case("check", config_with(line("velocity", "-inf")),
        [r"limits\.velocity must be a finite positive number, got -inf$"]),
    "limit overflowing to inf": cfg_case("check", config_with(line("stroke", "1e400")),
        [r"limits\.stroke must be a finite positive number, got inf$"]),
    # --- configs: mass model
    "negative mass": cfg_case("check", config_with(line("mass", "-447.92", r"447\.92")),
        [r"mechanism\.platform\.mass must be a non-negative number, got -447\.92$"]),
    "negative inertia": cfg_case("check", config_with(
        line("inertia", "[-73.2, 143.3, 73.2]", r"\[73\.2, 143\.3, 73\.2\]")),
        [r"mechanism\.platform\.inertia must be", r"-73\.2"]),
    "negative segment COM distance": cfg_case("check", config_with(
        line("center_of_mass", "-400.0", r"400\.0")),
        [r"mechanism\.lower_segment\.center_of_mass must be a non-negative number, got -400$"]),
    # --- configs: poses and joints of the wrong shape
    "pose of 5 values": cfg_case("check", config_with(
        line("start", "[0.0, 1005.07, 0.0, 0.0, 0.0]")),
        [r"task\.start must be a list of 6 finite numbers, got \[0\.0, 1005\.07, 0\.0, 0\.0, 0\.0\]$"]),
    "pose of 7 values": cfg_case("plan", config_with(
        line("home", "[0.0, 1005.07, 0.0, 0.0, 0.0, 0.0, 0.0]")),
        [r"task\.home must be a list of 6 finite numbers"]),
    "pose not a list": cfg_case("check", config_with(line("goal", '"up there"')),
        [r"task\.goal must be a list of 6 finite numbers, got 'up there'$"]),
    "5 base joints": cfg_case("check", config_with(
        (r"^  \[-512\.65, 0\.00, -1408\.31\], ", "  ")),
        [r"mechanism\.base_joints must be a list of 6 points \[x, y, z\]"]),
    "a base joint of 2 coordinates": cfg_case("evaluate", config_with(
        (r"\[-963\.58, 0\.00, 1147\.96\]", "[-963.58, 0.00]")),
        [r"mechanism\.base_joints\[1\] \(joint 2\) must be a list of 3 finite numbers, got \[-963\.58, 0\.0\]$"]),
    "a platform joint with NaN": cfg_case("check", config_with(
        (r"\[450\.08, -233\.70, 536\.70\]", "[450.08, nan, 536.70]")),
        [r"mechanism\.platform_joints\[5\] \(joint 6\) must be a list of 3 finite numbers"]),
    # --- configs: geometry the task validation refuses
    "two coincident base joints": cfg_case("check", config_with(
        (r"\[-963\.58, 0\.00, -1147\.96\]", "[-963.58, 0.00, 1147.96]")),
        [r"mechanism\.base_joints: joints 2 and 3 coincide; each leg has a joint of its own"]),
    "two coincident platform joints": cfg_case("plan", config_with(
        (r"\[450\.08, -233\.70, 536\.70\]", "[450.08, -233.70, -536.70]")),
        [r"mechanism\.platform_joints: joints 5 and 6 coincide; .* 6-3 or 3-3 design"]),
    "goal beyond the stroke": cfg_case("check", config_with(
        line("goal", pose_text(GOAL_FAR))), [stroke_message("goal", GOAL_FAR)]),
    "goal beyond a smaller stroke limit": cfg_case("plan", config_with(
        line("stroke", "100.0")),
        # SPEC: leg 4 is 1312.99 mm at the start (home) and 1445.92 mm at the goal
        [r"task\.goal needs 132\.9 mm of stroke on leg 4; the limit is 100 mm$"]),
    "start beyond the stroke": cfg_case("evaluate", config_with(
        line("start", pose_text(START_HIGH))), [stroke_message("start", START_HIGH)]),
    "goal with a zero-length leg": cfg_case("check", config_with(
        line("goal", pose_text(ZERO_LEG_GOAL))), [r"task\.goal: leg 1 has zero length$"]),
    "singular goal (platform in the base plane)": cfg_case("check", config_with(
        line("goal", pose_text(FLAT_GOAL))),
        [r"task\.goal: the mechanism is singular at this pose"]),
    # --- configs: choices
    "euler with a repeated axis": cfg_case("check", config_with(line("euler", '"xxy"')),
        [r"mechanism\.euler must be one of 'xyx', 'xyz', ", r"got 'xxy'$"]),
    "euler as roll-pitch-yaw": cfg_case("plan", config_with(line("euler", '"rpy"')),
        [r"mechanism\.euler must be one of ", r"got 'rpy'$"]),
    "energy foo": cfg_case("check", config_with(line("energy", '"foo"')),
        [r"objectives\.energy must be one of 'absolute', 'net', 'regenerative', got 'foo'$"]),
    # --- configs: optimiser values
    "population 0": cfg_case("plan", config_with(line("population", "0")),
        [r"optimizer\.population must be an integer in \[4, 5000\], got 0$"]),
    "crossover 1.5": cfg_case("check", config_with(line("crossover", "1.5")),
        [r"optimizer\.crossover must be a number in \[0, 1\], got 1\.5$"]),
    "mutation negative": cfg_case("check", config_with(line("mutation", "-0.2")),
        [r"optimizer\.mutation must be a number in \[0, 1\], got -0\.2$"]),
    "bits 100": cfg_case("plan", config_with(line("bits", "100")),
        [r"optimizer\.bits must be an integer in \[4, 52\], got 100$"]),
    "algorithm ga": cfg_case("check", config_with(line("algorithm", '"ga"')),
        [r"optimizer\.algorithm must be one of 'aia', 'nsga2', got 'ga'$"]),
    "checkpoint_every 0": cfg_case("check", config_with(line("checkpoint_every", "0")),
        [r"optimizer\.checkpoint_every must be an integer >= 1, got 0$"]),
    # --- configs: trajectory settings
    "samples_per_interval even": cfg_case("check", config_with(line("samples_per_interval", "8")),
        [r"trajectory\.samples_per_interval must be an odd integer >= 3 \(Simpson's rule\), got 8$"]),
    "time_bounds reversed": cfg_case("check", config_with(line("time_bounds", "[60.0, 0.1]")),
        [r"trajectory\.time_bounds must be \[lo, hi\] with 0 < lo < hi \(s\), got \[60\.0, 0\.1\]$"]),
    "time_bounds from zero": cfg_case("evaluate", config_with(line("time_bounds", "[0.0, 60.0]")),
        [r"trajectory\.time_bounds must be \[lo, hi\] with 0 < lo < hi"]),
    # a trial: [0.02, 300000] passed check, then plan stopped after its search (its longest
    # motion could not be certified) and replaced an earlier run's checkpoint
    "time_bounds beyond an evaluation at 1 kHz": cfg_case(
        "plan", config_with(line("time_bounds", "[0.02, 300000.0]")),
        [r"trajectory\.time_bounds must be \[lo, hi\] within \[1e-06, 10000\] s \(a run's "
         r"report evaluates its extremes at 1 kHz.*got \[0\.02, 300000\.0\]$"]),
    "too few control points for the degree": cfg_case("check", config_with(
        line("degree", "9"), line("free_control_points", "3")),
        [r"trajectory\.free_control_points must be at least 4 for degree 9, got 3$"]),
    "negative control margin": cfg_case("check", config_with(line("control_margin", "-0.1")),
        [r"trajectory\.control_margin must be a non-negative number, got -0\.1$"]),
    # --- configs: missing parts, broken files
    "missing section [limits]": cfg_case("check", config_with(without_table("limits")),
        [r"missing section \[limits\]$"]),
    "missing section [mechanism.platform]": cfg_case("plan", config_with(
        without_table("mechanism.platform")), [r"missing section \[mechanism\.platform\]$"]),
    "missing key limits.force": cfg_case("check", config_with((r"^force = 3500\.0[^\n]*\n", "")),
        [r"missing key limits\.force$"]),
    "missing key task.goal": cfg_case("export", config_with((r"^goal = [^\n]*\n", "")),
        [r"missing key task\.goal$"]),
    "invalid TOML syntax": cfg_case("check", config_with(line("velocity", "= 15.0")),
        [r"not valid TOML"], subprocess=True),
    "duplicate TOML key": cfg_case("plan", config_with(
        (r"^velocity = 15\.0", "velocity = 15.0\nvelocity = 16.0")), [r"not valid TOML"]),
    "config not UTF-8": cfg_case("check", b"\xff\xfe[limits]\n", [r"cannot read config"]),
    "config path is a folder": Case(["check", "--config", "conf"], [r"conf: is a folder, not a config file"],
                                    {"conf": None}),
    # --- solution files
    "solution: empty file": sol_case("evaluate", "", [r"not valid JSON"], subprocess=True),
    "solution: plain text": sol_case("export", "control points: none", [r"not valid JSON"]),
    "solution: a JSON list": sol_case("evaluate", "[1, 2, 3]",
        [r"a solution must be a JSON object with control_points, knots and duration$"]),
    "solution: a JSON string": sol_case("export", '"hello"', [r"a solution must be a JSON object"]),
    "solution: missing knots": sol_case("evaluate", solution_text(knots=_DROP),
        [r"missing key knots$"]),
    "solution: missing duration": sol_case("export", solution_text(duration=_DROP),
        [r"missing key duration$"]),
    "solution: 6 control-point rows": sol_case("evaluate", solution_text(
        control_points=straight_line()["control_points"] + [START_MM]),
        [r"has 6 free control points, the config it is judged on 5"]),
    "solution: a row of 5 values": sol_case("export", solution_text(
        control_points=[START_MM[:5]] + straight_line()["control_points"][1:]),
        [r"control_points must be a list of 5 rows of 6 finite numbers"]),
    "solution: Infinity in a control point": sol_case("evaluate", solution_text(
        control_points=[[0.0, float("inf"), 0.0, 0.0, 0.0, 0.0]] + straight_line()["control_points"][1:]),
        [r"control_points must be a list of 5 rows of 6 finite numbers"]),
    "solution: NaN in the knots": sol_case("export", solution_text(
        knots=[float("nan"), 10.0, 15.0, 20.0, 25.0]),
        [r"knots must be a list of 5 finite numbers, got \[NaN, 10\.0"]),
    "solution: -Infinity duration": sol_case("evaluate", solution_text(duration=float("-inf")),
        [r"duration must be a finite number, got -inf$"]),
    "solution: first knot at zero": sol_case("evaluate", solution_text(
        knots=[0.0, 10.0, 15.0, 20.0, 25.0]), [r"knots must satisfy 0 < t_1 <= \.\.\. <= t_5 < duration"]),
    "solution: knots beyond the duration": sol_case("export", solution_text(
        knots=[5.0, 10.0, 15.0, 20.0, 35.0]),
        [r"knots must satisfy 0 < t_1 <= \.\.\. <= t_5 < duration, got "
         r"\[5\.0, 10\.0, 15\.0, 20\.0, 35\.0\] with duration 30$"]),
    "solution: last knot at the duration": sol_case("evaluate", solution_text(
        knots=[5.0, 10.0, 15.0, 20.0, 30.0]), [r"knots must satisfy .* with duration 30$"]),
    "solution: negative duration": sol_case("evaluate", solution_text(duration=-30.0),
        [r"duration must be a positive number \(s\), got -30$"]),
    "solution: zero duration": sol_case("export", solution_text(duration=0),
        [r"duration must be a positive number \(s\), got 0$"]),
    "solution: duration a string": sol_case("evaluate", solution_text(duration="30"),
        [r'duration must be a finite number, got "30"$']),
    "solution: duration a boolean": sol_case("export", solution_text(duration=True),
        [r"duration must be a positive number \(s\), got true$"]),
    "solution: knots a string": sol_case("evaluate", solution_text(knots="5,10,15,20,25"),
        [r'knots must be a list of 5 finite numbers, got "5,10,15,20,25"$']),
    "solution: a string in a control point": sol_case("export", solution_text(
        control_points=[["0", 1005.07, 0, 0, 0, 0]] + straight_line()["control_points"][1:]),
        [r"control_points must be a list of 5 rows of 6 finite numbers"]),
    "solution: strings in the knots": sol_case("evaluate", solution_text(
        knots=["5", "10", "15", "20", "25"]), [r"knots must be a list of 5 finite numbers"]),
    "solution: a boolean in the knots": sol_case("export", solution_text(
        knots=[True, 10.0, 15.0, 20.0, 25.0]), [r"knots must be a list of 5 finite numbers"]),
    "solution: duration 1e300": sol_case("evaluate", solution_text(
        duration=1e300, knots=[1e299, 2e299, 3e299, 4e299, 5e299]), [r"at most 1e\+09 in magnitude"],
        subprocess=True),
    "solution: file missing (export)": sol_case("export", _DROP, [r"no such solution file$"]),
    "solution: not UTF-8": sol_case("evaluate", b'{"knots": "\xff\xfe"}', [r"cannot read"]),
    # --- command-line values
    "export --rate -1": Case(["export", "sol.json", "--rate", "-1", "--out", "sp.csv"],
        [r"argument --rate: must be a positive number, got '-1'$"], {"sol.json": GOOD_SOLUTION}),
    "evaluate --rate nan": Case(["evaluate", "sol.json", "--rate", "nan", "--out", "out.csv"],
        [r"argument --rate: must be a finite positive number, got 'nan'$"], {"sol.json": GOOD_SOLUTION},
        subprocess=True),
    "export --rate inf": Case(["export", "sol.json", "--rate", "inf", "--out", "sp.csv"],
        [r"argument --rate: must be a finite positive number, got 'inf'$"], {"sol.json": GOOD_SOLUTION}),
    "evaluate --out a .json": Case(["evaluate", "sol.json", "--out", "out.JSON"],
        [r"out\.JSON: evaluate writes its trajectory table as CSV: give --out a \.csv name"],
        {"sol.json": GOOD_SOLUTION}),
    "evaluate --rate 0": Case(["evaluate", "sol.json", "--rate", "0", "--out", "out.csv"],
        [r"argument --rate: must be a positive number, got '0'$"], {"sol.json": GOOD_SOLUTION}),
    "export --rate fast": Case(["export", "sol.json", "--rate", "fast", "--out", "sp.csv"],
        [r"argument --rate: must be a positive number, got 'fast'$"], {"sol.json": GOOD_SOLUTION}),
    "export --rate 1e12 (more samples than memory)": Case(
        ["export", "sol.json", "--rate", "1e12", "--out", "sp.csv"], [r"rate"],
        {"sol.json": GOOD_SOLUTION}, subprocess=True),
    "evaluate --rate 1e12 (more samples than memory)": Case(
        ["evaluate", "sol.json", "--rate", "1e12", "--out", "out.csv"], [r"rate"],
        {"sol.json": GOOD_SOLUTION}, subprocess=True),
    "plan --generations -3": Case(["plan", "--out", "run", "--generations", "-3"],
        [r"argument --generations: must be an integer >= 0, got '-3'$"]),
    "plan --population 2": Case(["plan", "--out", "run", "--population", "2"],
        [r"argument --population: must be an integer >= 4, got '2'$"]),
    "plan --population 2.5": Case(["plan", "--out", "run", "--population", "2.5"],
        [r"argument --population: must be an integer >= 4, got '2\.5'$"]),
    "plan --seed x": Case(["plan", "--out", "run", "--seed", "x"],
        [r"argument --seed: must be an integer >= 0, got 'x'$"]),
    "plan --algorithm ga": Case(["plan", "--out", "run", "--algorithm", "ga"],
        [r"argument --algorithm: invalid choice: 'ga'"]),
    "plan --popsize (unknown option)": Case(["plan", "--out", "run", "--popsize", "10"],
        [r"unrecognized arguments: --popsize 10$"]),
    "plan --out an existing file": Case(["plan", "--out", "results", "--generations", "1"],
        [r"results: --out must be a folder, and this is a file$"], {"results": "my notes\n"}),
    "plan --resume in an empty folder": Case(
        ["plan", "--out", "empty", "--resume", "--quiet", "--generations", "1", "--population", "4"],
        [r"empty/checkpoint\.bin: no checkpoint to resume from"], {"empty": None}, subprocess=True),
    "plan --resume from a file that is not a checkpoint": Case(
        ["plan", "--out", "run", "--resume", "--quiet", "--generations", "1", "--population", "4"],
        [r"run/checkpoint\.bin: not a hexaplan checkpoint$"],
        {"run": None, "run/checkpoint.bin": "just some text\n"}, subprocess=True),
    "plan --config missing": Case(["plan", "--config", "nowhere.toml", "--out", "run"],
        [r"nowhere\.toml: no such config file$"]),
    "select --by foo": Case(["select", "run", "--by", "foo", "--out", "pick.json"],
        [r"--by must be one of min-time, min-energy, min-jerk, knee or weights=W1,W2,W3, "
         r"got 'foo'$"], fake_run("[]")),
    "select --by weights=1,2": Case(["select", "run", "--by", "weights=1,2", "--out", "pick.json"],
        [r"--by weights= needs three non-negative numbers, not all zero, got 'weights=1,2'$"],
        fake_run("[]")),
    "select --by weights=1,-1,1": Case(["select", "run", "--by", "weights=1,-1,1"],
        [r"--by weights= needs three non-negative numbers"], fake_run("[]")),
    "select --by weights=0,0,0": Case(["select", "run", "--by", "weights=0,0,0"],
        [r"--by weights= needs three non-negative numbers, not all zero"], fake_run("[]")),
    "select --by weights=a,b,c": Case(["select", "run", "--by", "weights=a,b,c"],
        [r"--by weights= needs three non-negative numbers"], fake_run("[]")),
    "select on a folder that is not a run": Case(["select", "notes", "--by", "knee", "--out",
        "pick.json"], [r"notes: not a hexaplan run folder"], {"notes": None, "notes/a.txt": "x"}),
    "select on a missing folder": Case(["select", "nowhere", "--by", "knee"],
        [r"nowhere: not a hexaplan run folder"]),
    "select on a front that is not a list": Case(["select", "run", "--by", "knee", "--out",
        "pick.json"], [r"front\.json: must hold a list of solutions$"], fake_run('{"a": 1}')),
    "select on a front that is not JSON": Case(["select", "run", "--by", "knee", "--out",
        "pick.json"], [r"front\.json: (not valid JSON|cannot read)"], fake_run("[{")),
    "select on an empty front": Case(["select", "run", "--by", "min-time", "--out", "pick.json"],
        [r"error: run: the front is empty"], fake_run("[]")),
    "select on a front member with a bad record": Case(["select", "run", "--by", "knee", "--out",
        "pick.json"], [r"front\.json\[0\]: missing key knots$"],
        fake_run(json.dumps([{"control_points": straight_line()["control_points"],
                              "duration": 30.0}]))),
    "export without --rate": Case(["export", "sol.json", "--out", "sp.csv"],
        [r"the following arguments are required: --rate$"], {"sol.json": GOOD_SOLUTION}),
    "export --format xml": Case(["export", "sol.json", "--rate", "100", "--format", "xml",
        "--out", "sp.xml"], [r"argument --format: invalid choice: 'xml'"],
        {"sol.json": GOOD_SOLUTION}),
    "report on a folder that is not a run": Case(["report", "notes"],
        [r"notes: not a hexaplan run folder"], {"notes": None}),
    "unknown command": Case(["frobnicate"], [r"invalid choice: 'frobnicate'"]),
    "no command": Case([], [r"the following arguments are required: command$"]),
}


# ---------------------------------------------------------------------------------------------
# the test


def snapshot(folder: Path) -> dict[str, str | None]:
    """Every file and folder below ``folder``, with a digest of each file's contents."""
    out: dict[str, str | None] = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        out[rel] = hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else None
    return out


def run_cli(case: Case, folder: Path, capsys, monkeypatch) -> tuple[int, str, str]:
    if case.subprocess:
        proc = subprocess.run([sys.executable, "-m", "hexaplan.cli", *case.argv], cwd=folder,
                              capture_output=True, text=True, timeout=120)
        return proc.returncode, proc.stdout, proc.stderr
    monkeypatch.chdir(folder)
    capsys.readouterr()
    status = main(list(case.argv))
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("name", list(CASES), ids=list(CASES))
def test_bad_input_ends_with_one_line_and_leaves_nothing(name, tmp_path, capsys, monkeypatch):
    case = CASES[name]
    for rel, content in case.files.items():
        path = tmp_path / rel
        if content is None:
            path.mkdir(parents=True, exist_ok=True)
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content, encoding="utf-8")
    before = snapshot(tmp_path)

    status, out, err = run_cli(case, tmp_path, capsys, monkeypatch)

    assert "Traceback" not in err and "Traceback" not in out, err
    assert status == 2, (status, out, err)
    lines = err.splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got {len(lines)}:\n{err}"
    message = lines[0]
    assert message.startswith("hexaplan: error: "), message
    for part in case.expect:
        assert re.search(part, message), f"{part!r} not in {message!r}"
    after = snapshot(tmp_path)
    assert not [p for p in after if Path(p).name.startswith(".") and p.endswith(".tmp")], after
    assert after == before, "files were written, changed or removed"


def test_a_resume_with_no_checkpoint_prints_its_one_line_alone(tmp_path, capsys):
    """It printed the run's header first, with the config's population and generations, as if
    the run were starting (a trial's new user): the refusal is the only output."""
    from hexaplan.cli import main

    (tmp_path / "empty").mkdir()
    assert main(["plan", "--out", str(tmp_path / "empty"), "--resume", "--quiet"]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.count("\n") == 1 and "no checkpoint to resume from" in err, (out, err)
    assert list((tmp_path / "empty").iterdir()) == []


def test_the_table_is_large_and_covers_every_command():
    assert len(CASES) >= 30
    commands = {c.argv[0] for c in CASES.values() if c.argv}
    assert {"check", "evaluate", "plan", "select", "export", "report"} <= commands


def test_every_config_section_has_an_unknown_key_case():
    sections = ["mechanism", "mechanism.platform", "mechanism.lower_segment",
                "mechanism.upper_segment", "mechanism.payload", "limits", "task", "trajectory",
                "objectives", "optimizer"]
    for section in sections:
        assert f"unknown key in [{section}]" in CASES, section


def test_the_independent_leg_lengths_match_the_spec():
    """The stroke cases' expected figures come from this helper: it must give SPEC's lengths."""
    np.testing.assert_allclose(leg_lengths_mm(START_MM),
                               [1312.99, 1312.90, 1312.90, 1312.99, 1312.73, 1312.73], atol=0.006)
    np.testing.assert_allclose(leg_lengths_mm(GOAL_MM),
                               [1367.63, 1371.03, 1300.16, 1445.92, 1269.20, 1244.05], atol=0.006)


def test_a_non_finite_number_is_named_for_being_infinite():
    """An infinity or NaN is refused as not finite (its sign is not what is wrong with it)."""
    from hexaplan.text import expected_number

    assert expected_number("positive") == "a positive number"
    assert expected_number("positive", -3.0) == "a positive number"
    assert expected_number("positive", float("inf")) == "a finite positive number"
    assert expected_number("positive", float("-inf")) == "a finite positive number"
    assert expected_number("nonnegative", float("nan")) == "a finite non-negative number"
    assert expected_number("finite", float("inf")) == "a finite number"
    assert expected_number("positive", "fast") == "a positive number"


def test_a_malformed_solution_is_refused_before_the_task_is_checked(tmp_path, monkeypatch):
    """The solution file's own fields are read first: a malformed motion is refused without
    the task's checks, which start the compiled kernels (about a second in a new process)."""
    import hexaplan.solutions
    from hexaplan.errors import UserError

    checked = []
    monkeypatch.setattr(hexaplan.solutions, "validate_task", lambda *a: checked.append(a))
    bad = tmp_path / "four.json"
    bad.write_text(json.dumps({"control_points": [START_MM] * 4, "knots": [1, 2, 3, 4, 5],
                               "duration": 6.0}), encoding="utf-8")
    with pytest.raises(UserError, match="has 4 free control points"):
        hexaplan.solutions.open_solution(bad)
    assert checked == []
    good = tmp_path / "five.json"
    good.write_text(json.dumps({"control_points": [START_MM] * 5, "knots": [1, 2, 3, 4, 5],
                                "duration": 6.0}), encoding="utf-8")
    opened = hexaplan.solutions.open_solution(good)
    assert len(checked) == 1 and opened.spline.duration[0] == 6.0


def test_a_home_pose_outside_the_legs_hard_stops_is_noted():
    """A trial's task.home had legs of 759 and 755 mm against an extended stop of 750 mm, its
    start and goal inside the range: check said nothing, and the stroke was counted from a
    pose the legs cannot take."""
    from hexaplan.config import parse_config, shipped_config_text
    from hexaplan.plausibility import config_notes

    text = shipped_config_text("precision")
    assert not [n for n in config_notes(parse_config(text, "p.toml")) if "task.home" in n]
    moved = text.replace("home = [0.0, 100.0,", "home = [0.0, 109.0,").replace(
        "leg_length = [96.0, 124.0]", "leg_length = [96.0, 117.5]")
    notes = [n for n in config_notes(parse_config(moved, "p.toml")) if "task.home" in n]
    assert len(notes) == 1 and re.match(r"task.home puts leg \d at 117\.\d+ mm, outside "
                                        r"limits.leg_length \[96, 117\.5\] mm", notes[0]), notes
