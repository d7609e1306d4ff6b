"""Other machines, end to end (SPEC "Other machines": any machine, any task).

* ``plan``, ``select``, ``export``, ``evaluate`` and ``report`` run through
  :func:`hexaplan.cli.main` without a traceback on both shipped example machines
  (``simulator``, ``precision``) and on three machines generated here, with the platform joints
  in the platform frame's plane (y = 0 in {M}) at 0.3 m, 3 m and 10 m base radius (limits and
  masses to match), on small budgets (population 24, 6 generations);
* the fastest certified motion of each run is within 5 % of ``check``'s lower bound on time;
* the hypervolume is in [0, 1]; the reference (Table III) comparison appears only for a config
  with ``[reference]`` (the default), in summary.json, report.html and the printed tables;
* random in-bounds decision vectors (ties, equal time values, values at the bounds) on a
  machine with planar joints never make ``problem.evaluate`` raise and never score NaN;
* a solution evaluated on another machine says so in one line on stderr; evaluated on its own
  machine it gives the run folder's numbers;
* ``plan`` that finds nothing feasible exits 3, names the violated constraint, writes
  summary.json with ``nothing_feasible`` and no ``trajectories/``.

The runs are shared by the tests of this module (one per machine). The full runs are ``slow``;
the fast suite runs every command on the 3 m machine with the refinement off.
"""

from __future__ import annotations

import contextlib
import io
import json
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hexaplan.cli import NOTHING_FEASIBLE, main
from hexaplan.config import default_config_text, load_config, parse_config, shipped_config_text
from hexaplan.dynamics import static_forces
from hexaplan.errors import UserError
from hexaplan.io import solution_to_dict
from hexaplan.kinematics import leg_lengths
from hexaplan.mechanism import build_mechanism
from hexaplan.problem import make_problem
from hexaplan.reference import reference_points
from hexaplan.task import analyse_task
from hexaplan.units import pose_to_si

from tomltext import toml_text

POPULATION, GENERATIONS = 24, 6
TIME_GAP = 0.05
"""The fastest certified motion may be at most this much slower than the lower bound."""


# ---------------------------------------------------------------------------------------------
# machines


def ring(radius_mm: float, angles_deg, y: float = 0.0) -> list[list[float]]:
    a = np.radians(np.asarray(angles_deg, dtype=float))
    return [[float(radius_mm * np.cos(t)), y, float(radius_mm * np.sin(t))] for t in a]


def planar_machine(r: float) -> dict:
    """A 6-6 machine of base radius ``r`` (m), both joint sets in their frame's plane (the
    platform frame's origin at the centre of its joints, so y = 0 for every B_i): platform
    radius 0.6 r, home 1.1 r above the base; masses grow as r^3 (8 kg at 0.3 m, 300 t at
    10 m), speeds as sqrt(r), accelerations stay at 0.25 g, jerks fall as 1/sqrt(r); the force
    limit is 8 times the static force at home, the longest duration 8 times the task's
    lower bound on time."""
    R, m, h = 1000.0 * r, 300.0 * r**3, 1100.0 * r
    data = {
        "mechanism": {
            "name": f"planar 6-6, {r:g} m base radius",
            "euler": "xyz",
            "gravity": [0.0, -9.81, 0.0],
            "base_joints": ring(R, [-12, 12, 108, 132, 228, 252]),
            "platform_joints": ring(0.6 * R, [-48, 48, 72, 168, 192, 288]),
            "leg_diameter": 0.05 * R,
            "platform": {"mass": m, "center_of_mass": [0.0, 0.1 * R, 0.0],
                         "inertia": [m * (0.6 * r) ** 2 / 4, m * (0.6 * r) ** 2 / 2,
                                     m * (0.6 * r) ** 2 / 4]},
            "lower_segment": {"mass": 0.04 * m, "center_of_mass": 0.3 * h,
                              "inertia": 0.04 * m * (0.6 * r) ** 2 / 12},
            "upper_segment": {"mass": 0.015 * m, "center_of_mass": 0.25 * h,
                              "inertia": 0.015 * m * (0.5 * r) ** 2 / 12},
        },
        "limits": {"stroke": 0.2 * R, "velocity": 250.0 * np.sqrt(r), "acceleration": 2500.0,
                   "jerk": 25000.0 / np.sqrt(r), "force": 1e11, "base_joint_angle": 45.0,
                   "platform_joint_angle": 45.0, "leg_clearance": 0.01 * R,
                   "condition_number": 20.0},
        "task": {"home": [0.0, h, 0.0, 0.0, 0.0, 0.0], "start": [0.0, h, 0.0, 0.0, 0.0, 0.0],
                 "goal": [0.06 * R, h + 0.04 * R, -0.04 * R, 3.0, -2.0, 5.0]},
        "trajectory": {"time_bounds": [0.05, 1000.0]},
    }
    config = parse_config(toml_text(data), "planar.toml")
    mech = build_mechanism(config)
    home = pose_to_si(data["task"]["home"])
    lengths = leg_lengths(mech, home) * 1000.0
    data["limits"]["leg_length"] = [float(0.75 * lengths.min()), float(1.25 * lengths.max())]
    data["limits"]["force"] = float(8.0 * np.abs(static_forces(mech, home)).max())
    data["trajectory"]["time_bounds"] = [0.05, round(8.0 * analyse_task(config, mech).min_time, 3)]
    return data


