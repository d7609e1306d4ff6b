"""Notes on valid but unlikely machine numbers (hexaplan.plausibility): the unit mistakes a
user makes in a TOML file pass every limit check, so ``check`` names them.

The shipped machines give no note; an inertia in kg mm^2 or kg cm^2, principal moments no body
can have, a segment inertia off by a unit, joints given in metres and a segment's centre of
mass off the leg and gravity in mm/s^2 each give one note naming the key, and ``check`` prints them and still passes.
"""

from __future__ import annotations

import dataclasses
import re

import pytest

from hexaplan.cli import main
from hexaplan.config import BodyConfig, config_to_toml, load_config
from hexaplan.mechanism import build_mechanism
from hexaplan.plausibility import machine_notes
from hexaplan.task import analyse_task


def _notes(config):
    leg = float(analyse_task(config, build_mechanism(config)).start_lengths.max())
    return machine_notes(config, leg)


def _with(config, **changes):
    return dataclasses.replace(config, mechanism=dataclasses.replace(config.mechanism, **changes))


@pytest.mark.parametrize("name", [None, "precision", "simulator"])
def test_the_shipped_machines_give_no_note(name):
    assert _notes(load_config(name)) == []


@pytest.mark.parametrize("factor, unit", [(1e6, "kg mm^2"), (1e4, "kg cm^2")])
def test_a_platform_inertia_in_other_units_is_named(factor, unit):
    config = load_config("precision")
    body = config.mechanism.platform
    wrong = BodyConfig(body.mass, body.center_of_mass, tuple(v * factor for v in body.inertia))
    notes = _notes(_with(config, platform=wrong))
    assert len(notes) == 1 and notes[0].startswith("mechanism.platform.inertia:")
    assert "inertias are in kg m^2" in notes[0] and unit in notes[0]


def test_principal_moments_no_body_can_have_are_named():
    config = load_config()
    body = config.mechanism.platform
    notes = _notes(_with(config, platform=BodyConfig(body.mass, body.center_of_mass,
                                                     (10.0, 10.0, 30.0))))
    assert len(notes) == 1 and "no rigid body has these principal moments" in notes[0]
    assert "10 + 10 < 30" in notes[0]
    # a flat disc (I3 = I1 + I2) is a body
    assert _notes(_with(config, platform=BodyConfig(body.mass, body.center_of_mass,
                                                    (10.0, 10.0, 20.0)))) == []


def test_a_segment_inertia_off_by_a_unit_and_a_centre_of_mass_off_the_leg():
    config = load_config()
    seg = config.mechanism.lower_segment
    heavy = _notes(_with(config, lower_segment=dataclasses.replace(seg, inertia=seg.inertia * 1e6)))
    assert len(heavy) == 1 and heavy[0].startswith("mechanism.lower_segment.inertia:")
    light = _notes(_with(config, lower_segment=dataclasses.replace(seg, inertia=seg.inertia * 1e-6)))
    assert len(light) == 1 and "puts all of the" in light[0]
    off = _notes(_with(config, lower_segment=dataclasses.replace(
        seg, center_of_mass=seg.center_of_mass * 1000)))
    assert len(off) == 1 and off[0].startswith("mechanism.lower_segment.center_of_mass:")
    # massless legs (inertia 0) are a modelling choice, not a mistake
    assert _notes(_with(config, lower_segment=dataclasses.replace(seg, inertia=0.0))) == []


def test_joints_given_in_metres_are_named():
    config = load_config()
    mc = config.mechanism
    scaled = tuple(tuple(c * 1e-3 for c in p) for p in mc.base_joints)
    notes = machine_notes(_with(config, base_joints=scaled), 1.3)
    assert any(n.startswith("mechanism.base_joints:") and "metres" in n for n in notes)


def test_gravity_in_mm_per_s2_is_named_and_a_moon_or_orbit_is_not():
    config = load_config()
    notes = _notes(_with(config, gravity=(0.0, -9810.0, 0.0)))
    assert len(notes) == 1 and notes[0].startswith("mechanism.gravity:")
    assert "1000 times the Earth's" in notes[0] and "mm/s^2" in notes[0]
    for g in ((0.0, 0.0, 0.0), (0.0, -1.62, 0.0), (0.0, 0.0, -24.8)):
        assert _notes(_with(config, gravity=g)) == []


