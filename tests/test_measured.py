"""Your own trajectories: ``hexaplan evaluate --poses`` and ``--legs``.

Evidence: a pose CSV (full precision, 100 Hz) sampled from a planned motion gives that motion's
numbers to the interpolating quintic spline's accuracy (objectives and utilisations to 1e-4
relative; the jerk, a third derivative, to 1e-3); with the derivative columns given, the
numbers are the model's exactly at the samples; a leg-length CSV (forward kinematics) gives
the same; a noisy pose file with --smooth stays close; malformed files are refused in one line.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

import hexaplan as hp
from hexaplan.cli import main
from hexaplan.optimize.refine import straight_line
from hexaplan.problem import make_problem

POSE = ["t_s", "x_mm", "y_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg"]


@pytest.fixture(scope="module")
def motion(tmp_path_factory):
    folder = tmp_path_factory.mktemp("measured")
    config = hp.load_config()
    problem = make_problem(config)
    x = straight_line(problem, 24.0)
    x[-6:-1] = [3.0, 7.5, 12.0, 16.0, 20.5]                 # uneven knots: a curved timing
    from hexaplan.io import solution_to_dict, write_json

    sol_path = write_json(folder / "sol.json", solution_to_dict(problem, x, config=config))
    sol = hp.load_solution(sol_path)
    tr = sol.trajectory(rate=100.0)
    return folder, sol, tr


def write(path, columns, tr, rows=slice(None), fmt=repr, noise=None):
    data = np.column_stack([tr[c] for c in columns])[rows]
    if noise is not None:
        data = data + noise(data.shape)
    with open(path, "w") as fh:
        fh.write(",".join(columns) + "\n")
        for r in data:
            fh.write(",".join(fmt(float(v)) for v in r) + "\n")
    return path


def summary(capsys) -> dict:
    out = capsys.readouterr().out
    assert re.search(r"(?m)^machine\s+PAP: .*\(the embedded default; --config names another\)$",
                     out), out
    nums = {k: float(re.search(rf"{k}\s+([\d.e+-]+)", out).group(1)) for k in
            ("duration", "max leg jerk")}
    nums["energy"] = float(re.search(r"energy\s+([\d.]+) J absolute", out).group(1))
    util = re.search(r"utilisation\s+(.*?) \(", out).group(1)
    nums["util"] = {k: float(v) for k, v in (p.split() for p in util.split(", "))}
    return nums


def test_a_sampled_pose_trajectory_gives_the_motions_numbers(motion, tmp_path, capsys):
    folder, sol, tr = motion
    cert = sol.certify()
    path = write(tmp_path / "poses.csv", POSE, tr)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    got = summary(capsys)
    t, e, j = cert.evaluation.objectives_out[0]
    assert got["duration"] == pytest.approx(t, rel=1e-9)
    assert got["energy"] == pytest.approx(e, rel=1e-4)
    assert got["max leg jerk"] == pytest.approx(j, rel=1e-3)
    for name, u in cert.evaluation.utilisation_dict().items():
        assert got["util"][name] == pytest.approx(u, abs=2e-3), name


def test_a_1khz_table_hexaplan_wrote_reads_back_with_its_jerk(motion, capsys):
    """``evaluate``'s own 1 kHz table, read back by ``--poses``: its pose columns are written
    exactly (repr), so the interpolating spline's jerk is the motion's. At 12 digits the ends'
    third derivative amplified the rounding of y = 1005 mm: a run's fastest motion (jerk
    0.684 of its limit, certified) read back at 1.701."""
    folder, sol, _ = motion
    table = folder / "sol.csv"
    assert main(["evaluate", str(folder / "sol.json"), "--out", str(table)]) == 0
    capsys.readouterr()
    row = table.read_text().splitlines()[1].split(",")
    assert float(row[2]) == sol.trajectory(rate=1000.0)["y_mm"][0]     # exact, not 12 digits
    assert main(["evaluate", "--poses", str(table), "--out", str(folder / "back.csv")]) == 0
    got = summary(capsys)
    cert = sol.certify()          # the bound over every instant: the 1 kHz peak is a little under
    assert got["max leg jerk"] == pytest.approx(cert.evaluation.objectives_out[0][2], rel=2e-3)
    for name, u in cert.evaluation.utilisation_dict().items():
        assert got["util"][name] == pytest.approx(u, abs=2e-3), name


def test_given_derivatives_are_used_as_they_are(motion, tmp_path, capsys):
    folder, sol, tr = motion
    prof = sol.problem.profile(sol.spline, __import__("hexaplan.trajectory", fromlist=["x"]).uniform_samples(sol.spline, 100.0, 2))
    from hexaplan.units import POSE_SCALE

    cols = list(POSE)
    data = {c: tr[c] for c in POSE}
    for k, suffix in enumerate(("_s", "_s2", "_s3"), start=1):
        for c, name in enumerate(POSE[1:]):
            data[name + suffix] = prof.pose[0, :, k, c] / POSE_SCALE[c]
            cols.append(name + suffix)
    path = write(tmp_path / "derivs.csv", cols, data)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    got = summary(capsys)
    jerk = np.abs(prof.lengths[0, :, 3, :]).max() * 1000.0
    assert got["max leg jerk"] == pytest.approx(jerk, rel=1e-5)
    # --smooth would be ignored on given derivatives: refused, nothing written
    assert main(["evaluate", "--poses", str(path), "--smooth", "0.1",
                 "--out", str(tmp_path / "s.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "gives its own derivative columns" in err
    assert not (tmp_path / "s.csv").exists()
    # derivatives that are not the poses' (zeros, m/s for mm/s) judged a moving motion "within
    # every limit" at velocity 0; they are refused, naming the column and the step
    for name, factor, needle in (("y_mm_s", 0.0, "y_mm_s does not match y_mm"),
                                 ("x_mm_s2", 1e-3, "x_mm_s2 does not match x_mm_s")):
        wrong = dict(data, **{name: data[name] * factor})
        path = write(tmp_path / "wrong.csv", cols, wrong)
        assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "w.csv")]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and needle in err and "check its values and unit" in err, err
        assert not (tmp_path / "w.csv").exists()


def test_a_leg_length_trajectory_by_forward_kinematics(motion, tmp_path, capsys):
    folder, sol, tr = motion
    cert = sol.certify()
    path = write(tmp_path / "legs.csv", ["t_s"] + [f"len{i}_mm" for i in range(1, 7)], tr)
    assert main(["evaluate", "--legs", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    got = summary(capsys)
    t, e, j = cert.evaluation.objectives_out[0]
    assert got["energy"] == pytest.approx(e, rel=1e-4)
    assert got["max leg jerk"] == pytest.approx(j, rel=1e-2)


def test_smoothing_a_noisy_trajectory(motion, tmp_path, capsys):
    folder, sol, tr = motion
    rng = np.random.default_rng(7)
    noise = lambda shape: np.column_stack([np.zeros(shape[0]), rng.normal(0, 1e-3, (shape[0], 6))])
    path = write(tmp_path / "noisy.csv", POSE, tr, noise=noise)
    assert main(["evaluate", "--poses", str(path), "--smooth", "0.001", "--out",
                 str(tmp_path / "o.csv")]) == 0
    got = summary(capsys)
    cert = sol.certify()
    assert got["util"]["velocity"] == pytest.approx(cert.evaluation.utilisation_dict()["velocity"], rel=0.02)


def test_an_infeasible_motion_says_which_limits_where_and_when(motion, tmp_path, capsys):
    """It named only the largest utilisation; each exceeded limit is a line with its peak, the
    leg, the instant, and the stretches over the limit. A motion that does not start or end at
    rest says so (a plan from rest would step in velocity there)."""
    _, _, tr = motion
    fast = {c: tr[c] for c in POSE}
    fast["t_s"] = tr["t_s"] * 0.3                     # the same path in 30 % of the time
    path = write(tmp_path / "fast.csv", POSE, fast)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert "INFEASIBLE: " in out
    lines = re.findall(r"(?m)^  exceeded      (\w+) reaches \S+ \S+, ([\d.]+) of the limit, on leg (\d) at "
                       r"t = ([\d.]+) s; over it in (\d+) stretch(?:es)? from t = ([\d.]+) s, "
                       r"([\d.]+) s in all$", out)
    assert {m[0] for m in lines} >= {"velocity", "acceleration"}, out
    for name, u, leg, at, runs, first, total in lines:
        assert float(u) > 1.0 and 1 <= int(leg) <= 6 and int(runs) >= 1
        assert 0.0 <= float(first) <= float(at) <= 24.0 * 0.3 and 0.0 <= float(total) <= 7.2
    assert "does not start at rest" not in out
    # a constant-speed line: neither starts nor ends at rest
    line = {c: np.linspace(tr[c][0], tr[c][-1], len(tr["t_s"])) for c in POSE}
    path = write(tmp_path / "line.csv", POSE, line)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"(?m)^note: the motion does not start at rest: leg \d moves at [\d.]+ mm/s at "
                     r"its first sample \(\d+% of the velocity limit\)$", out), out
    assert "does not end at rest" in out


def test_the_rounding_step_of_a_file_s_columns():
    from hexaplan.measured import FINEST_STEP, resolution

    rng = np.random.default_rng(3)
    v = 1000.0 * rng.random((500, 2))
    written = lambda fmt: np.vectorize(lambda x: float(fmt % x))(v)
    assert resolution(["a", "b"], written("%.3f")) == ("a", 1e-3)
    # significant digits: the step of the typical (large) value, not the smallest one's
    assert resolution(["a", "b"], written("%.10g")) == ("a", 1e-7)
    assert resolution(["a", "b"], np.column_stack([written("%.2f")[:, 0], written("%.5f")[:, 1]])) \
        == ("a", 1e-2)
    # written finely enough (full precision, or more places than FINEST_STEP): nothing to say
    assert resolution(["a", "b"], v) is None
    assert resolution(["a"], written(f"%.{FINEST_STEP + 2}f")[:, :1]) is None


def test_an_interpolated_file_whose_jerk_is_its_rounding_says_so(motion, tmp_path, capsys):
    """A pose file rounded to micrometres at 400 Hz, a slow motion well inside its limits,
    was judged INFEASIBLE at 20 times the jerk limit with no word on why: an interpolating
    fit makes the rounding an oscillation of the jerk. The note says so and gives the file's
    rounding step; --smooth at that rounding's RMS gives the motion's own numbers back. A
    file written exactly, and a motion really too fast, get no such note."""
    folder, sol, _ = motion
    tr = sol.trajectory(rate=400.0)
    path = write(tmp_path / "rounded.csv", POSE, tr, fmt=lambda v: f"{v:.6f}")
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert "INFEASIBLE: jerk" in out, out
    note = re.search(r"(?m)^note: the leg jerk changes sign between (\d+)% of the file's samples: "
                     r"an oscillation at the sampling rate.*--smooth S.* \(its \w+ is written to "
                     r"steps of 1e-06 (mm|deg): rounding alone is 2\.9e-07 \w+ RMS\)$", out)
    assert note and int(note.group(1)) > 25, out
    assert main(["evaluate", "--poses", str(path), "--smooth", "2.9e-7", "--out",
                 str(tmp_path / "o.csv")]) == 0
    smoothed = summary(capsys)
    for name, u in sol.certify().evaluation.utilisation_dict().items():
        assert smoothed["util"][name] == pytest.approx(u, abs=2e-3), name
    exact = write(tmp_path / "exact.csv", POSE, tr)
    assert main(["evaluate", "--poses", str(exact), "--out", str(tmp_path / "o.csv")]) == 0
    assert "changes sign" not in capsys.readouterr().out
    fast = dict(tr, t_s=tr["t_s"] * 0.15)             # the same path in 15 % of the time
    path = write(tmp_path / "fast.csv", POSE, fast)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr().out
    assert re.search(r"exceeded      (acceleration|jerk) reaches", out), out
    assert "changes sign" not in out, out


def test_a_smoothing_fit_says_its_residuals_and_warns_when_it_fits_the_motion_away(
        motion, tmp_path, capsys):
    _, _, tr = motion
    path = write(tmp_path / "poses.csv", POSE, tr)
    assert main(["evaluate", "--poses", str(path), "--smooth", "1e-6", "--out",
                 str(tmp_path / "o.csv")]) == 0
    out = capsys.readouterr()
    assert re.search(r"\(a quintic smoothing spline for --smooth 1e-06: residuals [\d.e-]+ RMS, "
                     r"at most [\d.e-]+ \(\w+ at t = [\d.]+ s\)\)", out.out), out.out
    assert "warning" not in out.err
    wiggle = dict(tr, x_mm=tr["x_mm"] + 30.0 * np.sin(2.0 * np.pi * tr["t_s"] / 2.0))
    path = write(tmp_path / "wiggle.csv", POSE, wiggle)            # +-30 mm every 2 s
    assert main(["evaluate", "--poses", str(path), "--smooth", "1000", "--out",
                 str(tmp_path / "o.csv")]) == 0
    err = capsys.readouterr().err
    assert re.search(r"warning: the fit strays [\d.]+ (mm|deg) from the samples of \w+, \d+% of its "
                     r"[\d.]+ (mm|deg) range: --smooth removed motion", err), err


@pytest.mark.parametrize("text, needle", [
    ("t_s,x_mm,y_mm\n0,1,2\n1,2,3\n", "missing column z_mm"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n", "at least two samples"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,a,1005,0,0,0,0\n", "row 3, column x_mm: not a number: 'a'"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n0,0,1005,0,0,0,0\n", "times must increase"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,nan,1005,0,0,0,0\n", "not a finite number"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg,x_mm_s\n0,0,1005,0,0,0,0,0\n1,0,1005,0,0,0,0,0\n", "full sets"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,0,1005,0,0,0\n", "row 3 has 6 values"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,0,1005,0,0,0,0\n", "at least 6 samples"),
    ('{"control_points": [[0, 1005, 0, 0, 0, 0]],\n"knots": [],\n"duration": 1}\n', "this is JSON"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg,x_mm\n0,0,1005,0,0,0,0,1\n1,0,1005,0,0,0,0,1\n",
     "column x_mm appears 2 times"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg,x_mm_S\n0,0,1005,0,0,0,0,1\n1,0,1005,0,0,0,0,1\n",
     "column x_mm_S: did you mean x_mm_s?"),
    # a trial's: no header row, semicolons (with decimal commas), a misspelt column
    ("0,0,1005,0,0,0,0\n1,0,1005,0,0,0,0\n2,0,1005,0,0,0,0\n", "the first row is numbers, not a header"),
    ("t_s;x_mm;y_mm;z_mm;alpha_deg;beta_deg;gamma_deg\n0;0;1005,07;0;0;0;0\n1;0;1005;0;0;0;0\n",
     "must be separated by commas"),
    ("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gama_deg\n0,0,1005,0,0,0,0\n1,0,1005,0,0,0,0\n",
     "missing column gamma_deg (is gama_deg it?)"),
    # a trial's: a column in capitals was "missing column y_mm (is z_mm it?)", a column present
    ("t_s,x_mm,Y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,0,1005,0,0,0,0\n",
     "missing column y_mm (is Y_mm it? column names are case-sensitive) (a pose file"),
    ("t_s,X_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,0,1005,0,0,0,0\n",
     "missing column x_mm (is X_mm it? column names are case-sensitive)"),
    ("t_s,x_mm,y_mm,zz_mm,alpha_deg,beta_deg,gamma_deg\n0,0,1005,0,0,0,0\n1,0,1005,0,0,0,0\n",
     "missing column z_mm (is zz_mm it?)"),
])
def test_malformed_pose_files_are_refused_in_one_line(text, needle, tmp_path, capsys):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    assert main(["evaluate", "--poses", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and needle in err, err
    assert not (tmp_path / "bad.evaluated.csv").exists()


def test_poses_in_metres_are_refused_as_another_assembly_mode(motion, tmp_path, capsys):
    """Positions in metres put the platform through the base: judged, it read "INFEASIBLE:
    force 2.8" with no word of the cause."""
    _, _, tr = motion
    metres = dict(tr, **{c: tr[c] / 1000.0 for c in ("x_mm", "y_mm", "z_mm")})
    path = write(tmp_path / "metres.csv", POSE, metres)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "row 2 (t = 0 s): the pose is in another assembly mode" in err
    assert "the positions look like metres" in err and not (tmp_path / "o.csv").exists()


