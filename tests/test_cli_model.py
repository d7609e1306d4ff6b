"""End-to-end tests of the ``hexaplan`` command line, run as a user runs it: in a subprocess.

Covers ``hexaplan config`` (round trip through TOML), ``hexaplan check`` (SPEC's reference
figures), ``hexaplan evaluate`` (the trajectory CSV of a straight-line solution) and bad input
(SPEC "Command line": exit status 2, one line on stderr naming the problem, no traceback, no
output file left behind).
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest

from hexaplan.config import default_config_text, load_config, parse_config
from hexaplan.io import TRAJECTORY_COLUMNS

START_MM = [0.0, 1005.07, 0.0, 0.0, 0.0, 0.0]
GOAL_MM = [103.26, 1028.47, -6.18, 4.36, -2.58, 3.24]
START_LEGS = ["1312.99", "1312.90", "1312.90", "1312.99", "1312.73", "1312.73"]
GOAL_LEGS = ["1367.63", "1371.03", "1300.16", "1445.92", "1269.20", "1244.05"]


def hexaplan(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hexaplan.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def straight_line_solution(duration: float) -> dict:
    """SPEC solution record (mm, deg, s): five control points evenly spaced on the segment from
    start to goal, five evenly spaced interior knots."""
    ctrl = np.linspace(START_MM, GOAL_MM, 7)[1:-1]
    return {"control_points": ctrl.tolist(),
            "knots": [duration * i / 6 for i in range(1, 6)],
            "duration": duration}


def write_solution(folder: Path, duration: float = 30.0, name: str = "solution.json") -> Path:
    path = folder / name
    path.write_text(json.dumps(straight_line_solution(duration)), encoding="utf-8")
    return path


def config_with(line_pattern: str, replacement: str) -> str:
    """The default config with exactly one line (matched from its start) replaced."""
    text, count = re.subn(rf"(?m)^{line_pattern}", replacement, default_config_text())
    assert count == 1, f"pattern {line_pattern!r} matched {count} lines"
    return text


def files_in(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


# ---------------------------------------------------------------------------------------------
# hexaplan config


def test_config_prints_toml_that_reloads_to_the_default(tmp_path):
    proc = hexaplan("config", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""
    data = tomllib.loads(proc.stdout)
    assert {"mechanism", "limits", "task", "trajectory", "objectives", "optimizer"} <= set(data)
    assert data["limits"]["velocity"] == 15.0
    assert parse_config(proc.stdout, "printed.toml") == load_config()


def test_printed_config_is_accepted_as_a_config_file(tmp_path):
    path = tmp_path / "copy.toml"
    path.write_text(hexaplan("config", cwd=tmp_path).stdout, encoding="utf-8")
    proc = hexaplan("check", "--config", path, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "copy.toml" in proc.stdout


@pytest.mark.skipif(shutil.which("hexaplan") is None, reason="console script not on PATH")
def test_console_script_is_the_same_command(tmp_path):
    proc = subprocess.run(["hexaplan", "config"], cwd=tmp_path, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout == default_config_text()


# ---------------------------------------------------------------------------------------------
# hexaplan check


def test_check_shows_a_micrometre_move_in_significant_digits(tmp_path):
    """A 5 um move of the precision hexapod: the table, the time floor and the jerk floor name
    the travel with its significant digits (fixed decimals printed 0.00 and 0.01)."""
    from hexaplan.config import shipped_config_text

    text = shipped_config_text("precision").replace(
        "goal = [6.0, 103.0, -4.0, 3.0, -2.0, 4.0]", "goal = [0.005, 100.0, 0.0, 0.0, 0.0, 0.0]")
    assert "goal = [0.005, 100.0" in text
    (tmp_path / "micro.toml").write_text(text)
    proc = hexaplan("check", "--config", "micro.toml", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    rows = [line.split() for line in out.splitlines() if line.split()[:1] in (["1"], ["2"], ["3"],
                                                                            ["4"], ["5"], ["6"])]
    travels = [float(r[3]) for r in rows[:6]]
    assert max(travels) > 0 and all(t == 0 or len(r[3].strip("0.")) >= 4 for t, r in zip(travels, rows))
    time_line = next(line for line in out.splitlines() if line.startswith("lower bound on time"))
    shown = float(re.search(r"must travel (\S+) mm", time_line).group(1))
    assert shown == pytest.approx(max(travels), rel=1e-4), (time_line, travels)
    jerk_line = next(line for line in out.splitlines() if line.startswith("lower bound on max leg jerk"))
    floor, travel, duration = map(float, re.search(
        r": (\S+) mm/s\^3 \(32 \* (\S+) / (\S+)\^3\)", jerk_line).groups())
    assert floor == pytest.approx(32 * travel / duration**3, rel=5e-3), jerk_line   # 3 digits
    # shares of a limit below 0.1 % in significant digits, not "0.0%"
    use = re.search(r"^stroke use at the ends: (\S+)% of", out, re.M).group(1)
    assert float(use) > 0 and float(use) == pytest.approx(100 * max(travels) / 15.0, rel=0.05), use
    assert "0.0%" not in out, out


def _near_singular_goal(text: str, beta: float = 85.0) -> str:
    """The default task with its goal turned ``beta`` deg about y, on a machine whose stroke,
    force and time bounds allow it and whose only safety limit left is ``condition_number``."""
    goal = re.search(r"^goal = \[(.*)\]", text, re.M)
    values = goal.group(1).split(",")
    values[4] = f" {beta}"
    text = text.replace(goal.group(0), "goal = [" + ",".join(values) + "]")
    text = re.sub(r"^(base_joint_angle|platform_joint_angle|leg_clearance|leg_length) .*\n", "",
                  text, flags=re.M)
    return text.replace("stroke = 250.0", "stroke = 2000.0").replace(
        "force = 3500.0", "force = 100000.0")


def test_check_notes_a_path_near_a_singular_pose_without_a_conditioning_limit(tmp_path, capsys):
    """Without limits.condition_number nothing kept check from passing a goal 85 deg about y
    (condition number 31, static forces far above the start's) without a word; with the
    limit it is refused, and the default task (2.3) gets no note."""
    from hexaplan.cli import main
    from hexaplan.config import default_config_text

    text = _near_singular_goal(default_config_text())
    (tmp_path / "limited.toml").write_text(text)
    (tmp_path / "open.toml").write_text(re.sub(r"^condition_number .*\n", "", text, flags=re.M))
    assert main(["check", "--config", str(tmp_path / "open.toml")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"note: the straight path comes near a singular pose: the condition number "
                     r"of the scaled Jacobian reaches 3\d\.?\d* at the goal; .* no "
                     r"limits.condition_number keeps the motion away", out), out
    assert main(["check", "--config", str(tmp_path / "limited.toml")]) == 2
    assert "condition number" in capsys.readouterr().err
    assert main(["check"]) == 0
    assert "singular" not in capsys.readouterr().out


def test_check_prints_the_reference_figures(tmp_path):
    proc = hexaplan("check", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    out = proc.stdout
    for value in START_LEGS + GOAL_LEGS:
        assert value in out
    leg4 = next(line for line in out.splitlines() if line.split()[:1] == ["4"])
    assert leg4.split()[1:4] == ["1312.99", "1445.92", "132.93"]
    assert re.search(r"lower bound on time: 9\.74\d s", out), out
    assert "0.0197 mm/s^3" in out
    assert "task OK" in out


# ---------------------------------------------------------------------------------------------
# hexaplan evaluate


def read_csv(path: Path) -> tuple[list[str], np.ndarray]:
    with path.open(newline="", encoding="utf-8") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.mark.parametrize("duration", [30.0, 17.3333])
def test_evaluate_writes_the_trajectory_csv(tmp_path, duration):
    rate = 200
    sol = write_solution(tmp_path, duration)
    out = tmp_path / "traj.csv"
    proc = hexaplan("evaluate", sol, "--rate", rate, "--out", out, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stderr == ""

    header, rows = read_csv(out)
    assert header == TRAJECTORY_COLUMNS
    assert rows.shape == (math.ceil(duration * rate) + 1, len(TRAJECTORY_COLUMNS))
    t = rows[:, 0]
    assert t[0] == 0.0
    assert t[-1] == pytest.approx(duration, abs=1e-9)
    assert np.all(np.diff(t) > 0) and np.diff(t).max() <= 1.0 / rate + 1e-9
    np.testing.assert_allclose(rows[0, 1:7], START_MM, atol=1e-6)
    np.testing.assert_allclose(rows[-1, 1:7], GOAL_MM, atol=1e-6)
    len4 = rows[:, TRAJECTORY_COLUMNS.index("len4_mm")]
    assert len4[0] == pytest.approx(1312.99, abs=0.01)
    assert len4[-1] == pytest.approx(1445.92, abs=0.01)
    # rest to rest: every leg starts and ends with zero velocity
    vel = rows[:, [TRAJECTORY_COLUMNS.index(f"vel{i}_mm_s") for i in range(1, 7)]]
    np.testing.assert_allclose(vel[[0, -1]], 0.0, atol=1e-9)

    summary = proc.stdout
    # the spacing said is the spacing written (1 / rate only when the duration fits it)
    step = np.diff(t).mean()
    said = re.search(r"^(\d+) samples (?:at ([\d.]+) Hz|every ([\d.]+) ms \(evenly over "
                     r"([\d.]+) s, at least ([\d.]+) Hz\)) -> ", summary, re.M)
    assert said and int(said.group(1)) == len(rows), summary
    # SPEC's bare form records no config: the line says which machine judged it
    assert re.search(r"^machine\s+PAP: 6-UPU cabin assembly platform \(the embedded default: "
                     r"the file records no config; --config names its own\)$", summary, re.M), summary
    if said.group(2):
        assert float(said.group(2)) == rate and step == pytest.approx(1.0 / rate, rel=1e-9)
    else:
        assert float(said.group(3)) == pytest.approx(1e3 * step, rel=1e-5)
        assert float(said.group(4)) == pytest.approx(duration, rel=1e-5)
        assert float(said.group(5)) == rate
    assert str(out) in summary
    assert re.search(rf"duration\s+{duration:.4f} s", summary), summary
    assert re.search(r"energy\s+[\d.]+ J absolute, [\d.]+ J net, [\d.]+ J regenerative", summary)
    assert re.search(r"utilisation\s+stroke [\d.]+, velocity [\d.]+, acceleration [\d.]+, "
                     r"jerk [\d.]+, force [\d.]+", summary), summary
    assert re.search(r"^(feasible \(certified\); (binding limits?: \w+|no limit binds)|INFEASIBLE: \w+"
                     r"|NOT CERTIFIED: )", summary, re.M), summary
    assert re.search(r"certified\s+stroke [\d.]+, velocity [\d.]+", summary), summary
    # the summary describes the exported samples: its max leg jerk is the CSV's
    jerk = rows[:, [TRAJECTORY_COLUMNS.index(f"jerk{i}_mm_s3") for i in range(1, 7)]]
    printed = float(re.search(r"max leg jerk\s+(\S+) mm/s\^3", summary).group(1))
    assert printed == pytest.approx(np.abs(jerk).max(), rel=1e-5)


def test_an_infeasible_solution_is_told_where_it_exceeds_its_limits(tmp_path, capsys):
    """8 s for the default move is too fast (the floor is 9.745 s): the verdict is followed by
    a line per exceeded limit, with its peak, the leg and the time, as for a measured file."""
    from hexaplan.cli import main

    sol = write_solution(tmp_path, duration=8.0)
    assert main(["evaluate", str(sol), "--out", str(tmp_path / "fast.csv")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^INFEASIBLE: velocity reaches [\d.]+ of its limit$", out, re.M), out
    where = re.findall(r"^  exceeded      (\w+) reaches (-?[\d.]+) (\S+), ([\d.]+) of the limit, "
                       r"on leg (\d) at t = ([\d.]+) s; over it in (?:1 stretch|\d+ stretches) "
                       r"from t = ([\d.]+) s, ([\d.]+) s in all$", out, re.M)
    assert "velocity" in [w[0] for w in where], out
    header, rows = read_csv(tmp_path / "fast.csv")
    for name, value, unit, ratio, leg, t, first, total in where:
        column = {"velocity": "vel", "acceleration": "acc", "jerk": "jerk", "force": "force"}[name]
        col = header.index(next(h for h in header if h.startswith(f"{column}{leg}_")))
        at = int(np.argmin(np.abs(rows[:, 0] - float(t))))
        assert rows[at, col] == pytest.approx(float(value), rel=1e-4)
        assert 0.0 <= float(first) <= float(t) <= 8.0 and 0.0 < float(total) < 8.0


@pytest.mark.parametrize("knots, unbounded", [([7.5] * 5, "acceleration and jerk are"),
                                               ([5.0] + [7.5] * 4, "jerk is")])
def test_repeated_knots_say_why_the_motion_counts_as_unbounded(tmp_path, capsys, knots, unbounded):
    """Five (four) equal knots leave a quintic C^0 (C^1): its acceleration (jerk) counts as
    unbounded, and evaluate said "INFEASIBLE: acceleration reaches inf" with no word why."""
    from hexaplan.cli import main

    sol = tmp_path / "knots.json"
    sol.write_text(json.dumps(dict(straight_line_solution(15.0), knots=knots)), encoding="utf-8")
    assert main(["evaluate", str(sol), "--out", str(tmp_path / "k.csv")]) == 0
    out = capsys.readouterr().out
    count = knots.count(7.5)
    assert (f"note: the knot at t = 7.5 s is repeated {count} times: a degree-5 spline is only "
            f"C^{5 - count} there, so the {unbounded} taken as unbounded; spread the knots apart "
            "(at most 3 equal knots keep the jerk bounded)") in out, out
    assert main(["export", str(sol), "--rate", "100", "--out", str(tmp_path / "e.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"is repeated {count} times" in err, err
    assert not (tmp_path / "e.csv").exists()


def test_a_solution_longer_than_the_search_s_time_bounds_is_judged_with_a_note(tmp_path, capsys):
    """time_bounds bound the search, not the machine: a 70 s motion on the default [0.1, 60] s
    is judged on its limits (feasible), and the note says so."""
    from hexaplan.cli import main

    sol = write_solution(tmp_path, duration=70.0)
    assert main(["evaluate", str(sol), "--out", str(tmp_path / "long.csv")]) == 0
    out = capsys.readouterr().out
    assert "note: the motion lasts 70.0000 s, outside the config's trajectory.time_bounds [0.1, " \
           "60] s, which bound the search only: it is judged on the machine's limits" in out, out
    assert main(["evaluate", str(write_solution(tmp_path, 30.0, "ok.json")), "--out",
                 str(tmp_path / "ok.csv")]) == 0
    assert "time_bounds" not in capsys.readouterr().out


def test_evaluate_default_output_is_next_to_the_solution(tmp_path):
    sol = write_solution(tmp_path, 20.0, "move.json")
    proc = hexaplan("evaluate", sol.name, "--rate", 50, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    header, rows = read_csv(tmp_path / "move.csv")
    assert header == TRAJECTORY_COLUMNS and len(rows) == 20 * 50 + 1
    assert files_in(tmp_path) == {"move.json", "move.csv"}


def test_commands_that_print_no_machine_say_a_bare_file_was_judged_on_the_default(tmp_path, capsys):
    """plot and export judged a file in SPEC's bare form (no config) on the paper's machine
    without a word (evaluate's machine line said so): a user's motion for their own machine
    was certified and exported for another. The note comes after the work, so that a refusal
    stays the error's one line; a named config or one the file records gives no note."""
    from hexaplan.cli import main

    sol = write_solution(tmp_path, 30.0, "bare.json")
    note = ("hexaplan: note: bare.json records no config: judged on the embedded default "
            "(PAP: 6-UPU cabin assembly platform); --config names its own")
    for args in (["plot", str(sol), "--out", str(tmp_path / "figs")],
                 ["export", str(sol), "--rate", "100", "--out", str(tmp_path / "sp.csv")]):
        assert main(args) == 0
        assert capsys.readouterr().err.strip() == note
        assert main(args + ["--config", "pap"]) == 0
        assert "records no config" not in capsys.readouterr().err
    # refused: the error alone, no note
    assert main(["export", str(sol), "--rate", "0.001", "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hexaplan: error:"), err
    # refused as infeasible: the one line names the machine it was judged on (a user who
    # forgot --config read only "jerk reaches 10872 of its limit")
    fast = write_solution(tmp_path, 1.0, "fast.json")
    assert main(["export", str(fast), "--rate", "100", "--out", str(tmp_path / "y.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "fast.json is infeasible: " in err[0], err
    assert err[0].endswith("; fast.json records no config: judged on the embedded default "
                           "(PAP: 6-UPU cabin assembly platform); --config names its own"), err
    assert not (tmp_path / "y.csv").exists()


# ---------------------------------------------------------------------------------------------
# bad input: status 2, one line on stderr naming the problem, no traceback, nothing written


def _setup_missing(tmp):
    return ["evaluate", "missing.json"], r"missing\.json: .*no such"


def _setup_malformed(tmp):
    (tmp / "broken.json").write_text('{"control_points": [[0, 1005.07, 0, 0, 0', encoding="utf-8")
    return ["evaluate", "broken.json"], r"broken\.json: .*not valid JSON"


def _setup_four_rows(tmp):
    sol = straight_line_solution(30.0)
    sol["control_points"] = sol["control_points"][:4]
    (tmp / "four.json").write_text(json.dumps(sol), encoding="utf-8")
    return ["evaluate", "four.json"], (r"four\.json: has 4 free control points, the config it "
                                       r"is judged on 5 \(trajectory\.free_control_points\)")


def _setup_nan_duration(tmp):
    text = json.dumps(straight_line_solution(30.0)).replace('"duration": 30.0', '"duration": NaN')
    (tmp / "nan.json").write_text(text, encoding="utf-8")
    return ["evaluate", "nan.json"], r"nan\.json: duration .*nan"


def _setup_unsorted_knots(tmp):
    sol = straight_line_solution(30.0)
    sol["knots"] = [5.0, 4.0, 15.0, 20.0, 25.0]
    (tmp / "unsorted.json").write_text(json.dumps(sol), encoding="utf-8")
    return ["evaluate", "unsorted.json"], r"unsorted\.json: knots must satisfy"


def _config_case(name, pattern, replacement, message):
    def setup(tmp):
        write_solution(tmp)
        (tmp / name).write_text(config_with(pattern, replacement), encoding="utf-8")
        return ["evaluate", "solution.json", "--config", name], message
    return setup


def _setup_negative_rate(tmp):
    write_solution(tmp)
    return ["evaluate", "solution.json", "--rate", "-5"], r"--rate: .*positive.*-5"


BAD_INPUT = {
    "missing solution file": _setup_missing,
    "malformed JSON": _setup_malformed,
    "4 control-point rows": _setup_four_rows,
    "NaN duration in JSON": _setup_nan_duration,
    "unsorted knots": _setup_unsorted_knots,
    "NaN in a config value": _config_case(
        "nan.toml", r"velocity = 15\.0", "velocity = nan",
        r"nan\.toml: limits\.velocity must be a finite positive number, got nan$"),
    "NaN in a config vector": _config_case(
        "nanpose.toml", r"goal = \[103\.26", "goal = [nan",
        r"nanpose\.toml: task\.goal must be .*finite.*nan"),
    "unknown config key": _config_case(
        "typo.toml", r"velocity = 15\.0", "velocty = 15.0",
        r"typo\.toml: unknown key limits\.velocty \(did you mean limits\.velocity\?\)$"),
    "unknown config table": _config_case(
        "typo_table.toml", r"\[mechanism\.platform\]", "[mechanism.platfrom]",
        r"typo_table\.toml: unknown key mechanism\.platfrom .*mechanism\.platform\b"),
    "negative limit": _config_case(
        "negative.toml", r"velocity = 15\.0", "velocity = -15",
        r"negative\.toml: limits\.velocity must be a positive number, got -15$"),
    "zero limit": _config_case(
        "zero.toml", r"jerk = 150\.0", "jerk = 0",
        r"zero\.toml: limits\.jerk must be a positive number, got 0$"),
    "negative rate": _setup_negative_rate,
}


def assert_clean_failure(proc: subprocess.CompletedProcess, message: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stdout, proc.stderr)
    assert "Traceback" not in proc.stderr and "Traceback" not in proc.stdout
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert re.search(message, lines[0]), lines[0]


@pytest.mark.parametrize("case", list(BAD_INPUT))
def test_bad_input_fails_cleanly(tmp_path, case):
    args, message = BAD_INPUT[case](tmp_path)
    before = files_in(tmp_path)
    proc = hexaplan(*args, "--out", "out.csv", cwd=tmp_path)
    assert_clean_failure(proc, message)
    assert files_in(tmp_path) == before, "output left behind"


@pytest.mark.parametrize("case", [c for c in BAD_INPUT if "config" in c or "limit" in c])
def test_check_rejects_bad_config(tmp_path, case):
    args, message = BAD_INPUT[case](tmp_path)
    config = args[args.index("--config") + 1]
    before = files_in(tmp_path)
    proc = hexaplan("check", "--config", config, cwd=tmp_path)
    assert_clean_failure(proc, message)
    assert proc.stdout == ""
    assert files_in(tmp_path) == before


def test_negative_limit_message_is_exact(tmp_path):
    (tmp_path / "pap.toml").write_text(config_with(r"velocity = 15\.0", "velocity = -15"),
                                       encoding="utf-8")
    proc = hexaplan("check", "--config", "pap.toml", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip() == ("hexaplan: error: pap.toml: limits.velocity must be a positive "
                                   "number, got -15")


def test_missing_config_file(tmp_path):
    proc = hexaplan("check", "--config", "nowhere.toml", cwd=tmp_path)
    assert_clean_failure(proc, r"nowhere\.toml: no such config file")


@pytest.mark.parametrize("kind", ["existing folder", "parent is a file"])
def test_unwritable_output_fails_cleanly(tmp_path, kind):
    """An --out that cannot be written is bad input too (SPEC: exit 2, one line, no traceback).

    Fails at the time of writing: ``atomic_write``'s ``OSError`` (IsADirectoryError from
    ``os.replace``, FileExistsError from ``mkdir``) is not turned into a ``UserError``, so the
    command dies with a traceback and status 1.
    """
    write_solution(tmp_path)
    if kind == "existing folder":
        (tmp_path / "out").mkdir()
        target = "out"
    else:
        (tmp_path / "afile").write_text("x", encoding="utf-8")
        target = "afile/out.csv"
    before = files_in(tmp_path)
    proc = hexaplan("evaluate", "solution.json", "--rate", 10, "--out", target, cwd=tmp_path)
    assert_clean_failure(proc, r"out")
    assert files_in(tmp_path) == before


def _certificate(sampled, bound, names=("velocity", "force")):
    from types import SimpleNamespace

    from hexaplan.problem import Evaluation

    ev = Evaluation(F=np.zeros((1, 3)), utilisation=np.array([sampled], dtype=float),
                    energies=np.zeros((1, 3)), names=names)
    bound = np.asarray(bound, dtype=float)
    return SimpleNamespace(evaluation=ev, bound=bound, passed=bool((bound <= 1).all()),
                           worst=lambda: (names[int(np.argmax(bound))], float(bound.max())))


def test_the_binding_limit_is_judged_on_the_sampled_peak():
    """A loose certified bound near the limit does not make a far-off limit 'binding'; the
    figure shown beside a binding limit is its own certified bound."""
    from hexaplan.cli import _status

    assert _status(_certificate([0.99, 0.40], [0.999, 0.60])) == \
        "feasible (certified); binding limit: velocity (0.999)"
    assert _status(_certificate([0.70, 0.52], [0.75, 0.60])) == \
        "feasible (certified); no limit binds (largest: velocity 0.750 < 0.98)"
    # the largest certified bound on another limit than the largest sampled peak (a trial's
    # 6-3 machine: clearance certified at 0.925, sampled at 0.796, below the leg length's
    # 0.887): both are named, not the loose bound alone
    assert _status(_certificate([0.887, 0.796], [0.89, 0.925])) == (
        "feasible (certified); no limit binds (largest sampled peak: velocity 0.887 < 0.98; "
        "largest certified bound: force 0.925)")
    line = _status(_certificate([0.30, 0.52], [0.35, 0.993]))
    assert line.startswith("feasible (certified); no limit binds (largest sampled peak: force "
                           "0.520 < 0.98; largest certified bound: force 0.993)")
    # the binding limit's own bound, even when another limit's bound is larger
    assert _status(_certificate([0.985, 0.50], [0.99, 0.995])).endswith("velocity (0.990)")
    # several limits at the sampled peak: each is named, the closest first
    assert _status(_certificate([0.985, 0.999], [0.99, 0.9995])) == \
        "feasible (certified); binding limits: force (1.000), velocity (0.990)"


def test_every_binding_limit_of_an_extreme_is_named_the_closest_first():
    """The default run's fastest motion holds its velocity (0.99970) and its acceleration
    (0.99978) limit: summary.json, plan's table and the report named only the closest."""
    from hexaplan.problem import Evaluation

    ev = Evaluation(F=np.zeros((3, 3)), energies=np.zeros((3, 3)),
                    names=["velocity", "acceleration", "force"],
                    utilisation=np.array([[0.99970, 0.99978, 0.5], [0.2, 0.3, 0.1],
                                          [0.985, np.nan, 0.99]]))
    assert ev.binding_all() == [["acceleration", "velocity"], [], ["force", "velocity"]]
    assert ev.binding() == ["acceleration", None, "force"]