MACHINES = {
    "simulator": None,
    "precision": None,
    "planar-3m": 3.0,
    "planar-0.3m": 0.3,
    "planar-10m": 10.0,
}
SLOW = set(MACHINES)
"""The full runs (refinement on) are all in the slow suite; the fast suite runs every command
on the 3 m machine with the refinement off (:func:`test_every_command_runs_on_another_machine`)."""
QUICK = "planar-3m"


def machine_params():
    return [pytest.param(name, marks=pytest.mark.slow) if name in SLOW else name
            for name in MACHINES]


def config_argument(name: str, folder: Path) -> str:
    """``--config`` for a machine: a shipped name, or a config file written here."""
    r = MACHINES[name]
    if r is None:
        return name
    path = folder / f"{name}.toml"
    path.write_text(toml_text(planar_machine(r)), encoding="utf-8")
    return str(path)


def cli(*argv) -> tuple[int, str, str]:
    """Run ``hexaplan`` in this process: (exit status, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main([str(a) for a in argv])
    return rc, out.getvalue(), err.getvalue()


def assert_clean(rc, out, err, status=0):
    assert "Traceback" not in out + err, out + err
    assert rc == status, (rc, out, err)


_RUNS: dict = {}


@pytest.fixture(scope="module")
def workdir(tmp_path_factory):
    return tmp_path_factory.mktemp("machines")


def planned(name: str, workdir: Path, quick: bool = False) -> dict:
    """Plan, select, export, evaluate and report on one machine (once per module); ``quick``:
    with the refinement off and a smaller search."""
    key = (name, quick)
    if key in _RUNS:
        return _RUNS[key]
    folder = workdir / (name + ("-quick" if quick else ""))
    folder.mkdir()
    config = config_argument(name, folder)
    run = folder / "run"
    budget = (["--population", 16, "--generations", 3, "--no-refine"] if quick
              else ["--population", POPULATION, "--generations", GENERATIONS])
    # the figures and report.html come from the `report` step below (drawn once, not twice)
    steps = {"plan": cli("plan", "--config", config, "--out", run, *budget, "--quiet",
                         "--no-report")}
    selected = folder / "selected.json"
    steps["select"] = cli("select", run, "--by", "min-time", "--out", selected)
    steps["export"] = cli("export", selected, "--rate", 250, "--out", folder / "setpoints.csv")
    steps["evaluate"] = cli("evaluate", selected, "--rate", 500, "--out", folder / "selected.csv")
    steps["report"] = cli("report", run)
    _RUNS[key] = {"config": config, "run": run, "folder": folder, "steps": steps,
                  "summary": json.loads((run / "summary.json").read_text())}
    return _RUNS[key]


# ---------------------------------------------------------------------------------------------
# end to end


def test_every_machine_has_planar_platform_joints_and_passes_check(tmp_path):
    for name, r in MACHINES.items():
        data = planar_machine(r) if r is not None else tomllib.loads(shipped_config_text(name))
        B = np.asarray(data["mechanism"]["platform_joints"])
        assert np.all(B[:, 1] == 0.0), name
        assert np.allclose(B.mean(axis=0), 0.0, atol=1e-3), name        # {M} at their centre
        rc, out, err = cli("check", "--config", config_argument(name, tmp_path))
        assert_clean(rc, out, err)
        assert "task OK" in out


def assert_every_command_ran(result: dict) -> None:
    for step, (rc, out, err) in result["steps"].items():
        assert "Traceback" not in out + err, (step, out, err)
        assert rc == 0, (step, rc, out, err)
    run, folder = result["run"], result["folder"]
    for item in ("front.csv", "front.json", "summary.json", "config.toml", "history.csv",
                 "report.html", "trajectories/min_time.json", "trajectories/min_time.csv"):
        assert (run / item).exists(), item
    assert (folder / "setpoints.csv").stat().st_size > 0
    assert (folder / "selected.csv").stat().st_size > 0
    assert "feasible (certified)" in result["steps"]["evaluate"][1]
    assert result["summary"]["front_size"] > 0
    # each extreme's file carries its certificate: the grid, the sampled peaks, the bounds
    for extreme in ("min_time", "min_energy", "min_jerk"):
        record = json.loads((run / "trajectories" / f"{extreme}.json").read_text())
        cert = record["certification"]
        assert cert["passed"] is True and cert["samples"] >= 2 and cert["max_spacing_s"] > 0
        assert cert["certified_utilisation"] == record["certified_utilisation"]
        assert max(cert["certified_utilisation"].values()) <= 1.0
        # its table's rate is that of its rows (a motion under 2 s has 2000, above 1 kHz)
        times = np.loadtxt(run / "trajectories" / f"{extreme}.csv", delimiter=",",
                           skiprows=1, usecols=0)
        table = record["trajectory_csv"]
        assert table["samples"] == len(times) >= 2000
        assert table["rate_hz"] == pytest.approx(1.0 / np.diff(times).mean(), rel=1e-9)


def assert_no_reference(result: dict) -> None:
    summary = result["summary"]
    assert 0.0 <= summary["hypervolume"] <= 1.0
    assert summary["hypervolume"] > 0.0
    assert "reference" not in summary
    assert "reference" not in summary["config"]
    html = (result["run"] / "report.html").read_text(encoding="utf-8")
    assert "beside this front" not in html and "Table III" not in html
    printed = result["steps"]["plan"][1]
    assert "beside hexaplan" not in printed and "Table III" not in printed


@pytest.mark.parametrize("name", machine_params())
def test_every_command_runs_end_to_end(name, workdir):
    assert_every_command_ran(planned(name, workdir))


def test_every_command_runs_on_another_machine(workdir):
    """The fast suite's machine other than the paper's: plan (search and certification), select,
    export, evaluate and report, with nothing of the paper's in what they write."""
    result = planned(QUICK, workdir, quick=True)
    assert_every_command_ran(result)
    assert_no_reference(result)


