"""Trust, round two (the issue of that name): what a hostile or careless user can do.

Evidence, each case of the issue as a test:

* checkpoints hold data only: a file in the old pickle format, or one whose payload would run
  a command, is refused and the command does not run;
* one run per folder: a second ``plan`` into a folder in use is refused naming the process,
  the first's folder is intact; a stale lock is taken over with a notice;
* a run folder is complete or says it is not: a folder without its manifest, or with a file
  missing or changed, is refused by select and report naming what is missing; a full disk (a
  small tmpfs, where mounting is allowed) leaves the folder marked incomplete;
* bounded memory and depth: deeply nested JSON and TOML, a 5000-digit integer, 1e308 and
  1e-300 limits, control points of 1e300, a margin of 1e308, a 40,000 s solution and a
  population of ten million are each refused in one line;
* workers die with their parent: after SIGKILL of the parent alone its pool workers are gone
  within a second; two SIGTERMs 30 ms apart still exit 130 with the checkpoint line;
* no silent nonsense: a NaN objective in a front is refused naming the member; a rate that
  gives one setpoint and ``--out ""`` are refused; ``check`` refuses a 60 kN external load;
  a name with ANSI escape sequences is printed escaped.
"""

from __future__ import annotations

import json
import os
import stat
import pickle
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from hexaplan.cli import main
from hexaplan.config import default_config_text
from hexaplan.optimize import checkpoint

SMALL = ["--population", "12", "--generations", "2", "--no-refine", "--quiet", "--no-report"]


@pytest.fixture(scope="module")
def short(tmp_path_factory) -> list[str]:
    """``--config`` of the default with motions of at most 20 s: a tiny search's slowest take
    the default's 60 s, and their 1 kHz tables were most of a run's time here (where only the
    folder's trust is looked at, not the motion)."""
    from tomltext import with_time_bound

    path = tmp_path_factory.mktemp("short") / "short.toml"
    path.write_text(with_time_bound(default_config_text(), 20.0))
    return ["--config", str(path)]


def one_line_error(capsys, code, *needles):
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.startswith("hexaplan: error: ") and err.count("\n") == 1, err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


def config_file(tmp_path, text=None, **replace):
    text = text or default_config_text()
    for old, new in replace.items():
        assert old in text, old
        text = text.replace(old, new)
    path = tmp_path / "c.toml"
    path.write_text(text)
    return str(path)


# ---------------------------------------------------------------------------------------------
# checkpoints: data, not code


class _Boom:
    def __reduce__(self):
        return (os.system, (f"touch {os.environ['BOOM_MARKER']}",))


@pytest.mark.parametrize("fmt", ["old pickle format", "new format, pickle payload"])
def test_a_checkpoint_that_would_run_code_is_refused_and_runs_nothing(tmp_path, capsys,
                                                                       monkeypatch, fmt):
    import hashlib

    marker = tmp_path / "ran"
    monkeypatch.setenv("BOOM_MARKER", str(marker))
    body = pickle.dumps({"state": {"x": _Boom()}, "history": []})
    version = 1 if fmt == "old pickle format" else checkpoint.VERSION
    header = {"magic": checkpoint.MAGIC, "version": version, "generation": 1,
              "identity": {}, "payload_sha256": hashlib.sha256(body).hexdigest()}
    out = tmp_path / "run"
    out.mkdir()
    (out / checkpoint.FILENAME).write_bytes(json.dumps(header).encode() + b"\n" + body)
    code = main(["plan", "--out", str(out), "--resume"] + SMALL)
    err = capsys.readouterr().err
    assert code == 2 and "checkpoint" in err and err.count("\n") == 1, err
    assert not marker.exists(), "the checkpoint's payload ran a command"


# ---------------------------------------------------------------------------------------------
# one run per folder


def test_a_second_plan_into_a_folder_in_use_is_refused(tmp_path, short):
    out = tmp_path / "run"
    env = dict(os.environ, HEXAPLAN_TEST_SIGNAL="SIGSTOP@generation=1")
    argv = [sys.executable, "-m", "hexaplan.cli", "plan", *short, "--out", str(out), "--population",
            "12", "--generations", "3", "--no-refine", "--quiet", "--no-report"]
    first = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 120
        while not (out / ".hexaplan.lock").exists() or first.poll() is None and _state(first.pid) != "T":
            assert time.monotonic() < deadline and first.poll() is None
            time.sleep(0.05)
        second = subprocess.run(argv, capture_output=True, text=True)
        assert second.returncode == 2, second.stderr
        assert "is in use by hexaplan plan" in second.stderr and f"pid {first.pid}" in second.stderr
        assert second.stderr.count("\n") == 1
        # a reader of the folder is told the same, not that the folder is not a run folder
        reader = subprocess.run([sys.executable, "-m", "hexaplan.cli", "select", str(out),
                                 "--by", "knee", "--out", str(tmp_path / "early.json")],
                                capture_output=True, text=True)
        assert reader.returncode == 2 and reader.stderr.count("\n") == 1, reader.stderr
        assert f"is in use by hexaplan plan (pid {first.pid}" in reader.stderr, reader.stderr
        assert not (tmp_path / "early.json").exists()
    finally:
        first.send_signal(signal.SIGCONT)
        out_, err = first.communicate(timeout=300)
    assert first.returncode == 0, err
    assert (out / "manifest.json").is_file() and not (out / ".hexaplan.lock").exists()
    assert main(["select", str(out), "--by", "knee", "--out", str(tmp_path / "k.json")]) == 0


