"""Bad input gets one line that names what is wrong (a tester's findings): a config key given
as a table, an unknown key's suggestion from its own table, a TOML key given twice, a batch
grid too large, a task id's bad characters, a measured CSV's bad row or absurd value."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from hexaplan.cli import main
from hexaplan.config import default_config_text, parse_config
from hexaplan.errors import UserError


def edited(old: str, new: str) -> str:
    """The default config with the first line matching ``old`` (a regex) replaced by ``new``."""
    text, n = re.subn(old, new, default_config_text(), count=1, flags=re.M)
    assert n == 1, old
    return text


def cli_error(argv: list[str], capsys) -> str:
    """The one line ``hexaplan ARGV`` ends with, after checking it exits 2 without a traceback."""
    capsys.readouterr()
    status = main(argv)
    out, err = capsys.readouterr()
    assert status == 2, (status, out, err)
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    assert err.startswith("hexaplan: error: "), err
    return err.strip()[len("hexaplan: error: "):]


def check_config(text: str, tmp_path: Path, capsys) -> str:
    path = tmp_path / "x.toml"
    path.write_text(text, encoding="utf-8")
    return cli_error(["check", "--config", str(path)], capsys)


# ---------------------------------------------------------------------------------------------
# configs


def test_a_value_given_as_a_table_is_named_as_such(tmp_path, capsys):
    message = check_config(edited(r"^\[limits\]", "[limits.velocity]"), tmp_path, capsys)
    assert message == "x.toml: limits.velocity must be a positive number, got a table"
    assert "did you mean" not in message
    message = check_config(edited(r"^\[task\]", "[task.stages]"), tmp_path, capsys)
    assert message == "x.toml: task.stages must be a list of [[task.stages]] tables, got a table"


PAYLOAD = "\n[mechanism.payload]\nmass = 1.0\ncenter_of_mass = [0.0, 0.0, 0.0]\ninertia = [1.0, 1.0, 1.0]\n"


def test_an_unknown_key_is_matched_within_its_own_table(tmp_path, capsys):
    message = check_config(default_config_text() + PAYLOAD + 'colour = "red"\n', tmp_path, capsys)
    assert message == "x.toml: unknown key mechanism.payload.colour"
    with pytest.raises(UserError, match=r"unknown key mechanism\.payload\.inertai \(did you mean "
                                        r"mechanism\.payload\.inertia\?\)$"):
        parse_config(default_config_text() + PAYLOAD.replace("inertia =", "inertai ="), "x.toml")
    with pytest.raises(UserError, match=r"unknown key mechanism\.platfrom \(did you mean "
                                        r"mechanism\.platform\?\)$"):
        parse_config(edited(r"^\[mechanism\.platform\]", "[mechanism.platfrom]"), "x.toml")


def test_a_key_given_twice_is_named_with_its_line(tmp_path, capsys):
    text = edited(r"^velocity = 15\.0", "velocity = 15.0\nvelocity = 16.0")
    line = [n for n, row in enumerate(text.split("\n"), 1) if row.startswith("velocity = 16")][0]
    assert check_config(text, tmp_path, capsys) == (
        f"x.toml: not valid TOML: line {line}: key limits.velocity is given twice")


@pytest.mark.parametrize("extra, expect", [
    # a value spanning lines: the line of its key, not the line the parser stopped on
    ("base_joints = [\n  [1, 2, 3],\n  [4, 5, 6]]",
     r"line \d+: key mechanism\.base_joints is given twice$"),
    ('"leg_diameter" = 1.0', r"line \d+: key mechanism\.leg_diameter is given twice$"),
    ("name.x = 1.0", r"line \d+: key mechanism\.name\.x: mechanism\.name already has a value, "
                     r"not a table$"),
    ("[limits]", r"line \d+: table \[limits\] is given twice$"),
    ("[mechanism.name]", r"line \d+: table \[mechanism\.name\]: mechanism\.name already has a "
                         r"value, not a table$"),
])
def test_what_tomllib_cannot_overwrite_is_named(extra, expect):
    at = "leg_diameter = 120.0" if not extra.startswith("[") else None
    text = (default_config_text().replace(at, f"{at}\n{extra}", 1) if at
            else default_config_text() + f"\n{extra}\nx = 1\n")
    with pytest.raises(UserError) as info:
        parse_config(text, "x.toml")
    assert re.search(expect, str(info.value)), str(info.value)
    line = int(re.search(r"line (\d+)", str(info.value)).group(1))
    assert text.split("\n")[line - 1].startswith(extra.split("\n")[0][:6])


# ---------------------------------------------------------------------------------------------
# batch grids and task files


def test_a_grid_too_wide_is_refused_for_its_size_not_as_not_finite(tmp_path, capsys):
    out = tmp_path / "out"
    message = cli_error(["batch", "--grid", "--grid-x", "-1e308:1e308:1", "--out", str(out)],
                        capsys)
    assert message == ("--grid-x: MIN must be at most 1e+12 in magnitude (an offset from the "
                       "config's goal, mm or degrees), got '-1e308'")
    assert not out.exists()


@pytest.mark.parametrize("spec, message", [
    ("-1e12:1e12:1", "--grid-x: 2000000000001 values; at most 1000 per axis"),
    ("-1e12:1e12:1e-300", "--grid-x: far too many values (STEP 1e-300 on MAX - MIN = 2e+12); "
                          "at most 1000 per axis"),
    ("0:inf:1", "--grid-x: MAX must be a finite number, got 'inf'"),
])
def test_a_grid_axis_names_its_problem(spec, message):
    from hexaplan.batch.tasks import parse_axis

    with pytest.raises(UserError) as info:
        parse_axis(spec, "--grid-x")
    assert str(info.value) == message


def test_a_task_id_names_its_bad_characters(tmp_path, capsys):
    from hexaplan.batch.tasks import TASK_COLUMNS

    tasks = tmp_path / "t.csv"
    tasks.write_text(",".join(TASK_COLUMNS) + "\n\u00fc sp/x,0,1005.07,0,0,0,0,40,1015,0,1,0,0\n",
                     encoding="utf-8")
    message = cli_error(["batch", str(tasks), "--out", str(tmp_path / "out")], capsys)
    assert message == (f"{tasks}: line 2, column id: id '\u00fc sp/x' is not a safe folder name: "
                       "it holds '\u00fc', a space and '/' (only ASCII letters, digits, '.', '_' "
                       "and '-' are allowed)")
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------------------------
# measured motions: evaluate --poses / --legs

POSES = "t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n"
LEGS = "t_s," + ",".join(f"len{i}_mm" for i in range(1, 7)) + "\n"


def pose_rows(n: int = 12) -> list[str]:
    return [f"{0.5 * k:g},{0.1 * k:g},1005.07,0,0,0,0" for k in range(n)]


def evaluate_error(option: str, text: str, tmp_path: Path, capsys, *extra: str) -> str:
    path = tmp_path / "m.csv"
    path.write_text(text, encoding="utf-8")
    message = cli_error(["evaluate", option, str(path), "--out", str(tmp_path / "o.csv"),
                         *extra], capsys)
    assert not (tmp_path / "o.csv").exists()
    return message.replace(str(path), "m.csv")


def test_a_pose_row_that_is_not_numbers_names_its_row_and_column(tmp_path, capsys):
    rows = pose_rows()
    rows[4] = "0.5,abc,1000,0,0,0,0"
    assert evaluate_error("--poses", POSES + "\n".join(rows) + "\n", tmp_path, capsys) == (
        "m.csv: row 6, column x_mm: not a number: 'abc'")
    # a comment line moves the file's lines off the rows: the line is named too
    assert evaluate_error("--poses", "# logged\n" + POSES + "\n".join(rows) + "\n", tmp_path,
                          capsys) == "m.csv: row 6 (line 7), column x_mm: not a number: 'abc'"
    assert evaluate_error("--poses", POSES + rows[0] + "\n", tmp_path, capsys) == (
        "m.csv: needs a header row and at least two samples; it has a header row and one sample")


def test_an_absurd_value_is_refused_as_in_a_solution_file(tmp_path, capsys):
    rows = pose_rows()
    rows[3] = rows[3].replace(",1005.07,", ",1e308,")
    assert evaluate_error("--poses", POSES + "\n".join(rows) + "\n", tmp_path, capsys) == (
        "m.csv: row 5, column y_mm: must be at most 1e+09 in magnitude, got 1e+308")
    legs = [f"{0.5 * k:g}," + ",".join(["1500"] * 6) for k in range(12)]
    legs[2] = legs[2][:-4] + "1e308"
    assert evaluate_error("--legs", LEGS + "\n".join(legs) + "\n", tmp_path, capsys) == (
        "m.csv: row 4, column len6_mm: must be at most 1e+09 in magnitude, got 1e+308")
    legs[2] = legs[2][:-5] + "abc"
    assert evaluate_error("--legs", LEGS + "\n".join(legs) + "\n", tmp_path, capsys) == (
        "m.csv: row 4, column len6_mm: not a number: 'abc'")


def test_an_absurd_smoothing_is_refused_naming_the_option(tmp_path, capsys):
    message = evaluate_error("--poses", POSES + "\n".join(pose_rows()) + "\n", tmp_path, capsys,
                             "--smooth", "1e308")
    assert message == ("--smooth must be at most 1e+09 (the RMS of the fit's residuals, mm and "
                       "deg), got 1e+308")


@pytest.mark.parametrize("smooth, message", [
    (1e308, "smooth= must be at most 1e+09 (the RMS of the fit's residuals, mm and deg), got "
            "1e+308"),
    (float("inf"), "smooth= must be a finite non-negative number (the RMS of the fit's "
                   "residuals, mm and deg), got inf"),
    (-1.0, "smooth= must be a non-negative number (the RMS of the fit's residuals, mm and "
           "deg), got -1.0"),
    ("1", "smooth= must be a non-negative number (the RMS of the fit's residuals, mm and "
          "deg), got '1'"),
])
def test_fit_pose_refuses_a_smoothing_that_is_not_a_sane_rms(smooth, message):
    import numpy as np

    from hexaplan.measured import fit_pose

    t = np.linspace(0.0, 1.0, 8)
    with pytest.raises(UserError) as info:
        fit_pose(t, np.zeros((8, 6)), smooth, "m.csv")
    assert str(info.value) == message