def test_a_file_too_long_to_judge_at_once_is_refused_before_allocating(tmp_path, capsys):
    """12 rows over 20,000 s: the 1 kHz grid between them ran out of memory (a traceback)."""
    path = tmp_path / "long.csv"
    path.write_text(",".join(POSE) + "\n" + "".join(
        f"{float(t)!r},0,1005.07,0,0,0,0\n" for t in np.linspace(0.0, 20000.0, 12)))
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "o.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "judging it takes 20,000,013 samples" in err, err
    assert "at most 2,000,000" in err and not (tmp_path / "o.csv").exists()


def test_a_spreadsheet_s_byte_order_mark_is_read(motion, tmp_path, capsys):
    """Excel's "CSV UTF-8" starts with a BOM: it said "missing column t_s"."""
    _, _, tr = motion
    plain = write(tmp_path / "plain.csv", POSE, tr)
    bom = tmp_path / "bom.csv"
    bom.write_bytes(b"\xef\xbb\xbf" + plain.read_bytes())
    assert main(["evaluate", "--poses", str(bom), "--out", str(tmp_path / "o.csv")]) == 0
    assert summary(capsys)["duration"] == pytest.approx(24.0)


def test_a_leg_file_with_unreachable_lengths_is_refused(tmp_path, capsys):
    path = tmp_path / "legs.csv"
    path.write_text("t_s," + ",".join(f"len{i}_mm" for i in range(1, 7)) + "\n"
                    + "0," + ",".join(["1312.9"] * 6) + "\n" + "1," + ",".join(["10"] * 6) + "\n")
    assert main(["evaluate", "--legs", str(path)]) == 2
    assert "row 3" in capsys.readouterr().err
    # the first row has no previous row: the search starts at home
    path.write_text("t_s," + ",".join(f"len{i}_mm" for i in range(1, 7)) + "\n"
                    + "0," + ",".join(["10"] * 6) + "\n" + "1," + ",".join(["1312.9"] * 6) + "\n")
    assert main(["evaluate", "--legs", str(path)]) == 2
    assert "row 2 (t = 0 s): no pose has these leg lengths near the home pose, where the search " \
           "starts" in capsys.readouterr().err


