"""hexaplan.sim: the MuJoCo model of a machine against hexaplan's own model, and the
``simulate`` command.

Evidence by kind: statics (MuJoCo's actuator forces at rest against ``static_forces``, by
inverse dynamics and by a forward hold), dynamics (MuJoCo's inverse dynamics with the loops
closed against hexaplan's virtual work along a fast motion, and a 1 % change of an inertia is
detected), replay (tracking under the two controllers and a wrong mass), energy, the files
and the command line.
"""

from __future__ import annotations

import dataclasses
import json
import re
import shutil
import subprocess
import sys
import warnings

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from hexaplan.cli import main  # noqa: E402
from hexaplan.config import load_config, parse_config, shipped_config_text  # noqa: E402
from hexaplan.dynamics import inverse_dynamics, static_forces  # noqa: E402
from hexaplan.io import solution_to_dict, write_json  # noqa: E402
from hexaplan.optimize.refine import straight_line  # noqa: E402
from hexaplan.problem import make_problem  # noqa: E402
from hexaplan.solutions import open_solution  # noqa: E402
from hexaplan.trajectory import decode, samples_at, time_scaled  # noqa: E402
from hexaplan.units import DEG, pose_to_si  # noqa: E402
from hexaplan.sim import (build_model, joint_state, mujoco_inverse_dynamics,  # noqa: E402
                          pd_gains, simulate, simulate_run_folder)
from hexaplan.sim.model import loop_gaps  # noqa: E402
from hexaplan.sim.output import FILES, simulation_columns  # noqa: E402
from hexaplan.sim.run import SimulationWarning  # noqa: E402

REPLAY_DURATION = 3.0
"""s: the default task's straight line in 3 s, 3.3 times faster than its 9.74 s floor."""


def _config_with(text_changes: dict[str, str]) -> "object":
    text = shipped_config_text("pap")
    for old, new in text_changes.items():
        assert old in text
        text = text.replace(old, new)
    return parse_config(text, "test.toml")


def _exotic_config():
    """The default machine with a payload off the platform origin, an external wrench, a
    moving-axes Euler convention and a leg-length limit."""
    return _config_with({
        'euler = "xyz"': 'euler = "ZYX"',
        "leg_diameter = 120.0": "leg_diameter = 120.0\nexternal_force = [120.0, -300.0, 50.0]\n"
                                "external_moment = [40.0, -25.0, 80.0]",
        "[mechanism.lower_segment]": "[mechanism.payload]\nmass = 200.0\n"
                                     "center_of_mass = [50.0, 300.0, -20.0]\n"
                                     "inertia = [20.0, 30.0, 25.0]\n\n[mechanism.lower_segment]",
        "force = 3500.0": "force = 3500.0\nleg_length = [1150.0, 1500.0]",
    })


def _fast_motion(problem, duration: float = 10.0, factor: float = 0.2, rng=None):
    """A plan's motion with its time scaled by ``factor``: the straight line, or (with
    ``rng``) a random in-bounds decision vector."""
    lay = problem.layout
    if rng is None:
        x = straight_line(problem, duration)
    else:
        x = lay.lower + rng.random(lay.n_var) * (lay.upper - lay.lower)
        x[-lay.n_times:] = np.sort(rng.uniform(0.1, 1.0, lay.n_times)) * duration
    return decode(lay, time_scaled(lay, x, [factor]))


def _pose_derivs(problem, spline, count: int = 151):
    samples = samples_at(spline, np.linspace(0.0, float(spline.duration[0]), count))
    return problem.profile(spline, samples).pose[0][:, :3]


# ---------------------------------------------------------------------------------------------
# the model


def test_model_parts_follow_the_config(config):
    machine = build_model(config)
    m = machine.model
    mech = machine.mechanism
    assert m.opt.timestep == pytest.approx(5e-4)
    assert m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    assert m.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CONTACT
    np.testing.assert_allclose(m.opt.gravity, mech.gravity)
    assert m.neq == 6 and all(t == mujoco.mjtEq.mjEQ_CONNECT for t in m.eq_type)
    assert m.nu == 6                                             # no external wrench here
    np.testing.assert_allclose(m.actuator_forcerange[:6], [[-3500.0, 3500.0]] * 6)
    # slides: the stroke limit; hinges: the 30 degree base cone
    np.testing.assert_allclose(m.jnt_range[_joint_ids(m, "slide")],
                               [[-0.25, 0.25]] * 6)
    hinges = _joint_ids(m, "base_")
    assert m.jnt_limited[hinges].all()
    np.testing.assert_allclose(m.jnt_range[hinges], [[-30 * DEG, 30 * DEG]] * 12)
    # the SPEC mass model: total mass, and the leg's transverse and axial inertia
    assert m.body_mass[1:].sum() == pytest.approx(mech.platform_mass
                                                  + 6 * (mech.lower_mass + mech.upper_mass))
    lower = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "leg1_lower")
    np.testing.assert_allclose(m.body_ipos[lower], [0, 0, 0.4])
    inertia = np.sort(m.body_inertia[lower])
    assert inertia[1:] == pytest.approx([6.85, 6.85]) and 0 < inertia[0] < 1e-5


def _joint_ids(m, part: str) -> np.ndarray:
    return np.array([j for j in range(m.njnt) if part in mujoco.mj_id2name(
        m, mujoco.mjtObj.mjOBJ_JOINT, j)])


def test_limits_without_settings_do_not_interfere():
    config = _config_with({"base_joint_angle = 30.0": "", "platform_joint_angle = 30.0": ""})
    machine = build_model(config)
    assert not machine.model.jnt_limited[_joint_ids(machine.model, "base_")].any()
    assert machine.hinge_limit is None


def test_leg_length_limit_narrows_the_slides():
    config = _exotic_config()
    machine = build_model(config)
    zero = machine.mechanism.stroke_zero
    expected = np.stack([np.maximum(1.15 - zero, -0.25), np.minimum(1.5 - zero, 0.25)], axis=1)
    np.testing.assert_allclose(machine.slide_range, expected)
    np.testing.assert_allclose(machine.model.jnt_range[_joint_ids(machine.model, "slide")],
                               expected)
    assert machine.model.nu == 7                                  # the external wrench


def test_mass_error_scales_the_payload_else_the_platform():
    sim = load_config("simulator")                               # 1500 kg platform, 2000 kg cabin
    base = build_model(sim).mechanism.platform_mass
    heavier = build_model(sim, mass_error=0.1).mechanism.platform_mass
    assert heavier - base == pytest.approx(200.0)
    pap = load_config()
    assert (build_model(pap, mass_error=0.1).mechanism.platform_mass
            == pytest.approx(1.1 * 447.92))


def test_joint_state_closes_the_loops(config, problem):
    machine = build_model(config)
    pd = _pose_derivs(problem, _fast_motion(problem), 9)
    state = joint_state(machine, pd)
    data = mujoco.MjData(machine.model)
    jp1, jp2 = np.zeros((3, machine.model.nv)), np.zeros((3, machine.model.nv))
    for k in range(len(pd)):
        data.qpos[:] = state.qpos[k]
        mujoco.mj_forward(machine.model, data)
        assert loop_gaps(machine, data).max() < 1e-12
        for i in range(6):                                        # velocity closure
            mujoco.mj_jacSite(machine.model, data, jp1, None, int(machine.tip_sites[i]))
            mujoco.mj_jacSite(machine.model, data, jp2, None, int(machine.platform_sites[i]))
            assert np.abs((jp1 - jp2) @ state.qvel[k]).max() < 1e-12


# ---------------------------------------------------------------------------------------------
# statics


