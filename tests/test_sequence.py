"""Sequences of stages (way-poses, per-stage limits, dwells): the issue "Assembly sequences".

Evidence: a two-stage docking on the default machine plans; the whole sequence is continuous,
rests at its way-pose during the dwell, and each stage keeps its own limits (the insertion's
slower velocity included) at every sample of a 1 kHz trajectory and in its certificate; the
combined front is non-dominated, and its extremes are those of the stage fronts; select,
evaluate and export work on the whole sequence; the one-stage config is unchanged.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from hexaplan import plan_sequence
from hexaplan.cli import main
from hexaplan.config import default_config_text, load_config, parse_config, stage_configs
from hexaplan.optimize import pareto
from hexaplan.optimize.sequence import combine_fronts
from hexaplan.io import TRAJECTORY_COLUMNS
from tomltext import with_time_bound

WAY = [80.0, 1040.0, -5.0, 4.36, -2.58, 3.24]
GOAL = [103.26, 1028.47, -6.18, 4.36, -2.58, 3.24]
DWELL = 2.0
SLOW = 5.0


def sequence_text() -> str:
    text = default_config_text().replace("goal = [103.26, 1028.47, -6.18, 4.36, -2.58, 3.24]\n", "")
    return text + f"""
[[task.stages]]
name = "pre-insertion"
pose = {WAY}
dwell = {DWELL}

[[task.stages]]
name = "insertion"
pose = {GOAL}
limits = {{velocity = {SLOW}, acceleration = 8.0}}
"""


def test_stage_configs_chain_the_poses_and_override_the_limits():
    config = parse_config(sequence_text(), "seq.toml")
    assert config.is_sequence and tuple(config.task.goal) == tuple(GOAL)
    a, b = stage_configs(config)
    assert tuple(a.task.start) == tuple(config.task.start) and tuple(a.task.goal) == tuple(WAY)
    assert tuple(b.task.start) == tuple(WAY) and tuple(b.task.goal) == tuple(GOAL)
    assert a.limits.velocity == 15.0 and b.limits.velocity == SLOW and b.limits.acceleration == 8.0
    assert b.limits.jerk == config.limits.jerk
    assert not a.is_sequence and a.task.home == config.task.home
    assert parse_config(__import__("hexaplan.config", fromlist=["x"]).config_to_toml(config)) == config
    # a sequence is never compared with the paper's single-move solutions: no note about them
    from hexaplan.plausibility import setting_notes

    assert not [n for n in setting_notes(config) if "[reference]" in n]
    # the single move is the one-stage case, unchanged
    single = load_config()
    assert stage_configs(single) == [single] and not single.is_sequence


def test_a_stage_s_own_time_bounds_are_shown_by_check_and_plan(tmp_path, capsys):
    """A stage's time_bounds worked but were shown nowhere: check and the plan's stage table
    said "limits overridden: -" (a trial's new user)."""
    from hexaplan.cli import main

    cfg = tmp_path / "seq.toml"
    cfg.write_text(with_time_bound(sequence_text(), 20.0).replace(      # small 1 kHz tables
        'name = "pre-insertion"\n', 'name = "pre-insertion"\ntime_bounds = [0.5, 19.0]\n'))
    assert main(["check", "--config", str(cfg)]) == 0
    out = capsys.readouterr().out
    assert "stage 1 of 2: pre-insertion (then 2 s at rest); time bounds [0.5, 19] s" in out, out
    assert "stage 2 of 2: insertion; limits overridden: velocity = 5.0, acceleration = 8.0\n" in out
    run = tmp_path / "run"
    assert main(["plan", "--config", str(cfg), "--out", str(run), "--population", "8",
                 "--generations", "1", "--no-refine", "--no-report"]) == 0
    assert "time bounds [0.5, 19] s" in capsys.readouterr().out
    stages = json.loads((run / "summary.json").read_text())["stages"]
    assert [s["time_bounds_s"] for s in stages] == [[0.5, 19.0], None]


def test_a_goal_that_is_not_the_last_stage_is_refused():
    text = sequence_text().replace("\nstart = ", "\ngoal = [1.0, 1000.0, 0.0, 0.0, 0.0, 0.0]\nstart = ", 1)
    from hexaplan.errors import UserError

    with pytest.raises(UserError, match="last stage"):
        parse_config(text, "seq.toml")


def test_combined_front_is_nondominated_with_the_stage_extremes():
    rng = np.random.default_rng(5)

    def front(n):
        t = np.sort(rng.uniform(5, 20, n))
        return np.column_stack([t, 600 + 1000 / t + rng.uniform(0, 5, n), 500 / t**3])

    fa, fb = front(30), front(25)
    members, F = combine_fronts([fa, fb], dwell=DWELL)
    np.testing.assert_array_equal(pareto.nondominated(pareto.search_objectives(F)), np.arange(len(F)))
    np.testing.assert_allclose(F[:, 0], fa[members[:, 0], 0] + fb[members[:, 1], 0] + DWELL)
    np.testing.assert_allclose(F[:, 1], fa[members[:, 0], 1] + fb[members[:, 1], 1])
    np.testing.assert_allclose(F[:, 2], np.maximum(fa[members[:, 0], 2], fb[members[:, 1], 2]))
    assert F[:, 0].min() == pytest.approx(fa[:, 0].min() + fb[:, 0].min() + DWELL)
    assert F[:, 1].min() == pytest.approx(fa[:, 1].min() + fb[:, 1].min())
    assert F[:, 2].min() == pytest.approx(max(fa[:, 2].min(), fb[:, 2].min()))


def test_times_an_ulp_apart_that_the_dwell_makes_equal_leave_no_dominated_member():
    """Two stage-2 members whose times differ by one ulp: with the dwell added they tie, and
    the one with more energy and jerk is then dominated; it must not reach the front."""
    fa = np.array([[1.0, 10.0, 1e-3]])
    fb = np.array([[2.0, 6.0, 2e-3], [np.nextafter(2.0, 3.0), 5.0, 1e-3]])
    assert fa[0, 0] + fb[0, 0] != fa[0, 0] + fb[1, 0]
    assert fa[0, 0] + fb[0, 0] + 5.0 == fa[0, 0] + fb[1, 0] + 5.0
    members, F = combine_fronts([fa, fb], dwell=5.0)
    np.testing.assert_array_equal(members, [[0, 1]])
    np.testing.assert_array_equal(F, [[8.0, 15.0, 1e-3]])
    single, F1 = combine_fronts([fb], dwell=5.0 + 1.0)
    assert len(F1) == 1 and single[0, 0] == 1


def test_extra_objectives_combine_by_their_own_rule():
    """A fourth column that takes the largest over the stages (the peak force) and a fifth
    that adds up: each sequence's values follow from its members', the front is
    non-dominated in all five, and each objective's best is the stages' best combined."""
    from dataclasses import replace

    from hexaplan.objectives import make_objectives

    objectives = make_objectives(extra=("max_force_N",))
    objectives += (replace(objectives[3], name="work_J", short="work", reduction="sum"),)
    rng = np.random.default_rng(7)

    def front(n):
        t = np.sort(rng.uniform(5, 20, n))
        return np.column_stack([t, 600 + 1000 / t + rng.uniform(0, 5, n), 500 / t**3,
                                rng.uniform(1000, 3000, n), rng.uniform(0, 50, n)])

    fa, fb = front(12), front(10)
    members, F = combine_fronts([fa, fb], dwell=DWELL, objectives=objectives)
    a, b = fa[members[:, 0]], fb[members[:, 1]]
    np.testing.assert_allclose(F[:, 0], a[:, 0] + b[:, 0] + DWELL)
    np.testing.assert_allclose(F[:, [1, 4]], a[:, [1, 4]] + b[:, [1, 4]])
    np.testing.assert_array_equal(F[:, [2, 3]], np.maximum(a[:, [2, 3]], b[:, [2, 3]]))
    log = [o.log for o in objectives]
    np.testing.assert_array_equal(pareto.nondominated(pareto.search_objectives(F, log)),
                                  np.arange(len(F)))
    assert F[:, 3].min() == pytest.approx(max(fa[:, 3].min(), fb[:, 3].min()))
    assert F[:, 4].min() == pytest.approx(fa[:, 4].min() + fb[:, 4].min())


def test_a_sequence_minimises_the_peak_force_too(tmp_path, capsys):
    """[objectives] extra in a sequence: the front of whole sequences has the peak force as
    its fourth column (the largest of its stage motions', as each stage's front gives it),
    its extreme's trajectory, select's min-force and four weights, and a continuous export."""
    text = with_time_bound(sequence_text(), 20.0).replace(
        'energy = "absolute"', 'energy = "absolute"\nextra = ["max_force_N"]', 1)
    cfg = tmp_path / "seq4.toml"
    cfg.write_text(text)
    out = tmp_path / "run"
    assert main(["plan", "--config", str(cfg), "--out", str(out), "--population", "8",
                 "--generations", "1", "--no-refine", "--quiet", "--no-report"]) == 0
    printed = capsys.readouterr().out
    assert "peak leg force (N)" in printed and "peak leg force the largest" in printed
    header, body = read_csv(out / "front.csv")
    assert header[:4] == ["time_s", "energy_J", "max_jerk_mm_s3", "max_force_N"]
    stage_force = []
    for k, name in enumerate(("01-pre-insertion", "02-insertion")):
        h, b = read_csv(out / "stages" / name / "front.csv")
        stage_force.append(b[:, h.index("max_force_N")])
    members = body[:, 4:6].astype(int)
    np.testing.assert_array_equal(body[:, 3], np.maximum(stage_force[0][members[:, 0]],
                                                         stage_force[1][members[:, 1]]))
    summary = json.loads((out / "summary.json").read_text())
    box = summary["hypervolume_box"]
    assert [b["name"] for b in box] == ["time_s", "energy_J", "max_jerk_mm_s3", "max_force_N"]
    stage_boxes = [json.loads((out / s["folder"] / "summary.json").read_text())["hypervolume_box"]
                   for s in summary["stages"]]
    for k, pick, shift in ((0, sum, DWELL), (1, sum, 0.0), (2, max, 0.0), (3, max, 0.0)):
        for end in ("lo", "hi"):
            assert box[k][end] == pytest.approx(pick(b[k][end] for b in stage_boxes) + shift)
    assert summary["extremes"]["min_force"]["max_force_N"] == body[:, 3].min()
    assert (out / "trajectories" / "min_force.json").is_file()
    assert main(["select", str(out), "--by", "min-force", "--out", str(tmp_path / "f.json")]) == 0
    chosen = json.loads((tmp_path / "f.json").read_text())
    assert chosen["objectives"]["max_force_N"] == body[:, 3].min()
    assert "peak leg force" in capsys.readouterr().out
    assert main(["select", str(out), "--by", "weights=1,1,1"]) == 2
    assert "four non-negative numbers" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "f.json"), "--rate", "50",
                 "--out", str(tmp_path / "f.csv")]) == 0
    capsys.readouterr()


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    folder = tmp_path_factory.mktemp("seq")
    cfg = folder / "seq.toml"
    cfg.write_text(with_time_bound(sequence_text(), 20.0))        # stages of at most 20 s
    out = folder / "run"
    import hexaplan.cli
    import hexaplan.optimize.run as run_module
    from hexaplan.optimize.refine import RefineSettings

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_module, "RefineSettings", lambda **kw: RefineSettings(
            **(kw | {"maxiter": 10, "jerk_durations": (1.3,), "energy_durations": (2.0,), "sweep": 4})))
        mp.setattr(hexaplan.cli, "_build_report", lambda out, records=None, **kw: None)
        assert main(["plan", "--config", str(cfg), "--out", str(out), "--population", "16",
                     "--generations", "3", "--quiet"]) == 0
    return folder, out