def _state(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2]
    except OSError:
        return "?"


def test_a_stale_lock_is_taken_over_with_a_notice(tmp_path, capsys, short):
    out = tmp_path / "run"
    out.mkdir()
    (out / ".hexaplan.lock").write_text(json.dumps({"pid": 999999, "host": os.uname().nodename,
                                                   "command": "hexaplan plan"}))
    assert main(["plan", *short, "--out", str(out)] + SMALL) == 0
    err = capsys.readouterr().err
    assert "taking over the lock" in err and "999999" in err


@pytest.mark.parametrize("pid", ["abc", 10 ** 20, [1], True, -5])
def test_a_lock_file_with_a_pid_that_names_no_process_is_taken_over(tmp_path, capsys, pid):
    """The lock file is data: a pid that is a string, a list or past any pid is no process
    (it crashed plan with a traceback, every time, so the folder stayed unusable)."""
    from hexaplan.rundir import RunLock

    out = tmp_path / "run"
    out.mkdir()
    (out / ".hexaplan.lock").write_text(json.dumps({"pid": pid, "host": os.uname().nodename,
                                                   "command": "hexaplan plan"}))
    notes = []
    with RunLock(out, what="test", notice=notes.append):
        pass
    assert len(notes) == 1 and "taking over the lock" in notes[0] and "no longer running" in notes[0]


def test_report_holds_the_folder_s_lock_while_it_draws(tmp_path, capsys, short, monkeypatch):
    """A report started before a plan into the same folder wrote the earlier run's figures
    and page into the new, complete run: the report now holds the folder's lock, so either
    waits its turn (is refused, naming the holder)."""
    from hexaplan.rundir import RunLock

    out = tmp_path / "run"
    assert main(["plan", *short, "--out", str(out), "--no-report"] + SMALL) == 0
    capsys.readouterr()
    with RunLock(out, what="hexaplan report"):              # a report drawing
        assert main(["plan", *short, "--out", str(out)] + SMALL) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "is in use by hexaplan report" in err, err
    with RunLock(out, what="hexaplan plan"):                # a plan replacing the run
        assert main(["report", str(out)]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "is in use by hexaplan plan" in err, err
    assert not list(out.glob("figures/*")) and not (out / "report.html").exists()
    # a report that ran gives the lock back (a stand-in draws: the drawing is tested elsewhere)
    import hexaplan.report

    monkeypatch.setattr(hexaplan.report, "build_report",
                        lambda folder, records=None, progress=None: [])
    assert main(["report", str(out), "--quiet"]) == 0 and not (out / ".hexaplan.lock").exists()


def test_a_lock_that_cannot_be_written_leaves_no_lock_and_names_the_folder(tmp_path,
                                                                          monkeypatch):
    """A full disk failed the lock's record: 'cannot write the output: No space left on
    device', naming nothing, and a 0-byte lock in a folder of its own."""
    import errno

    from hexaplan.errors import UserError
    from hexaplan.rundir import RunLock

    def full(*args):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "pwrite", full)
    out = tmp_path / "new" / "run"
    with pytest.raises(UserError, match=r"^.*/new/run: cannot lock the run folder \(writing "
                                        r"\.hexaplan\.lock\): No space left on device$"):
        with RunLock(out, what="hexaplan plan"):
            pass
    assert not out.exists()
    # out of inodes: the lock file itself cannot be made (the folder was left, empty)
    monkeypatch.undo()
    real_open = os.open

    def no_inodes(path, *args, **kwargs):
        if str(path).endswith(".hexaplan.lock"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real_open(path, *args, **kwargs)
    monkeypatch.setattr(os, "open", no_inodes)
    with pytest.raises(UserError, match=r"/new/run: cannot lock the run folder: No space left"):
        with RunLock(out, what="hexaplan plan"):
            pass
    assert not out.exists()


# ---------------------------------------------------------------------------------------------
# complete or marked incomplete


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory, short):
    out = tmp_path_factory.mktemp("trust") / "run"
    assert main(["plan", *short, "--out", str(out)] + SMALL) == 0
    return out


def copy(src: Path, dst: Path) -> Path:
    import shutil

    shutil.copytree(src, dst)
    return dst


def _one_digit_changed(text: str) -> str:
    line = text.index("\n") + 1                       # the first digit of the first row
    return text[:line] + ("9" if text[line] != "9" else "8") + text[line + 1:]


@pytest.mark.parametrize("damage, needle", [
    (lambda d: (d / "manifest.json").unlink(), "incomplete (no manifest.json"),
    (lambda d: (d / "summary.json").unlink(), "summary.json is missing"),
    (lambda d: (d / "front.json").write_text("[]"), "front.json has changed"),
    # the same length, one digit changed: the size alone did not see it
    (lambda d: (d / "front.csv").write_text(_one_digit_changed((d / "front.csv").read_text())),
     "front.csv has changed"),
])
@pytest.mark.parametrize("command", ["select", "report"])
def test_an_incomplete_folder_is_refused_naming_what_is_missing(run_folder, tmp_path, capsys,
                                                                 damage, needle, command):
    folder = copy(run_folder, tmp_path / "copy")
    damage(folder)
    argv = [command, str(folder)] + (["--by", "knee", "--out", str(tmp_path / "k.json")]
                                     if command == "select" else [])
    one_line_error(capsys, main(argv), needle)
    assert not (tmp_path / "k.json").exists()