@pytest.mark.parametrize("name", [None, "simulator", "precision"])
def test_static_forces_match_hexaplan(name):
    config = load_config(name)
    machine = build_model(config)
    mech = machine.mechanism
    poses = np.stack([mech.home, pose_to_si(config.task.start), pose_to_si(config.task.goal)])
    derivs = np.zeros((3, 3, 6))
    derivs[:, 0] = poses
    tau = mujoco_inverse_dynamics(machine, derivs)
    expected = static_forces(mech, poses)
    print(f"\n{name or 'pap'}: static forces, MuJoCo - hexaplan <= "
          f"{np.abs(tau - expected).max():.3g} N")
    assert np.abs(tau - expected).max() < 1e-3
    if name is None:
        assert expected[0] == pytest.approx(np.full(6, 1824.0), abs=1.0)


@pytest.mark.parametrize("name", [None, "simulator"])
def test_a_forward_hold_settles_on_the_static_forces(name):
    """Forward dynamics: held at home by the static forces plus PD for 0.5 s, the simulated
    actuators carry hexaplan's static forces to 1e-3 N."""
    config = load_config(name)
    machine = build_model(config)
    mech = machine.mechanism
    static = static_forces(mech, mech.home)
    gains = pd_gains(mech, mech.home)
    data = mujoco.MjData(machine.model)
    data.qpos[:] = joint_state(machine, mech.home[None, None]).qpos[0]
    mujoco.mj_forward(machine.model, data)
    hold = data.qpos[machine.qpos_slide].copy()
    for _ in range(1000):
        fb = (gains.kp * (hold - data.qpos[machine.qpos_slide])
              - gains.kd * data.qvel[machine.dof_slide])
        data.ctrl[:6] = static + fb
        mujoco.mj_step(machine.model, data)
    error = np.abs(data.actuator_force[:6] - static).max()
    print(f"\n{name or 'pap'}: held 0.5 s, |actuator force - static force| <= {error:.3g} N")
    assert error < 1e-3


# ---------------------------------------------------------------------------------------------
# dynamics


def test_inverse_dynamics_agree_along_a_fast_motion(config, problem, mech):
    """A plan's motion 5 times faster: MuJoCo's forces with the loops closed match hexaplan's
    to 0.1 % of the dynamic part at every sample; a 1 % error in hexaplan's platform inertia
    does not."""
    machine = build_model(config)
    pd = _pose_derivs(problem, _fast_motion(problem))
    tau = mujoco_inverse_dynamics(machine, pd)
    ours = inverse_dynamics(mech, pd)
    dynamic = np.abs(ours - static_forces(mech, pd[:, 0])).max()
    assert dynamic > 50.0                                          # inertia matters
    gap = np.abs(tau - ours).max() / dynamic
    wrong = dataclasses.replace(mech, platform_inertia=mech.platform_inertia * 1.01)
    detected = np.abs(tau - inverse_dynamics(wrong, pd)).max() / dynamic
    print(f"\ndynamics: MuJoCo - hexaplan {gap:.3g} of the dynamic part ({dynamic:.4g} N); "
          f"with the platform inertia 1 % off {detected:.3g}")
    assert gap < 1e-3
    assert detected > 1e-3
    # the agreement is far tighter than the test needs: even a 1 % error in the lower
    # segment's transverse inertia, a few 1e-4 of the dynamic part, stands out
    legs = mech.with_legs(lower_inertia=mech.lower_inertia * 1.01)
    assert np.abs(tau - inverse_dynamics(legs, pd)).max() / dynamic > 1e3 * gap


@pytest.mark.parametrize("which", ["simulator", "exotic"])
def test_inverse_dynamics_agree_on_other_machines(which, rng):
    """A payload off the origin, an external wrench, moving Euler axes, random paths."""
    config = load_config("simulator") if which == "simulator" else _exotic_config()
    problem = make_problem(config)
    machine = build_model(config)
    mech = machine.mechanism
    pd = _pose_derivs(problem, _fast_motion(problem, 2.0, 1.0, rng), 61)
    tau = mujoco_inverse_dynamics(machine, pd)
    ours = inverse_dynamics(mech, pd)
    dynamic = np.abs(ours - static_forces(mech, pd[:, 0])).max()
    assert np.abs(tau - ours).max() < 1e-3 * dynamic


# ---------------------------------------------------------------------------------------------
# replay


@pytest.fixture(scope="module")
def replay():
    """The default task's straight line in 3 s, under each controller and a 10 % heavier
    platform."""
    config = load_config()
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, REPLAY_DURATION))
    run = {}
    for key, options in {"ffpd": {}, "pd": {"controller": "pd"},
                         "mass": {"mass_error": 0.1}}.items():
        run[key] = simulate(config, spline, problem=problem, **options)
    return problem, spline, run


def test_feedforward_pd_tracks_the_plan(replay):
    _, _, run = replay
    s = run["ffpd"].summary()
    print(f"\nfeedforward-pd: position {s['max_position_error_mm']:.3g} mm, angle "
          f"{s['max_angle_error_deg']:.3g} deg, leg {s['max_leg_error_mm']:.3g} mm, feedback "
          f"ratio {s['feedback_ratio']:.3g}, loop gap {s['max_loop_gap_mm']:.3g} mm, "
          f"wall {s['wall_per_simulated_s']:.3g} s per simulated s")
    assert s["max_position_error_mm"] < 0.01
    assert s["max_leg_error_mm"] < 0.01
    assert s["feedback_ratio"] < 0.01
    assert not s["diverged"] and not s["saturated"]
    assert s["max_loop_gap_mm"] < 1e-3


def test_pd_alone_tracks_much_worse(replay):
    _, _, run = replay
    ff, pd = run["ffpd"].summary(), run["pd"].summary()
    factor = pd["max_position_error_mm"] / ff["max_position_error_mm"]
    print(f"\npd alone: position {pd['max_position_error_mm']:.3g} mm, {factor:.3g} times "
          f"feedforward-pd's; feedback ratio {pd['feedback_ratio']:.3g}")
    assert factor > 100
    assert pd["max_position_error_mm"] > 0.1


def test_a_heavier_machine_tracks_worse(replay):
    _, _, run = replay
    ff, heavy = run["ffpd"].summary(), run["mass"].summary()
    print(f"\nmass error +10 %: position {heavy['max_position_error_mm']:.3g} mm")
    assert heavy["max_position_error_mm"] > 10 * ff["max_position_error_mm"]
    assert heavy["mass_error"] == 0.1


def test_a_leg_driven_into_its_end_stop_is_reported(replay, tmp_path, capsys):
    """A payload four times as heavy as planned, on slides narrowed to 150 mm: the force
    saturates and a leg sags onto (and, MuJoCo's stops being stiff but not rigid, into) its
    retracted stop. simulation.json says which leg, where and when; the command warns. The
    straight line on the default machine keeps over 100 mm from every stop."""
    _, _, run = replay
    fine = run["ffpd"].summary()
    assert not fine["reached_end_stop"] and fine["end_stop_margin_mm"] > 100
    assert fine["min_stroke_mm"] < 0 < fine["max_stroke_mm"]
    config = _config_with({"stroke = 250.0": "stroke = 150.0"})
    problem = make_problem(config)
    path = tmp_path / "heavy.json"
    write_json(path, solution_to_dict(problem, straight_line(problem, REPLAY_DURATION),
                                      config=config))
    capsys.readouterr()
    assert main(["simulate", str(path), "--mass-error", "3", "--quiet"]) == 0
    err = capsys.readouterr().err
    s = json.loads((tmp_path / "heavy.sim" / "simulation.json").read_text())
    assert s["reached_end_stop"] and s["end_stop_margin_mm"] < 0
    stop = s["end_stop"]
    assert stop["stop"] == "retracted" and stop["range_mm"] == [-150.0, 150.0]
    assert stop["stroke_mm"] == pytest.approx(-150.0 + s["end_stop_margin_mm"])
    assert stop["stroke_mm"] == pytest.approx(s["min_stroke_mm"])
    assert 1 <= stop["leg"] <= 6 and 0 <= stop["t_s"] <= REPLAY_DURATION
    assert re.search(rf"warning: leg {stop['leg']} reached its retracted end stop at t = "
                     r"[\d.]+ s: stroke -1\d\d\.?\d* mm, the slide's range \[-150, 150\] mm, "
                     r"[\d.]+ mm through it", err), err


