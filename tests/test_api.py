"""The Python interface (hexaplan.plan, make_config, Machine/Task objects, hexaplan.mm).

Evidence: a machine, limits and task built in Python give a config equal to the one loaded
from TOML; a bad value is refused naming it; the interface plans, selects and exports the
paper case with the same front as the CLI (bit for bit); the mm/deg edge agrees with the SI
model.
"""

from __future__ import annotations

import csv
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

import hexaplan as hp
import hexaplan.mm as hm
from hexaplan.cli import main
from hexaplan.errors import UserError

BUDGET = {"population": 16, "generations": 2, "refine": False}


def python_built_default():
    c = hp.load_config()
    m = c.mechanism
    machine = hp.Machine(
        name=m.name, base_joints=m.base_joints, platform_joints=m.platform_joints,
        platform=hp.Body(mass=447.92, center_of_mass=(0.0, 0.0, 0.0), inertia=(73.2, 143.3, 73.2)),
        lower_segment=hp.Segment(mass=99.12, center_of_mass=400.0, inertia=6.85),
        upper_segment=hp.Segment(mass=17.99, center_of_mass=350.0, inertia=0.964),
        leg_diameter=120.0)
    limits = hp.limits(250.0, 15.0, 20.0, 150.0, 3500.0, base_joint_angle=30.0,
                       platform_joint_angle=30.0, leg_clearance=20.0, condition_number=10.0)
    task = hp.Task(start=c.task.start, goal=c.task.goal)
    return hp.make_config(machine, limits, task, optimizer=c.optimizer, reference=c.reference)


@pytest.mark.parametrize("change, needle", [
    ({"limits": {"stroke": 20}}, r"python: limits must be made by hexaplan\.limits\(\.\.\.\), got dict$"),
    ({"objectives": "net"}, r"objectives must be made by hexaplan\.Objectives\(\.\.\.\) or None, "
                            r"got str$"),
    ({"task": None}, r"task must be made by hexaplan\.Task\(\.\.\.\), got NoneType$"),
    ({"machine": "pap"}, r"machine must be made by hexaplan\.Machine\(\.\.\.\), got str$")])
def test_make_config_names_an_argument_of_the_wrong_kind(change, needle):
    """A dict for the limits raised a bare KeyError: 'optional'."""
    c = hp.load_config()
    args = {"machine": c.mechanism, "limits": c.limits, "task": c.task} | change
    with pytest.raises(UserError, match=needle):
        hp.make_config(args.pop("machine"), args.pop("limits"), args.pop("task"), **args)


def test_a_machine_built_in_python_equals_the_one_from_toml():
    assert python_built_default() == hp.load_config()


def test_numpy_numbers_and_arrays_build_the_same_config():
    """Joints computed with numpy (arrays, float64 and int64 scalars) are plain numbers."""
    c = hp.load_config()
    m = c.mechanism
    machine = hp.Machine(
        name=m.name, base_joints=np.array(m.base_joints), platform_joints=np.array(m.platform_joints),
        platform=hp.Body(mass=np.float64(447.92), center_of_mass=np.zeros(3),
                         inertia=np.array([73.2, 143.3, 73.2])),
        lower_segment=hp.Segment(mass=np.float64(99.12), center_of_mass=np.float64(400.0),
                                 inertia=6.85),
        upper_segment=hp.Segment(mass=17.99, center_of_mass=350.0, inertia=np.float64(0.964)),
        leg_diameter=np.int64(120))
    limits = hp.limits(np.float64(250.0), 15.0, 20.0, 150.0, 3500.0, base_joint_angle=30.0,
                       platform_joint_angle=30.0, leg_clearance=20.0, condition_number=10.0)
    task = hp.Task(start=np.array(c.task.start), goal=np.array(c.task.goal))
    built = hp.make_config(machine, limits, task, optimizer=c.optimizer, reference=c.reference)
    assert built == python_built_default()


def test_make_config_checks_like_the_loader():
    c = hp.load_config()
    with pytest.raises(UserError, match="limits.velocity must be a positive number"):
        hp.make_config(c.mechanism, hp.limits(250, -15, 20, 150, 3500), c.task)
    with pytest.raises(UserError, match="limits.base_joint_angle"):
        hp.make_config(c.mechanism, hp.limits(250, 15, 20, 150, 3500, base_joint_angle=200), c.task)



def test_a_misspelt_limit_is_refused_not_dropped():
    """A safety limit with a typo in its name would otherwise leave the machine unguarded."""
    with pytest.raises(UserError, match=r"unknown key limits\.leg_clearence \(did you mean "
                                        r"limits\.leg_clearance\?\)"):
        hp.limits(250, 15, 20, 150, 3500, leg_clearence=2.0)
    with pytest.raises(UserError, match=r"unknown key limits\.condition_numbr"):
        hp.limits(250, 15, 20, 150, 3500).replaced(condition_numbr=10.0)
    assert hp.limits(250, 15, 20, 150, 3500, leg_clearance=2.0).optional == (("leg_clearance", 2.0),)

def test_the_interface_gives_the_cli_front(small_result, saved_run, tmp_path, monkeypatch):
    import hexaplan.output

    result = small_result                   # hp.plan(python_built_default(), **BUDGET)
    out = tmp_path / "cli"
    # only the command's front is compared: its 1 kHz trajectory CSVs (the slow part of
    # writing the folder) are left out, as a batch's runs do
    real = hexaplan.output.write_run
    monkeypatch.setattr(hexaplan.output, "write_run",
                        lambda *args, **kw: real(*args, **{**kw, "trajectories": False}))
    assert main(["plan", "--out", str(out), "--population", "16", "--generations", "2",
                 "--no-refine", "--quiet", "--no-report"]) == 0
    monkeypatch.undo()
    with open(out / "front.csv", newline="") as fh:
        body = np.array(list(csv.reader(fh))[1:], dtype=float)
    np.testing.assert_array_equal(result.front, body[:, :3])
    assert 0.0 <= result.hypervolume <= 1.0
    assert set(result.extremes) == {"min_time", "min_energy", "min_jerk"}
    knee = result.select("knee")
    assert knee.certify().passed and knee.index is not None
    assert result.select("weights", weights=(1, 0, 0)).duration == pytest.approx(result.front[:, 0].min())
    knee.export(tmp_path / "knee.csv", rate=50)
    again = hp.load_solution(knee.save(tmp_path / "knee.json"))
    assert again.objectives == knee.objectives and again.config == knee.config
    saved = saved_run                       # result.save(..., report=False)
    assert (saved / "manifest.json").is_file()
    with open(saved / "front.csv", newline="") as fh:
        assert np.array_equal(np.array(list(csv.reader(fh))[1:], dtype=float)[:, :3], result.front)


