"""Objectives as data: a fourth objective (``[objectives] extra``) goes through the whole
pipeline (search, certification, files, select, the extremes, the report), and the default
three stay exactly as they were. The two whole-pipeline runs (a four-objective plan through
its report, an objective of one's own) are in the slow suite: their reports draw 15 figures
each; a sequence's fourth objective is planned in the fast suite (``tests/test_sequence.py``)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import hexaplan as hp
from hexaplan.config import (config_to_toml, default_config_text, load_config, made_for,
                             parse_config)
from hexaplan.errors import UserError
from hexaplan.front import choices, choose, parse_choice
from hexaplan.objectives import EXTRA_OBJECTIVES, PeakForce, extreme_names, make_objectives
from hexaplan.problem import make_problem
from tomltext import with_time_bound

BUDGET = {"population": 16, "generations": 3, "refine": False}
SHORT = 20.0
"""The longest motion (s) of the plans whose run folders are written: the tiny search keeps
its slowest motions, and at the default's 60 s their 1 kHz tables and figures were most of
the time (the time bounds are no section the objectives or the references depend on)."""


def _with_extra(extra: str, longest: float | None = None) -> str:
    text = default_config_text()
    assert text.count('energy = "absolute"') == 1
    text = text.replace('energy = "absolute"', f'energy = "absolute"\nextra = {extra}')
    return text if longest is None else with_time_bound(text, longest)


@pytest.fixture(scope="module")
def four():
    return parse_config(_with_extra('["max_force_N"]'), "four.toml")


@pytest.fixture(scope="module")
def four_result(four):
    short = parse_config(_with_extra('["max_force_N"]', SHORT), "four.toml")
    assert short.objectives == four.objectives
    return hp.plan(short, **BUDGET)


def test_the_default_objectives_and_their_digests_are_unchanged():
    """The extra key left out, a config is the one it always was: three objectives, the
    same section digests (the paper's references still match) and the same printed config."""
    c = load_config()
    assert c.objectives.extra == ()
    assert [o.name for o in make_problem(c).objectives] == ["time_s", "energy_J",
                                                           "max_jerk_mm_s3"]
    assert extreme_names() == ("min_time", "min_energy", "min_jerk")
    assert choices() == ("min-time", "min-energy", "min-jerk", "knee")
    assert "extra" not in config_to_toml(c)
    assert set(c.reference.made_for) == set(made_for(c))


def test_an_extra_objective_round_trips_through_the_printed_config(four):
    again = parse_config(config_to_toml(four), "again.toml")
    assert again.objectives == four.objectives
    assert again.objectives.extra == ("max_force_N",)


def test_an_extra_objective_keeps_the_reference_comparison(four):
    """The references give time, energy and jerk: a fourth objective does not change what
    they mean, so they are still compared (the objectives' digest leaves ``extra`` out)."""
    assert set(four.reference.made_for) == set(made_for(four))


KNOWN = ", ".join(repr(name) for name in EXTRA_OBJECTIVES)   # one's own objectives too


@pytest.mark.parametrize("extra, message", [
    ('"max_force_N"', f"objectives.extra must be a list of names, each one of {KNOWN}"),
    ('["no_such_objective"]', f"objectives.extra[0] must be one of {KNOWN}, got"),
    ('["max_force_N", "max_force_N"]', "objectives.extra[1]: objective max_force_N appears twice"),
    ('[3]', "objectives.extra[0] must be one of"),
])
def test_a_bad_extra_objective_is_refused_naming_it(extra, message):
    with pytest.raises(UserError, match=message.replace("[", r"\[").replace("]", r"\]")):
        parse_config(_with_extra(extra), "x.toml")


SEQUENCE_STAGES = """
[[task.stages]]
pose = [80.0, 1040.0, -5.0, 4.36, -2.58, 3.24]

[[task.stages]]
pose = [103.26, 1028.47, -6.18, 4.36, -2.58, 3.24]
"""


def test_a_sequence_takes_an_extra_objective_that_combines_over_its_stages(monkeypatch):
    """The peak force of a sequence is its stages' largest: a sequence takes it. An objective
    whose stages' values neither add up nor take the largest cannot be minimised over a
    sequence, and the config says so, naming it."""
    text = (_with_extra('["max_force_N"]') + SEQUENCE_STAGES).replace("\ngoal =", "\n# goal =")
    config = parse_config(text, "seq.toml")
    assert config.is_sequence and config.objectives.extra == ("max_force_N",)
    objectives = make_objectives(extra=("max_force_N",))
    assert [o.across_stages() for o in objectives] == ["sum", "sum", "max", "max"]
    monkeypatch.setitem(EXTRA_OBJECTIVES, "first_force_N",
                        lambda: PeakForce("first_force_N", "first force", "N", short="first"))
    with pytest.raises(UserError, match=r"seq.toml: objectives.extra: first_force_N cannot be "
                                        r"minimised over a sequence"):
        parse_config(text.replace('["max_force_N"]', '["first_force_N"]'), "seq.toml")
    # a single move takes it
    assert parse_config(_with_extra('["first_force_N"]'), "x.toml").objectives.extra == (
        "first_force_N",)


def test_the_peak_force_objective_is_the_largest_force_of_the_motion(four, rng):
    """PeakForce against the profile's own forces, sample by sample."""
    p = make_problem(four)
    lay = p.layout
    X = lay.lower + rng.random((6, lay.n_var)) * (lay.upper - lay.lower)
    ev = p.evaluate(X)
    assert ev.F.shape == (6, 4)
    from hexaplan.trajectory import decode, interval_samples

    spline = decode(lay, X)
    prof = p.profile(spline, interval_samples(spline, p.samples_per_interval))
    expected = np.where(prof.samples.valid[..., None], np.abs(prof.force), 0.0).max(axis=(1, 2))
    finite = np.isfinite(expected)
    np.testing.assert_array_equal(ev.F[finite, 3], expected[finite])
    assert np.all(np.isinf(ev.F[~finite, 3]))
    # the first three objectives are those of the three-objective problem, bit for bit
    np.testing.assert_array_equal(ev.F[:, :3], make_problem(load_config()).evaluate(X).F)


def test_choices_take_one_weight_and_one_extreme_per_objective():
    objs = make_objectives(extra=("max_force_N",))
    assert choices(objs) == ("min-time", "min-energy", "min-jerk", "min-force", "knee")
    F = np.array([[10.0, 600.0, 50.0, 3000.0], [20.0, 620.0, 1.0, 2000.0],
                  [30.0, 590.0, 0.1, 2500.0], [15.0, 640.0, 5.0, 1500.0]])
    assert choose(F, "min-force", objectives=objs) == 3
    assert choose(F, "min-energy", objectives=objs) == 2
    kind, w = parse_choice("weights=0,0,0,1", objectives=objs)
    assert choose(F, kind, w, objs) == 3
    with pytest.raises(UserError, match="needs four non-negative numbers"):
        parse_choice("weights=1,1,1", objectives=objs)
    with pytest.raises(UserError, match="min-force, knee or weights=W1,W2,W3,W4"):
        parse_choice("min-power", objectives=objs)
    with pytest.raises(UserError, match="min-jerk, knee or weights=W1,W2,W3, got 'min-force'"):
        parse_choice("min-force")


@pytest.mark.slow
def test_a_four_objective_plan_writes_selects_and_reports_every_extreme(four_result, tmp_path,
                                                                         capsys):
    from hexaplan.cli import main

    r = four_result
    assert len(r) > 0 and r.front.shape[1] == 4
    assert set(r.extremes) == {"min_time", "min_energy", "min_jerk", "min_force"}
    best = r.select("min-force")
    assert best.objectives["max_force_N"] == pytest.approx(r.front[:, 3].min())
    with pytest.raises(UserError, match="weights must be four non-negative numbers"):
        r.select(weights=(1, 1, 1))
    assert r.select(weights=(0, 0, 0, 1)).index == best.index

    folder = r.save(tmp_path / "run")
    summary = json.loads((folder / "summary.json").read_text())
    assert list(summary["extremes"]) == ["min_time", "min_energy", "min_jerk", "min_force"]
    assert [b["name"] for b in summary["hypervolume_box"]][-1] == "max_force_N"
    assert summary["hypervolume_box"][-1]["hi"] == pytest.approx(3500.0)
    assert 0.0 < summary["hypervolume"] <= 1.0
    with open(folder / "front.csv") as fh:
        header = next(csv.reader(fh))
    # SPEC's columns first (three objectives, five utilisations, the decision values), then
    # the added ones: the fourth objective leads them
    assert header[:4] == ["time_s", "energy_J", "max_jerk_mm_s3", "util_stroke"]
    assert header[header.index("time6_s") + 1] == "max_force_N"
    assert (folder / "trajectories" / "min_force.csv").exists()
    assert (folder / "figures" / "limits_min_force.png").exists()
    # the Pareto figure draws time, energy and jerk; a figure of its own the fourth against them
    assert (folder / "figures" / "pareto_extra.png").exists()
    svg = (folder / "figures" / "pareto_extra.svg").read_text()
    assert "peak leg force (N)" in svg and "max leg jerk" in svg
    # an extreme's figures give every objective of it below their title
    from hexaplan.report.data import load_run
    from hexaplan.report.histories import solution_title
    from hexaplan.text import sig

    title = solution_title(load_run(folder).trajectories["min_force"])
    assert title.endswith(f", peak leg force = {sig(best.objectives['max_force_N'], 5)} N"), title
    page = (folder / "report.html").read_text()
    assert "min force" in page and "peak leg force (N)" in page
    assert "<h2>The four extremes</h2>" in page
    assert "(time, energy, max actuator jerk, peak leg force)" in page
    assert '"extra_objectives":[{"label":"peak leg force","unit":"N"}]' in page

    # the plan's own table of the extremes gives the fourth objective too
    from hexaplan.cli import _print_plan_summary

    _print_plan_summary(r.run, summary, folder)
    table = capsys.readouterr().out
    assert "peak leg" in table and "min_force" in table     # (a narrow console wraps the header)

    # a batch's rows: a column of the least peak force, for the tasks that minimised it
    from hexaplan.batch.run import batch_csv_text, read_batch_csv, summary_row

    rows = [summary_row("four", summary), summary_row("three", {**summary, "extremes": {
        k: v for k, v in summary["extremes"].items() if k != "min_force"}})]
    text = batch_csv_text(rows)
    header = text.splitlines()[0].split(",")
    assert header[2:6] == ["time_s", "energy_J", "max_jerk_mm_s3", "max_force_N"]
    (tmp_path / "batch.csv").write_text(text)
    back = read_batch_csv(tmp_path / "batch.csv")
    assert back["four"]["max_force_N"] == pytest.approx(r.front[:, 3].min(), rel=1e-9)
    assert "max_force_N" not in back["three"]
    assert batch_csv_text(rows[1:]).splitlines()[0].split(",")[2:6] == [
        "time_s", "energy_J", "max_jerk_mm_s3", "front_size"]
    # ... and batch's printed table has the column too, a dash for the task without it
    from types import SimpleNamespace

    from hexaplan.batch.command import _table
    from hexaplan.text import sig

    for r_ in rows:
        r_.setdefault("reason", "")
    _table(SimpleNamespace(rows=rows))
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].split()[2:6] == ["time_s", "energy_J", "jerk_mm_s3", "max_force_N"]
    assert printed[1].split()[5] == sig(back["four"]["max_force_N"])
    assert printed[2].split()[5] == "-"

    assert main(["select", str(folder), "--by", "min-force"]) == 0
    out = capsys.readouterr().out
    assert f"selected front member {best.index} by min-force" in out
    assert "peak leg force" in out
    assert main(["select", str(folder), "--by", "weights=1,1,1"]) == 2
    assert "needs four non-negative numbers" in capsys.readouterr().err