def test_simulated_energy_matches_the_plan(replay):
    problem, spline, run = replay
    # the plan's energy from hexaplan's problem, independently of the simulation's sampling
    plan = problem.evaluate_dense(straight_line(problem, REPLAY_DURATION), rate=2000.0)
    e_plan = float(plan.energies[0, 0])
    e_sim = run["ffpd"].energy
    print(f"\nenergy: simulated {e_sim:.6g} J, plan {e_plan:.6g} J")
    assert abs(e_sim - e_plan) < 1e-3 * e_plan
    assert run["ffpd"].plan_energy == pytest.approx(e_plan, rel=1e-4)


def test_replay_with_a_payload_an_external_wrench_and_moving_axes():
    config = _exotic_config()
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, 1.5))
    result = simulate(config, spline, problem=problem)
    s = result.summary()
    assert s["max_position_error_mm"] < 0.01 and s["feedback_ratio"] < 0.01
    assert abs(s["energy_relative_difference"]) < 1e-3
    # the external wrench is the seventh actuator of the model
    assert result.machine.model.nu == 7


WALL_MACHINE = """
[mechanism]
name = "wall-mounted asymmetric tool hexapod"
euler = "yzx"
gravity = [0.0, 0.0, -9.81]
base_joints = [[420.0, 0.0, -60.0], [380.0, 30.0, 140.0], [-120.0, -20.0, 400.0],
               [-330.0, 10.0, 230.0], [-300.0, 0.0, -260.0], [-40.0, 25.0, -410.0]]
platform_joints = [[230.0, -100.0, -150.0], [210.0, -90.0, 120.0], [40.0, -110.0, 260.0],
                   [-250.0, -100.0, 110.0], [-230.0, -95.0, -140.0], [60.0, -105.0, -250.0]]
leg_diameter = 40.0
external_force = [0.0, -300.0, 0.0]

[mechanism.platform]
mass = 8.0
center_of_mass = [0.0, -60.0, 0.0]
inertia = [0.12, 0.2, 0.12]

[mechanism.payload]
mass = 20.0
center_of_mass = [30.0, -40.0, 20.0]
inertia = [0.3, 0.2, 0.3]

[mechanism.lower_segment]
mass = 2.0
center_of_mass = 120.0
inertia = 0.02

[mechanism.upper_segment]
mass = 1.0
center_of_mass = 100.0
inertia = 0.008

[limits]
stroke = 200.0
velocity = 100.0
acceleration = 800.0
jerk = 20000.0
force = 1500.0

[task]
home = [0.0, 600.0, 0.0, 0.0, 0.0, 0.0]
start = [0.0, 600.0, 0.0, 0.0, 0.0, 0.0]
goal = [40.0, 640.0, -30.0, 35.0, 5.0, -4.0]

[trajectory]
time_bounds = [0.05, 5.0]
"""
"""A machine whose joint-space inertia spreads 120 times (3.5 kg to 430 kg at the start): with
one PD gain for all legs from ``trace / 6``, its lightest mode is unstable at 1 kHz and 20 Hz."""


def _sampled_pd_radius(kp: float, kd: float, mass: float, period: float) -> float:
    """Spectral radius of a PD loop on a point mass sampled every ``period`` with a zero-order
    hold (the exact discretisation: position and velocity after one constant force)."""
    a = np.array([[1.0 - kp * period ** 2 / (2 * mass), period - kd * period ** 2 / (2 * mass)],
                  [-kp * period / mass, 1.0 - kd * period / mass]])
    return float(np.abs(np.linalg.eigvals(a)).max())


@pytest.mark.parametrize("name", [None, "precision", "simulator", "wall"])
def test_default_gains_keep_every_joint_space_mode_stable(name):
    """Each mode of the joint-space inertia, under the default gains sampled at 1 kHz, is a
    stable discrete loop (checked on the exact discretisation, not on the rule's bound); the
    shipped machines keep the 20 Hz bandwidth, the wall machine's is lowered."""
    from hexaplan.mechanism import build_mechanism
    from hexaplan.sim.controller import KD_MARGIN, joint_space_inertia

    config = parse_config(WALL_MACHINE, "wall.toml") if name == "wall" else load_config(name)
    mech = build_mechanism(config)
    pose = pose_to_si(config.task.start)
    period = 1e-3
    gains = pd_gains(mech, pose, 20.0, period=period, stable=True)
    masses = np.linalg.eigvalsh(joint_space_inertia(mech, pose))
    assert gains.lightest_mass == pytest.approx(masses.min())
    radius = max(_sampled_pd_radius(gains.kp, gains.kd, m, period) for m in masses)
    assert radius < 1.0
    assert gains.kd * period <= KD_MARGIN * masses.min() * (1 + 1e-9)
    if name == "wall":
        assert gains.bandwidth < 10.0 and gains.stable
        fixed = pd_gains(mech, pose, 20.0, period=period)            # as asked: unstable
        assert not fixed.stable
        assert max(_sampled_pd_radius(fixed.kp, fixed.kd, m, period) for m in masses) > 1.0
    else:
        assert gains.bandwidth == 20.0


def test_a_machine_with_a_light_mode_tracks_with_the_default_gains():
    """The wall machine's straight line in 2 s: tracked to micrometres with the default gains;
    at the 20 Hz that the other machines use, the loop oscillates against the force limit."""
    config = parse_config(WALL_MACHINE, "wall.toml")
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, 2.0))
    s = simulate(config, spline, problem=problem).summary()
    assert s["gains"]["bandwidth_Hz"] < 10.0
    assert s["max_position_error_mm"] < 0.01 and not s["saturated"]
    assert abs(s["energy_relative_difference"]) < 1e-3
    forced = simulate(config, spline, problem=problem, bandwidth=20.0).summary()
    assert forced["max_position_error_mm"] > 1.0 or forced["saturated"] or forced["diverged"]


def test_cli_says_when_it_lowers_the_bandwidth_and_warns_on_a_forced_one(tmp_path, capsys):
    config = parse_config(WALL_MACHINE, "wall.toml")
    problem = make_problem(config)
    path = tmp_path / "wall.json"
    write_json(path, solution_to_dict(problem, straight_line(problem, 3.0), config=config))
    assert main(["simulate", str(path), "--quiet"]) == 0
    out = capsys.readouterr()
    assert "PD bandwidth lowered to" in out.out and "lightest joint-space mode" in out.out
    assert out.err == ""
    assert main(["simulate", str(path), "--quiet", "--bandwidth", "20", "--out",
                 str(tmp_path / "forced")]) == 0
    err = capsys.readouterr().err
    assert "--bandwidth 20 Hz is above the stable" in err
    assert "reached the force limit" in err or "went unstable" in err
    # plan --simulate says it too (a trial: only simulation.json's gains recorded it)
    from hexaplan.cli import _simulate_extremes

    run = tmp_path / "run"
    (run / "trajectories").mkdir(parents=True)
    shutil.copyfile(path, run / "trajectories" / "min_time.json")
    _simulate_extremes(run, quiet=True)
    out = capsys.readouterr().out
    assert "simulated min_time" in out and "note: PD bandwidth lowered to" in out