def test_plan_refuses_bad_overrides():
    with pytest.raises(UserError, match=r"^generations must be an integer in \[0, "):
        hp.plan(generations=-1)


@pytest.fixture(scope="module")
def small_result():
    return hp.plan(python_built_default(), **BUDGET)


@pytest.fixture(scope="module")
def saved_run(small_result, tmp_path_factory):
    """``small_result.save(..., report=False)``, once for the module (its 1 kHz tables are
    most of a save's time); the tests that use it only read it."""
    return small_result.save(tmp_path_factory.mktemp("api") / "run", report=False)


def _saved_copy(saved_run, dest):
    """A run folder of its own, for a test that writes into it: a copy of ``saved_run`` (the
    files ``small_result.save(dest, report=False)`` writes, which hold no path; writing its
    1 kHz tables again took 3 s of a test)."""
    import shutil

    return Path(shutil.copytree(saved_run, dest))


def test_a_solution_does_not_write_over_its_file_or_a_run_folder_s_files(small_result,
                                                                        saved_run, tmp_path):
    """The command line refused these; Solution.save and .export wrote them (the run folder
    was then 'incomplete or changed' for select)."""
    run = _saved_copy(saved_run, tmp_path / "run")       # small_result.save(..., report=False)
    knee = small_result.select("knee")
    path = knee.save(run / "selected-knee.json")          # a new file beside the run: fine
    mine = hp.load_solution(path)
    for target in ("front.json", "summary.json", "front.csv", "trajectories/min_time.csv"):
        before = (run / target).read_bytes()
        for write in (lambda p: mine.save(p), lambda p: mine.export(p, rate=100)):
            with pytest.raises(UserError, match=r"is a file of the run folder .* write it to "
                                                r"another path$"):
                write(run / target)
        assert (run / target).read_bytes() == before
    with pytest.raises(UserError, match=r"is the input file itself; write it to another path$"):
        mine.export(path, rate=100)
    mine.save(tmp_path / "elsewhere.json")
    assert main(["select", str(run), "--by", "min-time", "--out", str(tmp_path / "s.json")]) == 0


def test_select_takes_weights_only_with_by_weights(small_result):
    fastest = small_result.select("min-time")
    assert small_result.select(weights=(1, 0, 0)).duration == fastest.duration
    assert small_result.select("weights", weights=(1, 0, 0)).duration == fastest.duration
    with pytest.raises(UserError, match=r"^weights go with by='weights' \(or no by\), not "
                                        r"by='knee'$"):
        small_result.select("knee", weights=(1, 0, 0))        # it took the weights, silently
    with pytest.raises(UserError, match=r"^by='weights' needs weights=\(w_time, w_energy, w_jerk\)$"):
        small_result.select("weights")
    assert small_result.select().index == small_result.select("knee").index
    # the extremes as summary.json names them are taken too
    assert small_result.select("min_time").index == fastest.index


def test_limits_read_like_a_mapping():
    limits = hp.load_config().limits
    assert limits["velocity"] == limits.get("velocity") == dict(limits.items())["velocity"]
    assert "leg_clearance" in limits and "no_such_limit" not in limits
    with pytest.raises(KeyError, match="is not a set limit; set: stroke, velocity"):
        limits["no_such_limit"]


def test_select_names_its_python_argument_not_the_option(small_result):
    for by, start in (("fastest", "by must be one of min-time"), ("weights=1,x,0", "by weights=")):
        with pytest.raises(UserError) as refused:
            small_result.select(by)
        assert str(refused.value).startswith(start), str(refused.value)