GAP_XFAIL: dict[str, str] = {}
"""Machines expected to miss the 5 % (none: the shipped example machines use 8 free control
points, which bring their fastest motion within about 2 % of the floor)."""


def gap_params():
    out = []
    for name in MACHINES:
        marks = [pytest.mark.slow] if name in SLOW else []
        if name in GAP_XFAIL:
            marks.append(pytest.mark.xfail(strict=True, reason=GAP_XFAIL[name]))
        out.append(pytest.param(name, marks=marks))
    return out


@pytest.mark.parametrize("name", gap_params())
def test_fastest_certified_motion_is_near_the_lower_bound(name, workdir):
    summary = planned(name, workdir)["summary"]
    floor = summary["lower_bounds"]["time_s"]
    fastest = summary["extremes"]["min_time"]["time_s"]
    assert fastest >= floor * (1 - 1e-9)                      # nothing beats the lower bound
    assert fastest <= (1 + TIME_GAP) * floor, (
        f"{name}: fastest certified motion {fastest:.4f} s is {100 * (fastest / floor - 1):.1f} % "
        f"above the lower bound {floor:.4f} s at population {POPULATION}, {GENERATIONS} generations")


@pytest.mark.parametrize("name", machine_params())
def test_hypervolume_in_unit_interval_and_no_reference_without_one(name, workdir):
    assert_no_reference(planned(name, workdir))


@pytest.mark.slow
def test_reference_comparison_present_for_the_default(tmp_path):
    """The default config carries the paper's ten Table III points (a tiny budget: only the
    presence of the comparison is in question here)."""
    run = tmp_path / "run"
    rc, out, err = cli("plan", "--out", run, "--population", 8, "--generations", 1,
                       "--no-refine", "--quiet")
    assert_clean(rc, out, err)
    summary = json.loads((run / "summary.json").read_text())
    assert summary["reference"]["label"] == "paper Table III"
    assert len(summary["reference"]["points"]) == 10
    assert 0.0 <= summary["hypervolume"] <= 1.0
    html = (run / "report.html").read_text(encoding="utf-8")
    assert "paper Table III beside this front" in html
    assert "paper Table III beside hexaplan" in out