TOOL_TIP_MACHINE = """
[mechanism]
name = "ODD-3: non-planar joints, tool-tip frame, ZYX"
euler = "ZYX"
gravity = [0.0, -9.81, 0.0]
base_joints = [[281.908, 0.0, -102.606], [281.908, 40.0, 102.606], [-52.094, 0.0, 295.442], [-229.813, 40.0, 192.836], [-229.813, 0.0, -192.836], [-52.094, 40.0, -295.442]]
platform_joints = [[137.888, -150.0, -115.702], [137.888, -170.0, 115.702], [31.257, -150.0, 177.265], [-169.145, -170.0, 61.564], [-169.145, -150.0, -61.564], [31.257, -170.0, -177.265]]
leg_diameter = 40.0
external_force = [0.0, 0.0, -30.0]
external_moment = [0.0, 2.0, 0.0]

[mechanism.platform]
mass = 6.0
center_of_mass = [0.0, -140.0, 0.0]
inertia = [0.06, 0.11, 0.06]

[mechanism.payload]
mass = 15.0
center_of_mass = [60.0, -80.0, -40.0]
inertia = [0.15, 0.2, 0.15]

[mechanism.lower_segment]
mass = 1.5
center_of_mass = 80.0
inertia = 0.004

[mechanism.upper_segment]
mass = 0.6
center_of_mass = 70.0
inertia = 0.001

[limits]
stroke = 80.0
velocity = 80.0
acceleration = 800.0
jerk = 15000.0
force = 600.0
leg_length = [250.0, 420.0]
base_joint_angle = 40.0
platform_joint_angle = 40.0
leg_clearance = 8.0
condition_number = 20.0

[task]
home = [0.0, 480.0, 0.0, 0.0, 0.0, 0.0]
start = [10.0, 470.0, -5.0, 5.0, 0.0, 0.0]
goal = [-25.0, 490.0, 20.0, -10.0, 6.0, -4.0]

[trajectory]
free_control_points = 5
time_bounds = [0.1, 6.0]
"""
"""A machine whose lightest joint-space mode is 3.9 kg at the start and 2.7 kg along its move
(non-planar joints, {M} at a tool tip 150 mm above the platform joints, an offset payload,
``"ZYX"`` angles, a constant process force)."""

MASSLESS_LEGS = """
[mechanism]
name = "DESK-1: desktop 6-UPS"
euler = "xyz"
gravity = [0.0, -9.81, 0.0]
base_joints = [[98.481, 0.0, -17.365], [98.481, 0.0, 17.365], [-34.202, 0.0, 93.969], [-64.279, 0.0, 76.604], [-64.279, 0.0, -76.604], [-34.202, 0.0, -93.969]]
platform_joints = [[38.567, 0.0, -45.963], [38.567, 0.0, 45.963], [20.521, 0.0, 56.382], [-59.088, 0.0, 10.419], [-59.088, 0.0, -10.419], [20.521, 0.0, -56.382]]
leg_diameter = 12.0

[mechanism.platform]
mass = 0.3
center_of_mass = [0.0, 5.0, 0.0]
inertia = [0.0003, 0.0005, 0.0003]

[mechanism.payload]
mass = 0.5
center_of_mass = [0.0, 30.0, 0.0]
inertia = [0.0006, 0.0005, 0.0006]

[mechanism.lower_segment]
mass = 0.0
center_of_mass = 30.0
inertia = 2.0e-5

[mechanism.upper_segment]
mass = 0.0
center_of_mass = 25.0
inertia = 5.0e-6

[limits]
stroke = 25.0
velocity = 30.0
acceleration = 300.0
jerk = 6000.0
force = 40.0
leg_length = [100.0, 160.0]
base_joint_angle = 35.0
platform_joint_angle = 35.0
leg_clearance = 3.0
condition_number = 15.0

[task]
home = [0.0, 110.0, 0.0, 0.0, 0.0, 0.0]
start = [0.0, 110.0, 0.0, 0.0, 0.0, 0.0]
goal = [10.0, 118.0, 8.0, -4.0, 5.0, 10.0]

[trajectory]
free_control_points = 5
time_bounds = [0.05, 5.0]
"""
"""A desktop 6-UPS hexapod (100 mm base radius, 0.8 kg platform and payload) whose legs are
massless."""


def test_the_default_bandwidth_is_stable_along_the_whole_motion():
    """The tool-tip machine's straight move in 2 s: gains whose bandwidth is stable for the
    start pose alone (16 Hz) oscillate against the force limit half-way; the default gains,
    judged on the lightest mode along the motion, track it to a tenth of a micrometre."""
    from hexaplan.sim.controller import joint_space_inertia, lightest_mode

    config = parse_config(TOOL_TIP_MACHINE, "tool-tip.toml")
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, 2.0))
    mech = problem.mechanism
    start = pose_to_si(config.task.start)
    poses = _pose_derivs(problem, spline)[:, 0]
    on_path = lightest_mode(mech, poses)
    assert on_path == pytest.approx(np.linalg.eigvalsh(joint_space_inertia(mech, poses)).min())
    assert on_path < 0.8 * np.linalg.eigvalsh(joint_space_inertia(mech, start)).min()
    at_start = pd_gains(mech, start, 20.0, period=1e-3, stable=True)
    along = pd_gains(mech, start, 20.0, period=1e-3, stable=True, along=poses)
    assert along.lightest_mass == pytest.approx(on_path)
    assert along.bandwidth < at_start.bandwidth < 20.0
    assert along.kp / along.bandwidth ** 2 == pytest.approx(at_start.kp / at_start.bandwidth ** 2)
    s = simulate(config, spline, problem=problem).summary()
    assert s["gains"]["bandwidth_Hz"] <= along.bandwidth * 1.01
    assert s["max_position_error_mm"] < 1e-3 and not s["saturated"] and not s["diverged"]
    forced = simulate(config, spline, problem=problem, bandwidth=at_start.bandwidth).summary()
    assert forced["max_position_error_mm"] > 0.1 and forced["saturated"]


def test_massless_legs_are_simulated_with_closed_loops():
    """Massless legs (allowed in a config) get segments of 1e-4 of the platform's mass in the
    model: the loops close to a micrometre and the move is tracked with the planned energy
    (with MuJoCo's bare 1e-6 kg the loops opened by 0.14 mm and the run saturated)."""
    from hexaplan.sim.model import SEGMENT_FLOOR, segment_masses

    config = parse_config(MASSLESS_LEGS, "desk.toml")
    problem = make_problem(config)
    mech = problem.mechanism
    lower, upper, least = segment_masses(mech)
    assert lower == upper == least == pytest.approx(SEGMENT_FLOOR * mech.platform_mass)
    spline = decode(problem.layout, straight_line(problem, 2.0))
    s = simulate(config, spline, problem=problem).summary()
    assert s["max_loop_gap_mm"] < 1e-2 and s["max_position_error_mm"] < 1e-2
    assert not s["saturated"] and abs(s["energy_relative_difference"]) < 1e-2


def _zxz_config():
    """The default machine with its angles in the proper Euler convention ``"ZXZ"``, whose
    middle angle is 0 at the home pose: singular there (only alpha + gamma is defined)."""
    return _config_with({'euler = "xyz"': 'euler = "ZXZ"'})