def test_a_full_disk_leaves_the_folder_marked_incomplete(tmp_path, capsys):
    if os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root")
    mnt = tmp_path / "small"
    mnt.mkdir()
    proc = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=600k", "tmpfs", str(mnt)],
                          capture_output=True, text=True)
    if proc.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {proc.stderr.strip()}")
    try:
        out = mnt / "run"
        code = main(["plan", "--out", str(out)] + SMALL)
        err = capsys.readouterr().err
        assert code == 2 and "cannot write" in err and err.count("\n") == 1, err
        assert not (out / "manifest.json").exists()
        assert not list(out.rglob("*.tmp")), "a temporary file was left behind"
        code = main(["select", str(out), "--by", "knee", "--out", str(tmp_path / "k.json")])
        one_line_error(capsys, code, "incomplete")
    finally:
        subprocess.run(["umount", str(mnt)], capture_output=True)


def test_a_plan_into_an_earlier_runs_folder_leaves_none_of_its_outputs(tmp_path, capsys, short):
    out = tmp_path / "run"
    stale = {"figures/legs_min_time.png": "old", "simulations/min_time/simulation.json": "{}",
             "report.html": "<html>old</html>", "trajectories/min_time.sim/tracking.png": "old",
             "front.json": "[]", "summary.json": "{}", "selected-knee.json": "{}",
             "selected-knee.sim/tracking.png": "old",
             # what evaluate, export and plot write beside a selection by default
             "selected-knee.csv": "old", "selected-knee.setpoints.csv": "old",
             "selected-knee.setpoints.json": "{}", "selected-knee-figures/pose.png": "old"}
    for name, text in stale.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    (out / "notes.txt").write_text("the user's own file")
    # files of such names without their selection beside them are not hexaplan's: they stay
    (out / "selected-mynotes.csv").write_text("mine")
    (out / "selected-photos-figures").mkdir()
    (out / "selected-photos-figures" / "keep.png").write_text("mine")
    assert main(["plan", *short, "--out", str(out)] + SMALL) == 0, capsys.readouterr().err
    assert (out / "selected-mynotes.csv").read_text() == "mine"
    assert (out / "selected-photos-figures" / "keep.png").read_text() == "mine"
    for name in ("figures", "simulations", "report.html", "trajectories/min_time.sim",
                 "selected-knee.json", "selected-knee.sim", "selected-knee.csv",
                 "selected-knee.setpoints.csv", "selected-knee.setpoints.json",
                 "selected-knee-figures"):
        assert not (out / name).exists(), f"{name} of the earlier run is still there"
    assert (out / "notes.txt").read_text() == "the user's own file"
    assert json.loads((out / "front.json").read_text()), "the new front was not written"
    assert main(["select", str(out), "--by", "knee", "--out", str(tmp_path / "k.json")]) == 0


def test_a_plan_interrupted_in_an_earlier_runs_folder_leaves_it_incomplete(run_folder, tmp_path,
                                                                          capsys, monkeypatch):
    """A new plan into a complete run's folder, interrupted in its search, left the earlier
    run passing for complete beside the new checkpoint: a trial's select and export handed
    out the earlier motion, planned on other limits. The earlier run's outputs go as the plan
    starts; its config.toml stays until the new run writes its own (the resuming command may
    name it), and --resume finishes the new run."""
    folder = copy(run_folder, tmp_path / "run")
    (folder / "selected-knee.json").write_text("{}")        # as select and export write them
    (folder / "selected-knee.setpoints.csv").write_text("t_s\n")
    before = (folder / "config.toml").read_text()
    faster = config_file(tmp_path, before, **{"velocity = 15.0": "velocity = 18.0"})
    monkeypatch.setenv("HEXAPLAN_TEST_SIGNAL", "SIGINT@generation=1")
    assert main(["plan", "--config", faster, "--out", str(folder)] + SMALL) == 130
    monkeypatch.delenv("HEXAPLAN_TEST_SIGNAL")
    assert (folder / "checkpoint.bin").is_file()
    for name in ("manifest.json", "front.json", "front.csv", "summary.json", "trajectories",
                 "selected-knee.json", "selected-knee.setpoints.csv"):
        assert not (folder / name).exists(), f"{name} of the earlier run is still there"
    assert (folder / "config.toml").read_text() == before
    capsys.readouterr()
    one_line_error(capsys, main(["select", str(folder), "--by", "knee", "--out",
                                 str(tmp_path / "k.json")]),
                   "an interrupted plan (a checkpoint, no front yet)")
    assert not (tmp_path / "k.json").exists()
    assert main(["plan", "--config", faster, "--out", str(folder), "--resume"] + SMALL) == 0
    assert "velocity = 18.0" in (folder / "config.toml").read_text()
    assert main(["select", str(folder), "--by", "knee", "--out", str(tmp_path / "k.json")]) == 0


def test_a_plan_does_not_replace_its_own_config_file(tmp_path, capsys):
    """``--config DIR/config.toml --out DIR``: a hand-written config (or one the options would
    change) is refused in one line and left as it was, nothing written; the run folder's own
    resolved config plans again in place."""
    from hexaplan.config import shipped_config_text

    out = tmp_path / "run"
    out.mkdir()
    mine = out / "config.toml"
    mine.write_text(shipped_config_text("precision"))          # comments and all
    before = mine.read_bytes()
    assert main(["plan", "--config", str(mine), "--out", str(out)] + SMALL) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "config.toml that plan --out" in err and "Traceback" not in err
    assert mine.read_bytes() == before and sorted(p.name for p in out.iterdir()) == ["config.toml"]
    # a run's own resolved config, planned into its own folder with the same settings: fine
    done = tmp_path / "done"
    assert main(["plan", "--config", "precision", "--out", str(done)] + SMALL) == 0
    capsys.readouterr()
    assert main(["plan", "--config", str(done / "config.toml"), "--out", str(done)] + SMALL) == 0


