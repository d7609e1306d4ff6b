"""Batch planning on Dask (hexaplan.batch and ``hexaplan batch``).

Tiny budgets (population 12, 2 generations, no refinement, motions of at most 20 s so that the
1 kHz trajectory files stay small) on the paper's machine, with goals near its start. One
local Dask cluster of two worker processes serves the library-level tests (``scheduler=`` its
address, which is also the ``--scheduler`` path of the command); the interruption test starts
the command in a process of its own, with its own local cluster. What must hold:

* every task's front is byte for byte the front of a plain ``plan`` of the same task and seed
  (front.csv digests), on two workers, with a worker killed under it, and after a resume;
* a task whose goal the machine cannot reach is ``refused`` with validate_task's reason, one
  with nothing feasible is ``nothing-feasible``, and the others finish;
* a worker killed (SIGKILL) while it runs a task loses no task;
* ``--resume`` after SIGTERM (exit 130) redoes nothing that was complete;
* a task interrupted halfway continues from the checkpoint in its folder (``--resume``), one
  whose checkpoint is not its own, or a batch that is not resumed, starts afresh;
* bad task files and grid specs are refused in one line naming the row and column (exit 2)
  before any work (no folder is made);
* the grid builds the right tasks and draws the map.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import os
import re
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hexaplan.batch import BatchTask, build_grid, parse_tasks, plan_batch, read_tasks, write_tasks
from hexaplan.batch.map import draw_map, map_cells
from hexaplan.batch.progress import BatchProgress
from hexaplan.batch.run import (BATCH_COLUMNS, BLAS_ENV, read_batch_csv, run_task, task_digest)
from hexaplan.batch.tasks import TASK_COLUMNS, parse_axis, task_config
from hexaplan.cli import main
from hexaplan.config import config_to_toml, load_config
from hexaplan.errors import UserError
from hexaplan.optimize.run import plan
from hexaplan.output import write_run
from hexaplan.rundir import check_complete

START = (0.0, 1005.07, 0.0, 0.0, 0.0, 0.0)
NEAR = (40.0, 1015.0, 0.0, 1.0, 0.0, 0.0)           # reachable; a feasible front at this budget
UNREACHABLE = (0.0, 1500.0, 0.0, 0.0, 0.0, 0.0)     # 340 mm of stroke on leg 5: refused
PAPER_GOAL = (103.26, 1028.47, -6.18, 4.36, -2.58, 3.24)   # nothing feasible within 20 s here


def small_config():
    c = load_config()
    return replace(c, trajectory=replace(c.trajectory, time_bounds=(0.1, 20.0)),
                   task=replace(c.task, goal=NEAR)).with_optimizer(
        population=12, generations=2, refine=False, seed=3)


@pytest.fixture(scope="module")
def config():
    return small_config()


@pytest.fixture(scope="module")
def config_file(tmp_path_factory, config):
    path = tmp_path_factory.mktemp("cfg") / "small.toml"
    path.write_text(config_to_toml(config), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def cluster():
    """A local Dask cluster of two worker processes (one thread each) for the module."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0", env=dict(BLAS_ENV)) as c:
        yield c.scheduler_address


def task(task_id, goal, seed=None):
    return BatchTask(task_id, START, tuple(goal), seed)


def front_digest(folder: Path) -> str:
    return hashlib.sha256((Path(folder) / "front.csv").read_bytes()).hexdigest()


def plain_plan_digest(config, t: BatchTask, folder: Path) -> str:
    """front.csv digest of a plain plan (the library call ``hexaplan plan`` makes) of a task."""
    result = plan(task_config(config, t), None, workers=1)
    write_run(result, folder)
    return front_digest(folder)


def batch_rows(folder: Path) -> list[dict]:
    with (Path(folder) / "batch.csv").open(newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))


HEADER = ",".join(TASK_COLUMNS)
ROW_A = "a,0,1005.07,0,0,0,0,40,1015,0,1,0,0"


# ---------------------------------------------------------------------------------------------
# task files and grids (no Dask)


def test_a_task_file_round_trips(tmp_path):
    tasks = [task("a", NEAR, 3), task("b-2.x_y", PAPER_GOAL), task("C", UNREACHABLE, 2**63 - 1)]
    path = write_tasks(tasks, tmp_path / "t.csv")
    back = read_tasks(path)
    assert [(t.id, t.start, t.goal, t.seed) for t in back] == \
        [(t.id, t.start, t.goal, t.seed) for t in tasks]
    assert [t.line for t in back] == [2, 3, 4]
    # blank lines are passed over, a BOM and spaces around cells are accepted, seed optional
    text = "\ufeff" + HEADER + "\n\n" + " a , 0,1005.07,0,0,0,0,40,1015,0,1,0,0\n"
    (one,) = parse_tasks(text, "x.csv")
    assert one.id == "a" and one.seed is None and one.line == 3 and one.goal == NEAR