def read_csv(path):
    with open(path, newline="") as fh:
        rows = [r for r in csv.reader(fh) if r and not r[0].startswith("#")]
    return rows[0], np.array(rows[1:], dtype=float)


def test_the_sequence_run_folder(planned):
    folder, out = planned
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "sequence" and [s["name"] for s in summary["stages"]] == [
        "pre-insertion", "insertion"]
    for s in summary["stages"]:
        assert (out / s["folder"] / "manifest.json").is_file()
    assert (out / "manifest.json").is_file()
    header, body = read_csv(out / "front.csv")
    assert header[:3] == ["time_s", "energy_J", "max_jerk_mm_s3"] and len(body) > 0
    F = body[:, :3]
    np.testing.assert_array_equal(pareto.nondominated(pareto.search_objectives(F)), np.arange(len(F)))
    assert 0.0 <= summary["hypervolume"] <= 1.0
    assert F[:, 0].min() >= summary["lower_bounds"]["time_s"] - 1e-9


def test_the_whole_sequence_is_continuous_rests_at_the_way_pose_and_keeps_each_stage_limits(planned,
                                                                                          capsys):
    folder, out = planned
    sol = out / "sel.json"
    assert main(["select", str(out), "--by", "knee", "--out", str(sol)]) == 0
    data = json.loads(sol.read_text())
    assert [s["name"] for s in data["sequence"]] == ["pre-insertion", "insertion"]
    traj = folder / "whole.csv"
    assert main(["evaluate", str(sol), "--rate", "1000", "--out", str(traj)]) == 0
    header, rows = read_csv(traj)
    assert header == TRAJECTORY_COLUMNS
    t = rows[:, 0]
    pose = rows[:, 1:7]
    t1 = data["sequence"][0]["duration"]
    t2 = data["sequence"][1]["duration"]
    assert t[-1] == pytest.approx(t1 + DWELL + t2, abs=1e-6)      # %.9g in the CSV
    # continuous: no jump between consecutive 1 kHz samples beyond what the speed allows
    assert np.abs(np.diff(pose[:, :3], axis=0)).max() < 15.0 * 1e-3 * 2
    vel = rows[:, [header.index(f"vel{i}_mm_s") for i in range(1, 7)]]
    acc = rows[:, [header.index(f"acc{i}_mm_s2") for i in range(1, 7)]]
    dwell = (t >= t1 + 1e-6) & (t <= t1 + DWELL - 1e-6)
    assert dwell.sum() > 1000
    np.testing.assert_allclose(pose[dwell], np.broadcast_to(WAY, pose[dwell].shape), atol=1e-6)
    assert np.abs(vel[dwell]).max() < 1e-9 and np.abs(acc[dwell]).max() < 1e-9
    jerk = rows[:, [header.index(f"jerk{i}_mm_s3") for i in range(1, 7)]]
    assert np.abs(jerk[t < t1]).max() > 0 and not jerk[dwell].any()    # at rest: no jerk
    first, second = t < t1, t > t1 + DWELL
    assert np.abs(vel[first]).max() <= 15.0 and np.abs(vel[second]).max() <= SLOW
    assert np.abs(acc[second]).max() <= 8.0
    sp = folder / "whole.setpoints.csv"
    assert main(["export", str(sol), "--rate", "100", "--out", str(sp)]) == 0
    header, rows = read_csv(sp)
    assert rows[0, 0] == 0.0 and rows[-1, 0] >= t[-1] - 1e-9
    np.testing.assert_allclose(np.diff(rows[:, 0]), 0.01, atol=1e-12)
    # the metadata says where each stage's rows start (the second after the first and its dwell)
    meta = json.loads(sp.read_text().splitlines()[0][2:])
    assert [s["start_s"] for s in meta["stages"]] == pytest.approx([0.0, t1 + DWELL], abs=1e-9)
    # too few setpoints in the shortest stage's motion: warned, naming the stage (a sequence's
    # export said nothing, however few)
    durations = [t1, t2]
    k = int(np.argmin(durations))
    capsys.readouterr()
    assert main(["export", str(sol), "--rate", f"{20.0 / durations[k]:.6g}", "--out", str(sp)]) == 0
    err = capsys.readouterr().err
    assert f"warning: stage {k + 1} (" in err and "setpoint periods at" in err, err
    # a period longer than a stage's motion is refused, as for a single move (at 0.25 Hz a
    # trial's 0.5 s lift fell between two setpoints, exit 0 with a warning)
    rate = 0.5 / durations[k]
    assert 1.0 / rate < t1 + DWELL + t2
    sp.unlink()
    assert main(["export", str(sol), "--rate", f"{rate:.6g}", "--out", str(sp)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(f"hexaplan: error: stage {k + 1} (") and "\n" not in err, err
    assert "is longer than the motion" in err and not sp.exists()


def test_report_of_a_sequence_builds_each_stage_and_animate_refuses_it(planned, capsys,
                                                                       monkeypatch):
    folder, out = planned
    import hexaplan.report

    built = []
    monkeypatch.setattr(hexaplan.report, "build_report",
                        lambda d, records=None, progress=None: built.append(Path(d)) or [])
    assert main(["report", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert built == [out / s["folder"] for s in summary["stages"]]
    # and the front of whole sequences, drawn (a trial found no report for the whole move)
    printed, err = capsys.readouterr()
    assert "report of whole sequences (figures) 1/1" in err, err
    assert f"wrote 3 files to {out}/ (the front of whole sequences)" in printed, printed
    page = (out / "report.html").read_text()
    assert "sequence report" in page and "data:image/png;base64," in page
    assert "; dwells 2, 0 s" in page                 # as given (not "2.000, 0 s")
    for s in summary["stages"]:
        assert f'href="{s["folder"]}/report.html"' in page
    for name, e in summary["extremes"].items():
        assert f"<td class=\"l\">{name}</td>" in page
    assert (out / "figures" / "pareto.png").read_bytes()[:4] == b"\x89PNG"
    # its members are whole sequences, and the title says so
    count = len(json.loads((out / "front.json").read_text()))
    assert (f"Pareto front: {count} certified sequences"
            in (out / "figures" / "pareto.svg").read_text())
    capsys.readouterr()
    assert main(["animate", str(out / "trajectories" / "min_time.json"), "--out",
                 str(folder / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "a sequence solution" in err and "stages/" in err, err
    assert not (folder / "a.gif").exists()


def test_a_stage_s_report_waits_for_the_plan_of_its_sequence(planned, capsys):
    """A plan of a sequence holds its folder's lock, not its stages': a report of a stage
    folder ran beside a re-plan of the sequence, which replaced the figures it read."""
    from hexaplan.rundir import RunLock

    folder, out = planned
    stage = out / json.loads((out / "summary.json").read_text())["stages"][0]["folder"]
    with RunLock(out, what="hexaplan plan"):
        assert main(["report", str(stage), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{out}: is in use by hexaplan plan" in err, err
    assert not (out / ".hexaplan.lock").exists() and not (stage / ".hexaplan.lock").exists()


def test_an_edited_sequence_solution_is_refused_with_a_remedy_that_works(planned, capsys):
    """A sequence plays on its own config alone (--config is refused for one), so an edited
    file's message points at the run folder and the stages' own solutions, not at --config."""
    folder, out = planned
    chosen = folder / "edited-knee.json"
    assert main(["select", str(out), "--by", "knee", "--out", str(chosen)]) == 0
    data = json.loads(chosen.read_text())
    data["config"] = data["config"].replace("velocity = 15", "velocity = 30", 1)
    assert "velocity = 30" in data["config"]
    chosen.write_text(json.dumps(data))
    capsys.readouterr()
    assert main(["export", str(chosen), "--rate", "50", "--out", str(folder / "e.csv")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "does not match its config_digest" in err[0], err
    assert "hexaplan select SEQDIR" in err[0] and "--config" not in err[0]
    assert not (folder / "e.csv").exists()


@pytest.mark.slow
def test_the_library_simulates_a_sequence_stage_by_stage(planned, capsys):
    """hexaplan.simulate of a sequence only named the command line as the way forward (a
    trial of the Python API): simulate_sequence gives one result per stage, each named as the
    command's, and simulate's refusal names it."""
    pytest.importorskip("mujoco")
    import hexaplan as hp
    from hexaplan.errors import UserError

    folder, out = planned
    chosen = folder / "api-knee.json"
    assert main(["select", str(out), "--by", "knee", "--out", str(chosen)]) == 0
    capsys.readouterr()
    with pytest.raises(UserError, match="simulate_sequence"):
        hp.simulate(chosen)
    seen = set()
    results = hp.simulate_sequence(chosen, rate=200, settle=0.0,
                                   progress=lambda k, done, total: seen.add(k))
    sol = json.loads(chosen.read_text())
    assert len(results) == 2 and seen == {0, 1}
    for k, (result, stage) in enumerate(zip(results, sol["sequence"])):
        name = ("pre-insertion", "insertion")[k]
        assert result.names["solution"] == f"api-knee.json (stage {k + 1} of 2: {name})"
        summary = result.summary()
        assert summary["duration_s"] == pytest.approx(stage["duration"])
        assert summary["max_position_error_mm"] < 1.0
    assert "[stage 2 of 2: insertion]" in results[1].summary()["config"]
    # a member of a sequence's front (SequencePlanResult.select gives one): the same motions
    from hexaplan.sequences import open_sequence

    member = hp.SequenceSolution(config=open_sequence(chosen).config, record_=sol,
                                 objectives=sol["objectives"], index=7)
    again = hp.simulate_sequence(member, rate=200, settle=0.0)
    for k, (a, b) in enumerate(zip(again, results)):
        assert a.names["solution"].startswith(f"sequence member 7 (stage {k + 1} of 2: ")
        np.testing.assert_array_equal(a.summary()["max_position_error_mm"],
                                      b.summary()["max_position_error_mm"])
    with pytest.raises(UserError, match="problem is the stages' own"):
        hp.simulate_sequence(chosen, problem=None)
    with pytest.raises(UserError, match="give a SequenceSolution"):
        hp.simulate_sequence(3.0)


@pytest.mark.slow
def test_simulate_runs_a_selected_sequence_stage_by_stage(planned, capsys, monkeypatch):
    """A selected sequence was refused by simulate, whose hint pointed at the stages' own
    extremes (not the motions the sequence uses). Each stage's motion is now simulated on
    the sequence's machine, with its own limits, into its own folder."""
    pytest.importorskip("mujoco")
    folder, out = planned
    chosen = folder / "sim-knee.json"
    assert main(["select", str(out), "--by", "knee", "--out", str(chosen)]) == 0
    sol = json.loads(chosen.read_text())
    capsys.readouterr()
    sims = folder / "sim-knee.sim"
    # into a folder that holds an earlier simulation of a sequence with stages of the same
    # names and one more (its files' stand-ins: simulating the sequence once more for them
    # took a third of the test), with a model per stage (a stage's limits are its model's):
    # the earlier stage folders are replaced, never left beside the new ones
    for name in ("01-pre-insertion", "02-insertion", "03-old-stage"):
        (sims / name).mkdir(parents=True)
        (sims / name / "simulation.json").write_text("{}")
        (sims / name / "simulation.csv").write_text("t_s\n0\n")
        (sims / name / "tracking.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    earlier = {p: p.read_bytes() for p in sims.rglob("*") if p.is_file()}
    # interrupted as stage 2's figure is drawn (a trial's Ctrl-C then left the folder empty):
    # the earlier simulation stays whole
    import hexaplan.sim.output as sim_output

    real, drawn = sim_output.tracking_png, []

    def interrupted(result):
        drawn.append(1)
        if len(drawn) == 2:
            raise KeyboardInterrupt
        return real(result)

    monkeypatch.setattr(sim_output, "tracking_png", interrupted)
    assert main(["simulate", str(chosen), "--rate", "200", "--settle", "0", "--quiet"]) == 130
    assert {p: p.read_bytes() for p in sims.rglob("*") if p.is_file()} == earlier
    monkeypatch.undo()
    capsys.readouterr()
    assert main(["simulate", str(chosen), "--rate", "200", "--settle", "0", "--quiet",
                 "--model-out", str(folder / "m.xml")]) == 0
    text, err = capsys.readouterr()
    assert "stage 1 of 2 (pre-insertion):" in text and "stage 2 of 2 (insertion):" in text
    assert "replaced the earlier simulations" in err and "03-old-stage/" in err
    assert "01-pre-insertion/" in err and "02-insertion/" in err, err
    assert sorted(p.name for p in sims.iterdir()) == ["01-pre-insertion", "02-insertion"]
    for name, stage in zip(("01-pre-insertion", "02-insertion"), sol["sequence"]):
        summary = json.loads((sims / name / "simulation.json").read_text())
        assert summary["duration_s"] == pytest.approx(stage["duration"])
        assert (sims / name / "tracking.png").stat().st_size > 8       # drawn, not the old one
        assert (sims / name / "simulation.csv").read_text() != "t_s\n0\n"
        assert summary["model_xml"] == str(folder / f"m-{name}.xml")
        assert (folder / f"m-{name}.xml").is_file()
    second = json.loads((sims / "02-insertion" / "simulation.json").read_text())
    assert second["solution"] == "sim-knee.json (stage 2 of 2: insertion)"
    assert "[stage 2 of 2: insertion]" in second["config"]          # on the stage's own limits
    assert main(["simulate", str(chosen), "--config", "precision"]) == 2
    assert "--config does not apply" in capsys.readouterr().err
    # a single move simulated into that folder replaces the stages too: its files are never
    # beside a sequence's stage folders
    single = out / "stages" / "01-pre-insertion" / "trajectories" / "min_time.json"
    assert main(["simulate", str(single), "--rate", "200", "--settle", "0", "--quiet",
                 "--out", str(sims)]) == 0
    err = capsys.readouterr().err
    assert "replaced the earlier simulations" in err and "02-insertion/" in err, err
    assert sorted(p.name for p in sims.iterdir()) == ["simulation.csv", "simulation.json",
                                                      "tracking.png"]
    # the other commands that read a sequence refuse --config too (export ignored it)
    for command in (["export", str(chosen), "--rate", "50"], ["evaluate", str(chosen)],
                    ["plot", str(chosen)]):
        assert main(command + ["--config", "precision"]) == 2
        assert "--config does not apply" in capsys.readouterr().err
    # and plan --simulate of a sequence says what to do instead of ignoring it
    assert main(["plan", "--config", str(folder / "seq.toml"), "--simulate", "--out",
                 str(folder / "never")]) == 2
    assert "select one and run hexaplan simulate" in capsys.readouterr().err
    assert not (folder / "never").exists()


def test_plot_of_a_sequence_draws_every_stage_on_its_own_limits(planned, capsys):
    """``plot`` takes any solution file plan or select writes: a sequence solution gets the
    four figures of each stage in a folder of its own (it was refused)."""
    from hexaplan.report.plot_command import STEMS

    folder, out = planned
    summary = json.loads((out / "summary.json").read_text())
    target = folder / "seq-figures"
    assert main(["plot", str(out / "trajectories" / "min_time.json"), "--out", str(target)]) == 0
    text = capsys.readouterr().out
    names = [Path(s["folder"]).name for s in summary["stages"]]
    assert sorted(p.name for p in target.iterdir()) == names
    for name in names:
        assert sorted(p.name for p in (target / name).iterdir()) == sorted(
            f"{stem}.{ext}" for stem in STEMS for ext in ("png", "svg"))
        assert f"{name}/" in text
    assert main(["plot", str(out / "trajectories" / "min_time.json"), "--config", "precision",
                 "--out", str(folder / "other")]) == 2
    assert "--config does not apply" in capsys.readouterr().err
    assert not (folder / "other").exists()


def test_plain_progress_names_each_stage_of_a_sequence_and_starts_its_clock():
    """Plain-line progress (not a terminal) went quiet after a sequence's first stage: the
    second stage's search shared the first one's counters, so only its last line printed, and
    no line said which stage it was."""
    import io

    from hexaplan.progress import RunProgress

    out = io.StringIO()
    bar = RunProgress(stream=out)
    for k, name in enumerate(("lift", "place")):
        seq = {"sequence_stage": k, "sequence_stages": 2, "stage_name": name}
        for g in range(41):
            bar({"generation": g, "target": 40, "front": 3, "best_time_s": 1.0,
                 "best_energy_J": 2.0, "best_max_jerk_mm_s3": 3.0} | seq)
        bar({"stage": "refine", "done": 11, "total": 11} | seq)
    lines = out.getvalue().splitlines()
    for k, name in enumerate(("lift", "place")):
        search = [line for line in lines if line.startswith(f"{k + 1}/2 {name}: search ")]
        assert len(search) == 11, lines                      # every tenth, from 0 to 40
        assert any(line.startswith(f"{k + 1}/2 {name}: refine") for line in lines)


@pytest.mark.slow
def test_a_folder_replanned_as_the_other_kind_keeps_none_of_the_earlier_run(tmp_path):
    """A single move planned into a sequence's folder left its stages/ (the other machine's
    fronts and reports beside the new run); a sequence planned into a single move's folder
    left its checkpoint, and one with other stages the old stage folders."""
    budget = ["--population", "8", "--generations", "1", "--no-refine", "--quiet", "--no-report"]
    cfg = tmp_path / "seq.toml"
    cfg.write_text(sequence_text())
    out = tmp_path / "run"
    assert main(["plan", "--out", str(out)] + budget) == 0
    assert (out / "checkpoint.bin").is_file()
    (out / "notes.txt").write_text("mine")
    assert main(["plan", "--config", str(cfg), "--out", str(out)] + budget) == 0
    assert not (out / "checkpoint.bin").exists()
    assert sorted(p.name for p in (out / "stages").iterdir()) == ["01-pre-insertion", "02-insertion"]
    # another sequence: its own stage folders only
    other = tmp_path / "other.toml"
    other.write_text(sequence_text().replace('"insertion"', '"insert"'))
    (out / "stages" / "my-notes").mkdir()
    assert main(["plan", "--config", str(other), "--out", str(out)] + budget) == 0
    assert sorted(p.name for p in (out / "stages").iterdir()) == [
        "01-pre-insertion", "02-insert", "my-notes"]
    (out / "stages" / "my-notes").rmdir()
    assert main(["plan", "--out", str(out)] + budget) == 0
    assert not (out / "stages").exists() and (out / "checkpoint.bin").is_file()
    assert (out / "notes.txt").read_text() == "mine"               # files of other names stay
    assert main(["report", str(out)]) == 0


def test_a_stage_s_refusal_names_the_stage_as_check_counts_them():
    """A stage's refusal said "[insertion]: task.goal equals task.start" (its goal is the
    stage's pose, its start the previous stage's); a typo in a stage's limits had no hint."""
    from hexaplan.errors import UserError
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import validate_task

    text = sequence_text().replace(f"pose = {GOAL}", f"pose = {WAY}")
    config = parse_config(text, "seq.toml")
    with pytest.raises(UserError) as info:
        validate_task(config, build_mechanism(config))
    assert str(info.value).startswith("seq.toml [stage 2 of 2: insertion]: stage 2's pose equals "
                                      "stage 1's pose: there is no motion to plan")
    # the library says the same (it checked each stage alone, which called stage 1's pose
    # "task.start")
    with pytest.raises(UserError, match=r"^seq\.toml \[stage 2 of 2: insertion\]: stage 2's "
                                        r"pose equals stage 1's pose"):
        plan_sequence(config, generations=1)
    far = [80.0, 1040.0, -900.0, 4.36, -2.58, 3.24]            # 900 mm down: past every stroke
    config = parse_config(sequence_text().replace(f"pose = {WAY}", f"pose = {far}"), "seq.toml")
    with pytest.raises(UserError, match=r"^seq\.toml \[stage 1 of 2: pre-insertion\]: stage 1's "
                                        r"pose needs [0-9.]+ mm of stroke on leg \d"):
        validate_task(config, build_mechanism(config))
    # the key's path counts from 0, as TOML arrays do: the message says which stage it is
    with pytest.raises(UserError, match=r"unknown key task\.stages\[1\]\.limits\.velocty \(did "
                                        r"you mean task\.stages\[1\]\.limits\.velocity\?\) "
                                        r"\(task\.stages\[1\] is stage 2\)$"):
        parse_config(sequence_text().replace("{velocity =", "{velocty ="), "seq.toml")


def test_an_interruption_as_a_later_stage_starts_names_the_stages_kept(tmp_path, capsys,
                                                                       monkeypatch):
    """A signal after stage 1 was planned, before stage 2's first generation, said "nothing to
    resume" while stage 1's checkpoint was kept (and --resume used it)."""
    import hexaplan.optimize.sequence as sequence_module
    from hexaplan.optimize.run import Interrupted

    real = sequence_module.plan
    calls = []

    def plan(cfg, folder, **kw):
        calls.append(folder)
        if len(calls) == 2:                   # stage 2, before its first generation
            raise Interrupted(-1, None)
        return real(cfg, folder, **kw)

    monkeypatch.setattr(sequence_module, "plan", plan)
    cfg = tmp_path / "seq.toml"
    cfg.write_text(sequence_text())
    out = tmp_path / "run"
    code = main(["plan", "--config", str(cfg), "--out", str(out), "--population", "8",
                 "--generations", "1", "--no-refine", "--quiet", "--no-report"])
    err = capsys.readouterr().err
    assert code == 130 and err.count("\n") == 1, err
    assert ("interrupted as stage 2 of 2 started; the checkpoint of stage 1 (pre-insertion) is "
            f"kept under {out}/stages/: continue with the same command and --resume") in err, err
    assert (calls[0] / "checkpoint.bin").is_file()


def test_a_sequence_planned_chosen_saved_and_exported_in_python(tmp_path, capsys):
    """Choosing, saving and exporting a sequence was the command line's only: the Python API
    refused a sequence config. plan_sequence's front, selection and setpoints are the command
    line's from the folder it saves."""
    import hexaplan as hp
    from hexaplan.errors import UserError

    config = parse_config(with_time_bound(sequence_text(), 20.0), "seq.toml")
    with pytest.raises(UserError, match="a sequence of stages: plan it with hexaplan.plan_sequence"):
        hp.plan(config, generations=1)
    with pytest.raises(UserError, match="a single move, not a sequence"):
        hp.plan_sequence(load_config(), generations=1)
    result = hp.plan_sequence(config, population=12, generations=2, refine=False)
    assert len(result) == len(result.front) == len(result.members) > 0
    stages = result.stages
    assert len(stages) == 2
    assert all(0 <= result.members[:, k].min() and result.members[:, k].max() < len(st)
               for k, st in enumerate(stages))
    folder = result.save(tmp_path / "run", report=False)
    header, body = read_csv(folder / "front.csv")
    np.testing.assert_array_equal(body[:, :3], result.front)
    # the summary's figures, from the result too (a trial: only a single move's had them)
    summary = json.loads((folder / "summary.json").read_text())
    assert result.hypervolume == summary["hypervolume"]
    assert result.lower_bounds == summary["lower_bounds"]
    assert {k: v.index for k, v in result.extremes.items()} == \
        {k: v["index"] for k, v in summary["extremes"].items()}
    knee = result.select("knee")
    assert knee.objectives == dict(zip(("time_s", "energy_J", "max_jerk_mm_s3"),
                                       result.front[knee.index]))
    assert list(knee.members) == result.members[knee.index].tolist()
    path = knee.save(tmp_path / "knee.json")
    assert main(["select", str(folder), "--by", "knee", "--out", str(tmp_path / "cli.json")]) == 0
    ours, theirs = (json.loads(p.read_text()) for p in (path, tmp_path / "cli.json"))
    for a, b in zip(ours["sequence"], theirs["sequence"]):
        assert (a["name"], a["front_index"], a["control_points"], a["knots"], a["duration"]) == \
            (b["name"], b["front_index"], b["control_points"], b["knots"], b["duration"])
        # to the last digit (a trial: the saved file's were the run's, off in the last ones)
        assert a["certified_utilisation"] == b["certified_utilisation"]
    assert ours["front_index"] == theirs["front_index"] and ours["objectives"] == theirs["objectives"]
    knee.export(tmp_path / "api.csv", rate=100)
    assert main(["export", str(path), "--rate", "100", "--out", str(tmp_path / "cli.csv")]) == 0
    rows = [(tmp_path / f"{n}.csv").read_text().split("\n", 1)[1] for n in ("api", "cli")]
    assert rows[0] == rows[1]
    with pytest.raises(UserError, match="weights"):
        result.select("weights")
    capsys.readouterr()


def test_a_sequence_solution_is_judged_stage_by_stage_in_python(tmp_path, capsys):
    """A sequence solution had no certify() or trajectory(), and a saved one could not be read
    back in Python (load_solution refuses it): load_sequence reads it as hexaplan evaluate
    does, its certificates are evaluate's, its trajectory evaluate's CSV, and each stage is a
    Solution of its own stage's config."""
    import hexaplan as hp
    from hexaplan.errors import UserError

    config = parse_config(with_time_bound(sequence_text(), 20.0), "seq.toml")
    result = hp.plan_sequence(config, population=12, generations=2, refine=False)
    knee = result.select("knee")
    path = knee.save(tmp_path / "knee.json")
    loaded = hp.load_sequence(path)
    assert loaded.members == knee.members and loaded.index == knee.index
    for name, value in knee.objectives.items():     # recomputed, to the summation's rounding
        assert loaded.objectives[name] == pytest.approx(value, rel=1e-12), name
    with pytest.raises(UserError, match="load_solution takes one move .hexaplan.load_sequence"):
        hp.load_solution(path)
    with pytest.raises(UserError, match="not a sequence solution .*hexaplan.load_solution"):
        hp.load_sequence(result.stages[0][0].save(tmp_path / "single.json"))

    # the certificates and the stages, on each stage's own limits
    certs = loaded.certify()
    assert [c.passed for c in certs] == [True, True]
    stages = loaded.stages
    limits = [cfg.limits for cfg in stage_configs(config)]
    assert limits[0] != limits[1]                        # the insertion is slower
    for k, (stage, cert) in enumerate(zip(stages, certs)):
        assert stage.config.limits == limits[k]
        assert stage.index == knee.members[k]
        np.testing.assert_array_equal(stage.certify().bound, cert.bound)
        assert stage.objectives["time_s"] == stage.duration
    assert sum(s.duration for s in stages) + DWELL == pytest.approx(loaded.duration, rel=1e-14)
    stages[1].export(tmp_path / "stage2.csv", rate=100)
    assert "stage 2 (insertion)" in (tmp_path / "stage2.csv").read_text().split("\n", 1)[0]
    # a setpoint period between the stages' durations is refused naming the shorter stage
    durations = [s.duration for s in stages]
    short = int(np.argmin(durations))
    with pytest.raises(UserError, match=rf"^stage {short + 1} \("):
        loaded.export(tmp_path / "slow.csv", rate=2.0 / sum(durations))

    # the whole trajectory is what hexaplan evaluate writes, dwell included
    columns = loaded.trajectory(rate=50)
    assert main(["evaluate", str(path), "--rate", "50", "--out", str(tmp_path / "k.csv")]) == 0
    header, body = read_csv(tmp_path / "k.csv")
    assert header == list(columns)
    ours = np.column_stack(list(columns.values()))
    np.testing.assert_allclose(ours, body, rtol=1e-8, atol=1e-9)     # the CSV's %.9g
    assert ours[0, 0] == 0.0 and ours[-1, 0] == pytest.approx(loaded.duration, rel=1e-15)
    capsys.readouterr()

    # a stage beyond its limits says where and when, as a single move's evaluate does
    quick = json.loads(path.read_text())
    stage = quick["sequence"][1]
    stage["duration"] /= 4
    stage["knots"] = [t / 4 for t in stage["knots"]]
    (tmp_path / "quick.json").write_text(json.dumps(quick))
    assert main(["evaluate", str(tmp_path / "quick.json"), "--out", str(tmp_path / "q.csv")]) == 0
    lines = capsys.readouterr().out.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("stage 2 (insertion):"))
    assert "INFEASIBLE" in lines[at] and lines[at + 1].startswith("  exceeded      "), lines
    assert re.search(r"of the limit, on leg \d at t = ", lines[at + 1]), lines

    # a stage record's name and dwell are its config's: an edited one is refused, not ignored
    for key, value in (("dwell", 3.0), ("name", "other")):
        edited = json.loads(path.read_text())
        edited["sequence"][0][key] = value
        (tmp_path / "edited.json").write_text(json.dumps(edited))
        words = (rf"^edited\.json: sequence\[0\]\.{key} is {re.escape(repr(value))}, but its "
                 rf"config's stage 1 has {key} ")
        with pytest.raises(UserError, match=words):
            hp.load_sequence(tmp_path / "edited.json")
        assert main(["evaluate", str(tmp_path / "edited.json")]) == 2
        assert re.search(words[1:], capsys.readouterr().err)

    # a rate past the sample cap is refused in one line, before anything is written
    with pytest.raises(UserError, match=r"^knee\.json: the whole sequence, .* at rate 1e\+09 Hz"):
        loaded.trajectory(rate=1e9)
    assert main(["evaluate", str(path), "--rate", "1e9", "--out", str(tmp_path / "big.csv")]) == 2
    assert "at --rate 1e+09 Hz, would need" in capsys.readouterr().err
    assert not (tmp_path / "big.csv").exists()


def test_a_signal_between_two_stages_names_the_kept_checkpoints(tmp_path, monkeypatch, capsys):
    """A signal after one stage was planned and before the next began said "interrupted before
    the first generation was complete; nothing to resume", though the first stage's checkpoint
    was kept (and --resume used it): now it names the kept checkpoints."""
    import hexaplan.optimize.sequence as sequence_module

    cfg = tmp_path / "seq.toml"
    cfg.write_text(with_time_bound(sequence_text(), 20.0))
    real = sequence_module.plan
    calls = []

    def plan(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:                 # as the second stage is about to start
            raise KeyboardInterrupt
        return real(*args, **kwargs)
    monkeypatch.setattr(sequence_module, "plan", plan)
    out = tmp_path / "run"
    argv = ["plan", "--config", str(cfg), "--out", str(out), "--population", "8",
            "--generations", "1", "--no-refine", "--quiet", "--no-report"]
    assert main(argv) == 130
    err = capsys.readouterr().err.splitlines()
    assert err == [f"hexaplan: interrupted after stage 1 of 2; every finished stage's checkpoint "
                   f"is kept under {out}/stages/: continue with the same command and --resume"]
    kept = sorted(out.glob("stages/*/checkpoint.bin"))
    assert len(kept) == 1
    # in Python, the same in its own words
    calls.clear()
    from hexaplan.optimize.run import Interrupted

    with pytest.raises(Interrupted, match=r"kept under .*/stages/: plan again with resume=True$"):
        sequence_module.plan_sequence(load_config(cfg).with_optimizer(
            population=8, generations=1, refine=False), tmp_path / "py")
    # and a signal as the command starts, with stage checkpoints there, names them too
    monkeypatch.setenv("HEXAPLAN_TEST_SIGNAL", "SIGINT@launch")
    assert main(argv + ["--resume"]) == 130
    assert capsys.readouterr().err.splitlines() == [
        f"hexaplan: interrupted while starting; the stages' checkpoints under {out}/stages/ are "
        "unchanged: continue with the same command and --resume"]


@pytest.mark.slow
def test_a_sequence_interrupted_in_a_later_stage_s_refinement_resumes_to_the_same_front(
        tmp_path, monkeypatch, capsys):
    """A sequence's --resume claims the uninterrupted run's result: interrupted (the test hook,
    deterministically) in stage 2's refinement, with stage 1 finished, the resumed run's front
    and trajectories are the uninterrupted run's, byte for byte."""
    cfg = tmp_path / "seq.toml"
    cfg.write_text(with_time_bound(sequence_text(), 20.0).replace(
        "refine_iterations = 60", "refine_iterations = 3"))
    argv = ["--config", str(cfg), "--population", "8", "--generations", "2", "--quiet",
            "--no-report"]
    whole, cut = tmp_path / "whole", tmp_path / "cut"
    assert main(["plan", "--out", str(whole)] + argv) == 0
    monkeypatch.setenv("HEXAPLAN_TEST_SIGNAL", "SIGINT@stage=refine:2@sequence=2")
    assert main(["plan", "--out", str(cut)] + argv) == 130
    err = capsys.readouterr().err
    assert "during refinement (2 of" in err and "Traceback" not in err, err
    assert "stages/02-insertion/checkpoint.bin" in err, err        # stage 2's refinement
    assert not (cut / "manifest.json").exists()
    monkeypatch.delenv("HEXAPLAN_TEST_SIGNAL")
    assert main(["plan", "--out", str(cut), "--resume"] + argv) == 0
    for name in ["front.csv", "front.json", "trajectories/min_time.csv",
                 "stages/02-insertion/front.json"]:
        assert (cut / name).read_bytes() == (whole / name).read_bytes(), name


@pytest.mark.slow
def test_a_sequence_that_cannot_be_written_says_resume_writes_it_again(tmp_path, capsys,
                                                                       monkeypatch):
    """A full disk while a sequence's folder was written named the file, but not (as a single
    move's message does) that --resume writes it again without searching: it does."""
    import hexaplan.sequences as sequences
    from hexaplan.errors import UserError

    cfg = tmp_path / "seq.toml"
    cfg.write_text(with_time_bound(sequence_text(), 20.0))
    out = tmp_path / "run"
    argv = ["plan", "--config", str(cfg), "--out", str(out), "--population", "8",
            "--generations", "1", "--no-refine", "--quiet", "--no-report"]
    real = sequences.write_sequence_run

    def full(result, folder):
        raise UserError(f"{folder}/front.csv: cannot write: No space left on device")
    monkeypatch.setattr(sequences, "write_sequence_run", full)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err == (f"hexaplan: error: {out}/front.csv: cannot write: No space left on device; "
                   f"{out}/ is incomplete (it has no manifest): the same command with --resume "
                   "writes it again from the stages' checkpoints, without searching again\n")
    monkeypatch.setattr(sequences, "write_sequence_run", real)
    seen = []
    monkeypatch.setattr("hexaplan.progress.RunProgress.__call__",
                        lambda self, rec: seen.append(rec))
    assert main(argv[:-2] + ["--no-report", "--resume"]) == 0
    assert (out / "manifest.json").is_file()
    search = [r for r in seen if "stage" not in r]               # generation 0 is a search's
    assert len(search) == 2 and all(r["generation"] == 1 for r in search)   # one per stage


def test_a_stage_folder_keeps_a_long_name_short():
    """A stage named with 300 characters passed check and failed the plan (a folder name has
    at most 255 bytes): its folder takes the first 60, after its number."""
    from hexaplan.optimize.sequence import STAGE_SLUG, stage_folder

    assert stage_folder(0, "Pre-insertion (slow)") == "stages/01-pre-insertion--slow"
    long = stage_folder(11, "x" * 300)
    assert long == f"stages/12-{'x' * STAGE_SLUG}"
    assert len(stage_folder(2, "é" * 300).split("/")[1].encode()) <= 255
    assert stage_folder(0, "-" * 70 + "a") == "stages/01-a"
    assert stage_folder(0, "a" + "-" * 70 + "b") == "stages/01-a"


def test_a_stage_s_figures_and_report_name_their_stage(planned, tmp_path):
    """A trial: a stage's figures and report named the machine and the extreme, not the
    stage; taken out of stages/02-insertion/ a figure of one stage read as the other's. Each
    figure now carries the stage in its corner, and the report's title names it."""
    from hexaplan.report.data import load_run
    from hexaplan.report.figures import pose_job, render_jobs
    from hexaplan.report.html import render_html

    _, out = planned
    summary = json.loads((out / "summary.json").read_text())
    second = load_run(out / summary["stages"][1]["folder"])
    assert second.stage == "stage 2 of 2: insertion"
    assert load_run(out / summary["stages"][0]["folder"]).stage == "stage 1 of 2: pre-insertion"
    figures = render_jobs([pose_job(list(second.trajectories.values()))], tmp_path,
                          stamp=second.stage)
    svg = next(p for p in figures[0].paths if p.suffix == ".svg").read_text()
    assert "stage 2 of 2: insertion" in svg
    assert "<title>hexaplan run report — PAP: 6-UPU cabin assembly platform, stage 2 of 2: " \
        "insertion</title>" in render_html(second, [])


def test_a_resume_refused_by_a_later_stage_s_checkpoint_leaves_the_run_as_it_was(planned,
                                                                                 tmp_path,
                                                                                 capsys):
    """A trial: --resume with a later stage's limits changed was refused by that stage's
    checkpoint only once its turn came, after the finished run's front, trajectories and the
    earlier stages' outputs had been removed. Every stage's checkpoint is checked first."""
    import shutil

    _, out = planned
    copy = Path(shutil.copytree(out, tmp_path / "run"))
    before = sorted(str(p.relative_to(copy)) for p in copy.rglob("*"))
    cfg = tmp_path / "changed.toml"
    cfg.write_text(with_time_bound(sequence_text(), 20.0).replace(
        f"velocity = {SLOW}", f"velocity = {SLOW + 1}"))
    assert main(["plan", "--config", str(cfg), "--out", str(copy), "--population", "16",
                 "--generations", "3", "--quiet", "--resume"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "02-insertion/checkpoint.bin: checkpoint belongs to a " \
        "different run (limits.velocity:" in err, err
    assert sorted(str(p.relative_to(copy)) for p in copy.rglob("*")) == before
    assert main(["select", str(copy), "--by", "knee", "--out", str(tmp_path / "k.json")]) == 0


def test_a_sampled_motion_is_not_judged_on_a_sequence_whose_stages_set_limits(tmp_path, capsys):
    """A trial's insertion, at three times its stage's velocity limit, was judged within every
    limit on the sequence's [limits] (evaluate --poses with a sequence config): a file's
    samples name no stage, so such a config is refused, naming the stage."""
    cfg = tmp_path / "seq.toml"
    cfg.write_text(sequence_text())
    rows = ["t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg"]
    for k in range(11):
        s = k / 10
        pose = [w + s * s * (3 - 2 * s) * (g - w) for w, g in zip(WAY, GOAL)]
        rows.append(",".join(repr(float(v)) for v in [2.0 * s, *pose]))
    (tmp_path / "ins.csv").write_text("\n".join(rows) + "\n")
    argv = ["evaluate", "--poses", str(tmp_path / "ins.csv"), "--out", str(tmp_path / "x.csv")]
    assert main(argv + ["--config", str(cfg)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.endswith(
        "seq.toml: a sequence whose stage 2 (insertion) sets its own limits; a sampled motion is "
        "judged on one set of limits: give --config a single move's config, such as a stage's "
        "own (SEQDIR/stages/NN-name/config.toml)\n"), err
    assert not (tmp_path / "x.csv").exists()
    same = sequence_text().replace(f"limits = {{velocity = {SLOW}, acceleration = 8.0}}\n", "")
    cfg.write_text(same)                   # stages without limits of their own: the same limits
    assert main(argv + ["--config", str(cfg)]) == 0
    capsys.readouterr()


def test_select_and_report_check_every_stage_folder_first(planned, tmp_path, capsys):
    """A trial: a sequence folder whose last stage's front.csv was changed was selected from
    without a word, and report drew the first stages again before it refused the last.
    Both now check every stage folder as they check a single move's, before any work."""
    import shutil

    _, out = planned
    copy = Path(shutil.copytree(out, tmp_path / "run"))
    table = copy / "stages" / "02-insertion" / "front.csv"
    table.write_text(table.read_text().replace(",", ", ", 1))
    changed = (f"{copy}/stages/02-insertion: the run folder is incomplete or was changed: "
               "front.csv has changed")
    assert main(["select", str(copy), "--by", "knee", "--out", str(tmp_path / "k.json")]) == 2
    assert capsys.readouterr().err.strip() == f"hexaplan: error: {changed}"
    assert not (tmp_path / "k.json").exists()
    assert main(["report", str(copy), "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == f"hexaplan: error: {changed}"
    assert not (copy / "stages" / "01-pre-insertion" / "figures").exists()


def test_a_stage_with_no_feasible_motion_is_named_with_its_reason(tmp_path, capsys):
    """A trial's sequence with an impossible last stage said only "stages without a front:
    insert; see .../summary.json", and plan_sequence returned an empty result without a word:
    both now say what stopped the stage, as a single move's plan does."""
    import warnings

    import hexaplan as hp

    # the insertion within 0.2 % of its 5.661 s floor: a tiny search finds no such motion
    text = sequence_text().replace(f"limits = {{velocity = {SLOW}, acceleration = 8.0}}",
                                   f"limits = {{velocity = {SLOW}, acceleration = 8.0}}\n"
                                   "time_bounds = [5.67, 5.7]")
    cfg = tmp_path / "hard.toml"
    cfg.write_text(text)
    argv = ["--population", "12", "--generations", "2", "--no-refine", "--quiet", "--no-report"]
    assert main(["plan", "--config", str(cfg), "--out", str(tmp_path / "run")] + argv) == 3
    err = capsys.readouterr().err
    why = re.search(r"no feasible sequence found: (stage 2 \(insertion\): the least-violating "
                    r"candidates exceed \w+ \(utilisation [^)]+\)); see ", err)
    assert why and "stage 1" not in err, err
    # the crowded knots' note names the stage's own bounds (it named trajectory.time_bounds)
    assert "hexaplan: note: stage 2's time_bounds = [5.67, 5.7] bounds every time value" in err
    assert main(["check", "--config", str(cfg)]) == 0
    assert "  note: stage 2's time_bounds = [5.67, 5.7] bounds" in capsys.readouterr().out
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["nothing_feasible"]["why"] == why.group(1)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = hp.plan_sequence(cfg, population=12, generations=2, refine=False)
    assert len(result) == 0
    assert f"no feasible sequence found: {why.group(1)}" in [str(w.message) for w in caught]


def test_an_empty_stage_name_is_the_default_and_too_many_stages_are_counted():
    """A trial: name = "" was taken and printed as "stage 1 ()", and 101 stages were refused
    as "got '101 stages'"."""
    from hexaplan.errors import UserError

    blank = sequence_text().replace('name = "pre-insertion"', 'name = "  "')
    assert [s.name for s in parse_config(blank, "s.toml").task.stages] == ["stage 1", "insertion"]
    many = sequence_text() + "".join(f"\n[[task.stages]]\npose = {GOAL}\n" for _ in range(49))
    with pytest.raises(UserError, match=r"^s\.toml: task\.stages must be at most 50 stages, "
                                        r"got 51$"):
        parse_config(many, "s.toml")