def test_joint_space_inertia_does_not_depend_on_how_angles_are_written():
    """The same rotations in ``"xyz"`` and in ``"ZXZ"`` (singular at the default's start):
    the same joint-space inertia, positive definite."""
    from scipy.spatial.transform import Rotation

    from hexaplan.mechanism import build_mechanism
    from hexaplan.sim.controller import joint_space_inertia

    xyz = build_mechanism(load_config())
    zxz = build_mechanism(_zxz_config())
    rng = np.random.default_rng(3)
    poses = np.tile(xyz.home, (4, 1))
    poses[1:, :3] += rng.normal(0.0, 0.02, (3, 3))
    poses[1:, 3:] = rng.normal(0.0, 0.1, (3, 3))
    other = poses.copy()
    other[1:, 3:] = Rotation.from_euler("xyz", poses[1:, 3:]).as_euler("ZXZ")
    other[0, 3:] = 0.0                                # the home pose: ZXZ's singular angles
    a, b = joint_space_inertia(xyz, poses), joint_space_inertia(zxz, other)
    np.testing.assert_allclose(b, a, rtol=1e-9, atol=1e-9 * np.abs(a).max())
    assert np.linalg.eigvalsh(0.5 * (b + np.swapaxes(b, -1, -2))).min() > 0


def test_simulated_angles_follow_the_plan_where_the_convention_is_singular(recwarn):
    """A ZXZ machine starting at its singular angles: no gimbal-lock warning, and the
    simulated angles are written next to the plan's (the same split of alpha and gamma)."""
    config = _zxz_config()
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, 1.5))
    result = simulate(config, spline, problem=problem)
    assert not [w for w in recwarn if "Gimbal" in str(w.message)]
    s = result.summary()
    assert s["max_angle_error_deg"] < 1e-3
    assert np.abs(result.sim_pose[:, 3:] - result.plan_pose[:, 3:]).max() < np.radians(0.05)
    assert s["gains"]["bandwidth_Hz"] == 20.0


def test_force_noise_is_seeded(config, problem):
    spline = decode(problem.layout, straight_line(problem, 1.0))
    a, b, c = (simulate(config, spline, problem=problem, force_noise=5.0, seed=s)
               for s in (7, 7, 8))
    np.testing.assert_array_equal(a.force, b.force)
    assert np.abs(a.force - c.force).max() > 1.0
    quiet = simulate(config, spline, problem=problem)
    assert a.position_error.max() > quiet.position_error.max()


def test_rate_and_bad_options(config, problem):
    from hexaplan.errors import UserError

    spline = decode(problem.layout, straight_line(problem, 1.0))
    slow = simulate(config, spline, problem=problem, rate=250.0)
    assert slow.rate == pytest.approx(250.0) and len(slow.t) == 251
    assert slow.summary()["max_position_error_mm"] < 0.01
    for bad in ({"rate": 5000.0}, {"mass_error": -1.0}, {"force_noise": -1.0},
                {"controller": "pid"}, {"seed": -3}):
        with pytest.raises(UserError):
            simulate(config, spline, problem=problem, **bad)