def test_every_registered_objective_has_a_name_short_and_box(four):
    from hexaplan.config import load_config as _lc
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import analyse_task

    report = analyse_task(four, build_mechanism(four))
    for name, make in EXTRA_OBJECTIVES.items():
        o = make()
        assert o.name == name and o.short and o.extreme.startswith("min_")
        box = o.box(report, four)
        assert box is None or box["hi"] > box["lo"]
    assert isinstance(EXTRA_OBJECTIVES["max_force_N"](), PeakForce)
    assert _lc().objectives.extra == ()


@pytest.mark.slow
def test_the_search_progress_line_shows_the_best_of_a_fourth_objective(four_result):
    """Each generation's line gives the best of every objective, the peak force too (the
    history records carry it; the line showed only time, energy and jerk)."""
    import io

    from hexaplan.progress import RunProgress
    from hexaplan.text import sig

    last = four_result.history[-1]
    assert last["best_max_force_N"] > 0
    out = io.StringIO()
    RunProgress(stream=out)(last | {"target": last["generation"]})
    line = out.getvalue()
    assert f"force {sig(last['best_max_force_N'], 4)} N" in line and "jerk" in line


@pytest.mark.slow
def test_an_objective_of_ones_own_is_one_class_and_one_entry(monkeypatch, tmp_path, capsys):
    """A developer's own objective, added as the docs say (a subclass and a registry entry,
    nothing else), goes through plan, the files, select, batch's table and the report with
    its own name, unit and extreme; its values agree with the written trajectory."""
    from dataclasses import dataclass

    from hexaplan.cli import main
    from hexaplan.objectives import Objective, largest

    @dataclass(frozen=True)
    class PeakPower(Objective):
        def value(self, prof, duration, energies, valid):
            return largest(prof.power, valid)

        def box(self, report, config):
            return {"lo": 0.0, "hi": config.limits.force * config.limits.velocity * 1e-3}

    monkeypatch.setitem(EXTRA_OBJECTIVES, "max_power_W", lambda: PeakPower(
        "max_power_W", "peak leg power", "W", reduction="max", short="power"))
    config = parse_config(_with_extra('["max_power_W"]', SHORT), "power.toml")
    r = hp.plan(config, **BUDGET)
    assert r.front.shape[1] == 4 and "min_power" in r.extremes
    folder = r.save(tmp_path / "run")
    # the written trajectory of the least-power member: its largest |power| is the objective
    with open(folder / "trajectories" / "min_power.csv") as fh:
        rows = [line for line in fh if not line.startswith("#")]
    header = rows[0].strip().split(",")
    data = np.loadtxt(rows[1:], delimiter=",")
    cols = [header.index(f"power{i}_W") for i in range(1, 7)]
    best = r.select("min-power")
    assert np.abs(data[:, cols]).max() == pytest.approx(best.objectives["max_power_W"], rel=2e-3)
    assert main(["select", str(folder), "--by", "min-power"]) == 0
    assert "peak leg power" in capsys.readouterr().out
    page = (folder / "report.html").read_text()
    assert "peak leg power (W)" in page and "units mm, deg, s, J, N, W." in page
    assert (folder / "figures" / "pareto_extra.png").exists()
    from hexaplan.report.style import SOLUTION_COLOURS, SOLUTION_MARKERS

    assert (SOLUTION_COLOURS["min_power"], SOLUTION_MARKERS["min_power"]) != (
        SOLUTION_COLOURS["min_force"], SOLUTION_MARKERS["min_force"])