# ---------------------------------------------------------------------------------------------
# bounded memory and depth


@pytest.mark.parametrize("edit, needle", [
    ({"jerk = 150.0": "jerk = 1e308"}, "limits.jerk must be a positive number of at most 1e+12"),
    ({"velocity = 15.0": "velocity = 1e-300"}, "limits.velocity"),
    ({"control_margin = 0.0": "control_margin = 1e308"}, "trajectory.control_margin"),
    ({"mass = 447.92": "mass = 1e308"}, "mechanism.platform.mass"),
    ({"seed = 1": "seed = " + "9" * 5000}, "not valid TOML"),
    ({"population = 180": "population = 10000000"}, "optimizer.population"),
    ({"name = ": "deep = " + "[" * 100000 + "]" * 100000 + "\nname = "}, "not valid TOML"),
])
def test_huge_and_deep_configs_are_refused_in_one_line(tmp_path, capsys, edit, needle):
    path = config_file(tmp_path, **edit)
    one_line_error(capsys, main(["check", "--config", path]), needle)


def test_population_of_ten_million_on_the_command_line(capsys):
    one_line_error(capsys, main(["plan", "--population", "10000000", "--out", "/tmp/never"]),
                   "--population")


def solution(tmp_path, **changes):
    sol = {"control_points": [[50.0, 1010.0, -3.0, 2.0, -1.0, 1.5]] * 5,
           "knots": [5.0, 10.0, 15.0, 20.0, 25.0], "duration": 30.0} | changes
    path = tmp_path / "sol.json"
    path.write_text(json.dumps(sol))
    return str(path)


@pytest.mark.parametrize("changes, needle", [
    ({"control_points": [[1e300] * 6] * 5}, "at most 1e+09 in magnitude"),
    ({"duration": 40000.0}, "samples"),
])
def test_huge_solutions_are_refused_before_allocating(tmp_path, capsys, changes, needle):
    path = solution(tmp_path, **changes)
    one_line_error(capsys, main(["evaluate", path, "--rate", "1000"]), needle)


def test_deeply_nested_json_is_refused(tmp_path, capsys):
    path = tmp_path / "deep.json"
    path.write_text("[" * 100000 + "]" * 100000)
    one_line_error(capsys, main(["evaluate", str(path)]), "nested more than")


# ---------------------------------------------------------------------------------------------
# workers die with their parent; signals


def _children(pid: int) -> list[int]:
    try:
        return [int(p) for p in Path(f"/proc/{pid}/task/{pid}/children").read_text().split()]
    except OSError:
        return []


def test_sigkill_of_the_parent_takes_its_workers(tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "hexaplan.cli", "plan", "--out", str(out), "--population",
            "40", "--generations", "400", "--quiet"]
    env = dict(os.environ, HEXAPLAN_TEST_SIGNAL="SIGSTOP@generation=2", HEXAPLAN_WORKERS="2")
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while _state(proc.pid) != "T":
            assert time.monotonic() < deadline and proc.poll() is None
            time.sleep(0.05)
        workers = _children(proc.pid)
        assert len(workers) >= 1, "no pool workers to watch"
        proc.kill()                       # SIGKILL to the parent alone, as the OOM killer does
        proc.wait(timeout=10)
        deadline = time.monotonic() + 10.0       # the kernel kills them at once; a busy machine
        alive = workers                           # may take a while to reap them
        while alive and time.monotonic() < deadline:
            alive = [w for w in alive if _state(w) not in ("?", "Z")]
            time.sleep(0.02)
        assert not alive, f"workers {alive} outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()


def test_two_sigterms_30_ms_apart_exit_130_with_the_checkpoint_line(tmp_path):
    out = tmp_path / "run"
    argv = [sys.executable, "-m", "hexaplan.cli", "plan", "--out", str(out), "--population",
            "40", "--generations", "400", "--quiet"]
    env = dict(os.environ, HEXAPLAN_TEST_SIGNAL="SIGSTOP@generation=3")
    proc = subprocess.Popen(argv, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while _state(proc.pid) != "T":
        assert time.monotonic() < deadline and proc.poll() is None
        time.sleep(0.05)
    proc.send_signal(signal.SIGCONT)
    proc.send_signal(signal.SIGTERM)
    time.sleep(0.03)
    proc.send_signal(signal.SIGTERM)
    out_, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, (proc.returncode, err)
    assert err.count("\n") == 1 and "checkpoint" in err and "--resume" in err, err


# ---------------------------------------------------------------------------------------------
# no silent nonsense


def test_a_folder_interrupted_before_its_front_says_resume(tmp_path, capsys):
    """select and report on a plan interrupted mid-search said "not a hexaplan run folder",
    beside its checkpoint."""
    for where in ("checkpoint.bin", "stages/01-a/checkpoint.bin"):
        folder = tmp_path / where.replace("/", "_")
        (folder / where).parent.mkdir(parents=True)
        (folder / where).write_bytes(b"x")
        for argv in (["select", str(folder), "--by", "knee"], ["report", str(folder)]):
            one_line_error(capsys, main(argv), f"{folder}: an interrupted plan (a checkpoint, "
                           "no front yet): the same hexaplan plan command with --resume finishes it")


def test_a_nan_objective_in_a_front_is_refused_naming_the_member(run_folder, tmp_path, capsys):
    import hashlib

    folder = copy(run_folder, tmp_path / "nan")
    front = json.loads((folder / "front.json").read_text())
    k = len(front) - 1                                  # the last member, not the first
    front[k]["objectives"]["energy_J"] = float("nan")
    text = json.dumps(front)
    (folder / "front.json").write_text(text)
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"]["front.json"] = {"bytes": len(text.encode()),
                                       "sha256": hashlib.sha256(text.encode()).hexdigest()}
    (folder / "manifest.json").write_text(json.dumps(manifest))
    one_line_error(capsys, main(["select", str(folder), "--by", "knee"]), f"front.json[{k}]",
                   "finite")