@pytest.mark.parametrize("call, needle", [
    (lambda r, d: r.select("knee").export(d / "x.csv", rate=0), "rate must be a positive number"),
    (lambda r, d: r.select("knee").export(d / "x.csv", rate=-100), "rate must be a positive"),
    (lambda r, d: r.select("knee").export(d / "x.csv", rate=True), "rate must be a positive"),
    (lambda r, d: r.select("knee").export(d / "x.csv", rate="100"), "rate must be a positive"),
    (lambda r, d: r.select("knee").export(d / "x.out", rate=50, fmt="xml"), "fmt must be"),
    (lambda r, d: r.select("knee").trajectory(rate=0), "rate must be a positive number"),
    (lambda r, d: r.select("knee").trajectory(rate=float("nan")), "rate must be a positive"),
    (lambda r, d: r.select("knee").trajectory(rate=1e8), "at most 1e+07 are allowed"),
    (lambda r, d: r.select("knee").export(d / "x.csv", rate=1e308), "at most 1e+07 are allowed"),
    (lambda r, d: hp.plan(python_built_default(), out=5, **BUDGET), "out must be a folder path"),
    (lambda r, d: r.save(5), "folder must be a folder path, got 5"),
    (lambda r, d: r.select(3), "by must be one of"),
    (lambda r, d: r.select("weights=1,x,0"), "by weights= needs three"),
    (lambda r, d: r.select("weights", weights=(1, 2)), "weights must be three"),
    (lambda r, d: r.select("weights", weights="1,0,2"), "weights must be three"),
    (lambda r, d: r.select("weights", weights=(0, 0, 0)), "weights must be three"),
    (lambda r, d: r.select("weights", weights=(-1, 0, 0)), "weights must be three"),
    (lambda r, d: r.select("weights", weights=(float("nan"), 1, 1)), "weights must be three"),
    (lambda r, d: r.select("min-time", weights=(1, 0, 0)), "weights go with by='weights'"),
    (lambda r, d: hp.plan(python_built_default(), progress=5, **BUDGET), "progress must be"),
    (lambda r, d: hp.plan(python_built_default(), workers=0, **BUDGET), "workers must be"),
    (lambda r, d: hp.plan({"a": 1}), "config must be a Config"),
    (lambda r, d: hp.load_config(123), "a config is a file path or a shipped config name"),
    (lambda r, d: r.select("knee").save(None), "path must be a file path, got None"),
    (lambda r, d: r.select("knee").export(None, rate=50), "path must be a file path"),
    (lambda r, d: r.select("knee").export("", rate=50), "path must be a file path"),
    # a library caller is told the parameter it gave, not the command line's flag
    (lambda r, d: r.select("knee").trajectory(rate=1e9), "at rate 1e+09 Hz would need"),
    (lambda r, d: r.select("knee").export(d / "x.csv", rate=1e9), "at rate 1e+09 Hz would be"),
    (lambda r, d: r.select("knee").export(d / "x.csv", rate=1e-6), "rate 1e-06 Hz: a setpoint"),
    (lambda r, d: hp.load_config(""), "a config needs a file or a shipped config name, got ''"),
    (lambda r, d: hp.plan(python_built_default(), resume=True, **BUDGET),
     "resume=True needs the run's output folder (out=)"),
    (lambda r, d: hp.plan(python_built_default(), out=d / "run", resume=True, **BUDGET),
     "no checkpoint to resume from (run without resume=True)"),
    (lambda r, d: hp.load_solution(3), "a solution is a file path, got int 3"),
    (lambda r, d: hp.parse_config(5), "a config is TOML text (a str"),
    (lambda r, d: hp.limits("1", 1, 1, 1, 1), "hexaplan.limits: stroke must be a number, got str"),
    (lambda r, d: hp.limits(1, True, 1, 1, 1), "velocity must be a number, got bool True"),
])
def test_the_python_interface_checks_its_arguments(small_result, tmp_path, call, needle):
    """What the command line refuses in one line, the Python interface refuses with a
    UserError naming the argument (it raised ZeroDivisionError, TypeError, a numpy error or a
    3.5 GiB allocation, or wrote CSV for fmt="xml"), before writing anything."""
    with pytest.raises(UserError, match=re.escape(needle)):
        call(small_result, tmp_path)
    assert not list(tmp_path.iterdir())


def test_a_part_of_a_machine_of_the_wrong_kind_is_named(small_result):
    """A body given as a tuple said only "'tuple' object has no attribute 'items'"; a front
    indexed by a name raised a bare comparison error."""
    import dataclasses

    c = hp.load_config()
    for part, value, make in (("platform", (1.0, (0, 0, 0), (1, 1, 1)), "Body"),
                              ("lower_segment", {"mass": 1.0}, "Segment"),
                              ("payload", [5.0], "Body")):
        machine = dataclasses.replace(c.mechanism, **{part: value})
        with pytest.raises(UserError, match=rf"python: machine\.{part} must be made by "
                                            rf"hexaplan\.{make}\(\.\.\.\)"):
            hp.make_config(machine, c.limits, c.task)
    with pytest.raises(TypeError, match=r"picked by its index.*select\('knee'\) chooses by name"):
        small_result["knee"]
    assert small_result[np.int64(0)].index == 0 and small_result[-1].index == len(small_result) - 1


def test_the_command_line_names_its_flags_where_the_library_names_parameters(tmp_path, capsys):
    assert main(["check", "--config", ""]) == 2
    assert capsys.readouterr().err.strip() == ("hexaplan: error: --config needs a file or a shipped "
                                               "config name, got ''")
    assert main(["plan", "--resume", "--out", str(tmp_path / "run"), "--quiet"]) == 2
    assert "(run without --resume)" in capsys.readouterr().err
    with pytest.raises(UserError, match=r"run without resume=True"):
        hp.plan(python_built_default(), out=tmp_path / "run", resume=True, **BUDGET)


def test_docstring_examples_run_as_shown():
    """The examples in the API reference's docstrings print what they show."""
    import doctest

    import hexaplan.rotations

    for module in (hm, hexaplan.rotations):
        failed, tried = doctest.testmod(module, optionflags=doctest.NORMALIZE_WHITESPACE)
        assert tried and not failed, module.__name__


def test_python_export_metadata_names_the_solution_not_the_output(small_result, tmp_path):
    knee = small_result.select("knee")
    path = knee.export(tmp_path / "knee.json", rate=50, fmt="JSON")
    meta = json.loads(path.read_text())
    assert meta["metadata"]["solution"] == f"front member {knee.index}"


def test_export_picks_json_from_the_file_name_on_the_command_line_as_in_python(small_result,
                                                                              tmp_path, capsys):
    """``--out x.json`` without ``--format`` wrote CSV into a file named .json; the command
    line now decides as ``Solution.export`` does (``--format`` decides for another ending,
    and is refused where the ending contradicts it)."""
    from hexaplan.cli import main

    sol = small_result.select("knee").save(tmp_path / "knee.json")
    for name, kind in (("a.json", "json"), ("b.JSON", "json"), ("c.csv", "csv"), ("d.txt", "csv")):
        assert main(["export", str(sol), "--rate", "50", "--out", str(tmp_path / name)]) == 0
        text = (tmp_path / name).read_text()
        assert (json.loads(text)["columns"][0] == "t_s") if kind == "json" else text.startswith("#")
    # --format decides for another ending; one that the file's ending contradicts is refused
    assert main(["export", str(sol), "--rate", "50", "--format", "json", "--out",
                 str(tmp_path / "e.txt")]) == 0
    assert json.loads((tmp_path / "e.txt").read_text())["columns"][0] == "t_s"
    # the line says how large the file came out (a 1 MHz export wrote 790 MB without a word)
    from hexaplan.text import file_size

    assert f"-> {tmp_path / 'e.txt'} ({file_size((tmp_path / 'e.txt').stat().st_size)}; " \
        "certified on " in capsys.readouterr().out
    for fmt, name in (("csv", "e.json"), ("json", "e.CSV")):
        assert main(["export", str(sol), "--rate", "50", "--format", fmt, "--out",
                     str(tmp_path / name)]) == 2
        assert f"--format {fmt} contradicts the file's .{name.split('.')[1].lower()} ending" \
            in capsys.readouterr().err
        assert not (tmp_path / name).exists()
    # the library's message names its own parameter, not the command line's flag
    with pytest.raises(UserError, match=r"g\.csv: fmt='json' contradicts the file's \.csv "
                                        r"ending; name the file \.json or leave fmt out$"):
        small_result.select("knee").export(tmp_path / "g.csv", rate=50, fmt="json")
    py = small_result.select("knee").export(tmp_path / "f.JSON", rate=50)
    assert json.loads(py.read_text())["columns"][0] == "t_s"
    capsys.readouterr()