def test_the_tracking_figure_draws_the_error_magnitudes_from_zero(replay):
    """A precision stage's steady 7.3e-5 mm error was drawn on an axis from 7.27e-5 to
    7.30e-5 mm, which made it look like a trend: the error magnitudes start at 0."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from hexaplan.sim.output import _draw_tracking

    _, _, run = replay
    fig, axes = plt.subplots(4, 1)
    try:
        _draw_tracking(run["ffpd"], fig, axes)
        twin = [a for a in fig.axes if a not in axes][0]           # the angle error's axis
        for ax in (axes[0], twin):
            lo, hi = ax.get_ylim()
            assert lo == 0.0 and hi > 0.0
    finally:
        plt.close(fig)


def test_tiny_tracking_errors_are_drawn_in_a_unit_that_reads():
    """A precision stage's position errors of 4.6e-5 mm were ticks of 1 to 4 under a "1e-5"
    multiplier that the next panel's title overlapped: they are drawn in nm (or um, or mdeg
    and udeg for the angles), the largest at least 0.1 of the unit."""
    from hexaplan.sim.output import _in_readable_unit

    for values, unit, want, top in (([4.64e-5, 1e-5], "mm", "nm", 46.4), ([0.03], "mm", "µm", 30.0),
                                    ([0.5], "mm", "mm", 0.5), ([0.0], "mm", "mm", 0.0),
                                    ([1.52e-5], "deg", "µdeg", 15.2), ([2e-3], "deg", "mdeg", 2.0),
                                    ([1e-12], "mm", "nm", 1e-6)):
        scaled, name = _in_readable_unit(np.array(values), unit)
        assert name == want and np.max(np.abs(scaled)) == pytest.approx(top), (values, name)


def test_an_interrupt_while_the_figure_is_drawn_writes_none_of_the_files(replay, tmp_path,
                                                                         monkeypatch):
    """plan --simulate interrupted in a simulation's figure left its simulation.csv and
    simulation.json beside no tracking.png (a trial); now the three are made first and written
    last, the figure after the tables, and an earlier simulation's figure is not kept beside
    new tables."""
    from hexaplan.sim import output

    _, _, run = replay
    folder = tmp_path / "min_time"
    written = output.write_simulation(run["ffpd"], folder)
    assert [p.name for p in written] == list(output.FILES)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}

    def interrupted(result):
        raise KeyboardInterrupt

    monkeypatch.setattr(output, "tracking_png", interrupted)
    with pytest.raises(KeyboardInterrupt):
        output.write_simulation(run["pd"], folder)
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before   # untouched
    with pytest.raises(KeyboardInterrupt):
        output.write_simulation(run["pd"], tmp_path / "new")
    assert not (tmp_path / "new").exists() or not any((tmp_path / "new").iterdir())


# ---------------------------------------------------------------------------------------------
# files and the command line


@pytest.fixture
def solution_file(tmp_path, config, problem):
    path = tmp_path / "fast.json"
    write_json(path, solution_to_dict(problem, straight_line(problem, 1.0), config=config))
    return path


def test_the_library_simulates_a_solution_as_loaded_or_planned(solution_file, config, problem):
    """A trial: simulate(hp.load_solution(...)) and simulate(path) were refused ("give an
    opened solution or a config and a spline"). A Solution, a path and a Config with its spline
    now give the same simulation; a sequence or anything else is refused, saying what to give."""
    import hexaplan as hp
    from hexaplan.api import SequenceSolution
    from hexaplan.errors import UserError

    loaded = hp.load_solution(solution_file)
    a = hp.simulate(loaded)
    b = hp.simulate(str(solution_file))
    c = hp.simulate(config, loaded.spline, problem=problem)
    np.testing.assert_array_equal(a.force, b.force)
    np.testing.assert_array_equal(a.force, c.force)
    assert a.names["solution"] == "fast.json"
    with pytest.raises(UserError, match="a sequence is simulated stage by stage"):
        hp.simulate(SequenceSolution(config=config, record_={}))
    with pytest.raises(UserError, match=r"give a Solution \(hexaplan.load_solution.*got int"):
        hp.simulate(3)


def test_cli_writes_the_files(solution_file, tmp_path, capsys):
    model = tmp_path / "machine.xml"
    assert main(["simulate", str(solution_file), "--model-out", str(model), "--quiet"]) == 0
    out = solution_file.with_suffix(".sim")
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)
    summary = json.loads((out / "simulation.json").read_text())
    for key in ("max_position_error_mm", "max_angle_error_deg", "max_leg_error_mm",
                "feedback_ratio", "peak_force_N", "force_limit_N", "energy_J", "plan_energy_J",
                "max_loop_gap_mm", "timestep_s", "wall_s", "controller", "gains", "mass_error",
                "force_noise_N", "seed"):
        assert key in summary, key
    assert summary["controller"] == "feedforward-pd" and summary["force_limit_N"] == 3500.0
    assert "formula" in summary["gains"]
    lines = (out / "simulation.csv").read_text().splitlines()
    assert lines[0].split(",") == simulation_columns()
    assert len(lines) == 1 + 1001
    loaded = mujoco.MjModel.from_xml_path(str(model))
    assert loaded.nu == 6 and loaded.neq == 6
    assert "wrote" in capsys.readouterr().out


def test_a_signal_after_the_files_are_written_says_the_folder_is_complete(solution_file,
                                                                          capsys, monkeypatch):
    """It said only 'hexaplan: interrupted', as if nothing was kept."""
    import hexaplan.sim.command as command

    def interrupted(*args):
        raise KeyboardInterrupt
    monkeypatch.setattr(command, "_print_result", interrupted)
    assert main(["simulate", str(solution_file), "--quiet"]) == 130
    out = solution_file.with_suffix(".sim")
    assert capsys.readouterr().err == (
        f"hexaplan: interrupted after the simulation was written: {out}/ is complete "
        "(simulation.csv, simulation.json, tracking.png)\n")
    assert sorted(p.name for p in out.iterdir()) == sorted(FILES)


def test_cli_warns_when_the_motion_is_outside_its_limits(solution_file, capsys):
    """A motion over its limits (here the default task's straight line in 1 s, far faster than
    the actuators allow) was simulated without a word: the tracking numbers then say nothing
    of what the machine may do."""
    assert main(["simulate", str(solution_file), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: fast\.json is not within the limits of its own config, recorded "
                     r"in the file: "
                     r"\w+ reaches [\d.]+ of its limit \(at a sample\); the simulation runs it "
                     r"anyway, but the machine must not", err), err


def test_cli_options_reach_the_run(solution_file, tmp_path):
    out = tmp_path / "pd"
    assert main(["simulate", str(solution_file), "--controller", "pd", "--mass-error", "0.1",
                 "--force-noise", "1.5", "--seed", "3", "--rate", "500", "--out", str(out),
                 "--quiet"]) == 0
    s = json.loads((out / "simulation.json").read_text())
    assert (s["controller"], s["mass_error"], s["force_noise_N"], s["seed"], s["rate_Hz"]) == (
        "pd", 0.1, 1.5, 3, 500.0)


def test_a_second_simulation_into_the_same_folder_says_what_it_replaced(solution_file, tmp_path,
                                                                       capsys):
    """Two simulations of one solution with other options went to the same folder, the second
    over the first without a word (a trial compared them and found only the last)."""
    out = tmp_path / "same"
    argv = ["simulate", str(solution_file), "--rate", "250", "--out", str(out), "--quiet"]
    assert main(argv + ["--controller", "pd", "--mass-error", "0.2"]) == 0
    assert "replaced" not in capsys.readouterr().err
    assert main(argv) == 0
    err = capsys.readouterr().err
    assert (f"replaced the earlier simulation in {out}/ (controller pd, mass error +20%); "
            "give --out to keep both") in err, err
    assert json.loads((out / "simulation.json").read_text())["controller"] != "pd"


@pytest.mark.parametrize("args", [
    ["--rate", "5000"], ["--rate", "-1"], ["--mass-error", "-1"], ["--force-noise", "-2"],
    ["--hold", "1e308"], ["--settle", "1e308"], ["--mass-error", "1e308"],
    ["--bandwidth", "1e308"], ["--bandwidth", "1e-320"], ["--seed", "9223372036854775808"],
    ["--controller", "pid"], ["--seed", "x"], ["--model-only"], ["--config", "nosuch.toml"]])
def test_cli_bad_input_exits_2_with_one_line(solution_file, tmp_path, capsys, args):
    out = tmp_path / "never"
    assert main(["simulate", str(solution_file), "--out", str(out), "--quiet"] + args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("hexaplan: error:") and len(err.splitlines()) == 1, err
    assert not out.exists()


def test_a_bandwidth_of_half_the_rate_is_refused_saying_below(solution_file, tmp_path, capsys):
    """The refusal of 500 Hz at 1 kHz read "at most 500 Hz, got 500"."""
    argv = ["simulate", str(solution_file), "--rate", "1000", "--quiet", "--bandwidth"]
    assert main(argv + ["500", "--out", str(tmp_path / "a")]) == 2
    assert capsys.readouterr().err.strip().endswith(
        "the bandwidth must be below 500 Hz, half the controller rate (1000 Hz), got 500")


def test_a_simulation_that_cannot_be_written_leaves_no_folder(solution_file, tmp_path, capsys,
                                                            monkeypatch):
    """A full disk left an empty simulation folder; a failed write now takes its folder and
    files with it."""
    import hexaplan.sim.output as output
    from hexaplan.errors import UserError

    real = output.atomic_write

    def full(path, data):
        if str(path).endswith("simulation.json"):
            raise UserError(f"{path}: cannot write: No space left on device")
        return real(path, data)

    monkeypatch.setattr(output, "atomic_write", full)
    out = tmp_path / "sims" / "one"
    assert main(["simulate", str(solution_file), "--rate", "200", "--quiet", "--out", str(out)]) == 2
    assert "No space left" in capsys.readouterr().err and not (tmp_path / "sims").exists()


def test_cli_missing_solution(tmp_path, capsys):
    assert main(["simulate", str(tmp_path / "nope.json")]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_model_only(solution_file, tmp_path):
    model = tmp_path / "m.xml"
    assert main(["simulate", str(solution_file), "--model-out", str(model), "--model-only"]) == 0
    assert mujoco.MjModel.from_xml_path(str(model)).neq == 6
    assert not solution_file.with_suffix(".sim").exists()


def test_without_mujoco_simulate_says_so_and_the_rest_works(solution_file, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "mujoco", None)               # import mujoco fails
    assert main(["simulate", str(solution_file)]) == 2
    err = capsys.readouterr().err.strip()
    assert "mujoco" in err and len(err.splitlines()) == 1
    assert main(["config", "--list"]) == 0


def test_the_command_module_imports_nothing_heavy():
    code = ("import sys, hexaplan.sim.command, hexaplan.sim; "
            "print(any(m in sys.modules for m in ('mujoco', 'numpy', 'matplotlib')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_simulate_run_folder(tmp_path, config, problem):
    run_dir = tmp_path / "run"
    write_json(run_dir / "trajectories" / "min_time.json",
               solution_to_dict(problem, straight_line(problem, 1.0), config=config))
    done = simulate_run_folder(run_dir)
    assert list(done) == ["min_time"]                              # the others are absent
    folder = run_dir / "simulations" / "min_time"
    assert sorted(p.name for p in folder.iterdir()) == sorted(FILES)
    assert json.loads((folder / "simulation.json").read_text())["solution"] == "min_time.json"
    # one member that is two extremes is simulated once, and written for both (a plan
    # --simulate ran the same motion twice)
    (run_dir / "trajectories" / "min_energy.json").write_bytes(
        (run_dir / "trajectories" / "min_time.json").read_bytes())
    runs = []
    done = simulate_run_folder(run_dir, progress=lambda name, d, t: runs.append(name))
    assert list(done) == ["min_time", "min_energy"] and set(runs) == {"min_time"}
    for name in done:
        written = json.loads((run_dir / "simulations" / name / "simulation.json").read_text())
        assert written["solution"] == f"{name}.json"
        assert written["config"] == f"{name}.json (its config)"
    assert ((run_dir / "simulations" / "min_time" / "simulation.csv").read_bytes()
            == (run_dir / "simulations" / "min_energy" / "simulation.csv").read_bytes())


def test_a_malformed_sequence_solution_is_refused_in_one_line_and_run_folders_skip_them(
        tmp_path, config, problem, capsys):
    """A sequence solution is simulated stage by stage (tests/test_sequence.py); one whose
    config has no stages is refused, and a run folder's simulation skips sequences."""
    record = solution_to_dict(problem, straight_line(problem, 1.0), config=config)
    sequence = {"sequence": [dict(record, name="a", dwell=0.0)], "config": record["config"],
                "config_digest": record["config_digest"]}
    path = write_json(tmp_path / "run" / "trajectories" / "min_time.json", sequence)
    assert main(["simulate", str(path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == ("hexaplan: error: min_time.json: a sequence solution of 1 stage, but its "
                   "config has 0 stages (task.stages)")
    assert simulate_run_folder(tmp_path / "run") == {}


def test_open_solution_is_accepted(solution_file):
    result = simulate(open_solution(solution_file), rate=500.0)
    assert result.names["solution"] == solution_file.name
    assert result.duration == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------
# longer runs


@pytest.mark.slow
@pytest.mark.parametrize("name,duration", [("simulator", 2.0), ("precision", 0.5)])
def test_replay_on_example_machines(name, duration):
    config = load_config(name)
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, duration))
    ff = simulate(config, spline, problem=problem).summary()
    pd = simulate(config, spline, problem=problem, controller="pd").summary()
    print(f"\n{name}: feedforward-pd {ff['max_position_error_mm']:.3g} mm, feedback ratio "
          f"{ff['feedback_ratio']:.3g}; pd {pd['max_position_error_mm']:.3g} mm")
    assert ff["max_position_error_mm"] < 1e-3
    assert ff["feedback_ratio"] < 0.01
    assert pd["max_position_error_mm"] > 100 * ff["max_position_error_mm"]
    assert abs(ff["energy_relative_difference"]) < 1e-3


@pytest.mark.slow
def test_replay_of_a_paper_length_motion(config, problem):
    """The default task at its lower time bound, 10 s: millimetre-scale motion, micrometre
    errors."""
    spline = decode(problem.layout, straight_line(problem, 10.0))
    s = simulate(config, spline, problem=problem).summary()
    assert s["max_position_error_mm"] < 1e-3
    assert abs(s["energy_relative_difference"]) < 1e-4


def test_a_motion_of_few_control_periods_is_warned_about(tmp_path, capsys):
    """A 20 ms move of the precision hexapod made fast is 20 periods at 1000 Hz: the run
    warns, and so does its export at 1000 Hz (not at 10 kHz); the same move over 2 s (2000
    periods) does not."""
    text = shipped_config_text("precision")
    for old, new in (("velocity = 10.0", "velocity = 2000.0"), ("acceleration = 100.0", "acceleration = 1e6"),
                     ("jerk = 2000.0", "jerk = 1e9"), ("time_bounds = [0.05, 8.0]", "time_bounds = [0.005, 8.0]"),
                     ("force = 80.0", "force = 2000.0")):
        assert old in text
        text = text.replace(old, new)
    config = parse_config(text, "fast.toml")
    problem = make_problem(config)
    for duration, warned in ((0.02, True), (2.0, False)):
        path = tmp_path / f"move-{duration:g}.json"
        write_json(path, solution_to_dict(problem, straight_line(problem, duration), config=config))
        assert main(["simulate", str(path), "--quiet", "--out", str(tmp_path / f"sim-{duration:g}")]) == 0
        err = capsys.readouterr().err
        assert ("control periods at 1000 Hz" in err) is warned, err
        # the rate that gives enough periods is named when the time step allows it (2500 Hz
        # is beyond its 2000 Hz)
        assert "periods at 1000 Hz" not in err or "Hz gives 50 periods" not in err, err
        for rate, said in (("1000", warned), ("10000", False)):
            out = tmp_path / f"move-{duration:g}-{rate}.csv"
            assert main(["export", str(path), "--rate", rate, "--out", str(out)]) == 0
            err = capsys.readouterr().err
            assert ("setpoint periods at" in err) is said, err
            if said:
                assert err.startswith("hexaplan: warning: the motion lasts 0.02 s, 20 setpoint "
                                      "periods at 1000 Hz") and "at least 2500 Hz" in err, err
                assert err.count("\n") == 1
    slow = tmp_path / "move-2.json"
    assert main(["simulate", str(slow), "--quiet", "--rate", "5", "--out",
                 str(tmp_path / "sim-slow")]) == 0
    assert ("2 s, 10 control periods at 5 Hz" in (err := capsys.readouterr().err)
            and "read the errors as an upper bound; at least 25 Hz gives 50 periods" in err), err


def test_a_position_error_the_size_of_the_model_s_loop_gap_is_said_to_be_the_model_s():
    """A micrometre move's simulated "max position error 3.0e-05 mm" was the model's loop gap
    (2.7e-05 mm), its legs tracking to 1e-8 mm: a precision stage's reviewer read it as the
    tracking. Within 3 times the gap, simulate says whose error it is."""
    from hexaplan.sim.command import MODEL_FLOOR, model_floor_words

    s = {"max_position_error_mm": 3.0e-5, "max_loop_gap_mm": 2.7e-5, "max_leg_error_mm": 7.6e-9}
    words = model_floor_words(s)
    assert words.startswith("the platform's position error (3e-05 mm) is within 3 times the "
                            "model's loop gap (2.7e-05 mm") and "(7.6e-09 mm)" in words, words
    assert model_floor_words(s | {"max_position_error_mm": 1.01 * MODEL_FLOOR * 2.7e-5}) is None
    assert model_floor_words(s | {"max_loop_gap_mm": 0.0}) is None


def test_a_run_folder_s_simulations_follow_its_extremes(tmp_path):
    """plan --simulate simulates every extreme the run has (a fourth objective's too), and the
    three of the default without a readable summary."""
    from hexaplan.sim.run import RUN_NAMES, _extreme_names

    assert _extreme_names(tmp_path) == RUN_NAMES
    (tmp_path / "summary.json").write_text(json.dumps(
        {"extremes": {"min_time": {}, "min_energy": {}, "min_jerk": {}, "min_force": {}}}))
    assert _extreme_names(tmp_path) == RUN_NAMES + ("min_force",)
    (tmp_path / "summary.json").write_text("{not json")
    assert _extreme_names(tmp_path) == RUN_NAMES


TIPPING_MACHINE = """
[mechanism]
name = "small platform under a high payload"
euler = "xyz"
gravity = [0.0, 0.0, -9.81]
base_joints = [[420.0, 0.0, 0.0], [321.739, 269.971, 0.0], [-177.5, 380.649, 0.0],
               [-394.671, 143.648, 0.0], [-143.648, -394.671, 0.0], [143.648, -394.671, 0.0]]
platform_joints = [[65.778, 23.941, 0.0], [18.117, 67.615, 0.0], [-44.995, 53.623, 0.0],
                   [-65.778, -23.941, 0.0], [-40.15, -57.341, 0.0], [60.622, -35.0, 0.0]]

[mechanism.platform]
mass = 4.0
center_of_mass = [0.0, 0.0, 10.0]
inertia = [0.01, 0.01, 0.018]

[mechanism.payload]
mass = 20.0
center_of_mass = [0.0, 0.0, 60.0]
inertia = [0.1, 0.1, 0.08]

[mechanism.lower_segment]
mass = 1.2
center_of_mass = 150.0
inertia = 0.01

[mechanism.upper_segment]
mass = 0.5
center_of_mass = 120.0
inertia = 0.003

[limits]
stroke = 60.0
velocity = 40.0
acceleration = 300.0
jerk = 5000.0
force = 1500.0

[task]
home = [0.0, 0.0, 350.0, 0.0, 0.0, 0.0]
start = [0.0, 0.0, 350.0, 0.0, 0.0, 0.0]
goal = [0.0, 0.0, 350.0, 0.0, 0.0, 25.0]

[trajectory]
time_bounds = [0.1, 20.0]
"""
"""A trial's machine (a 420 mm base, a 70 mm platform, 20 kg 60 mm above it): its legs hold
the load only with a stiffness of hundreds of N/mm, far above the gains its light modes allow
at 1 kHz."""


def _potential(mech, poses) -> np.ndarray:
    """Gravitational potential (J) of platform, payload and leg segments at ``poses (..., 6)``
    (SI), from the mechanism's masses and the leg geometry alone."""
    from hexaplan.kinematics import leg_vectors
    from hexaplan.rotations import rotation_matrix

    rot = rotation_matrix(poses[..., 3:], mech.euler)
    com = poses[..., :3] + np.einsum("...ij,j->...i", rot, mech.platform_com)
    legs = leg_vectors(mech, poses)
    unit = legs / np.linalg.norm(legs, axis=-1, keepdims=True)
    platform_joints = mech.base + legs                                   # B_i in {S}
    lower = mech.base + mech.lower_com * unit
    upper = platform_joints - mech.upper_com * unit
    g = mech.gravity
    return -(mech.platform_mass * com @ g + mech.lower_mass * (lower @ g).sum(-1)
             + mech.upper_mass * (upper @ g).sum(-1))


def test_the_load_stiffness_is_the_curvature_of_the_potential_in_leg_lengths():
    """``load_stiffness`` (central differences of the static forces, by virtual work) is minus
    the lowest eigenvalue of the Hessian of the potential energy as a function of the leg
    lengths, taken here through the forward kinematics: at rest the leg forces are the
    potential's gradient, so their change with the lengths is its curvature."""
    from hexaplan.kinematics import forward_kinematics, leg_lengths
    from hexaplan.mechanism import build_mechanism
    from hexaplan.sim.controller import load_stiffness

    for text, tipping in ((TIPPING_MACHINE, True), (shipped_config_text("pap"), False)):
        config = parse_config(text, "load.toml")
        mech = build_mechanism(config)
        pose = pose_to_si(config.task.goal)
        l0 = leg_lengths(mech, pose)

        def hessian(h: float) -> np.ndarray:
            hess = np.empty((6, 6))
            for i in range(6):
                for j in range(6):
                    vals = []
                    for si, sj in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
                        length = l0.copy()
                        length[i] += si * h
                        length[j] += sj * h
                        fk = forward_kinematics(mech, length, guess=pose)
                        vals.append(si * sj * _potential(mech, fk.pose))
                    hess[i, j] = sum(vals) / (4 * h * h)
            return hess

        hess = (4.0 * hessian(5e-5) - hessian(1e-4)) / 3.0          # Richardson: O(h^4)
        expected = max(0.0, -np.linalg.eigvalsh(0.5 * (hess + hess.T)).min())
        got = load_stiffness(mech, pose[None])
        assert got == pytest.approx(expected, rel=1e-4, abs=1.0)
        assert (got > 1e5) == tipping              # hundreds of N/mm; the paper's: 17 N/mm


def test_default_gains_hold_a_load_that_would_tip_the_platform(capsys, tmp_path):
    """On the tipping machine at 1 kHz the light modes lower the bandwidth to 3.3 Hz, whose
    stiffness (80 N/mm) is below the 263 N/mm by which the load softens it: with those gains
    as asked the platform tips away from the plan; the default gains raise ``kp`` to four times
    the load stiffness and track it to micrometres, and the command says so."""
    config = parse_config(TIPPING_MACHINE, "tipping.toml")
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, 2.0))
    result = simulate(config, spline, problem=problem)
    s, gains = result.summary(), result.gains
    assert gains.raised_for_load and gains.kp == pytest.approx(4.0 * gains.load_stiffness)
    assert s["gains"]["load_stiffness_N_per_m"] == pytest.approx(gains.load_stiffness)
    assert s["max_position_error_mm"] < 0.01 and not s["saturated"] and not s["diverged"]
    soft = simulate(config, spline, problem=problem, bandwidth=gains.bandwidth)
    assert not soft.gains.holds_load
    t = soft.summary()
    assert t["max_position_error_mm"] > 1.0 or t["saturated"] or t["diverged"]

    (tmp_path / "tipping.toml").write_text(TIPPING_MACHINE)
    write_json(tmp_path / "line.json", solution_to_dict(problem, straight_line(problem, 2.0)))
    args = ["simulate", str(tmp_path / "line.json"), "--config", str(tmp_path / "tipping.toml")]
    assert main(args + ["--out", str(tmp_path / "a")]) == 0
    assert "PD stiffness raised to" in capsys.readouterr().out
    assert main(args + ["--out", str(tmp_path / "b"), "--bandwidth", "3"]) == 0
    assert "the platform may tip over" in capsys.readouterr().err