@pytest.mark.slow
def test_the_refinement_aims_at_an_extra_objective_too(four_result):
    """Each objective beyond the three gets a refinement sub-problem of its own, from the
    front's member least in it, no longer than it; its solution is certified and not worse."""
    from hexaplan.certify import certify_x
    from hexaplan.optimize.refine import (RefineSettings, _task_objective, refine_min_objective,
                                          refinement_tasks)

    r = four_result
    problem = r.run.problem
    k = int(np.argmin(r.front[:, 3]))
    tasks = refinement_tasks(problem, r.run.X, r.front, 9.0, RefineSettings())
    extra = [args for fn, args in tasks if fn is _task_objective]
    assert len(extra) == 1
    seed, duration, name, _ = extra[0]
    assert name == "max_force_N" and duration == pytest.approx(r.front[k, 0], rel=1e-12)
    out = refine_min_objective(problem, seed, duration, name, maxiter=20)
    assert certify_x(problem, out.x).passed
    f = problem.objective_index(name)
    assert problem.evaluate(out.x[None]).F[0, f] <= r.front[k, 3] * (1 + 1e-6)
    assert out.x[-1] <= duration * (1 + 1e-9)


def test_without_gravity_the_energy_box_is_the_force_limits_work_over_the_travel():
    """A zero-gravity machine's straight path does no static work: the energy's box ended at
    1e-9 J, below every motion's energy, and every front's hypervolume was 0 (a trial). It now
    ends at the force limit's work over each leg's travel; the default's box is unchanged."""
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import analyse_task, hypervolume_box

    default = load_config()
    box = {b["name"]: b for b in hypervolume_box(analyse_task(default, build_mechanism(default)),
                                                 default)}
    assert box["energy_J"]["hi"] == pytest.approx(1261, abs=1)        # twice the static work
    text = default_config_text()
    assert text.count("gravity = [0.0, -9.81, 0.0]") == 1
    weightless = parse_config(text.replace("gravity = [0.0, -9.81, 0.0]",
                                           "gravity = [0.0, 0.0, 0.0]"), "orbit.toml")
    report = analyse_task(weightless, build_mechanism(weightless))
    assert report.energy_scale == 0.0
    box = {b["name"]: b for b in hypervolume_box(report, weightless)}
    assert box["energy_J"]["hi"] == pytest.approx(weightless.limits.force * report.travel.sum())
    with pytest.warns(UserWarning, match="made for another problem"):   # the paper's points
        r = hp.plan(weightless, **BUDGET)
    assert len(r) > 0 and r.front[:, 1].max() < box["energy_J"]["hi"]
    assert r.hypervolume > 0.1