def test_an_interruption_reads_as_a_sentence_and_is_exported():
    """Ctrl-C in ``hp.plan`` raises ``hp.Interrupted``, whose text said
    ``(15, PosixPath('run/checkpoint.bin'))``."""
    from pathlib import Path

    from hexaplan.optimize.run import Interrupted, _stage_text

    assert hp.Interrupted is Interrupted and "Interrupted" in hp.__all__
    text = str(Interrupted(15, Path("run/checkpoint.bin")))
    assert text == ("interrupted after generation 15; the checkpoint run/checkpoint.bin is "
                    "valid: plan again with resume=True (--resume) to continue")
    late = Interrupted(500, Path("run/checkpoint.bin"),
                       stage=_stage_text({"stage": "refine", "done": 4, "total": 11}))
    assert str(late).startswith("interrupted during refinement (4 of 11 sub-problems done")
    # every sub-problem done, the certification not begun: not "during refinement (11 of 11)"
    after = _stage_text({"stage": "refine", "done": 11, "total": 11})
    assert after.startswith("after the refinement's 11 sub-problems, kept in the checkpoint")
    assert "nothing to resume" in str(Interrupted(-1, None))
    # a run without an output folder says that nothing was kept, not that nothing was done
    assert str(Interrupted(37, None)) == ("interrupted after generation 37; nothing was kept "
                                          "(the run had no output folder for a checkpoint)")
    assert _stage_text({"generation": 3}) is None


def test_a_saved_solution_holds_what_select_writes_and_keeps_its_name(small_result, saved_run,
                                                                      tmp_path, capsys):
    """``Solution.save`` wrote no certificate or utilisation where ``hexaplan select`` does,
    and a reloaded solution's export called itself "solution"."""
    from hexaplan.cli import main

    knee = small_result.select("knee")
    saved = json.loads(knee.save(tmp_path / "api.json").read_text())
    folder = saved_run                      # small_result.save(..., report=False)
    assert main(["select", str(folder), "--by", "knee", "--out", str(tmp_path / "cli.json")]) == 0
    capsys.readouterr()
    cli = json.loads((tmp_path / "cli.json").read_text())
    # select reads the front back from front.json (mm and degrees): the same motion to an ulp
    for key in ("objectives", "utilisation", "energies_J", "certified_utilisation"):
        assert saved[key] == pytest.approx(cli[key], rel=1e-9), key
    assert saved["front_index"] == cli["front_index"]
    assert saved["config_digest"] == cli["config_digest"]
    assert saved["certification"]["passed"] and saved["feasible"]
    # what chose it, as select writes it (the API's file had no selected_by: a trial)
    assert saved["selected_by"] == cli["selected_by"] == "knee"
    assert list(saved) == list(cli)
    weighed = small_result.select(weights=(1, 0, 2.5))
    assert weighed.selected_by == "weights=1,0,2.5"
    assert small_result[0].selected_by is None and "selected_by" not in small_result[0].record()
    again = hp.load_solution(tmp_path / "api.json")
    assert again.index == knee.index and again.selected_by == "knee"
    assert again.objectives == pytest.approx(saved["objectives"], rel=1e-12)
    meta = json.loads(again.export(tmp_path / "again.json", rate=50).read_text())["metadata"]
    assert meta["solution"].endswith("api.json")
    # the objectives are the motion's, not what an edited file states
    edited = dict(saved, objectives={"time_s": 1.0, "energy_J": 1.0, "max_jerk_mm_s3": 1.0})
    (tmp_path / "edited.json").write_text(json.dumps(edited))
    assert hp.load_solution(tmp_path / "edited.json").objectives == pytest.approx(
        saved["objectives"], rel=1e-12)


def test_the_mm_edge_agrees_with_the_si_model(mech, config):
    from hexaplan.dynamics import static_forces
    from hexaplan.kinematics import leg_lengths
    from hexaplan.units import pose_to_si

    poses = np.array([config.task.start, config.task.goal])
    np.testing.assert_allclose(hm.leg_lengths(config, poses),
                               leg_lengths(mech, pose_to_si(poses)) * 1000.0)
    np.testing.assert_allclose(hm.static_forces(None, poses), static_forces(mech, pose_to_si(poses)))
    np.testing.assert_allclose(hm.stroke("pap", config.task.home), 0.0, atol=1e-9)
    back = hm.forward_kinematics(config, hm.leg_lengths(config, poses))
    np.testing.assert_allclose(back, poses, atol=1e-7)


@pytest.mark.parametrize("fn", ["leg_lengths", "stroke", "static_forces", "forward_kinematics"])
@pytest.mark.parametrize("values, needle", [([0.0, 1005.07, 0.0, 0.0, 0.0], r"shape \(\.\.\., 6\)"),
                                            ([0.0, 1005.07, float("nan"), 0, 0, 0], "finite"),
                                            (5.0, r"shape \(\.\.\., 6\)"),
                                            (["a"] * 6, "must be numbers")])