def test_a_platform_that_leaves_the_plan_is_said_to_have_lost_track(tmp_path, capsys):
    """A loop softer than the load (the tipping machine at the gains its light modes allow)
    drifts away without diverging numerically: ``lost_track`` in ``simulation.json``, a
    warning from the command and one in the report's caption; a tracked motion has none."""
    from hexaplan.report.figures import simulation_caption

    config = parse_config(TIPPING_MACHINE, "tipping.toml")
    problem = make_problem(config)
    (tmp_path / "tipping.toml").write_text(TIPPING_MACHINE)
    write_json(tmp_path / "line.json", solution_to_dict(problem, straight_line(problem, 2.0)))
    args = ["simulate", str(tmp_path / "line.json"), "--config", str(tmp_path / "tipping.toml")]
    assert main(args + ["--out", str(tmp_path / "soft"), "--bandwidth", "3"]) == 0
    err = capsys.readouterr().err
    info = json.loads((tmp_path / "soft" / "simulation.json").read_text())
    assert not info["diverged"] and info["lost_track"] and "left the plan" in err
    assert info["max_angle_error_deg"] > 90.0                    # tipped over, 2 s in
    caption = simulation_caption(type("Sim", (), {"info": info, "name": "soft",
                                                  "folder": "soft"})())
    assert "lost track" in caption
    assert main(args + ["--out", str(tmp_path / "held")]) == 0
    assert "left the plan" not in capsys.readouterr().err
    assert not json.loads((tmp_path / "held" / "simulation.json").read_text())["lost_track"]