def test_a_copy_of_the_paper_config_with_another_problem_is_not_compared_with_table_iii(tmp_path):
    """`hexaplan config > mine.toml` copies the [reference] too: with another goal, machine,
    limit or energy the paper's solutions are not this problem's, so they are left out (a
    note says so); without made_for they are compared whatever the config."""
    from hexaplan.config import made_for, parse_config, reference_mismatch
    from hexaplan.plausibility import setting_notes
    from hexaplan.reference import comparison

    text = shipped_config_text()
    default = load_config()
    assert default.reference.made_for == made_for(default), (
        "the paper config's [reference] made_for no longer matches its sections' digests "
        "(a change of the config schema?): update src/hexaplan/data/pap.toml")
    assert reference_mismatch(default) == [] and len(reference_points(default)) == 10
    F = np.array([[9.9, 600.0, 0.05]])
    changes = {"task": ("goal = [103.26, 1028.47", "goal = [90.0, 1028.47"),
               "mechanism": ("mass = 447.92", "mass = 500.0"),
               "limits": ("velocity = 15.0", "velocity = 14.0"),
               "objectives": ("energy = \"absolute\"", "energy = \"net\"")}
    for section, (old, new) in changes.items():
        assert old in text, old
        config = parse_config(text.replace(old, new, 1), "mine.toml")
        assert reference_mismatch(config) == [section]
        assert len(reference_points(config)) == 0 and comparison(config, F) is None
        assert any(f"made for another problem (this config's [{section}] differs from theirs)" in n
                   for n in setting_notes(config)), setting_notes(config)
    # the trajectory and the optimiser are not the problem: still compared
    same = parse_config(text.replace("population = 180", "population = 40"), "mine.toml")
    assert reference_mismatch(same) == [] and comparison(same, F) is not None
    # without made_for: compared whatever the config
    lines = [line for line in text.replace(changes["task"][0], changes["task"][1]).splitlines()
             if not line.startswith(("made_for", '            "objectives:'))]
    anyway = parse_config("\n".join(lines), "mine.toml")
    assert anyway.reference.made_for == () and len(reference_points(anyway)) == 10
    # a config without made_for has the digest it had before made_for existed (the solution
    # files of earlier releases record such digests)
    from hexaplan.config import config_dict

    assert "made_for" not in config_dict(anyway)["reference"]
    # the command says it
    path = tmp_path / "mine.toml"
    path.write_text(text.replace(*changes["task"]), encoding="utf-8")
    rc, out, err = cli("check", "--config", path)
    assert rc == 0 and "this config's [task] differs from theirs" in out + err


@pytest.mark.parametrize("entries, needle", [
    ('"task"', r'reference\.made_for must be a list of strings "section:digest"'),
    ('["task:123"]', r'reference\.made_for\[0\] must be "section:digest", .*got .task:123.$'),
    ('["trajectory:0123456789ab"]', r"reference\.made_for\[0\] must be .*got .trajectory:"),
    ('["task:0123456789ab", "task:0123456789ab"]', r"made_for\[1\]: section task appears twice")])
def test_a_malformed_made_for_is_refused(entries, needle):
    from hexaplan.config import parse_config

    text = shipped_config_text()
    start = text.index("made_for = [")
    end = text.index("]", start) + 1
    with pytest.raises(UserError, match=needle):
        parse_config(text[:start] + f"made_for = {entries}" + text[end:], "mine.toml")


# ---------------------------------------------------------------------------------------------
# a solution on its own machine and on another


def test_solution_on_its_own_machine_gives_the_run_folders_numbers(workdir):
    result = planned(QUICK, workdir, quick=True)     # planned by the test above already
    sol = result["run"] / "trajectories" / "min_time.json"
    record = json.loads(sol.read_text())
    rc, out, err = cli("evaluate", sol, "--out", result["folder"] / "own.csv")
    assert_clean(rc, out, err)
    assert "note:" not in err                                # its own machine: nothing to say
    values = dict(re.findall(r"^(duration|max leg jerk)\s+(\S+)", out, flags=re.M))
    energy = re.search(r"^energy\s+(\S+) J absolute", out, flags=re.M).group(1)
    obj = record["objectives"]
    assert float(values["duration"]) == pytest.approx(obj["time_s"], rel=1e-5)
    assert float(values["max leg jerk"]) == pytest.approx(obj["max_jerk_mm_s3"], rel=1e-5)
    assert float(energy) == pytest.approx(obj["energy_J"], rel=1e-4)
    line = next(l for l in out.splitlines() if l.startswith("certified "))
    certified = dict(re.findall(r"(\w+) (\d+\.\d+|inf)", line))
    for key, value in record["certified_utilisation"].items():
        assert float(certified[key]) == pytest.approx(value, abs=6e-4), key
    # the same member in front.json
    front = json.loads((result["run"] / "front.json").read_text())
    member = front[record["front_index"]]
    assert member["objectives"] == record["objectives"]