def test_the_mm_edge_refuses_what_is_not_six_finite_numbers(fn, values, needle):
    """Five numbers raised numpy's broadcasting error; a NaN pose gave NaN lengths."""
    with pytest.raises(ValueError, match=needle):
        getattr(hm, fn)("pap", values)


@pytest.mark.parametrize("given", [{"velocity": 5.0}, (("velocity", 5.0),), [["velocity", 5.0]]])
def test_a_stage_s_limits_are_a_table_or_pairs(given):
    """``limits={"velocity": 5.0}`` (as the TOML inline table reads) raised a bare ValueError
    from deep inside config_to_toml."""
    c = hp.load_config()
    stages = (hp.Stage(pose=(50.0, 1015.0, -3.0, 2.0, -1.0, 1.5), name="a", dwell=1.0, limits=given),
              hp.Stage(pose=tuple(c.task.goal), name="b"))
    config = hp.make_config(c.mechanism, c.limits, hp.Task(start=c.task.start,
                                                           goal=tuple(c.task.goal), stages=stages))
    assert config.task.stages[0].limits == (("velocity", 5.0),)


@pytest.mark.parametrize("given", [("velocity", 5.0), "velocity=5", 5])
def test_a_stage_s_limits_in_another_shape_are_refused_by_name(given):
    c = hp.load_config()
    stages = (hp.Stage(pose=(50.0, 1015.0, -3.0, 2.0, -1.0, 1.5), limits=given),
              hp.Stage(pose=tuple(c.task.goal)))
    with pytest.raises(UserError, match=r"task\.stages\[0\]\.limits must be a table of limits"):
        hp.make_config(c.mechanism, c.limits, hp.Task(start=c.task.start, goal=tuple(c.task.goal),
                                                      stages=stages))


def test_saving_a_solution_that_fails_its_certificate_warns(small_result, tmp_path):
    """Judged on a machine with a third of the velocity limit, the knee fails: save writes it
    (marked feasible false) with a warning naming the limit; export refuses it."""
    import warnings

    knee = small_result.select("knee")
    path = knee.save(tmp_path / "knee.json")
    slow = tmp_path / "slow.toml"
    from hexaplan.config import default_config_text

    slow.write_text(re.sub(r"(?m)^velocity = [\d.]+", "velocity = 5.0", default_config_text()))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        judged = hp.load_solution(path, config=slow)
    with pytest.warns(UserWarning, match=r"fails its certificate on its config \(velocity may reach"):
        judged.save(tmp_path / "slow-knee.json")
    assert json.loads((tmp_path / "slow-knee.json").read_text())["feasible"] is False
    with pytest.raises(UserError, match="velocity reaches"):
        judged.export(tmp_path / "slow.csv", rate=50)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        knee.save(tmp_path / "again.json")                    # a certified one: no warning


def test_the_api_exports_what_the_command_line_exports_from_the_saved_files(small_result,
                                                                             saved_run, tmp_path):
    """An in-memory solution exported other setpoints than `hexaplan export` of its saved
    file (the last digit of a few: its control points go to mm and deg and back), and a
    run's trajectory table differed from `evaluate` of its own JSON on most rows. Both are
    now the motion as its file reads back (hexaplan.io.as_written)."""
    from hexaplan.cli import main

    knee = small_result.select("knee")
    path = knee.save(tmp_path / "knee.json")
    knee.export(tmp_path / "api.csv", rate=500)
    assert main(["export", str(path), "--rate", "500", "--out", str(tmp_path / "cli.csv")]) == 0
    api, cli = ((tmp_path / f"{n}.csv").read_text().split("\n", 1) for n in ("api", "cli"))
    assert api[1] == cli[1]                  # the rows; the header names each's source
    head_api, head_cli = (json.loads(h.removeprefix("# ")) for h in (api[0], cli[0]))
    differ = {"solution", "config_source"}                 # named as each knows it
    assert {k: v for k, v in head_api.items() if k not in differ} == \
        {k: v for k, v in head_cli.items() if k not in differ}
    assert hp.load_solution(path).spline.control.tobytes() == knee.spline.control.tobytes()
    run = saved_run                         # small_result.save(..., report=False)
    for name in ("min_time", "min_jerk"):
        table = run / "trajectories" / f"{name}.csv"
        assert main(["evaluate", str(run / "trajectories" / f"{name}.json"), "--out",
                     str(tmp_path / f"{name}.csv")]) == 0
        assert (tmp_path / f"{name}.csv").read_bytes() == table.read_bytes(), name


def test_exported_leg_lengths_differentiate_to_the_exported_rates(small_result, tmp_path):
    """A checker that differentiates the setpoints' leg lengths itself found up to 40 mm/s^3
    of third-difference noise at 1 kHz (12 digits of a 1300 mm leg): the lengths and strokes
    are written exactly, so their differences give the velocity and acceleration columns."""
    knee = small_result.select("knee")
    knee.export(tmp_path / "knee.csv", rate=1000)
    lines = [line for line in (tmp_path / "knee.csv").read_text().splitlines()
             if not line.startswith("#")]
    header = lines[0].split(",")
    body = np.array([line.split(",") for line in lines[1:]], dtype=float)
    legs = range(1, 7)
    t = body[:, 0]
    length = body[:, [header.index(f"len{i}_mm") for i in legs]]
    stroke = body[:, [header.index(f"stroke{i}_mm") for i in legs]]
    acc = body[:, [header.index(f"acc{i}_mm_s2") for i in legs]]
    inside = t[1:-1] <= knee.duration - 1e-3                 # the last row holds the goal
    dt = 1e-3
    second = (length[2:] - 2 * length[1:-1] + length[:-2]) / dt ** 2
    assert np.abs(second - acc[1:-1])[inside].max() < 1e-4 * max(np.abs(acc).max(), 1.0)
    home = length - stroke
    assert np.ptp(home, axis=0).max() < 1e-9                  # the same home length on every row