def test_a_controller_rate_too_slow_for_the_load_is_warned_about(tmp_path, capsys):
    """The raised ``kp`` stays within half of the sampled loop's limit ``kp T < 2 kd`` (a
    review: at 200 Hz the raise broke it and the platform left the plan, no warning): at 200 Hz
    the tipping machine is held, at 100 Hz the loop cannot be stiff enough, and the command
    says so and that a faster rate holds it."""
    config = parse_config(TIPPING_MACHINE, "tipping.toml")
    problem = make_problem(config)
    spline = decode(problem.layout, straight_line(problem, 2.0))
    for rate, held in ((200.0, True), (100.0, False)):
        with warnings.catch_warnings(record=True) as seen:
            warnings.simplefilter("always")
            result = simulate(config, spline, problem=problem, rate=rate)
        g = result.gains
        # in Python as the command says it (a trial: the library was silent)
        said = [str(w.message) for w in seen if issubclass(w.category, SimulationWarning)]
        assert any("the platform may tip over; a faster rate holds it" in m
                   for m in said) != held, said
        assert g.kp * (1.0 / rate) <= g.kd * (1 + 1e-9)          # half of kp T < 2 kd
        assert g.holds_load == held and result.summary()["lost_track"] != held
    (tmp_path / "tipping.toml").write_text(TIPPING_MACHINE)
    write_json(tmp_path / "line.json", solution_to_dict(problem, straight_line(problem, 2.0)))
    assert main(["simulate", str(tmp_path / "line.json"), "--config", str(tmp_path / "tipping.toml"),
                 "--rate", "100", "--out", str(tmp_path / "slow")]) == 0
    err = capsys.readouterr().err
    assert "at 100 Hz the sampled loop takes at most" in err and "a faster --rate holds it" in err