def test_solution_on_another_machine_says_so(tmp_path, config):
    """A solution planned for the default machine, judged on a heavier variant of it (a note
    names what differs), and on the precision hexapod, whose task differs (refused: the same
    control points would be another motion there)."""
    problem = make_problem(config, build_mechanism(config))
    lay = problem.layout
    free = lay.start + np.linspace(0.2, 0.8, lay.n_free)[:, None] * (lay.goal - lay.start)
    x = np.concatenate([free.ravel(), np.linspace(10.0, 60.0, lay.n_times)])
    sol = tmp_path / "default.json"
    sol.write_text(json.dumps(solution_to_dict(problem, x, config=config)), encoding="utf-8")
    text = default_config_text().replace("mass = 447.92", "mass = 600.0", 1)
    text = re.sub(r'(?m)^name = ".*"', 'name = "PAP, heavier cabin"', text, count=1)
    other = tmp_path / "heavier.toml"
    other.write_text(text, encoding="utf-8")
    # a 60 s motion: at 100 Hz its table is a tenth of the default 1 kHz one (only the notes
    # are looked at)
    rc, out, err = cli("evaluate", sol, "--config", other, "--rate", 100,
                       "--out", tmp_path / "other.csv")
    assert_clean(rc, out, err)
    notes = [line for line in err.splitlines() if line]
    assert len(notes) == 1, err
    note = notes[0]
    assert note.startswith("hexaplan: note: default.json was planned for another config than "
                           "heavier.toml")
    differs = re.search(r"differs in (.*)\); judging it on heavier.toml", note).group(1)
    keys = [k for k in differs.split(", ") if k != "..."]
    assert keys and all(re.fullmatch(r"[a-z_]+(\.[a-z_]+)+", k) for k in keys), keys
    assert "mechanism.name" in keys and "mechanism.platform.mass" in keys
    # the precision hexapod (with the default's spline size): another task, refused
    text = shipped_config_text("precision")
    text = re.sub(r"(?m)^free_control_points = \d+", f"free_control_points = {lay.n_free}", text)
    precision = tmp_path / "precision.toml"
    precision.write_text(text, encoding="utf-8")
    rc, out, err = cli("evaluate", sol, "--config", precision, "--out", tmp_path / "p.csv")
    assert rc == 2 and err.count("\n") == 1 and "Traceback" not in err, err
    assert "task.start is" in err and "another motion" in err, err
    assert not (tmp_path / "p.csv").exists()
    # the same machine with another goal: the file's control points would end elsewhere
    moved = tmp_path / "moved.toml"
    moved.write_text(re.sub(r"(?m)^goal = \[[^,]+", "goal = [93.26", default_config_text(), count=1),
                     encoding="utf-8")
    for command in ("evaluate", "export"):
        rate = ["--rate", "100"] if command == "export" else []
        rc, out, err = cli(command, sol, "--config", moved, "--out", tmp_path / f"m-{command}.csv",
                           *rate)
        assert rc == 2 and "task.goal is [" in err and "93.26" in err, err
        assert not (tmp_path / f"m-{command}.csv").exists()
    # the same machine read in another Euler convention: the same angles are another
    # orientation (a trial's export ended 30 degrees from the planned goal)
    turned = tmp_path / "turned.toml"
    turned.write_text(re.sub(r'(?m)^euler = "xyz"', 'euler = "ZYX"', default_config_text(),
                             count=1), encoding="utf-8")
    for command in ("evaluate", "export"):
        rate = ["--rate", "100"] if command == "export" else []
        rc, out, err = cli(command, sol, "--config", turned, "--out", tmp_path / f"t-{command}.csv",
                           *rate)
        assert rc == 2 and err.count("\n") == 1, err
        assert 'mechanism.euler is "xyz"' in err and '"ZYX" in turned.toml' in err, err
        assert not (tmp_path / f"t-{command}.csv").exists()
    # and on its own machine, nothing is said
    rc, out, err = cli("evaluate", sol, "--out", tmp_path / "own.csv")
    assert_clean(rc, out, err)
    assert err == ""