def test_load_solution_warns_what_the_commands_note(small_result, tmp_path):
    """load_solution printed its notes on stderr (a library's caller cannot catch those) and
    said nothing when a bare file was judged on the embedded default."""
    import warnings

    from hexaplan.config import default_config_text

    path = small_result.select("knee").save(tmp_path / "knee.json")
    data = json.loads(path.read_text())
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps({k: data[k] for k in ("control_points", "knots", "duration")}))
    with pytest.warns(UserWarning, match=r"bare\.json records no config: judged on the embedded "
                                         r"default \(PAP: .*\); config= names its own"):
        hp.load_solution(bare)
    other = tmp_path / "other.toml"
    other.write_text(re.sub(r"(?m)^velocity = [\d.]+", "velocity = 30.0", default_config_text()))
    with pytest.warns(UserWarning, match=r"was planned for another config .*limits\.velocity"):
        hp.load_solution(path, config=other)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hp.load_solution(path)                               # its own config: nothing to say
        hp.load_solution(bare, config="pap")


def test_plan_warns_what_the_command_notes(tmp_path):
    """Principal moments no rigid body has: ``hexaplan plan`` printed a note, ``plan()`` was
    silent."""
    from hexaplan.config import default_config_text

    text, n = re.subn(r"(?m)^inertia = \[73\.2, 143\.3, 73\.2\]", "inertia = [10.0, 10.0, 143.3]",
                      default_config_text())
    assert n == 1
    path = tmp_path / "odd.toml"
    path.write_text(text)
    with pytest.warns(UserWarning) as seen:
        hp.plan(path, population=8, generations=0, refine=False)
    notes = [str(w.message) for w in seen]
    assert any(re.match(r"mechanism\.platform\.inertia .*no rigid body", n) for n in notes), notes
    # and the paper's reference is not compared with a changed machine: said too
    assert any("[reference] solutions (paper Table III) were made for another problem" in n
               for n in notes), notes


def test_the_interface_locks_the_run_folder_as_the_command_does(small_result, tmp_path):
    """plan(out=...) and save() ran into a folder that a running `hexaplan plan` held, and two
    runs shared one checkpoint (a trial): both now take the folder's lock, and a folder in use
    is refused naming its holder."""
    from hexaplan.rundir import RunLock

    folder = tmp_path / "busy"
    with RunLock(folder, what="hexaplan plan"):
        with pytest.raises(UserError, match="in use by hexaplan plan"):
            hp.plan(python_built_default(), out=folder, **BUDGET)
        with pytest.raises(UserError, match="in use by hexaplan plan"):
            small_result.save(folder, report=False)
        assert sorted(p.name for p in folder.iterdir()) == [".hexaplan.lock"]
    # free again: the save goes through and leaves no lock behind
    small_result.save(folder, report=False)
    assert (folder / "manifest.json").is_file() and not (folder / ".hexaplan.lock").exists()


def test_an_empty_result_warns_why_and_workers_take_numpy_integers():
    """A plan that certified nothing returned an empty result without a word in Python (the
    command says which limit stopped it); numpy's integers were refused as workers only."""
    from hexaplan.config import default_config_text, parse_config

    text = default_config_text()
    assert text.count("control_margin = 0.0") == 1
    wide = parse_config(text.replace("control_margin = 0.0", "control_margin = 100.0"), "wide.toml")
    with pytest.warns(UserWarning, match="^no feasible motion found: the least-violating "
                                         "candidates exceed"):
        result = hp.plan(wide, population=12, generations=3, refine=False,
                         workers=np.int64(1))
    assert len(result) == 0


def test_an_argument_of_the_call_is_named_as_the_caller_wrote_it(small_result, tmp_path):
    """``plan("precision", population="20")`` blamed the file ("precision.toml:
    optimizer.population must be ..."), and load_solution's refusals named the command
    line's --config and "this command"."""
    with pytest.raises(UserError, match=r"^population must be an integer in \[4, 5000\], "
                                        r"got '20'$"):
        hp.plan("precision", population="20")
    with pytest.raises(UserError, match=r"^seed must be an integer >= 0, got 1\.5$"):
        hp.plan("precision", seed=1.5)
    path = small_result.select("knee").save(tmp_path / "knee.json")
    data = json.loads(path.read_text())
    data["config"] = data["config"].replace("velocity = 15.0", "velocity = 30.0", 1)
    path.write_text(json.dumps(data))
    with pytest.raises(UserError, match="with config=$") as info:
        hp.load_solution(path)
    assert "--config" not in str(info.value)
    (tmp_path / "seq.json").write_text(json.dumps({"sequence": []}))
    with pytest.raises(UserError, match="load_solution takes one move") as info:
        hp.load_solution(tmp_path / "seq.json")
    assert "this command" not in str(info.value)


def test_a_plan_into_an_earlier_runs_folder_clears_it_as_it_starts(small_result, saved_run,
                                                                  tmp_path):
    """plan(out=) of a folder that held a complete run, interrupted or never saved, left that
    run passing for complete beside the new checkpoint (a trial's select handed out its
    motion): as the command does, its outputs go as the run starts, with a warning, and its
    config.toml stays; save() writes the new run's."""
    folder = _saved_copy(saved_run, tmp_path / "run")    # small_result.save(..., report=False)
    config = (folder / "config.toml").read_text()
    with pytest.warns(UserWarning, match="held an earlier run, whose outputs are removed"):
        again = hp.plan(python_built_default(), out=folder, **BUDGET)
    assert not (folder / "front.json").exists() and not (folder / "manifest.json").exists()
    assert (folder / "config.toml").read_text() == config
    assert (folder / "checkpoint.bin").is_file()
    with warnings.catch_warnings():
        warnings.simplefilter("error")             # its own folder: nothing to say
        again.save(folder, report=False)
    assert (folder / "manifest.json").is_file() and (folder / "checkpoint.bin").is_file()

    # saving another run there (a trial's save removed the earlier run's selection without a
    # word, and left its checkpoint, of another seed and population, beside the new front)
    again.select("knee").save(folder / "selected-knee.json")
    (folder / "notes.txt").write_text("mine")
    with pytest.warns(UserWarning, match=r"run: held an earlier run, whose outputs save\(\) "
                                         r"removes .* with its checkpoint; files of other "
                                         r"names stay$"):
        small_result.save(folder, report=False)
    assert not (folder / "checkpoint.bin").exists()
    assert not (folder / "selected-knee.json").exists()
    assert (folder / "notes.txt").read_text() == "mine"
    assert main(["select", str(folder), "--by", "knee", "--out", str(tmp_path / "k.json")]) == 0