def test_a_leg_file_with_a_negative_length_is_refused_as_such(tmp_path, capsys):
    path = tmp_path / "legs.csv"
    path.write_text("t_s," + ",".join(f"len{i}_mm" for i in range(1, 7)) + "\n"
                    + "0," + ",".join(["1312.9"] * 6) + "\n" + "1,1312.9,-5" + ",1312.9" * 4 + "\n")
    assert main(["evaluate", "--legs", str(path)]) == 2
    assert capsys.readouterr().err == (f"hexaplan: error: {path}: row 3, column len2_mm: a leg "
                                       "length must be positive, got -5 mm\n")


def test_one_leg_far_out_is_refused_in_one_line_not_a_traceback(tmp_path, capsys):
    """One leg at 500 mm beside five at home: Newton's method meets a singular Jacobian, and
    numpy's LinAlgError escaped as a traceback (and from hexaplan.mm.forward_kinematics, whose
    docstring promises ValueError)."""
    import hexaplan.mm as hm
    from hexaplan.kinematics import forward_kinematics

    config = hp.load_config("precision")
    home = hm.leg_lengths(config, config.task.home)
    far = np.array(home, dtype=float)
    far[0] = 500.0
    path = tmp_path / "legs.csv"
    rows = [home, far, home]
    path.write_text("t_s," + ",".join(f"len{i}_mm" for i in range(1, 7)) + "\n" + "".join(
        f"{0.5 * k:g}," + ",".join(f"{v:.6f}" for v in row) + "\n" for k, row in enumerate(rows)))
    assert main(["evaluate", "--legs", str(path), "--config", "precision"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "row 3" in err and "Traceback" not in err, err
    with pytest.raises(ValueError, match="did not converge"):
        hm.forward_kinematics(config, far)
    with pytest.raises(ValueError, match=r"leg lengths must be positive \(mm\), got -118"):
        hm.forward_kinematics(config, -np.ones(6) * 118.0)      # not "did not converge"
    mech = hp.build_mechanism(config)
    both = forward_kinematics(mech, np.array([home, far]) * 1e-3, mech.home)
    assert list(both.converged) == [True, False]          # one bad row does not sink the other


def test_a_motion_is_judged_whatever_the_configs_own_task(motion, tmp_path, capsys):
    """The file is judged on the machine: a config whose start-goal task check refuses (here a
    longest duration below the time floor) still evaluates it, with the same numbers."""
    from hexaplan.config import shipped_config_text

    folder, sol, tr = motion
    path = write(tmp_path / "poses.csv", POSE, tr)
    assert main(["evaluate", "--poses", str(path), "--out", str(tmp_path / "a.csv")]) == 0
    plain = capsys.readouterr().out
    text = shipped_config_text("pap").replace("time_bounds = [0.1, 60.0]", "time_bounds = [0.1, 6.0]")
    assert "time_bounds = [0.1, 6.0]" in text
    (tmp_path / "short.toml").write_text(text)
    assert main(["check", "--config", str(tmp_path / "short.toml")]) == 2     # its task: refused
    capsys.readouterr()
    assert main(["evaluate", "--poses", str(path), "--config", str(tmp_path / "short.toml"),
                 "--out", str(tmp_path / "b.csv")]) == 0
    judged = capsys.readouterr().out
    keep = ("duration", "energy", "max leg jerk", "utilisation")
    assert [l for l in plain.splitlines() if l.startswith(keep)] == \
           [l for l in judged.splitlines() if l.startswith(keep)]


def test_a_leg_file_at_the_gimbal_lock_of_the_machines_angles_is_judged(tmp_path, capsys):
    """A machine described in ZXZ angles, its platform level (beta = 0): leg lengths fix only
    alpha + gamma there. The forward kinematics iterated on the Euler angles, whose Jacobian is
    singular at that lock, and the file was refused; it now iterates on the rotation, and the
    angles are split as the row before split them. The judged motion has the file's lengths
    and, summed, its angles."""
    import hexaplan.mm as hm
    from hexaplan.config import default_config_text

    text, count = re.subn(r'(?m)^euler = "\w+"', 'euler = "ZXZ"', default_config_text())
    assert count == 1
    config_path = tmp_path / "zxz.toml"
    config_path.write_text(text)
    config = hp.load_config(config_path)
    assert config.mechanism.euler == "ZXZ"
    home = np.asarray(config.task.home, dtype=float)
    t = np.linspace(0.0, 10.0, 21)
    turn = 3.0 * (t / 10.0) ** 3 * (10 - 15 * t / 10.0 + 6 * (t / 10.0) ** 2)   # rest to rest
    rows = [home + [0, 0, 0, 2.0 * a, 0, a / 2.0] for a in turn]      # alpha + gamma = 2.5 a
    lengths = np.array([hm.leg_lengths(config, pose) for pose in rows])
    path = tmp_path / "legs.csv"
    path.write_text("t_s," + ",".join(f"len{i}_mm" for i in range(1, 7)) + "\n" + "".join(
        f"{k:g}," + ",".join(repr(float(v)) for v in row) + "\n" for k, row in zip(t, lengths)))
    out = tmp_path / "judged.csv"
    assert main(["evaluate", "--legs", str(path), "--config", str(config_path),
                 "--out", str(out)]) == 0, capsys.readouterr().err
    judged = np.genfromtxt(out, delimiter=",", names=True)
    assert len(judged) == len(t)
    got = np.column_stack([judged[f"len{i}_mm"] for i in range(1, 7)])
    np.testing.assert_allclose(got, lengths, rtol=0, atol=1e-6)
    np.testing.assert_allclose(judged["alpha_deg"] + judged["gamma_deg"], 2.5 * turn, atol=1e-6)
    np.testing.assert_allclose(judged["beta_deg"], 0.0, atol=1e-6)
    # each angle moves smoothly (split as the row before, not a decomposition's own way)
    assert np.abs(np.diff(judged["alpha_deg"])).max() < 0.5


def test_a_pose_file_refused_on_the_default_machine_says_it_was_the_default(motion, tmp_path,
                                                                          capsys):
    """Without --config a file is judged on the embedded default: a refusal says so (a user's
    own machine's file read "another assembly mode" with no word of which machine)."""
    _, _, tr = motion
    metres = dict(tr, **{c: tr[c] / 1000.0 for c in ("x_mm", "y_mm", "z_mm")})
    path = write(tmp_path / "metres.csv", POSE, metres)
    assert main(["evaluate", "--poses", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "(judged on the embedded default machine, PAP" in err, err
    assert main(["evaluate", "--poses", str(path), "--config", "pap"]) == 2
    assert "embedded default" not in capsys.readouterr().err