BAD_FILES = {
    "empty": ("", r"^t\.csv: the task file is empty"),
    "blank lines only": ("\n\n  \n", r"^t\.csv: the task file is empty"),
    "header only": (HEADER + "\n", r"^t\.csv: no tasks"),
    "no header": (ROW_A + "\n", r"^t\.csv: line 1: no header row"),
    "missing column": (HEADER.replace(",goal_z_mm", "") + "\na,0,1005.07,0,0,0,0,40,1015,1,0,0\n",
                       r"^t\.csv: line 1: missing column goal_z_mm$"),
    "missing columns": (HEADER.replace(",goal_z_mm", "").replace(",start_x_mm", "") + "\n",
                        r"^t\.csv: line 1: missing columns start_x_mm, goal_z_mm$"),
    "misspelled column": (HEADER.replace("goal_gamma_deg", "goal_gama_deg") + "\n" + ROW_A + "\n",
                          r"^t\.csv: line 1: missing column goal_gamma_deg \(is 'goal_gama_deg' a "
                          r"misspelling of it\?\)$"),
    "unknown column": (HEADER + ",speed\n" + ROW_A + ",1\n", r"line 1: unknown column 'speed'"),
    "column twice": (HEADER + ",id\n", r"line 1: column 'id' appears twice"),
    "short row": (HEADER + "\n" + ROW_A + "\nb,1,2\n", r"^t\.csv: line 3: 3 fields, the header has 13$"),
    "not a number": (HEADER + "\n" + ROW_A + "\nb,0,1005.07,0,0,0,0,40,abc,0,1,0,0\n",
                     r"^t\.csv: line 3 \(id b\), column goal_y_mm: not a number: 'abc'$"),
    "empty cell": (HEADER + "\n" + ROW_A.replace(",40,", ",,") + "\n",
                   r"line 2 \(id a\), column goal_x_mm: not a number: ''"),
    "nan": (HEADER + "\n" + ROW_A.replace(",40,", ",nan,") + "\n",
            r"^t\.csv: line 2 \(id a\), column goal_x_mm: must be a finite number, got 'nan'$"),
    "inf": (HEADER + "\n" + ROW_A.replace("a,0,", "a,-inf,") + "\n",
            r"column start_x_mm: must be a finite number, got '-inf'"),
    "huge": (HEADER + "\n" + ROW_A.replace(",40,", ",1e300,") + "\n",
             r"column goal_x_mm: must be at most 1e\+12 in magnitude"),
    "duplicate id": (HEADER + "\n" + ROW_A + "\n" + ROW_A + "\n",
                     r"^t\.csv: line 3, column id: duplicate id 'a', first on line 2$"),
    "ids differing in case": (HEADER + "\n" + ROW_A + "\n" + ROW_A.replace("a,", "A,", 1) + "\n",
                              r"line 3, column id: duplicate id 'A', first on line 2 \(as 'a'"),
    "id with a slash": (HEADER + "\n" + ROW_A.replace("a,", "../x,", 1) + "\n",
                        r"^t\.csv: line 2, column id: id '\.\./x' is not a safe folder name: it "
                        r"holds '/' \(only ASCII letters, digits, '\.', '_' and '-' are allowed\) "
                        r"and starts with '\.', not a letter or a digit$"),
    "id with a space": (HEADER + "\n" + ROW_A.replace("a,", "a b,", 1) + "\n",
                        r"id 'a b' is not a safe folder name: it holds a space \(only ASCII letters"),
    "empty id": (HEADER + "\n" + ROW_A.replace("a,", ",", 1) + "\n",
                 r"line 2, column id: id '' is not a safe folder name: it is empty"),
    "dot id": (HEADER + "\n" + ROW_A.replace("a,", "..,", 1) + "\n", r"id '\.\.' is not a safe"),
    "long id": (HEADER + "\n" + ROW_A.replace("a,", "a" * 65 + ",", 1) + "\n",
                r"has 65 characters \(at most 64\)"),
    "reserved id": (HEADER + "\n" + ROW_A.replace("a,", "batch.csv,", 1) + "\n",
                    r"id 'batch.csv' is not allowed"),
    "bad seed": (HEADER + ",seed\n" + ROW_A + ",1.5\n",
                 r"line 2 \(id a\), column seed: seed must be an integer in \[0, 2\*\*63 - 1\]"),
    "negative seed": (HEADER + ",seed\n" + ROW_A + ",-1\n", r"column seed: seed must be an integer"),
    "bad csv": (HEADER + "\n" + 'a,"0,1005\n', r"^t\.csv: line \d+: not valid CSV"),
    # a spreadsheet's other separators and an upper-case header: the header is there, and
    # the message says what is wrong with it
    "semicolons": (HEADER.replace(",", ";") + "\n" + ROW_A.replace(",", ";") + "\n",
                   r"no header row: .* \(this one is separated by ';': a task file is "
                   r"comma-separated\)$"),
    "tabs": (HEADER.replace(",", "\t") + "\n", r"separated by '\\t'"),
    "upper case": (HEADER.upper() + "\n" + ROW_A + "\n", r"\(column names are lower case\)$"),
}


def test_comment_lines_of_a_task_file_are_skipped():
    """A "# ..." line (as in the other CSV files hexaplan reads) was a row of 1 field."""
    tasks = parse_tasks("# my goals\n" + HEADER + "\n# the first\n" + ROW_A + "\n", "t.csv")
    assert [t.id for t in tasks] == ["a"] and tasks[0].line == 4


@pytest.mark.parametrize("name", list(BAD_FILES))
def test_bad_task_files_are_refused_in_one_line(name):
    text, pattern = BAD_FILES[name]
    with pytest.raises(UserError, match=pattern) as info:
        parse_tasks(text, "t.csv")
    assert "\n" not in str(info.value)