# ---------------------------------------------------------------------------------------------
# random decision vectors on a machine with planar joints


_PLANAR: dict = {}


def planar_problem():
    if "p" not in _PLANAR:
        config = parse_config(toml_text(planar_machine(3.0)), "planar-3m.toml")
        _PLANAR["p"] = make_problem(config, build_mechanism(config))
    return _PLANAR["p"]


@st.composite
def decision_rows(draw, layout):
    """Rows within the bounds: each value at a bound, in the middle or anywhere between; the
    time values sometimes all equal or tied in pairs."""
    lo, hi = layout.lower, layout.upper
    n = layout.n_var
    where = draw(st.lists(st.sampled_from(["lo", "hi", "mid", "any"]), min_size=n, max_size=n))
    frac = draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n))
    x = np.array([lo[i] if w == "lo" else hi[i] if w == "hi" else 0.5 * (lo[i] + hi[i]) if w == "mid"
                  else lo[i] + f * (hi[i] - lo[i]) for i, (w, f) in enumerate(zip(where, frac))])
    times = slice(n - layout.n_times, n)
    tie = draw(st.sampled_from(["none", "all", "pairs", "all-at-lower", "all-at-upper"]))
    if tie == "all":
        x[times] = x[n - 1]
    elif tie == "pairs":
        t = x[times].copy()
        t[1::2] = t[0::2][: len(t[1::2])]
        x[times] = t
    elif tie == "all-at-lower":
        x[times] = lo[n - 1]
    elif tie == "all-at-upper":
        x[times] = hi[n - 1]
    return x