def test_an_export_larger_than_the_free_disk_is_refused_before_it_is_written(
        run_folder, tmp_path, capsys, monkeypatch):
    """A rate typed in Hz for kHz writes gigabytes: one that the disk cannot hold is refused
    up front, nothing written, and a large one that fits is announced with its size."""
    import shutil

    from hexaplan.export import ROW_BYTES, setpoint_count

    sol = str(run_folder / "trajectories" / "min_time.json")
    duration = json.loads(Path(sol).read_text())["duration"]
    rows = setpoint_count(float(np.ravel(duration)[0]), 1e4)
    real = shutil.disk_usage
    free = int(rows * ROW_BYTES["csv"] / 2)
    monkeypatch.setattr(shutil, "disk_usage", lambda p: real(p)._replace(free=free))
    one_line_error(capsys, main(["export", sol, "--rate", "1e4", "--out", str(tmp_path / "x.csv")]),
                   f"{rows} setpoints would take about", "is free on its disk; nothing written")
    assert list(tmp_path.iterdir()) == []
    monkeypatch.undo()
    monkeypatch.setattr("hexaplan.cli.LARGE_EXPORT_BYTES", 1000.0)
    assert main(["export", sol, "--rate", "100", "--out", str(tmp_path / "y.csv")]) == 0
    assert "setpoints at 100 Hz: writing about" in capsys.readouterr().err


def test_silly_rates_and_empty_outputs_are_refused(run_folder, tmp_path, capsys):
    sol = str(run_folder / "trajectories" / "min_time.json")
    one_line_error(capsys, main(["export", sol, "--rate", "1e-300", "--out", str(tmp_path / "x.csv")]),
                   "setpoint")
    assert not (tmp_path / "x.csv").exists()
    one_line_error(capsys, main(["export", sol, "--rate", "100", "--out", ""]), "--out")
    one_line_error(capsys, main(["export", sol, "--rate", "100", "--out", "-"]), "--out -")
    one_line_error(capsys, main(["select", "", "--by", "knee"]), "the run folder is empty")
    assert not Path("-").exists()
    one_line_error(capsys, main(["plan", "--out", ""] + SMALL), "--out")
    (tmp_path / "afile").write_text("")
    one_line_error(capsys, main(["export", sol, "--rate", "100", "--out",
                                 str(tmp_path / "afile" / "deeper" / "x.csv")]),
                   f"{tmp_path / 'afile'} is a file, not a folder")
    # refused before the work, not after it: nothing printed on stdout
    for argv in (["simulate", sol, "--out", str(tmp_path / "afile" / "sim")],
                 ["check", "--workspace", "--workspace-out", str(tmp_path / "afile" / "w.png")]):
        capsys.readouterr()
        code = main(argv)
        out = capsys.readouterr()
        assert code == 2 and out.out == "" and "is a file, not a folder" in out.err, (argv, out)
    # an export interrupted as it writes leaves no file and none of the folders it made
    import hexaplan.export

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hexaplan.export, "format_trajectory", interrupted)
        assert main(["export", sol, "--rate", "100", "--out",
                     str(tmp_path / "nd" / "sub" / "k.csv")]) == 130
    assert not (tmp_path / "nd").exists()
    capsys.readouterr()
    # a link to nothing is named as one (it was "a file"; a plan said only "File exists")
    (tmp_path / "dl").symlink_to(tmp_path / "gone" / "deeper")
    link = f"{tmp_path / 'dl'} is a link to {tmp_path / 'gone' / 'deeper'}, which does not exist"
    one_line_error(capsys, main(["export", sol, "--rate", "100", "--out",
                                 str(tmp_path / "dl" / "x.csv")]), link)
    one_line_error(capsys, main(["plan", "--out", str(tmp_path / "dl")] + SMALL),
                   f"cannot create the run folder: {link}")
    assert not (tmp_path / "gone").exists()


def test_a_solution_whose_config_was_edited_or_lost_its_digest_is_refused(run_folder, tmp_path,
                                                                           capsys):
    """Raised limits in a solution's embedded config, with its digest deleted, judged the motion
    on them and exported it as certified; a missing digest is refused as a wrong one is, and
    --config judges it on a config of the user's own."""
    data = json.loads((run_folder / "trajectories" / "min_time.json").read_text())
    edited = dict(data, config=re.sub(r"(?m)^velocity = .*$", "velocity = 150.0", data["config"]))
    assert edited["config"] != data["config"]
    for name, record, needle in (
            ("wrong.json", edited, "does not match its config_digest"),
            ("nodigest.json", {k: v for k, v in edited.items() if k != "config_digest"},
             "has no config_digest")):
        path = tmp_path / name
        path.write_text(json.dumps(record))
        for argv in (["export", str(path), "--rate", "100", "--out", str(tmp_path / "x.csv")],
                     ["evaluate", str(path), "--out", str(tmp_path / "x.csv")]):
            one_line_error(capsys, main(argv), name, needle)
            assert not (tmp_path / "x.csv").exists()
    cfg = tmp_path / "mine.toml"
    cfg.write_text(default_config_text())
    capsys.readouterr()
    assert main(["export", str(tmp_path / "nodigest.json"), "--config", str(cfg), "--rate", "100",
                 "--out", str(tmp_path / "x.csv")]) == 0
    assert "nodigest.json: the embedded config has no config_digest" in capsys.readouterr().err