def test_malformed_arguments_of_the_lower_level_functions_are_named():
    """A trial: 35 values of a 36-value layout were decoded to some motion, a 5-value pose
    gave numpy's broadcasting error, and ``save(report="no")`` drew the report."""
    import numpy as np

    from hexaplan.config import load_config
    from hexaplan.problem import make_problem
    from hexaplan.units import pose_to_si

    problem = make_problem(load_config())
    with pytest.raises(ValueError, match="36 values each"):
        problem.evaluate(np.zeros((3, 35)))
    with pytest.raises(ValueError, match="a pose has 6 values"):
        pose_to_si([1, 2, 3, 4, 5])
    assert pose_to_si([[0, 1000, 0, 180, 0, 0]]).shape == (1, 6)


def test_save_takes_a_boolean_report(small_result, tmp_path):
    from hexaplan.errors import UserError

    with pytest.raises(UserError, match="report must be True or False, got 'no'"):
        small_result.save(tmp_path / "run", report="no")
    assert not (tmp_path / "run").exists()


def test_the_model_functions_refuse_what_they_cannot_read_in_one_line():
    """A library trial: build_mechanism("precision") was an AttributeError, a pose of the
    wrong shape an IndexError deep in the model, evaluate() of no rows a reshape error, a
    misspelt limit a TypeError about five missing arguments, select("kne") no hint. Each now
    works or says what is wrong."""
    import numpy as np

    import hexaplan as hp
    from hexaplan.front import parse_choice

    mech = hp.build_mechanism("precision")
    assert np.array_equal(mech.base, hp.build_mechanism(hp.load_config("precision")).base)
    for fn, arg, shape in ((hp.jacobian, np.zeros(5), "(..., 6)"),
                           (hp.leg_lengths, [1.0, 2.0], "(..., 6)"),
                           (hp.static_forces, np.zeros((3, 4)), "(..., 6)"),
                           (hp.inverse_dynamics, np.zeros((2, 6)), "(..., 3 or more, 6)")):
        with pytest.raises(hp.UserError, match=re.escape(f"must have shape {shape}")):
            fn(mech, arg)
    assert hp.inverse_dynamics(mech, np.zeros((5, 3, 6)) + mech.home[None, None]).shape == (5, 6)
    problem = hp.make_problem(hp.load_config("precision"), mech)
    with pytest.raises(hp.UserError, match=r"make_problem: the mechanism is 'PAP: 6-UPU cabin "
                                           r"assembly platform', the config's machine is 'PH-5"):
        hp.make_problem(hp.load_config("precision"), hp.build_mechanism())
    empty = problem.evaluate(np.zeros((0, problem.n_var)))
    assert empty.F.shape == (0, 3) and empty.utilisation.shape == (0, len(problem.names))
    with pytest.raises(hp.UserError, match=r"unknown key limits.velocty \(did you mean limits.velocity\?\)"):
        hp.limits(stroke=10, velocty=15, acceleration=10, jerk=5, force=100)
    with pytest.raises(hp.UserError, match="hexaplan.limits: force is missing"):
        hp.limits(10, 15, 10, 5)
    with pytest.raises(hp.UserError, match=r"got 'kne' \(did you mean knee\?\)"):
        parse_choice("kne", name="by")