def test_a_force_explained_by_a_machine_note_gets_no_force_limit_note():
    """Gravity in mm/s^2 makes the static forces a thousand times too large: the gravity's
    note says why, and the force limit's own note ("12000 kN would be ...") would invite
    raising the limit too (a trial got both)."""
    from hexaplan import plausibility

    wrong = _with(load_config(), gravity=(0.0, -9810.0, 0.0))
    mech = build_mechanism(wrong)
    assert any("kN would be" in n for n in plausibility.limit_notes(wrong, mech))
    notes = plausibility.unit_notes(wrong, mech)
    assert len(notes) == 1 and notes[0].startswith("mechanism.gravity:"), notes


def test_a_force_from_the_external_load_names_the_load_not_a_limit_in_kn():
    """An external force a thousand times too large (kN meant, N read) puts the legs far past
    the force limit: the note names the load, which is what exceeds it, not the limit (the
    kN note invited raising the limit a thousand times)."""
    from hexaplan import plausibility

    wrong = _with(load_config(), external_force=(0.0, -2.0e5, 0.0))
    notes = plausibility.limit_notes(wrong, build_mechanism(wrong))
    assert len(notes) == 1 and "without the external load" in notes[0], notes
    assert "kN would be" not in notes[0]
    # far past any limit read in kN (a moment of 5e7 N m), and beside a note on another
    # part of the machine, the load is still named
    huge = _with(load_config(), external_moment=(0.0, 0.0, 5.0e7))
    notes = plausibility.limit_notes(huge, build_mechanism(huge))
    assert len(notes) == 1 and "without the external load" in notes[0], notes
    notes = plausibility.limit_notes(huge, build_mechanism(huge), kn=False)
    assert len(notes) == 1 and "without the external load" in notes[0], notes
    # the same excess from a small limit keeps the kN note
    typo = dataclasses.replace(wrong, limits=dataclasses.replace(wrong.limits, force=3.5))
    typo = _with(typo, external_force=(0.0, 0.0, 0.0))
    assert any("kN would be" in n for n in plausibility.limit_notes(typo, build_mechanism(typo)))


def _scaled_platform_file(tmp_path, factor):
    """A config file of the precision hexapod with its platform inertia times ``factor``."""
    config = load_config("precision")
    body = config.mechanism.platform
    wrong = _with(config, platform=BodyConfig(body.mass, body.center_of_mass,
                                              tuple(v * factor for v in body.inertia)))
    path = tmp_path / "machine.toml"
    path.write_text(config_to_toml(wrong))
    return path


@pytest.mark.parametrize("name", [None, "precision", "simulator"])
def test_gravity_along_the_machine_gives_no_note_and_across_it_one(name):
    """The shipped machines stand on their base (gravity along the legs' mean direction, y up
    or z up) and hang from it (gravity reversed): no note. Gravity turned into the base's
    plane (the default's y-up gravity left in a z-up machine's config) gets one, naming the
    gravity a standing machine has."""
    from hexaplan.plausibility import gravity_notes

    config = load_config(name)
    mech = build_mechanism(config)
    g = tuple(config.mechanism.gravity)
    assert gravity_notes(config, mech) == []
    assert gravity_notes(_with(config, gravity=tuple(-v for v in g)), mech) == []
    up = "y" if g[1] else "z"
    sideways = (-9.81, 0.0, 0.0)
    notes = gravity_notes(_with(config, gravity=sideways), mech)
    assert len(notes) == 1 and notes[0].startswith("mechanism.gravity [-9.81, 0.0, 0.0] m/s^2 is ")
    standing = [0.0, 0.0, 0.0]
    standing["xyz".index(up)] = -9.81
    assert f"({up} on this machine)" in notes[0] and f"gravity = {standing}" in notes[0], notes
    # the cause it names fits the machine: the default's y-up gravity only where it is along
    # y (a y-up machine's note blamed "the default's y-up gravity" on a y-up machine)
    assert "most often an x-up convention's gravity left in the config of a " \
        f"{up}-up machine" in notes[0], notes
    if up == "z":
        notes = gravity_notes(_with(config, gravity=(0.0, -9.81, 0.0)), mech)
        assert "most often the default's y-up gravity left in the config of a z-up" in notes[0]