@settings(max_examples=60, derandomize=True, deadline=None, database=None,
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(data=st.data())
def test_random_decision_vectors_never_raise_or_score_nan(data):
    problem = planar_problem()
    X = np.array([data.draw(decision_rows(problem.layout)) for _ in range(4)])
    assert np.all((X >= problem.layout.lower) & (X <= problem.layout.upper))
    ev = problem.evaluate(X)
    assert not np.isnan(ev.F).any() and not np.isnan(ev.utilisation).any()
    assert not np.isnan(ev.energies).any()
    for F, u in zip(ev.F, ev.utilisation):
        if not (np.isfinite(F).all() and np.isfinite(u).all()):
            assert u.max() > 1.0, (F, u)            # anything infinite is infeasible
    assert np.all(ev.F[:, 0] > 0)


# ---------------------------------------------------------------------------------------------
# nothing feasible


@pytest.mark.parametrize("name", ["pap", "precision"])
def test_plan_that_finds_nothing_feasible_exits_3(name, tmp_path):
    """The longest allowed duration 2 % above the lower bound on time: check passes, but no
    spline of a tiny search reaches that time within the limits."""
    config = load_config(None if name == "pap" else name)
    floor = analyse_task(config, build_mechanism(config)).min_time
    data = tomllib.loads(shipped_config_text(name))
    # the shipped lower bound (0.9 x the floor there, a bound on every knot, is noted too)
    data.setdefault("trajectory", {})["time_bounds"] = [config.trajectory.time_bounds[0],
                                                        round(1.02 * floor, 4)]
    path = tmp_path / f"{name}-tight.toml"
    path.write_text(toml_text(data), encoding="utf-8")
    rc, out, err = cli("check", "--config", path)
    assert_clean(rc, out, err)
    assert re.search(r"note: the longest duration allowed, [\d.]+ s, is only 2 % above this "
                     r"bound: .* plan may find nothing feasible", out), out
    run = tmp_path / "run"
    rc, out, err = cli("plan", "--config", path, "--out", run, "--population", 8,
                       "--generations", 1, "--no-refine", "--quiet")
    assert_clean(rc, out, err, status=NOTHING_FEASIBLE)
    lines = [line for line in err.splitlines() if line]
    assert len(lines) == 1, err
    summary = json.loads((run / "summary.json").read_text())
    miss = summary["nothing_feasible"]
    assert miss["constraint"] in summary["constraints"]
    assert miss["utilisation"] > 1.0
    assert f"exceed {miss['constraint']} (utilisation {miss['utilisation']:.3g})" in lines[0]
    assert summary["front_size"] == 0 and summary["hypervolume"] == 0.0
    assert not (run / "trajectories").exists()
    assert json.loads((run / "front.json").read_text()) == []


def _goal_at_stroke_use(fraction: float) -> str:
    """The precision machine's config with its goal a pure lift from the start, the lift
    chosen (by bisection) so that the most-used leg uses ``fraction`` of its stroke (and
    without its leg-length range, which such a lift leaves first)."""
    config = load_config("precision")
    mech = build_mechanism(config)
    start = np.array(config.task.start, dtype=float)

    def use(lift):
        pose = start + np.array([0.0, lift, 0.0, 0.0, 0.0, 0.0])
        stroke = np.abs(leg_lengths(mech, pose_to_si(pose)) - mech.stroke_zero) / 1e-3
        return stroke.max() / config.limits.stroke

    lo, hi = 0.0, 100.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if use(mid) < fraction else (lo, mid)
    data = tomllib.loads(shipped_config_text("precision"))
    data["limits"].pop("leg_length", None)
    data["task"]["goal"] = [float(v) for v in start + np.array([0.0, lo, 0.0, 0.0, 0.0, 0.0])]
    assert abs(use(lo) - fraction) < 1e-13
    return toml_text(data)


@pytest.mark.parametrize("use", [1.0 - 1e-14, 1.0 + 1e-14])
def test_a_goal_exactly_on_the_stroke_limit_is_refused_by_check(tmp_path, use):
    """A motion that ends on a limit cannot be certified within it (check used to say "task
    OK" and plan then certified nothing); a rounding step past it is on it too (a trial read
    "needs 300.0 mm of stroke ...; the limit is 300 mm")."""
    path = tmp_path / "full-stroke.toml"
    path.write_text(_goal_at_stroke_use(use), encoding="utf-8")
    rc, out, err = cli("check", "--config", path)
    assert rc == 2 and out == "" and err.count("\n") == 1, (rc, out, err)
    assert "task.goal puts leg" in err and "full stroke" in err and "move task.goal inside" in err


def test_a_goal_just_past_the_stroke_limit_shows_the_digits_that_pass_it(tmp_path):
    """The refusal of a goal a little past the stroke limit shows as many digits as it takes
    to read past it, not "10.0 mm; the limit is 10 mm"."""
    path = tmp_path / "past-stroke.toml"
    path.write_text(_goal_at_stroke_use(1.0 + 1e-7), encoding="utf-8")
    rc, out, err = cli("check", "--config", path)
    assert rc == 2 and out == "" and err.count("\n") == 1, (rc, out, err)
    shown, limit = re.search(r"needs ([\d.]+) mm of stroke on leg \d; the limit is ([\d.]+) mm",
                             err).groups()
    assert float(shown) > float(limit), err
    # and a limit that is not a round number is shown as it is (%g made 99.99996 "100")
    from hexaplan.text import apart, exact

    assert exact(99.99996) == "99.99996" and exact(250.0) == "250"
    for value, lim in ((99.99997, 99.99996), (132.9349, 132.9348), (3499.9996, 3499.9995)):
        assert float(apart(value, lim)) > float(exact(lim)) == lim


@settings(max_examples=300, deadline=None)
@given(st.floats(0.5, 2.0), st.floats(-1e-6, 1e-6), st.integers(1, 3), st.sampled_from("fg"))
def test_a_value_near_a_limit_reads_on_its_own_side(limit, offset, least, kind):
    """apart/percent/sig(limit=) show a value as many digits as it takes to read on its own side of the
    limit (a utilisation of 0.99996 is "99.996 %", not "100.0 %", and 1.00004 is not shown as
    within it); a value at the limit keeps the digits asked for."""
    from hexaplan.text import apart, percent, sig

    value = limit * (1.0 + offset)
    text = apart(value, limit, least, kind)
    if value == limit:
        assert text == f"{value:.{least}{kind}}"
    else:
        assert (float(text) > limit) == (value > limit) and float(text) != limit, (value, text)
        shown = sig(value, least + 1, limit)
        assert (float(shown) > limit) == (value > limit) and float(shown) != limit, (value, shown)
    assert sig(1499.55, 4, 1500.0) == "1499.5" and sig(127.19, 4, 1500.0) == "127.2"
    u = value / limit
    if 100.0 * u != 100.0:
        shown = float(percent(u).removesuffix(" %"))
        assert (shown > 100.0) == (100.0 * u > 100.0) and shown != 100.0, (u, percent(u))
    assert percent(0.0042) == "0.42 %" and percent(3e-5) == "< 0.01 %" and percent(1.0) == "100.0 %" and percent(0.5) == "50.0 %"


def test_a_front_lost_in_the_certification_names_the_limit(tmp_path, monkeypatch, capsys):
    """When every candidate the search found feasible fails the certification, the summary
    and the one-line message name the limit the closest one exceeds and its certified bound
    (here a goal within 1e-11 of the full stroke, let past check's refusal)."""
    import hexaplan.task

    monkeypatch.setattr(hexaplan.task, "ON_LIMIT", 0.0)
    path = tmp_path / "almost-full-stroke.toml"
    path.write_text(_goal_at_stroke_use(1.0 - 1e-11), encoding="utf-8")
    run = tmp_path / "run"
    rc = main(["plan", "--config", str(path), "--out", str(run), "--population", "12",
               "--generations", "3", "--no-refine", "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert rc == NOTHING_FEASIBLE, err
    miss = json.loads((run / "summary.json").read_text())["nothing_feasible"]
    assert miss["stage"] == "certification" and miss["constraint"] == "stroke", miss
    assert 1.0 < miss["utilisation"] < 1.0 + 1e-6
    assert err.count("\n") == 1 and "failed the certification, the closest on stroke" in err, err
    assert re.search(r"certified bound 1\.0+[1-9]\d* of the limit", err), err
    assert "leg stroke is a limit of the pose" in err and "move task.start or task.goal" in err


def test_nothing_found_with_a_wide_control_margin_advises_a_smaller_one(tmp_path, capsys):
    """A trial: control_margin = 100 made every candidate far infeasible, and the advice was a
    longer duration only."""
    from hexaplan.config import default_config_text

    text = default_config_text()
    assert text.count("control_margin = 0.0") == 1
    path = tmp_path / "wide.toml"
    path.write_text(text.replace("control_margin = 0.0", "control_margin = 100.0"))
    rc = main(["plan", "--config", str(path), "--out", str(tmp_path / "run"), "--population",
               "12", "--generations", "3", "--no-refine", "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert rc == NOTHING_FEASIBLE, err
    assert err.count("\n") == 1
    assert "a smaller trajectory.control_margin (now 100: it widens the control points' box)" in err


def test_poses_in_metres_that_stay_in_the_assembly_mode_get_a_unit_note(tmp_path, capsys):
    """On a machine whose platform stays above its base when the positions shrink a
    thousandfold, a pose file written in metres was judged "INFEASIBLE" with six exceeded
    limits and no word of the units (the paper's machine refuses it as another assembly
    mode, with the hint); now a note says they look like metres."""
    data = planar_machine(3.0)
    config = tmp_path / "planar.toml"
    config.write_text(toml_text(data), encoding="utf-8")
    start, goal = np.array(data["task"]["start"]), np.array(data["task"]["goal"])
    goal[3:] = 0.0                     # a translation: the platform stays level, above the base
    rows = ["t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg"]
    for t in np.linspace(0.0, 2.0, 21):
        s = 10 * (t / 2) ** 3 - 15 * (t / 2) ** 4 + 6 * (t / 2) ** 5
        pose = start + s * (goal - start)
        pose[:3] /= 1000.0                                  # metres in the mm columns
        rows.append(",".join(f"{v:.9g}" for v in [t, *pose]))
    poses = tmp_path / "metres.csv"
    poses.write_text("\n".join(rows) + "\n")
    assert main(["evaluate", "--poses", str(poses), "--config", str(config),
                 "--out", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert "INFEASIBLE" in out
    assert re.search(r"note: the positions of metres\.csv are all within [0-9.]+ mm of the base "
                     r"frame's origin and the machine's home pose is 3300 mm from it: they look "
                     r"like metres, and the columns are mm", out), out
    # in millimetres: no such note
    mm = tmp_path / "mm.csv"
    mm.write_text("\n".join(rows[:1] + [
        ",".join(f"{v:.9g}" for v in [float(r.split(",")[0]),
                                      *(np.array(r.split(",")[1:], dtype=float)
                                        * [1000, 1000, 1000, 1, 1, 1])])
        for r in rows[1:]]) + "\n")
    assert main(["evaluate", "--poses", str(mm), "--config", str(config),
                 "--out", str(tmp_path / "p.csv")]) == 0
    assert "look like metres" not in capsys.readouterr().out