def test_the_command_refuses_a_bad_task_file_before_any_work(tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text(HEADER + "\n" + ROW_A + "\n" + ROW_A.replace(",40,", ",inf,", 1)
                   .replace("a,", "b,", 1) + "\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["batch", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"hexaplan: error: {bad}: line 3 (id b), column goal_x_mm: must be a finite "
                   "number, got 'inf'")
    assert not out.exists()
    assert main(["batch", str(tmp_path / "none.csv"), "--out", str(out)]) == 2
    assert "no such task file" in capsys.readouterr().err
    assert main(["batch", "--out", str(out)]) == 2
    assert "give a task file (TASKS.csv) or --grid" in capsys.readouterr().err
    assert main(["batch", str(bad), "--grid", "--out", str(out)]) == 2
    assert "not both" in capsys.readouterr().err
    assert not out.exists()


def test_grid_axes():
    assert parse_axis("-50:50:25", "--grid-x") == (-50.0, -25.0, 0.0, 25.0, 50.0)
    assert parse_axis("0:1:0.1", "--grid-x")[-1] == 1.0
    assert len(parse_axis("0:1:0.1", "--grid-x")) == 11
    assert parse_axis("0:0.95:0.5", "--grid-x") == (0.0, 0.5)
    assert parse_axis("3:3:1", "--grid-x") == (3.0,)
    # an axis that stops short of MAX says so; one that reaches it (to rounding) does not
    notes = []
    assert parse_axis("-10:10:3", "--grid-x", notes.append)[-1] == 8.0
    assert notes == ["--grid-x -10:10:3: the last value is 8, not MAX (10): MAX - MIN is not a "
                     "multiple of STEP"]
    for spec in ("0:1:0.1", "-50:50:25", "3:3:1", "0:0.3:0.1", "-0.7:0.7:0.1"):
        parse_axis(spec, "--grid-x", notes.append)
    assert len(notes) == 1, notes


@pytest.mark.parametrize("spec, pattern", [
    ("1:2", r"--grid-x: must be MIN:MAX:STEP"),
    ("a:2:1", r"--grid-x: MIN is not a number: 'a'"),
    ("0:nan:1", r"--grid-x: MAX must be a finite number"),
    ("2:1:1", r"--grid-x: MAX \(1\) is below MIN \(2\)"),
    ("0:1:0", r"--grid-x: STEP must be positive, got 0"),
    ("0:1:-1", r"--grid-x: STEP must be positive"),
    ("0:1e6:1", r"--grid-x: 1000001 values; at most 1000 per axis"),
])
def test_bad_grid_specs_are_refused(spec, pattern):
    with pytest.raises(UserError, match=pattern):
        parse_axis(spec, "--grid-x")


def test_the_command_refuses_a_bad_grid_before_any_work(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["batch", "--grid", "--grid-y", "5:1:1", "--out", str(out)]) == 2
    assert capsys.readouterr().err.strip() == "hexaplan: error: --grid-y: MAX (1) is below MIN (5)"
    assert main(["batch", "--grid-x", "0:1:1", "--out", str(out)]) == 2
    assert "--grid-x needs --grid" in capsys.readouterr().err
    assert main(["batch", "--grid", "--grid-x", "0:999:1", "--grid-y", "0:999:1",
                 "--out", str(out)]) == 2
    assert "1000000 tasks; at most 100000" in capsys.readouterr().err
    assert not out.exists()


def test_the_grid_builds_goals_relative_to_the_config_goal(config):
    grid, tasks = build_grid(config, {"x": "-40:40:40", "gamma": "0:2:2"})
    assert grid.varying == (0, 5) and grid.shape == (3, 1, 1, 1, 1, 2)
    assert [t.id for t in tasks] == ["g0001", "g0002", "g0003", "g0004", "g0005", "g0006"]
    assert all(t.start == config.task.start and t.seed is None for t in tasks)
    gx, gy, gz, ga, gb, gg = config.task.goal
    assert [t.goal for t in tasks] == [(gx + dx, gy, gz, ga, gb, gg + dg)
                                       for dx in (-40, 0, 40) for dg in (0, 2)]
    grid1, (only,) = build_grid(config, {})
    assert only.goal == tuple(config.task.goal) and grid1.varying == ()
    with pytest.raises(UserError, match="unknown coordinate 'w'"):
        build_grid(config, {"w": "0:1:1"})


def test_the_map_shows_time_binding_and_status(config, tmp_path):
    grid, tasks = build_grid(config, {"x": "-10:10:10", "y": "0:10:10", "z": "0:5:5"})
    rows = {}
    for k, t in enumerate(tasks):
        status = ["ok", "refused", "nothing-feasible", "ok"][k % 4]
        rows[t.id] = {"id": t.id, "status": status, "time_s": 10.0 + k if status == "ok" else None,
                      "binding": "velocity" if k % 3 == 0 else ""}
    del rows["g0009"]
    cells = map_cells(grid, rows)
    assert cells["axes"] == (0, 1) and cells["fixed"] == {2: 0.0} and cells["hidden"] == 6
    # shown: z index 0, i.e. tasks 1, 3, 5, ... (z is the fastest of the three)
    assert cells["category"][0, 0] == "velocity" and cells["time"][0, 0] == 10.0
    assert cells["category"][0, 1] == "nothing-feasible" and np.isnan(cells["time"][0, 1])
    assert cells["category"][2, 0] == "not run"                        # g0009 has no row
    for name, spec in (("two", {"x": "-10:10:10", "y": "0:10:10"}), ("one", {"x": "-10:10:5"}),
                       ("none", {}), ("three", {"x": "-10:10:10", "y": "0:10:10", "z": "0:5:5"})):
        g, ts = build_grid(config, spec)
        path = draw_map(g, [rows[t.id] for t in ts if t.id in rows], tmp_path / f"{name}.png",
                        title="test")
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_refused_cell_of_the_map_names_its_cause(config, tmp_path):
    """The map said only "refused"; its cell now names the cause, read from the refusal that
    validate_task gives each task (the config's file name does not count)."""
    from dataclasses import replace

    from hexaplan.batch.map import refusal_cause
    from hexaplan.mechanism import build_mechanism
    from hexaplan.task import validate_task

    paper = load_config()
    cases = {"stroke": replace(paper, task=replace(paper.task, goal=(0, 1400, 0, 0, 0, 0))),
             "time bound": replace(paper, trajectory=replace(paper.trajectory,
                                                             time_bounds=(1.0, 5.0))),
             "platform joint": replace(paper, limits=paper.limits.replaced(
                 platform_joint_angle=5.0)),
             "static force": replace(paper, limits=paper.limits.replaced(force=1500.0)),
             "clearance": replace(paper, limits=paper.limits.replaced(leg_clearance=300.0))}
    for cause, cfg in cases.items():
        with pytest.raises(UserError) as info:
            validate_task(cfg, build_mechanism(cfg))
        assert refusal_cause(str(info.value)) == cause, str(info.value)
        assert refusal_cause("stroke_rig.toml: " + str(info.value).split(": ", 1)[1]) == cause
    assert refusal_cause("something else") == "refused" and refusal_cause("") == "refused"
    assert refusal_cause("x.toml: task.goal equals task.start: there is no motion to plan "
                         "(a wait at a pose is a stage's dwell)") == "no motion"
    grid, tasks = build_grid(config, {"x": "-10:10:10"})
    rows = {t.id: {"id": t.id, "status": "ok", "time_s": 10.0, "binding": "velocity"}
            for t in tasks}
    rows[tasks[0].id] = {"id": tasks[0].id, "status": "refused", "time_s": None, "binding": "",
                         "reason": "x.toml: task.goal needs 300 mm of stroke on leg 5; the limit "
                                   "is 250"}
    cells = map_cells(grid, rows)
    assert cells["category"][0] == "refused" and cells["cause"].tolist() == ["stroke", "", ""]
    assert draw_map(grid, rows, tmp_path / "m.png").read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("address", ["nonsense", "tcp://host", "tcp://host:0", "host:99999",
                                     "inproc://x"])
def test_a_scheduler_that_is_not_an_address_is_refused_at_once(tmp_path, capsys, address):
    """Dask tried 'nonsense' for 20 s, then printed a traceback while closing and waited 40 s
    more; the folder was made with a header-only batch.csv. Now: one line, nothing made."""
    good = tmp_path / "tasks.csv"
    good.write_text(HEADER + "\n" + ROW_A + "\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["batch", str(good), "--out", str(out), "--scheduler", address]) == 2
    err = capsys.readouterr().err
    assert err.splitlines() == [f"hexaplan: error: --scheduler {address}: not a Dask scheduler "
                                "address; give PROTOCOL://HOST:PORT, such as tcp://10.0.0.5:8786"]
    assert not out.exists()                  # refused before any folder, any connection


def test_an_address_that_is_not_a_dask_scheduler_is_refused_in_bounded_time(
        tmp_path, capsys, monkeypatch):
    """A port that accepts connections but speaks another protocol (a web server's) held the
    batch for minutes (Dask's timeout does not end that handshake), then a traceback; the
    folder had a header-only batch.csv. Now: one line after the deadline, nothing made."""
    import socket
    import threading

    import hexaplan.batch.run as batch_run

    monkeypatch.setattr(batch_run, "CONNECT_S", 0.4)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    held = []
    threading.Thread(target=lambda: held.append(server.accept()), daemon=True).start()
    port = server.getsockname()[1]
    good = tmp_path / "tasks.csv"
    good.write_text(HEADER + "\n" + ROW_A + "\n", encoding="utf-8")
    out = tmp_path / "out"
    try:
        assert main(["batch", str(good), "--out", str(out), "--scheduler",
                     f"tcp://127.0.0.1:{port}"]) == 2
    finally:
        server.close()
    err = capsys.readouterr().err.splitlines()
    assert err == [f"hexaplan: error: --scheduler tcp://127.0.0.1:{port}: no Dask scheduler "
                   "answered there within 0.5 s (something accepts connections at that address, "
                   "but does not speak Dask's protocol)"]
    assert not out.exists()


def test_a_config_with_stages_is_refused(config, tmp_path):
    try:
        from hexaplan.config import Stage
    except ImportError:                      # pragma: no cover - sequences not in this tree
        pytest.skip("no task stages in this version")
    staged = replace(config, task=replace(config.task, stages=(Stage(pose=NEAR),)))
    with pytest.raises(UserError, match=r"task\.stages: a batch task is one rest-to-rest move"):
        plan_batch(staged, [task("a", NEAR)], tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_task_rows_of_a_refused_and_an_empty_task(config, tmp_path):
    """run_task on its own: refused (no folder) and nothing-feasible (an empty run folder)."""
    row = run_task(task_config(config, task("far", UNREACHABLE)), "far", str(tmp_path))
    assert row["status"] == "refused" and "stroke on leg 5" in row["reason"]
    # the reason names the row's task, not only the config whose goal the row replaced
    assert f"{config.source} [task far]: task.goal needs" in row["reason"]
    line = replace(task("far", UNREACHABLE), line=7)
    assert task_config(config, line).source == f"{config.source} [task far, line 7]"
    # read from a file: the line is named as the task file's, not the config's
    read = parse_tasks(",".join(TASK_COLUMNS) + "\nfar," + ",".join(["0"] * 6) + ","
                       + ",".join(map(str, UNREACHABLE)) + "\n", "work/mine.csv")[0]
    assert task_config(config, read).source == f"{config.source} [task far, mine.csv line 2]"
    assert not (tmp_path / "far").exists()
    row = run_task(task_config(config, task("nf", PAPER_GOAL)), "nf", str(tmp_path))
    assert row["status"] == "nothing-feasible" and row["front_size"] == 0
    assert row["reason"].startswith("no feasible motion found: the least-violating candidates "
                                    "exceed ")
    check_complete(tmp_path / "nf")


def test_the_printed_table_marks_a_reason_it_cuts(config, tmp_path, capsys):
    """The table cut a long refusal at 70 characters without a mark: "... the limit is [2260,
    3300] m" read as metres. A cut reason ends with "..."; batch.csv keeps the whole."""
    from types import SimpleNamespace

    from hexaplan.batch.command import _table

    row = run_task(task_config(config, task("far", UNREACHABLE)), "far", str(tmp_path))
    row["reason"] += " mm, and its leg length would leave the range [2260, 3300] mm"
    _table(SimpleNamespace(rows=[row]))
    line = capsys.readouterr().out.splitlines()[-1]
    assert line.startswith("far") and line.endswith("...")
    shown = line.split("  ")[-1].strip()
    assert len(shown) == 70 and row["reason"].split(": ", 1)[1].startswith(shown[:-3])


def test_a_signal_between_saving_rows_and_naming_them_still_names_them(config, tmp_path,
                                                                        monkeypatch):
    """batch.csv was saved, then the signal came before the progress named its new rows (the
    slow suite saw it under load): the interruption names every saved row, once."""
    import contextlib

    import hexaplan.batch.run as batch_run
    from hexaplan.batch.run import BatchInterrupted

    tasks = [task("t0", NEAR), task("t1", (20.0, 1020.0, 5.0, 0.0, 1.0, 0.0)), task("t2", NEAR, 3)]

    class Client:
        def nthreads(self):
            return {"w": 1}

    @contextlib.contextmanager
    def client(scheduler, workers, log=None):
        yield Client()

    def run_all(client, todo, configs, out, finish):
        rows = [{"id": t.id, "status": "refused", "reason": "stand-in", "time_s": None,
                 "energy_J": None, "max_jerk_mm_s3": None, "front_size": None, "binding": "",
                 "wall_s": 0.0, "worker": {}} for t in todo[:2]]
        finish(rows)                        # saved; the first naming is interrupted
    monkeypatch.setattr(batch_run, "_client", client)
    monkeypatch.setattr(batch_run, "_run_all", run_all)
    named, raised = [], []

    def progress(rec):
        if rec.get("event") != "task":
            return
        if not raised:
            raised.append(rec["row"]["id"])
            raise KeyboardInterrupt           # as SIGTERM just after batch.csv was saved
        named.append((rec["done"], rec["row"]["id"]))
    with pytest.raises(BatchInterrupted):
        plan_batch(config, tasks, tmp_path / "out", progress=progress)
    assert named == [(1, "t0"), (2, "t1")]
    assert sorted(read_batch_csv(tmp_path / "out" / "batch.csv")) == ["t0", "t1"]


def test_a_task_refused_now_leaves_no_run_of_its_earlier_goal(config, tmp_path):
    """A resumed batch whose task file moved a goal out of reach said "refused" but kept the
    earlier goal's complete run folder, and select chose a motion from it. The refusal now
    removes that run (files of other names stay)."""
    row = run_task(task_config(config, task("t", NEAR)), "t", str(tmp_path))
    assert row["status"] == "ok"
    check_complete(tmp_path / "t")
    row = run_task(task_config(config, task("t", UNREACHABLE)), "t", str(tmp_path))
    assert row["status"] == "refused"
    assert not (tmp_path / "t").exists()
    with pytest.raises(UserError):
        check_complete(tmp_path / "t")
    # a file of the user's own in the folder stays, and so does the folder
    run_task(task_config(config, task("u", NEAR)), "u", str(tmp_path))
    (tmp_path / "u" / "notes.txt").write_text("mine")
    run_task(task_config(config, task("u", UNREACHABLE)), "u", str(tmp_path))
    assert sorted(p.name for p in (tmp_path / "u").iterdir()) == ["notes.txt"]


def test_a_resumed_batch_names_the_tasks_changed_new_and_gone(config, tmp_path):
    """A resumed batch planned an edited task again, and dropped a deleted one from batch.csv,
    without a word; now it says which (a task with no row, new or unfinished, is not named)."""
    from hexaplan.batch.run import _kept_rows, _empty_row, batch_csv_text

    before = [task(f"t{k}", UNREACHABLE, k) for k in range(8)]
    digests = {t.id: task_digest(task_config(config, t)) for t in before}
    (tmp_path / "batch.csv").write_text(batch_csv_text(
        [_empty_row(t.id, "refused", "out of reach") | {"task_digest": digests[t.id]}
         for t in before]))
    now = [before[0], task("t1", UNREACHABLE, 99), task("new", NEAR)] + before[3:]  # t2 deleted
    configs = {t.id: task_config(config, t) for t in now}
    notes: list[str] = []
    kept = _kept_rows(tmp_path, now, configs, {i: task_digest(c) for i, c in configs.items()},
                      notes.append)
    assert notes == [
        "task t1 changed since the earlier batch (goal, start, seed, config or optimiser "
        "options): planned again",
        "task t2 of the earlier batch.csv not among the tasks now: left out of batch.csv; its "
        "folder is left as it was"]
    assert sorted(kept) == ["t0", "t3", "t4", "t5", "t6", "t7"]      # refusals of the same row
    # each with the reason it has now, naming the task as the task file gives it now (a
    # resumed batch kept an earlier file's name and line)
    from hexaplan.batch.run import _refusal

    assert kept["t0"]["reason"] == _refusal(configs["t0"]) != "out of reach"
    # a row refused before that is not refused now is planned again, not kept
    (tmp_path / "batch.csv").write_text(batch_csv_text(
        [_empty_row("t0", "refused", "out of reach")
         | {"task_digest": task_digest(task_config(config, task("t0", NEAR)))}]))
    near = [task("t0", NEAR)]
    configs_near = {"t0": task_config(config, near[0])}
    assert _kept_rows(tmp_path, near, configs_near, {"t0": task_digest(configs_near["t0"])},
                      notes.append) == {}
    (tmp_path / "batch.csv").write_text(batch_csv_text(
        [_empty_row(t.id, "refused", "out of reach") | {"task_digest": digests[t.id]}
         for t in before]))
    # many at once are counted, the first few named; an unchanged file says nothing
    notes.clear()
    many = [task(f"t{k}", NEAR, 50 + k) for k in range(8)]
    configs = {t.id: task_config(config, t) for t in many}
    _kept_rows(tmp_path, many, configs, {i: task_digest(c) for i, c in configs.items()},
               notes.append)
    assert notes == ["8 tasks (t0, t1, t2, t3, t4 and 3 more) changed since the earlier batch "
                     "(goal, start, seed, config or optimiser options): planned again"]
    notes.clear()
    _kept_rows(tmp_path, before, {t.id: task_config(config, t) for t in before}, digests,
               notes.append)
    assert notes == []


# ---------------------------------------------------------------------------------------------
# on Dask


@pytest.mark.slow
def test_batch_on_two_workers_matches_plain_plans(cluster, config, tmp_path):
    tasks = [task("a", NEAR, 3), task("far", UNREACHABLE), task("b", (20.0, 1020.0, 5.0, 0.0, 1.0, 0.0), 7),
             task("nf", PAPER_GOAL), task("c", (-30.0, 1010.0, 0.0, 0.0, 0.0, 2.0))]
    out = tmp_path / "batch"
    seen = []
    result = plan_batch(config, tasks, out, scheduler=cluster, progress=seen.append)
    assert [r["id"] for r in result.rows] == ["a", "far", "b", "nf", "c"]
    status = {r["id"]: r["status"] for r in result.rows}
    assert status == {"a": "ok", "far": "refused", "b": "ok", "nf": "nothing-feasible", "c": "ok"}
    assert set(result.ran) == {t.id for t in tasks} and result.skipped == ()
    assert seen[0]["event"] == "start" and seen[0]["workers"] == 2
    assert [s["done"] for s in seen[1:]] == [1, 2, 3, 4, 5]
    # batch.csv: the columns, the task file's order, the reasons, the extremes of each front
    rows = batch_rows(out)
    assert list(rows[0]) == list(BATCH_COLUMNS)
    assert [r["id"] for r in rows] == ["a", "far", "b", "nf", "c"]
    far = rows[1]
    assert far["status"] == "refused" and "task.goal needs 340.1 mm of stroke on leg 5" in far["reason"]
    assert not (out / "far").exists()
    assert rows[3]["front_size"] == "0" and rows[3]["reason"].startswith("no feasible motion")
    for r in rows:
        assert r["task_digest"] == task_digest(task_config(config, tasks[[t.id for t in tasks].index(r["id"])]))
        if r["status"] == "ok":
            front = np.loadtxt(out / r["id"] / "front.csv", delimiter=",", skiprows=1, ndmin=2)
            assert float(r["time_s"]) == pytest.approx(front[:, 0].min(), rel=1e-9)
            assert float(r["energy_J"]) == pytest.approx(front[:, 1].min(), rel=1e-9)
            assert float(r["max_jerk_mm_s3"]) == pytest.approx(front[:, 2].min(), rel=1e-9)
            assert int(r["front_size"]) == len(front)
            assert float(r["wall_s"]) > 0 and r["reason"] == ""
            check_complete(out / r["id"])
    # the same fronts as plain plans of the same tasks and seeds
    for t in tasks:
        if status[t.id] in ("ok", "nothing-feasible"):
            assert front_digest(out / t.id) == plain_plan_digest(config, t, tmp_path / "plain" / t.id), t.id
    # resuming a finished batch starts no cluster (the scheduler given is not there) and
    # rewrites nothing
    before = read_batch_csv(out / "batch.csv")
    text = (out / "batch.csv").read_bytes()
    stamp = {p: p.stat().st_mtime_ns for p in out.rglob("*") if p.is_file() and p.name != "batch.csv"}
    again = plan_batch(config, tasks, out, scheduler="tcp://127.0.0.1:1", resume=True)
    assert again.ran == () and set(again.skipped) == {t.id for t in tasks}
    assert again.rows == tuple(before.values())
    assert {p: p.stat().st_mtime_ns for p in out.rglob("*")
            if p.is_file() and p.name != "batch.csv"} == stamp
    assert (out / "batch.csv").read_bytes() == text


def _interrupted_plan(config, folder: Path, generation: int) -> None:
    """Plan ``config`` into ``folder`` until a signal after ``generation`` (the progress hook
    raises KeyboardInterrupt there, as Ctrl-C would): the checkpoint holds that generation."""
    from hexaplan.optimize.run import Interrupted

    def stop(record):
        if record.get("generation") == generation and "stage" not in record:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted):
        plan(config, folder, progress=stop, workers=1)


@pytest.mark.slow
def test_a_resumed_batch_continues_a_task_from_its_checkpoint(cluster, config, tmp_path):
    """A task interrupted halfway continues from the checkpoint in its folder (the front of an
    uninterrupted plan); one whose checkpoint belongs to another seed starts afresh; a batch
    that is not resumed starts afresh too."""
    longer = config.with_optimizer(generations=4)
    tasks = [task("a", NEAR, 3), task("b", (20.0, 1020.0, 5.0, 0.0, 1.0, 0.0), 7)]
    out = tmp_path / "batch"
    _interrupted_plan(task_config(longer, tasks[0]), out / "a", 2)
    _interrupted_plan(task_config(longer, task("b", tasks[1].goal, 8)), out / "b", 1)
    (out / "batch.csv").write_text(",".join(BATCH_COLUMNS) + "\n")    # an interrupted batch
    with pytest.raises(UserError, match=r"/a: an interrupted batch \(a checkpoint, no front "
                                        r"yet\): the same hexaplan batch command with --resume"):
        check_complete(out / "a")
    seen = []
    result = plan_batch(longer, tasks, out, scheduler=cluster, resume=True, progress=seen.append)
    assert [r["status"] for r in result.rows] == ["ok", "ok"]
    assert result.row("a")["worker"]["resumed_from"] == 2
    assert result.row("b")["worker"]["resumed_from"] is None       # seed 8's checkpoint
    for t in tasks:
        check_complete(out / t.id)
        assert front_digest(out / t.id) == plain_plan_digest(longer, t, tmp_path / "plain" / t.id)
    # the progress line says so
    stream = io.StringIO()
    sink = BatchProgress(stream=stream)
    for record in seen:
        sink(record)
    assert "a: ok, " in stream.getvalue()
    assert "resumed from its checkpoint at generation 2" in stream.getvalue()
    # not resumed: the earlier checkpoint goes, and the task starts afresh
    _interrupted_plan(task_config(longer, tasks[0]), tmp_path / "fresh" / "a", 2)
    again = plan_batch(longer, tasks[:1], tmp_path / "fresh", scheduler=cluster)
    assert again.row("a")["worker"]["resumed_from"] is None
    assert front_digest(tmp_path / "fresh" / "a") == front_digest(out / "a")


def test_a_script_without_a_main_guard_is_told_to_add_one(tmp_path):
    """Dask starts a local cluster's workers by running the calling script again: without an
    ``if __name__ == "__main__":`` guard each would start a batch of its own (and met the
    batch's lock: 'w2: is in use by hexaplan batch', then 'Nanny failed to start.')."""
    script = tmp_path / "unguarded.py"
    script.write_text(
        "from hexaplan.batch import BatchTask, plan_batch\n"
        "from hexaplan.config import load_config\n"
        "config = load_config().with_optimizer(population=4, generations=0, refine=False)\n"
        f"plan_batch(config, [BatchTask('a', {START!r}, {NEAR!r}, None)], 'out', workers=1)\n")
    proc = subprocess.run([sys.executable, str(script)], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode != 0
    assert ("UserError: the local Dask cluster's workers did not start (Nanny failed to start.); "
            "a script that calls plan_batch() must call it under 'if __name__ == \"__main__\":' "
            "(Dask starts each worker by running unguarded.py again)") in proc.stderr, proc.stderr
    assert "is in use" not in proc.stderr


def _lock_holder(folder: Path) -> tuple[int, str] | None:
    for lock in folder.glob("*/.hexaplan.lock"):
        try:
            record = json.loads(lock.read_text() or "{}")
        except (OSError, ValueError):
            continue
        if record.get("pid") and record["pid"] != os.getpid():
            return int(record["pid"]), lock.parent.name
    return None


@pytest.mark.slow
def test_a_worker_killed_mid_task_loses_no_task(cluster, config, tmp_path):
    """SIGKILL the worker process that runs the first task to start (its pid is in the task
    folder's lock); the scheduler gives the task to another worker; all tasks end ok, and the
    killed task's front is still the plain plan's."""
    tasks = [task("k1", NEAR, 3), task("k2", (20.0, 1020.0, 5.0, 0.0, 1.0, 0.0), 7),
             task("k3", (-30.0, 1010.0, 0.0, 0.0, 0.0, 2.0), 5)]
    out = tmp_path / "batch"
    killed = {}

    def killer():
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline:
            holder = _lock_holder(out) if out.exists() else None
            if holder:
                pid, task_id = holder
                os.kill(pid, signal.SIGKILL)
                killed.update(pid=pid, task=task_id)
                return
            time.sleep(0.02)

    thread = threading.Thread(target=killer, daemon=True)
    thread.start()
    result = plan_batch(config, tasks, out, scheduler=cluster)
    thread.join(timeout=5)
    assert killed, "no task was seen starting"
    assert {r["id"]: r["status"] for r in result.rows} == {"k1": "ok", "k2": "ok", "k3": "ok"}
    row = result.row(killed["task"])
    assert row["worker"]["pid"] != killed["pid"]             # finished by another process
    for t in tasks:
        check_complete(out / t.id)
    t = next(t for t in tasks if t.id == killed["task"])
    assert front_digest(out / t.id) == plain_plan_digest(config, t, tmp_path / "plain")


def _wait_for_rows(path: Path, count: int, proc, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            return
        try:
            if len(read_batch_csv(path)) >= count:
                return
        except UserError:
            pass
        time.sleep(0.05)
    raise AssertionError(f"no {count} finished tasks in {timeout} s")


@pytest.mark.slow
def test_sigterm_then_resume_redoes_nothing_complete(config, config_file, tmp_path, capsys):
    """``hexaplan batch`` in its own process with its own local cluster: SIGTERM after the
    first finished task -> exit 130, batch.csv keeps the finished tasks; ``--resume`` plans
    only the others and leaves every complete folder untouched."""
    goals = [NEAR, (20.0, 1020.0, 5.0, 0.0, 1.0, 0.0), (-30.0, 1010.0, 0.0, 0.0, 0.0, 2.0),
             (10.0, 1012.0, -5.0, 0.0, 0.0, 1.0), (30.0, 1008.0, 0.0, 1.0, 1.0, 0.0),
             (-10.0, 1018.0, 5.0, 1.0, 0.0, 0.0)]
    tasks = [task(f"t{k}", g, k + 1) for k, g in enumerate(goals)] + [task("far", UNREACHABLE)]
    tasks_file = write_tasks(tasks, tmp_path / "tasks.csv")
    out = tmp_path / "batch"
    argv = ["batch", str(tasks_file), "--config", str(config_file), "--out", str(out),
            "--workers", "2"]
    env = os.environ | {"PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen([sys.executable, "-m", "hexaplan.cli", *argv], cwd=tmp_path,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        _wait_for_rows(out / "batch.csv", 2, proc, timeout=120)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, (stdout, stderr)
    assert "hexaplan: interrupted after" in stderr and "--resume" in stderr
    first = read_batch_csv(out / "batch.csv")
    assert 2 <= len(first) < len(tasks), first
    complete = {}
    for t in tasks:
        try:
            check_complete(out / t.id)
        except UserError:
            continue
        complete[t.id] = {p: p.stat().st_mtime_ns for p in (out / t.id).rglob("*") if p.is_file()}
    for task_id, row in first.items():          # every finished row is complete on disk
        assert row["status"] == "refused" or task_id in complete
    # and every complete folder is a row (a worker may finish a task the client has not
    # collected yet when the signal comes), and the message counts them
    assert set(complete) <= set(first), (sorted(complete), sorted(first))
    assert f"interrupted after {len(first)} of {len(tasks)} tasks" in stderr, stderr
    # the progress named each of them, those found complete at the interruption too (a new
    # user saw two task lines, then "interrupted after 3 of 6 tasks")
    named = re.findall(r"(?m)^task (\d+)/\d+ (\S+): ", stderr)
    assert sorted(i for _, i in named) == sorted(first), (named, sorted(first))
    assert [int(k) for k, _ in named] == list(range(1, len(first) + 1)), named
    assert len(complete) < len(goals), "every task was complete before the signal"
    empty = [p.name for p in out.iterdir() if p.is_dir() and not any(p.iterdir())]
    assert not empty, f"the interruption left empty task folders {empty}"

    capsys.readouterr()
    assert main(argv + ["--resume", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert f"{len(set(complete) | set(first))} kept from before" in text
    final = read_batch_csv(out / "batch.csv")
    assert [r for r in final] == [t.id for t in tasks]
    assert all(final[t.id]["status"] == "ok" for t in tasks[:-1]) and final["far"]["status"] == "refused"
    for task_id, stamps in complete.items():
        now = {p: p.stat().st_mtime_ns for p in (out / task_id).rglob("*") if p.is_file()}
        assert now == stamps, f"{task_id} was written again"
    for task_id, row in first.items():          # its row too (the task's own wall time)
        assert final[task_id] == row
    for t in tasks[:-1]:
        check_complete(out / t.id)
    t = tasks[-2]
    assert front_digest(out / t.id) == plain_plan_digest(config, t, tmp_path / "plain")


def test_the_grid_command_plans_and_maps(cluster, config_file, config, tmp_path, capsys):
    out = tmp_path / "grid"
    argv = ["batch", "--grid", "--config", str(config_file), "--out", str(out), "--scheduler",
            cluster, "--grid-x", "-40:0:40", "--grid-y", "0:500:500", "--quiet"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    assert "4 tasks: 2 ok, 2 refused" in text
    grid, tasks = build_grid(config, {"x": "-40:0:40", "y": "0:500:500"})
    assert [(t.id, t.goal) for t in read_tasks(out / "tasks.csv")] == [(t.id, t.goal) for t in tasks]
    rows = read_batch_csv(out / "batch.csv")
    assert {k: r["status"] for k, r in rows.items()} == {
        "g0001": "ok", "g0002": "refused", "g0003": "ok", "g0004": "refused"}
    assert (out / "map.png").read_bytes()[:4] == b"\x89PNG"
    assert map_cells(grid, rows)["category"][0, 1] == "refused"
    # report on the batch folder itself: told where the run folders are
    assert main(["report", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{out}: a batch folder, not a run folder: each task's run folder is {out}/ID" in err
    # the grid's task file edited (g0001's goal out of reach) and resumed: the refused task's
    # earlier run is gone, and the map of the earlier tasks with it (it showed g0001 ok)
    edited = [replace(t, goal=UNREACHABLE) if t.id == "g0001" else t
              for t in read_tasks(out / "tasks.csv")]
    write_tasks(edited, out / "tasks.csv")
    assert main(["batch", str(out / "tasks.csv"), "--config", str(config_file), "--out", str(out),
                 "--scheduler", cluster, "--resume", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert read_batch_csv(out / "batch.csv")["g0001"]["status"] == "refused"
    assert not (out / "g0001").exists() and not (out / "map.png").exists()
    assert f"removed {out}/map.png: it mapped this folder's earlier tasks" in err, err
    # every task refused: said as such (nothing was searched), exit 3 as for nothing feasible
    write_tasks([replace(t, goal=UNREACHABLE) for t in edited], out / "tasks.csv")
    assert main(["batch", str(out / "tasks.csv"), "--config", str(config_file), "--out", str(out),
                 "--scheduler", cluster, "--resume", "--quiet"]) == 3
    err = capsys.readouterr().err
    assert "hexaplan: every task was refused before planning (see the reason column" in err, err


@pytest.mark.slow
def test_a_batch_with_refinement_matches_the_plan_command(config, tmp_path, capsys):
    """With refinement on and the default local cluster: the batch's fronts are those of
    ``hexaplan plan`` (the command, report and all) of the same task and seed."""
    cfg = config.with_optimizer(refine=True, refine_iterations=15, population=16, generations=3)
    cfg_file = tmp_path / "refine.toml"
    cfg_file.write_text(config_to_toml(cfg), encoding="utf-8")
    tasks = [task("r1", NEAR, 4), task("r2", (20.0, 1020.0, 5.0, 0.0, 1.0, 0.0))]
    write_tasks(tasks, tmp_path / "tasks.csv")
    assert main(["batch", str(tmp_path / "tasks.csv"), "--config", str(cfg_file), "--out",
                 str(tmp_path / "b"), "--quiet"]) == 0
    for t in tasks:
        one = tmp_path / f"one-{t.id}.toml"
        one.write_text(config_to_toml(task_config(cfg, t)), encoding="utf-8")
        assert main(["plan", "--config", str(one), "--out", str(tmp_path / "p" / t.id),
                     "--quiet"]) == 0
        assert front_digest(tmp_path / "b" / t.id) == front_digest(tmp_path / "p" / t.id)


def test_a_batch_clears_the_earlier_runs_of_the_tasks_it_plans(config, tmp_path):
    """A batch that was not resumed, interrupted, counted the earlier batch's complete folders
    as its own finished tasks ("interrupted after 3 of 3", two of them half-searched); a
    resumed batch that replanned an edited task left the old goal's run for select to choose
    from. Now each task about to be planned loses its folder's earlier run as the batch
    starts; a resumed batch keeps the checkpoint to continue from, another drops it."""
    from hexaplan.batch.run import _clear_earlier_runs
    from hexaplan.optimize.checkpoint import FILENAME

    t = task("a", NEAR, 3)
    for resume in (False, True):
        out = tmp_path / f"resume-{resume}"
        result = plan(task_config(config, t), out / "a", workers=1)
        write_run(result, out / "a", workers=1)
        (out / "a" / "notes.txt").write_text("mine")
        (out / "batch.csv").write_text(",".join(BATCH_COLUMNS) + "\n")
        check_complete(out / "a")
        assert (out / "a" / FILENAME).is_file()
        _clear_earlier_runs(out, [t, task("new", NEAR)], resume)
        with pytest.raises(UserError, match="an interrupted batch" if resume else "not a hexaplan"):
            check_complete(out / "a")
        assert (out / "a" / FILENAME).is_file() == resume
        assert not (out / "a" / "front.json").exists() and not (out / "a" / "trajectories").exists()
        assert (out / "a" / "notes.txt").read_text() == "mine"        # not ours: kept
        assert not (out / "new").exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_while_the_local_cluster_starts_is_taken_once_it_is_whole(signum, monkeypatch):
    """Ctrl-C (or SIGTERM) in the first second of a batch, as Dask started its workers, left a
    half-made cluster that Python's exit hook failed to close ('AssertionError: Status.init');
    now the signal is held until the cluster is whole, then taken as the interruption, and
    the cluster is closed."""
    import distributed

    from hexaplan.batch.run import _client
    from hexaplan.signals import interruptible

    seen = []

    class FakeCluster:
        def __init__(self, **kw):
            os.kill(os.getpid(), signum)          # arrives in the middle of the start
            time.sleep(0.05)
            seen.append("whole")

        def close(self, timeout=None):
            seen.append("closed")

    class FakeClient:
        def __init__(self, cluster, set_as_default=False):
            seen.append("client")

        def close(self, timeout=None):
            seen.append("client closed")

    monkeypatch.setattr(distributed, "LocalCluster", FakeCluster)
    monkeypatch.setattr(distributed, "Client", FakeClient)
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(KeyboardInterrupt):
        with interruptible(fresh=True):
            with _client(None, 1):
                seen.append("used")
    assert seen == ["whole", "closed"], seen
    assert {s: signal.getsignal(s) for s in before} == before     # the handlers are back


def test_more_local_workers_than_the_machine_holds_are_refused(tmp_path, capsys, monkeypatch):
    """A trial's ``--workers 1000`` on 2 cores ran the machine out of memory: a local cluster
    takes at most 4 workers a core, within the memory; one line, nothing written; the
    library's plan_batch refuses the same."""
    from hexaplan.batch import run as batch_run

    monkeypatch.setattr(batch_run, "_machine", lambda: (2, 64 * 2**30))
    assert batch_run.max_local_workers() == 8
    monkeypatch.setattr(batch_run, "_machine", lambda: (64, 8 * 2**30))
    assert batch_run.max_local_workers() == 20                    # 8 GiB / 400 MB
    monkeypatch.setattr(batch_run, "_machine", lambda: (2, 64 * 2**30))
    tasks = tmp_path / "tasks.csv"
    tasks.write_text("id,start_x_mm,start_y_mm,start_z_mm,start_alpha_deg,start_beta_deg,"
                     "start_gamma_deg,goal_x_mm,goal_y_mm,goal_z_mm,goal_alpha_deg,goal_beta_deg,"
                     "goal_gamma_deg\nt1,0,1005.07,0,0,0,0,103.26,1028.47,-6.18,4.36,-2.58,3.24\n")
    code = main(["batch", str(tasks), "--workers", "9", "--out", str(tmp_path / "b")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "takes at most 8 workers" in err, err
    assert not (tmp_path / "b").exists()
    with pytest.raises(UserError, match="workers= 9: a local cluster"):
        batch_run.plan_batch(None, str(tasks), tmp_path / "c", workers=9)
    assert not (tmp_path / "c").exists()


def test_a_plan_s_run_folder_is_not_taken_as_a_batch_folder(tmp_path, capsys):
    """A trial's ``batch --out`` into a single run's folder mixed the batch into that run."""
    run = tmp_path / "run"
    run.mkdir()
    (run / "summary.json").write_text('{"hexaplan": "plan"}')
    tasks = tmp_path / "tasks.csv"
    tasks.write_text("id,start_x_mm,start_y_mm,start_z_mm,start_alpha_deg,start_beta_deg,"
                     "start_gamma_deg,goal_x_mm,goal_y_mm,goal_z_mm,goal_alpha_deg,goal_beta_deg,"
                     "goal_gamma_deg\nt1,0,1005.07,0,0,0,0,103.26,1028.47,-6.18,4.36,-2.58,3.24\n")
    code = main(["batch", str(tasks), "--out", str(run)])
    err = capsys.readouterr().err
    assert code == 2 and "is the run folder of a plan, not a batch folder" in err, err
    assert sorted(p.name for p in run.iterdir()) == ["summary.json"]