def test_options_that_would_be_ignored_are_refused(run_folder, tmp_path, capsys):
    """An option the command would silently ignore, or an output it would misname, is one
    line: --smooth with a solution (already a spline), config --list with a name, a workspace
    map that is a PNG under another suffix."""
    sol = str(run_folder / "trajectories" / "min_time.json")
    one_line_error(capsys, main(["evaluate", sol, "--smooth", "0.1", "--out",
                                 str(tmp_path / "x.csv")]), "--smooth")
    table = tmp_path / "poses.csv"
    table.write_text("t_s,x_mm,y_mm,z_mm,alpha_deg,beta_deg,gamma_deg\n" + "".join(
        f"{k},0,1005.07,{k},0,0,0\n" for k in range(8)))
    one_line_error(capsys, main(["evaluate", "--poses", str(table), "--rate", "100", "--out",
                                 str(tmp_path / "x.csv")]), "--rate samples a SOLUTION.json")
    assert not (tmp_path / "x.csv").exists()
    table.unlink()
    one_line_error(capsys, main(["config", "--list", "pap"]), "--list")
    one_line_error(capsys, main(["check", "--workspace", "--workspace-out",
                                 str(tmp_path / "w.xyz")]), "ending in .png")
    assert not list(tmp_path.iterdir())


def test_a_config_saved_with_a_byte_order_mark_is_read(tmp_path, capsys):
    """Some Windows editors start a UTF-8 file with a BOM, which TOML does not allow: it was
    refused as 'Invalid statement (line 1, column 1)'."""
    path = tmp_path / "bom.toml"
    path.write_bytes(b"\xef\xbb\xbf" + default_config_text().encode("utf-8"))
    assert main(["check", "--config", str(path)]) == 0
    assert "task OK" in capsys.readouterr().out


def test_select_given_a_file_says_it_is_not_a_folder(tmp_path, capsys):
    (tmp_path / "pap.toml").write_text(default_config_text())
    one_line_error(capsys, main(["select", str(tmp_path / "pap.toml"), "--by", "knee"]),
                   "a file, not a hexaplan run folder")


def test_a_rate_whose_period_outlasts_the_motion_is_refused(run_folder, tmp_path, capsys):
    """At 1e-9 Hz export wrote its second setpoint 1e9 s after the start; at 0.001 Hz simulate
    ran 1000 s of a motion of seconds. Both are one line now, nothing written."""
    pytest.importorskip("mujoco")
    sol = str(run_folder / "trajectories" / "min_time.json")
    one_line_error(capsys, main(["export", sol, "--rate", "1e-9", "--out", str(tmp_path / "x.csv")]),
                   "longer than the motion")
    one_line_error(capsys, main(["simulate", sol, "--rate", "0.001", "--out", str(tmp_path / "s"),
                                 "--quiet"]), "longer than the motion")
    assert not (tmp_path / "x.csv").exists() and not (tmp_path / "s").exists()


def test_an_output_never_replaces_its_input_or_a_run_folder_s_file(run_folder, tmp_path,
                                                                    capsys):
    """``--out`` onto the solution itself, onto a file a run's manifest lists (evaluate's
    default next to a run's trajectory is its 1 kHz CSV) or onto front.json: refused in one
    line, the files untouched, and the run folder still opens."""
    run = copy(run_folder, tmp_path / "run")
    sol = run / "trajectories" / "min_time.json"
    before = {p: p.read_bytes() for p in run.rglob("*") if p.is_file()}
    for argv, needle in (
            (["export", str(sol), "--rate", "50", "--out", str(sol)], "is the input file itself"),
            (["evaluate", str(sol), "--rate", "50", "--out", str(sol)], "is the input file itself"),
            (["evaluate", str(sol), "--rate", "50"], "is a file of the run folder"),
            (["select", str(run), "--by", "knee", "--out", str(run / "front.json")],
             "is a file of the run folder")):
        one_line_error(capsys, main(argv), needle)
    assert {p: p.read_bytes() for p in run.rglob("*") if p.is_file()} == before
    assert main(["select", str(run), "--by", "knee"]) == 0          # the run still opens


def test_outputs_write_through_links_and_refuse_pipes(tmp_path):
    """The atomic rename would replace a symbolic link or a named pipe by a plain file: a link
    is written through to its file, a pipe (or a device) is refused."""
    from hexaplan.errors import UserError
    from hexaplan.io import atomic_write

    (tmp_path / "target.csv").write_text("old")
    (tmp_path / "link.csv").symlink_to("target.csv")
    atomic_write(tmp_path / "link.csv", "new")
    assert (tmp_path / "link.csv").is_symlink() and (tmp_path / "target.csv").read_text() == "new"
    os.mkfifo(tmp_path / "pipe.csv")
    with pytest.raises(UserError, match="is not a regular file"):
        atomic_write(tmp_path / "pipe.csv", "x")
    assert stat.S_ISFIFO(os.lstat(tmp_path / "pipe.csv").st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["link.csv", "pipe.csv", "target.csv"]


@pytest.mark.skipif(not (os.path.exists("/dev/full") and stat.S_ISCHR(os.stat("/dev/full").st_mode)),
                    reason="needs /dev/full")
@pytest.mark.parametrize("command", [["config"], ["check"]])
def test_a_full_standard_output_is_one_line_and_status_2(command):
    """Writing the output to a full disk: one line on stderr naming it, status 2, no traceback
    (it was a traceback and status 1; only a closed pipe was handled)."""
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "hexaplan.cli", *command], stdout=full,
                              stderr=subprocess.PIPE, text=True)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == ["hexaplan: error: cannot write the output: "
                                        "No space left on device"]