def test_a_platform_in_the_base_s_plane_gets_no_gravity_note(tmp_path, capsys):
    """A singular start with the platform in the base's plane was refused with a gravity note
    naming an axis picked by rounding ("x on this machine"): the legs point along no axis
    there, and the refusal is the singular pose alone."""
    from hexaplan.cli import main
    from hexaplan.config import shipped_config_text

    text = shipped_config_text()
    for key in ("home", "start"):        # y = 233.7 mm: the platform joints in the base's plane
        text = text.replace(f"{key} = [0.0, 1005.07, 0.0,", f"{key} = [0.0, 233.7, 0.0,")
    assert "start = [0.0, 233.7, 0.0," in text and "home = [0.0, 233.7, 0.0," in text
    cfg = tmp_path / "flat.toml"
    cfg.write_text(text, encoding="utf-8")
    assert main(["check", "--config", str(cfg)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "singular" in err[0] and "gravity" not in err[0], err


def test_check_prints_the_notes_and_still_passes(tmp_path, capsys):
    path = _scaled_platform_file(tmp_path, 1e6)
    assert main(["check", "--config", str(path)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"^note: mechanism\.platform\.inertia: ", out, re.M)
    assert out.rstrip().endswith("task OK (1 note above)")
    assert main(["check"]) == 0
    assert capsys.readouterr().out.rstrip().endswith("\ntask OK")


def test_plan_repeats_the_notes_on_stderr(tmp_path, capsys):
    path = _scaled_platform_file(tmp_path, 1e4)
    assert main(["plan", "--config", str(path), "--population", "12", "--generations", "1",
                 "--no-refine", "--no-report", "--quiet", "--out", str(tmp_path / "run")]) == 0
    err = capsys.readouterr().err
    assert re.search(r"^hexaplan: note: mechanism\.platform\.inertia: .*kg cm\^2", err, re.M), err


def test_a_refused_task_names_the_unit_mistake_behind_it(tmp_path, capsys):
    """Gravity in mm/s^2 asks a thousand times the static force: the refusal says why."""
    path = tmp_path / "mm-gravity.toml"
    path.write_text(config_to_toml(_with(load_config(), gravity=(0.0, -9810.0, 0.0))))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hexaplan: error: "), err
    assert "static force" in err and "; note: mechanism.gravity: 9810 m/s^2" in err, err


def test_a_clearance_limit_on_legs_without_a_diameter_is_noted():
    from hexaplan.plausibility import config_notes, setting_notes

    config = load_config("precision")
    assert dict(config.limits.optional).get("leg_clearance") and config.mechanism.leg_diameter > 0
    assert setting_notes(config) == []
    bare = _with(config, leg_diameter=0.0)
    notes = config_notes(bare)
    assert len(notes) == 1 and notes[0].startswith("limits.leg_clearance is measured between "
                                                   "the legs' axes")
    assert "mechanism.leg_diameter" in notes[0]
    # no clearance limit: nothing to say about the diameter
    plain = dataclasses.replace(bare, limits=bare.limits.replaced(leg_clearance=None))
    assert setting_notes(plain) == []


def test_inertia_on_a_body_without_mass_is_noted():
    config = load_config()
    body = config.mechanism.platform
    notes = _notes(_with(config, platform=BodyConfig(0.0, body.center_of_mass, body.inertia)))
    assert len(notes) == 1 and notes[0].startswith("mechanism.platform.inertia: a body of 0 kg")
    assert _notes(_with(config, platform=BodyConfig(0.0, body.center_of_mass, (0.0, 0.0, 0.0)))) == []


def _task(config, start, goal):
    return dataclasses.replace(config, task=dataclasses.replace(config.task, start=start, goal=goal))


def test_an_angle_turning_the_long_way_is_named():
    """175 to -175 degrees is a 350-degree turn (angles are not wrapped): the note says so and
    gives the short way; within 180 degrees nothing is said."""
    from hexaplan.plausibility import angle_notes, unit_notes

    config = load_config("precision")
    s = config.task.start
    long_way = _task(config, s[:5] + (175.0,), s[:5] + (-175.0,))
    notes = angle_notes(long_way)
    assert len(notes) == 1 and notes[0].startswith("task.goal: gamma -175 deg is 350 deg from")
    assert "185 is the 10-degree turn" in notes[0]
    assert notes[0] in unit_notes(long_way)            # so a refusal of the task names it too
    assert angle_notes(_task(config, s[:3] + (-170.0, 0.0, 0.0), s[:3] + (10.0, 0.0, 0.0))) == []
    assert angle_notes(config) == []


def test_a_refusal_of_a_long_turn_names_the_wrapping(tmp_path, capsys):
    config = load_config()
    s = config.task.start
    path = tmp_path / "wrap.toml"
    path.write_text(config_to_toml(_task(config, s[:5] + (170.0,), s[:5] + (-170.0,))))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "angles are not wrapped" in err and "190 is the" in err, err


@pytest.mark.parametrize("name", [None, "precision", "simulator"])
def test_a_lower_time_bound_that_crowds_every_knot_is_noted_and_the_shipped_ones_are_not(
        name, tmp_path, capsys):
    """``time_bounds = [2, 3]`` read as "a 2 to 3 s motion" bounds every knot too: a new user's
    machine with a floor of 0.96 s planned nothing feasible, then motions with their knots
    crowded into the last 0.3 s, without a word. ``check`` and ``plan`` say so."""
    from hexaplan.plausibility import time_bound_notes

    config = load_config(name)
    floor = analyse_task(config, build_mechanism(config)).min_time
    assert time_bound_notes(config, floor) == []
    hi = config.trajectory.time_bounds[1]
    crowded = dataclasses.replace(config, trajectory=dataclasses.replace(
        config.trajectory, time_bounds=(0.5 * floor, hi)))
    (note,) = time_bound_notes(crowded, floor)
    assert note.startswith(f"trajectory.time_bounds = [{0.5 * floor:g}, {hi:g}] bounds every time "
                           "value, the ") and "50% of the fastest possible motion" in note, note
    # the bound it suggests gives no note
    suggested = float(re.search(r"lower it to ([\d.e-]+) or less", note).group(1))
    assert time_bound_notes(dataclasses.replace(config, trajectory=dataclasses.replace(
        config.trajectory, time_bounds=(suggested, hi))), floor) == []
    path = tmp_path / "crowded.toml"
    path.write_text(config_to_toml(crowded))
    assert main(["check", "--config", str(path)]) == 0
    assert re.search(r"(?m)^  note: trajectory\.time_bounds = .* bounds every time value",
                     capsys.readouterr().out)
    if name is None:                         # plan repeats it (one plan is enough)
        # only the note is looked at: the run's 1 kHz trajectory tables (of 60 s motions, most
        # of the test's time) are left out, as a batch's runs do
        import hexaplan.output

        real = hexaplan.output.write_run
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(hexaplan.output, "write_run",
                       lambda *args, **kw: real(*args, **{**kw, "trajectories": False}))
            assert main(["plan", "--config", str(path), "--population", "8", "--generations",
                         "1", "--no-refine", "--no-report", "--quiet", "--out",
                         str(tmp_path / "run")]) in (0, 3)
        assert re.search(r"(?m)^hexaplan: note: trajectory\.time_bounds = ",
                         capsys.readouterr().err)


def test_a_joint_angle_limit_in_radians_is_named(tmp_path, capsys):
    """A cone of 0.61 (meant: rad, 35 deg) was refused as "base joint angle of leg 2 is 13.9
    deg; the limit is 0.61 deg" with no word of the units; the shipped configs give no note."""
    from hexaplan.plausibility import limit_notes

    for name in (None, "precision", "simulator"):
        assert limit_notes(load_config(name)) == []
    config = load_config()
    radians = dataclasses.replace(config, limits=config.limits.replaced(base_joint_angle=0.61))
    assert limit_notes(radians) == [
        "limits.base_joint_angle = 0.61: angle limits are in degrees, so this is a cone of "
        "0.61 deg (0.61 rad would be 35 deg)"]
    path = tmp_path / "cone-rad.toml"
    path.write_text(config_to_toml(radians))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the limit is 0.61 deg" in err, err
    assert err.rstrip().endswith("; note: limits.base_joint_angle = 0.61: angle limits are in "
                                 "degrees, so this is a cone of 0.61 deg (0.61 rad would be 35 "
                                 "deg)"), err


@pytest.mark.parametrize("machine, limit, value, refusal, note", [
    (None, "velocity", 0.015, "needs at least 8862 s", "limits.velocity = 0.015: rate limits "
     "are in mm/s (mm/s^2, mm/s^3), so a leg would take 4.63 h over its 250 mm stroke (0.015 "
     "m/s would be 15 mm/s)"),
    (None, "force", 3.5, "of the force limit 3.5 N", "limits.force = 3.5: forces are in N, and "
     "the legs hold 1825 N at rest at the start (3.5 kN would be 3500 N)"),
    # a small machine: its stroke at 0.01 mm/s takes 25 minutes, its velocity is reached in
    # 0.1 ms; its static force is 125 times the 0.08 N limit (a trial's machine: 87 times)
    ("precision", "velocity", 0.01, "needs at least", "limits.velocity = 0.01: rate limits are "
     "in mm/s (mm/s^2, mm/s^3), so the 100 mm/s^2 acceleration limit would reach it from rest "
     "in 0.1 ms (0.01 m/s would be 10 mm/s)"),
    ("precision", "force", 0.08, "of the force limit 0.08 N", "limits.force = 0.08: forces are "
     "in N, and the legs hold 10.01 N at rest at the start (0.08 kN would be 80 N)"),
    # a trial's acceleration in m/s^2 was refused by the time floor alone
    ("precision", "acceleration", 0.1, "needs at least", "limits.acceleration = 0.1: rate "
     "limits are in mm/s^2, so a leg would need 1000 mm, 33.3 times its 30 mm from one end of "
     "its stroke to the other, to reach its 10 mm/s velocity limit and stop (0.1 m/s^2 would "
     "be 100 mm/s^2)"),
    (None, "acceleration", 0.02, "needs at least", "limits.acceleration = 0.02: rate limits "
     "are in mm/s^2, so a leg would need 11250 mm, 22.5 times its 500 mm"),
])
def test_a_rate_limit_in_m_s_and_a_force_limit_in_kn_are_named(tmp_path, capsys, machine, limit,
                                                               value, refusal, note):
    """The notes the known gaps listed: a velocity typed in m/s was refused as a time bound, a
    force in kN as a static force, neither with a word of the units; the shipped configs and
    the shipped machines with these limits as they are give no note."""
    from hexaplan.mechanism import build_mechanism
    from hexaplan.plausibility import limit_notes

    for name in (None, "precision", "simulator"):
        config = load_config(name)
        assert limit_notes(config, build_mechanism(config)) == []
    config = load_config(machine)
    typo = dataclasses.replace(config, limits=config.limits.replaced(**{limit: value}))
    assert any(n.startswith(note) for n in limit_notes(typo, build_mechanism(typo)))
    path = tmp_path / "typo.toml"
    path.write_text(config_to_toml(typo))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and refusal in err, err
    assert f"note: {note}" in err, err


def test_a_static_force_from_a_near_singular_start_is_not_put_down_to_kn(monkeypatch):
    """A trial's machine with two legs on nearly the same joints held 2611 N at rest against an
    80 N limit, and the note said the limit was in kN; near a singular pose the note names the
    conditioning instead. The shipped machines start far from one."""
    from hexaplan import plausibility
    from hexaplan.mechanism import build_mechanism

    for name in (None, "precision", "simulator"):
        config = load_config(name)
        assert plausibility._start_condition(config, build_mechanism(config)) < 5
    config = load_config()
    typo = dataclasses.replace(config, limits=config.limits.replaced(force=100.0))
    mech = build_mechanism(typo)
    assert any("kN would be" in n for n in plausibility.limit_notes(typo, mech))
    monkeypatch.setattr(plausibility, "_start_condition", lambda config, mechanism: 493.0)
    notes = [n for n in plausibility.limit_notes(typo, mech) if n.startswith("limits.force")]
    assert notes == ["limits.force = 100: the legs hold 1825 N at rest at the start because it "
                     "is near a singular pose (the scaled Jacobian's condition number there is "
                     "493): the joints' layout, not the force limit, is the likely cause"]


def test_a_machine_without_mass_or_load_gets_a_note():
    """Every body at 0 kg and no external load: forces and energies are all zero (a trial's
    config got 'task OK' and a front whose energies were all 0); one note says so."""
    from hexaplan.plausibility import machine_notes

    config = load_config()
    mc = config.mechanism
    weightless = dataclasses.replace(
        config, mechanism=dataclasses.replace(
            mc, platform=dataclasses.replace(mc.platform, mass=0.0),
            payload=None if mc.payload is None else dataclasses.replace(mc.payload, mass=0.0),
            lower_segment=dataclasses.replace(mc.lower_segment, mass=0.0),
            upper_segment=dataclasses.replace(mc.upper_segment, mass=0.0)))
    notes = machine_notes(weightless, 1.5)
    assert any(n.startswith("mechanism: every body has zero mass") for n in notes), notes
    assert not any("zero mass" in n for n in machine_notes(config, 1.5))
    loaded = dataclasses.replace(weightless, mechanism=dataclasses.replace(
        weightless.mechanism, external_force=(0.0, -100.0, 0.0)))
    assert not any("zero mass" in n for n in machine_notes(loaded, 1.5))


def test_masses_in_grams_are_named_beside_a_force_limit_in_kn():
    """A trial's 5 kg optic typed as 5000 (grams) was refused with the force limit's note
    alone ("0.08 kN would be 80 N"): the note now asks about the masses too when reading them
    in grams would hold the machine within the limit, and only then."""
    from hexaplan import plausibility

    config = load_config("precision")
    body = config.mechanism.payload
    grams = _with(config, payload=BodyConfig(1000.0 * body.mass, body.center_of_mass, body.inertia))
    notes = plausibility.limit_notes(grams, build_mechanism(grams))
    assert len(notes) == 1 and "80 kN would be 80000 N; or are the masses in grams? they are " \
        "in kg, and the platform and payload weigh 5000 kg" in notes[0], notes
    tight = dataclasses.replace(config, limits=dataclasses.replace(config.limits, force=0.08))
    notes = plausibility.limit_notes(tight, build_mechanism(tight))
    assert len(notes) == 1 and "grams" not in notes[0], notes


def test_a_goal_and_a_stroke_in_metres_are_named(tmp_path, capsys):
    """A trial: a goal typed in metres was refused with "needs 130 mm of stroke" alone, and a
    stroke limit of 0.025 (metres) got no word of the unit, though velocity, force, gravity
    and angle mistakes all do. Both now say what the number would be in mm; the shipped
    machines' strokes (the precision stage's 15 mm on its short legs too) get no note."""
    from hexaplan import plausibility

    config = load_config()
    goal = [v / 1000.0 if k < 3 else v for k, v in enumerate(config.task.goal)]
    metres = dataclasses.replace(config, task=dataclasses.replace(config.task, goal=tuple(goal)))
    path = tmp_path / "metres.toml"
    path.write_text(config_to_toml(metres))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "are task.goal's positions in metres? poses are in mm and " \
        "deg (0.10326, 1.02847, -0.00618 m would be 103.26, 1028.47, -6.18 mm" in err, err
    short = dataclasses.replace(config, limits=dataclasses.replace(config.limits, stroke=0.25))
    notes = plausibility.limit_notes(short, build_mechanism(short))
    assert notes == ["limits.stroke = 0.25: strokes are in mm, so legs 1313 mm long at home may "
                     "move 0.25 mm (0.25 m would be 250 mm)"], notes
    for name in (None, "precision", "simulator"):
        shipped = load_config(name)
        assert not any("limits.stroke" in n for n in plausibility.limit_notes(
            shipped, build_mechanism(shipped)))


def _in_metres(pose):
    return tuple(v / 1000.0 if k < 3 else v for k, v in enumerate(pose))


@pytest.mark.parametrize("name", [None, "precision", "simulator"])
def test_a_task_typed_wholly_in_metres_is_named(tmp_path, capsys, name):
    """A trial's task with its home, start and goal all in metres was refused for the static
    force, and the note blamed the joints' layout (the platform in the base's plane is near a
    singular pose); the note now asks about metres, and the shipped tasks get no such note.
    A start alone in metres beside a home pose in mm is asked about in the refusal, and the
    layout is not blamed beside it."""
    from hexaplan.task import metres_task_hint

    config = load_config(name)
    assert metres_task_hint(config, build_mechanism(config)) == ""
    task = config.task
    whole = dataclasses.replace(config, task=dataclasses.replace(
        task, home=_in_metres(task.home), start=_in_metres(task.start),
        goal=_in_metres(task.goal)))
    path = tmp_path / "whole.toml"
    path.write_text(config_to_toml(whole))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "; note: are the task's positions in metres? poses are in mm " \
        "and deg, and every one of them is within" in err, err
    home = ", ".join(f"{v:g}" for v in task.home[:3])
    assert f" would be {home} mm, where " in err and "joints' layout" not in err, err

    start = dataclasses.replace(config, task=dataclasses.replace(
        task, start=_in_metres(task.start)))
    path.write_text(config_to_toml(start))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert "are task.start's positions in metres?" in err and "joints' layout" not in err, err


def test_a_leg_length_range_in_metres_is_named(tmp_path, capsys):
    """A trial's leg_length = [0.118, 0.162] (metres) was refused as "the limit is [0.118,
    0.162] mm (utilisation 6343.765)" with no word of the unit; the refusal now says what it
    would be in mm, and a range the legs are merely outside of gets no such note."""
    from hexaplan import plausibility

    config = load_config("precision")
    lo, hi = config.limits.get("leg_length")
    metres = dataclasses.replace(config, limits=config.limits.replaced(
        leg_length=(lo / 1000.0, hi / 1000.0)))
    path = tmp_path / "legs.toml"
    path.write_text(config_to_toml(metres))
    assert main(["check", "--config", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and (f"; note: limits.leg_length = [{lo / 1000:g}, {hi / 1000:g}]: "
                                     "leg lengths are in mm, and the legs are ") in err, err
    assert f"[{lo / 1000:g}, {hi / 1000:g}] m would be [{lo:g}, {hi:g}] mm)" in err, err
    assert not any("task.home puts" in n for n in plausibility.config_notes(metres))
    short = dataclasses.replace(config, limits=config.limits.replaced(leg_length=(lo, lo + 1.0)))
    assert not any("leg_length" in n for n in plausibility.limit_notes(
        short, build_mechanism(short)))


def test_a_pose_file_in_milliseconds_is_asked_about(tmp_path, capsys):
    """A trial's pose file with its times in ms, a 500 s motion at ease within every limit on a
    machine whose time bounds end at 2 s, was judged feasible without a word."""
    import numpy as np

    config = load_config("precision")
    low, high = config.trajectory.time_bounds
    span = low                              # s, within the bounds; in ms beyond them
    assert span * 1000.0 > high
    t = np.linspace(0.0, span, 11)
    s = (t / span) ** 3 * (10 - 15 * t / span + 6 * (t / span) ** 2)
    start, goal = np.array(config.task.start), np.array(config.task.goal)
    poses = start + s[:, None] * (goal - start)
    rows = ["t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg"]
    for scale, name in ((1.0, "s.csv"), (1000.0, "ms.csv")):
        body = [",".join(repr(float(v)) for v in [ti * scale, *p]) for ti, p in zip(t, poses)]
        (tmp_path / name).write_text("\n".join(rows + body) + "\n")
        assert main(["evaluate", "--poses", str(tmp_path / name), "--config", "precision",
                     "--out", str(tmp_path / f"{name}.out.csv")]) == 0
        out = capsys.readouterr().out
        assert ("are its times in ms?" in out) == (scale > 1.0), out
    assert (f"note: ms.csv lasts {span * 1000:.6g} s, beyond the config's trajectory.time_bounds "
            f"[{low:g}, {high:g}] s: are its times in ms? the t_s column is in s "
            f"({span * 1000:.6g} ms would be {span:.6g} s)") in out, out