def test_forward_kinematics_in_mm_names_what_went_wrong():
    """A trial: lengths no pose has gave "largest residual nan mm", and a guess on the far
    side of the base gave the mirror-image pose without a word (the same lengths, but an
    assembly mode the machine cannot reach from home). The first says the iteration left
    the machine's poses; the second is refused, naming the joint and the plane."""
    import hexaplan.mm as hm

    lengths = hm.leg_lengths(None, [0.0, 1000.0, 0.0, 0.0, 0.0, 0.0])
    assert np.allclose(hm.forward_kinematics(None, lengths)[:3], [0.0, 1000.0, 0.0], atol=1e-9)
    with pytest.raises(ValueError, match=r"another assembly mode than the home pose \(platform "
                                         r"joint \d on the other side of the plane of the base"):
        hm.forward_kinematics(None, lengths, guess=[0.0, -1000.0, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="the iteration left the machine's poses") as info:
        hm.forward_kinematics(None, [1300.0] * 5 + [9000.0])
    assert "nan" not in str(info.value)


def test_small_conveniences_a_trial_missed(capsys):
    """hp.mm without its own import (the README names hexaplan.mm), a shipped config's name
    with a typo ("did you mean"), and a leg-length error that speaks of lengths."""
    import hexaplan as hp
    from hexaplan.cli import main
    from hexaplan.config import shipped_config_text

    assert hp.mm.leg_lengths(None, [0.0, 1005.07, 0.0, 0.0, 0.0, 0.0]).shape == (6,)
    assert "mm" in dir(hp)
    with pytest.raises(hp.UserError, match=r"'precison' \(did you mean precision\?\)"):
        shipped_config_text("precison")
    with pytest.raises(hp.UserError, match=r"no such config file \(did you mean precision\?\)"):
        hp.load_config("precison")
    assert main(["config", "precison"]) == 2
    assert "(did you mean precision?)" in capsys.readouterr().err
    with pytest.raises(ValueError, match=r"leg lengths must have shape \(\.\.\., 6\) \(six lengths "
                                         r"in mm per pose\), got shape \(5,\)"):
        hp.mm.forward_kinematics(None, [1300.0] * 5)


def test_the_si_functions_refuse_a_config_and_bad_shapes_in_one_line():
    """A trial: hp.leg_lengths(config, pose) raised AttributeError ('Config' has no 'euler'),
    hp.rotation_matrix with an unknown convention a KeyError, a five-number length vector a
    reshape error; make_problem("pap") an AttributeError, though build_mechanism("pap")
    works."""
    config = hp.load_config("pap")
    mech = hp.build_mechanism(config)
    pose = np.array([0.0, 1.00507, 0.0, 0.0, 0.0, 0.0])
    for name, args in (("leg_lengths", (config, pose)), ("jacobian", (config, pose)),
                       ("static_forces", ("pap", pose)), ("forward_kinematics", (None, pose)),
                       ("inverse_dynamics", (config, np.zeros((3, 6))))):
        with pytest.raises(hp.UserError, match=rf"^{name} takes a Mechanism \(SI: m, rad\), got "
                                               r"\w+: make one with hexaplan.build_mechanism"):
            getattr(hp, name)(*args)
    with pytest.raises(hp.UserError, match=r"hexaplan.mm.leg_lengths\(config, \.\.\.\) in mm"):
        hp.leg_lengths(config, pose)
    with pytest.raises(hp.UserError, match="euler must be one of scipy's 24 conventions"):
        hp.rotation_matrix([0.0, 0.0, 0.0], "abc")
    with pytest.raises(hp.UserError, match=r"angles must have shape \(\.\.\., 3\)"):
        hp.rotation_matrix([0.0, 0.0])
    with pytest.raises(hp.UserError, match=r"leg lengths must have shape \(\.\.\., 6\)"):
        hp.forward_kinematics(mech, np.ones(5))
    with pytest.raises(hp.UserError, match=r"guess must be one pose or one per row"):
        hp.forward_kinematics(mech, np.ones((3, 6)), np.zeros((2, 6)))
    by_name = hp.make_problem("pap")
    assert by_name.n_var == hp.make_problem(config).n_var
    assert hp.analyse_task("pap", mech).min_time == hp.analyse_task(config, mech).min_time


def test_plan_checks_a_config_object_as_it_checks_a_file():
    """dataclasses.replace builds a Config no check has seen: a negative population reached
    numpy ("negative dimensions"), a negative velocity ruckig."""
    import dataclasses

    config = hp.load_config("precision")
    with pytest.raises(hp.UserError, match=r"optimizer.population must be an integer in \[4, "):
        hp.plan(config.with_optimizer(population=-10), generations=1)
    slow = dataclasses.replace(config, limits=dataclasses.replace(config.limits, velocity=-5.0))
    with pytest.raises(hp.UserError, match="limits.velocity must be a positive number, got -5"):
        hp.plan(slow, generations=1)
    with pytest.raises(hp.UserError, match="resume must be True or False, got 'no'"):
        hp.plan(config, generations=1, resume="no")
    limits = config.limits
    assert list(limits) == limits.keys() == [k for k, _ in limits.items()]
    assert dict(limits) == dict(limits.items()) and len(limits) == len(limits.items())


def test_a_plan_s_certified_and_history_are_copies(tmp_path):
    """A trial set result.certified[:] = 0 and save() wrote certified utilisations of 0: a
    false certificate on disk."""
    result = hp.plan("precision", population=8, generations=2, refine=False, workers=1)
    before = result.certified.copy()
    result.certified[:] = 0.0
    result.history.clear()
    np.testing.assert_array_equal(result.certified, before)
    assert len(result.history) == 3
    assert {"simulate", "simulate_sequence", "write_simulation", "mm"} <= set(hp.__all__)
    # the command's warnings and checks, in Python too (a trial: export at 5 Hz was silent)
    knee = result.select()
    with pytest.warns(UserWarning, match=r"setpoint periods at 5 Hz: a controller"):
        knee.export(tmp_path / "coarse.csv", rate=5)
    for bad, match in ((dict(progress=5), "progress must be a function"),
                       (dict(mass_error=True), "the mass error must be a number, got True"),
                       (dict(rate="500"), "the controller rate must be a number, got '500'")):
        with pytest.raises(hp.UserError, match=match):
            hp.simulate(knee, **bad)
    with pytest.raises(hp.UserError, match="write_simulation: result must be what "):
        hp.write_simulation(None, tmp_path / "sim")
    # a folder that cannot be made is said so, not blamed on the disk's free space
    (tmp_path / "a-file").write_text("")
    with pytest.raises(hp.UserError, match=r"a-file/x\.csv: cannot write: ") as info:
        knee.export(tmp_path / "a-file" / "x.csv", rate=100)
    assert "free on its disk" not in str(info.value)


def test_encode_config_vectors_and_a_folder_say_what_is_wrong(tmp_path, capsys):
    """A trial: encode() took a knot past the duration and decoded a longer motion without a
    word; task.goal = [1e300, ...] was called "not finite" (the rule is a size cap); a folder
    given as a pose file read "[Errno 21] Is a directory"."""
    from hexaplan.cli import main
    from hexaplan.config import default_config_text

    layout = hp.make_layout(hp.load_config("pap"))
    points = np.zeros((layout.n_free, 6))
    knots = np.arange(1.0, layout.n_times)
    assert hp.encode(layout, points, knots, float(layout.n_times))[-1] == layout.n_times
    with pytest.raises(hp.UserError, match=r"knots must increase strictly inside \(0, duration"):
        hp.encode(layout, points, knots, knots[-1] - 0.5)
    with pytest.raises(hp.UserError, match=r"control_points must be \d+ free control points"):
        hp.encode(layout, points[1:], knots, 9.0)
    text = default_config_text()
    huge = re.sub(r"(?m)^goal = \[[\d.]+", "goal = [1e300", text)
    with pytest.raises(hp.UserError, match=r"task.goal must be a list of 6 finite numbers of at "
                                           r"most 1e\+12 in magnitude"):
        hp.parse_config(huge, "huge.toml")
    assert main(["evaluate", "--poses", str(tmp_path)]) == 2
    assert capsys.readouterr().err.strip().endswith("is a folder, not a pose trajectory file")