def test_check_refuses_an_external_load_beyond_the_force_limit(tmp_path, capsys):
    path = config_file(tmp_path, **{"[mechanism.platform]":
                                    "external_force = [0.0, -60000.0, 0.0]\n\n[mechanism.platform]"})
    one_line_error(capsys, main(["check", "--config", path]), "static force", "actuator")


def test_control_characters_in_a_name_are_printed_escaped(tmp_path, capsys):
    path = config_file(tmp_path, **{'name = "PAP: 6-UPU cabin assembly platform"':
                                    'name = "evil\\u001b[31mred\\u001b[0m"'})
    assert main(["check", "--config", path]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\\x1b" in out


def test_a_task_whose_goal_is_its_start_is_refused_before_any_work(tmp_path, capsys):
    text = default_config_text()
    start = next(line for line in text.splitlines() if line.startswith("start = "))
    goal = next(line for line in text.splitlines() if line.startswith("goal = "))
    path = config_file(tmp_path, **{goal: "goal = " + start.split("=", 1)[1].strip()})
    one_line_error(capsys, main(["check", "--config", path]), "task.goal equals task.start")
    out = tmp_path / "run"
    one_line_error(capsys, main(["plan", "--config", path, "--out", str(out)] + SMALL),
                   "task.goal equals task.start")
    assert not out.exists()


def test_a_standard_output_whose_reader_has_gone_drops_what_is_printed(monkeypatch):
    """``hexaplan plan | head -2``: a trial's plan met the closed pipe at a print part-way (a
    race with the reader's exit), stopped there, before its report, and exited 1. The console
    script's standard output drops what is printed once the reader has gone (the null device
    takes the file descriptor) and the command carries on."""
    from hexaplan import cli

    class Closed:
        def __init__(self):
            self.flushes = 0

        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            self.flushes += 1
            if self.flushes == 1:
                raise BrokenPipeError(32, "Broken pipe")

        encoding = "utf-8"

    dropped = []
    monkeypatch.setattr(cli, "_drop_stdout", lambda: dropped.append(True))
    out = cli._PipeSafe(Closed())
    assert out.write("the front's table\n") == len("the front's table\n")
    out.flush()                                 # the retry goes to the null device
    assert dropped == [True, True] and out.encoding == "utf-8"


def test_a_plan_removes_only_hexaplan_s_files_and_none_of_a_folder_that_held_no_run(
        tmp_path, capsys, short):
    """A trial's folder with a stray ``summary.json`` and the user's own files in
    ``figures/``, ``trajectories/`` and ``report.html`` lost them all to a plan. A file that
    hexaplan did not write makes no earlier run: nothing is removed (report.html is the new
    run's own); and of a real earlier run only hexaplan's files go, the user's stay in its
    folders."""
    out = tmp_path / "mine"
    own = {"summary.json": '{"thesis": 1}', "figures/thesis_plot.png": "mine",
           "trajectories/robot_log.csv": "mine", "simulations/bench/notes.txt": "mine"}
    for name, text in own.items():
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        (out / name).write_text(text)
    assert main(["plan", *short, "--out", str(out)] + SMALL) == 0, capsys.readouterr().err
    assert "held an earlier run" not in capsys.readouterr().err
    for name in ("figures/thesis_plot.png", "trajectories/robot_log.csv",
                 "simulations/bench/notes.txt"):
        assert (out / name).read_text() == "mine", name
    # now a run of hexaplan's, with the user's files beside its own: a plan again, which says
    # what it removed (a trial lost a selection and its exported setpoints without a word)
    assert (out / "trajectories" / "min_time.json").is_file()
    (out / "figures").mkdir(exist_ok=True)
    (out / "figures" / "legs_min_time.png").write_text("old")
    assert main(["select", str(out), "--by", "knee"]) == 0
    assert main(["export", str(out / "selected-knee.json"), "--rate", "10"]) == 0
    capsys.readouterr()
    assert main(["plan", *short, "--out", str(out)] + SMALL) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"hexaplan: note: {out}/ held an earlier run: its " in err
    assert "setpoints" in err, err
    assert not (out / "figures" / "legs_min_time.png").exists()
    assert not (out / "selected-knee.json").exists()
    assert not (out / "selected-knee.setpoints.csv").exists()
    for name in ("figures/thesis_plot.png", "trajectories/robot_log.csv",
                 "simulations/bench/notes.txt"):
        assert (out / name).read_text() == "mine", name
    assert (out / "trajectories" / "min_time.json").is_file()          # the new run's


@pytest.mark.parametrize("command", ["export", "select", "model"])
def test_no_output_replaces_a_run_folder_s_own_files(run_folder, tmp_path, capsys, command):
    """A trial broke a run with ``export --out RUN/manifest.json``, ``select --out
    RUN/checkpoint.bin`` and ``simulate --model-out`` onto the solution itself: the run's own
    files (listed in its manifest or not) and the input are refused in one line, untouched."""
    folder = copy(run_folder, tmp_path / "run")
    solution = folder / "trajectories" / "min_time.json"
    targets = {"export": folder / "manifest.json", "select": folder / "checkpoint.bin",
               "model": solution}
    target = targets[command]
    before = target.read_bytes()
    if command == "export":
        args = ["export", str(solution), "--rate", "10", "--out", str(target)]
    elif command == "select":
        args = ["select", str(folder), "--by", "knee", "--out", str(target)]
    else:
        pytest.importorskip("mujoco")
        args = ["simulate", str(solution), "--model-only", "--model-out", str(target)]
    one_line_error(capsys, main(args), target.name)
    assert target.read_bytes() == before


def test_a_name_too_long_for_the_system_is_one_line(run_folder, tmp_path, capsys):
    """A file name over 255 bytes gave a traceback on every command (a trial): one line naming
    it (shortened), status 2, nothing written."""
    long = "a" * 300
    solution = run_folder / "trajectories" / "min_time.json"
    for args in (["export", str(solution), "--rate", "10", "--out", str(tmp_path / long / "x.csv")],
                 ["evaluate", str(solution), "--out", str(tmp_path / f"{long}.csv")],
                 ["select", str(run_folder), "--by", "knee", "--out", str(tmp_path / f"{long}.json")],
                 ["check", "--config", f"{long}.toml"]):
        code = main(args)
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "File name too long" in err, (args, err)
        assert len(err) < 300, err
    assert not list(tmp_path.iterdir())


def test_a_manifest_that_is_not_complete_or_lists_files_elsewhere_is_refused(run_folder,
                                                                            tmp_path, capsys):
    """A trial's manifest with ``"complete": false`` was accepted, and one listing
    ``/etc/hostname`` had select read and hash it."""
    for change, needle in ((lambda m: m.update(complete=False), "not complete"),
                           (lambda m: m["files"].update({"/etc/hostname": {"bytes": 1}}),
                            "outside its folder"),
                           (lambda m: m["files"].update({"../x": {"bytes": 1}}),
                            "outside its folder")):
        folder = copy(run_folder, tmp_path / f"run{len(list(tmp_path.iterdir()))}")
        manifest = json.loads((folder / "manifest.json").read_text())
        change(manifest)
        (folder / "manifest.json").write_text(json.dumps(manifest))
        one_line_error(capsys, main(["select", str(folder), "--by", "knee"]), needle)


def test_an_error_line_of_a_huge_value_is_shortened(tmp_path, capsys):
    """An unknown key of 100,000 characters made an error line as long."""
    path = tmp_path / "long.toml"
    text = default_config_text()
    assert "[objectives]\n" in text
    path.write_text(text.replace("[objectives]\n", f"[objectives]\n{'k' * 100_000} = 1\n", 1))
    code = main(["check", "--config", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and len(err) < 2100 and "characters left out" in err


def test_a_json_input_with_a_key_twice_is_refused(run_folder, tmp_path, capsys):
    """A solution with ``"duration"`` twice was evaluated with the last value (a trial)."""
    text = (run_folder / "trajectories" / "min_time.json").read_text()
    assert text.count('"duration"') == 1
    path = tmp_path / "twice.json"
    path.write_text(text.replace('"duration":', '"duration": 30.0, "duration":', 1))
    one_line_error(capsys, main(["evaluate", str(path), "--out", str(tmp_path / "x.csv")]),
                   "the key 'duration' appears twice")
    assert not (tmp_path / "x.csv").exists()


def test_an_error_line_says_how_much_it_left_out():
    from hexaplan.cli import MAX_ERROR, _shortened

    text = "".join(chr(65 + k % 26) for k in range(10_000))
    short = _shortened(text)
    head, _, rest = short.partition(" ... (")
    count, _, tail = rest.partition(" characters left out) ... ")
    assert len(head) + int(count) + len(tail) == len(text) and len(short) <= MAX_ERROR
    assert text.startswith(head) and text.endswith(tail)


def test_a_sequence_s_front_counts_as_an_earlier_run(tmp_path):
    """A sequence interrupted while writing its folder (a front.json, no summary or
    manifest yet) is an earlier run: its files go (a review)."""
    from hexaplan.rundir import clear_run

    (tmp_path / "trajectories").mkdir()
    (tmp_path / "front.json").write_text('[{"objectives": {"time_s": 1}, "members": [0, 1]}]')
    (tmp_path / "trajectories" / "min_time.json").write_text("{}")
    (tmp_path / "trajectories" / "min_time-figures").mkdir()
    (tmp_path / "trajectories" / "min_time-figures" / "pose.png").write_text("old")
    assert clear_run(tmp_path, stages=["stages/01-a"])
    assert not (tmp_path / "front.json").exists() and not (tmp_path / "trajectories").exists()


def test_a_plan_into_a_closed_standard_output_writes_its_folder(tmp_path, short):
    """``hexaplan plan ... >&-``: with no standard output at all the console's wrapper is not
    put in (it wrapped None, and the plan ended with a traceback before any work)."""
    out = tmp_path / "run"
    cmd = [sys.executable, "-c", "import sys; from hexaplan._console import main; sys.exit(main())",
           "plan", "--out", str(out), "--population", "8", "--generations", "1", "--no-refine",
           "--quiet", "--no-report"] + short
    proc = subprocess.run(cmd, stderr=subprocess.PIPE, preexec_fn=lambda: os.close(1),
                          timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert (out / "manifest.json").is_file()
