"""Interrupting ``hexaplan plan`` and resuming it, as a user (or a service manager) does.

README "Interrupting and resuming": SIGINT or SIGTERM at any moment stops the run with exit
status 130 and one line naming the checkpoint, which always holds the last completed
generation; the same command with ``--resume`` continues, and the result is the same front,
byte for byte, as an uninterrupted run. A damaged checkpoint and one from another run are
refused, saying which.

Every run here is a subprocess::

    python -m hexaplan.cli plan --config fast.toml --out DIR --generations 300 --population 24
                                --seed 3 --quiet [--resume]

``fast.toml`` is the default config with ``refine_iterations = 8``: refinement stays on, but a
whole run is short. A reference run, uninterrupted, is made first.

Every signal is placed deterministically, never by the clock: the command's test hook
(``HEXAPLAN_TEST_SIGNAL=SIGNAL@EVENT``, :mod:`hexaplan.testhooks`) makes the run send the
signal to itself (or its process group) at a chosen generation, progress step of refinement
or certification, or file of the run folder; the signal then takes the same path as a user's.

* SIGTERM after three seeded-random generations, each time resuming; the final resume's
  front.csv (and front.json, history.csv) equal the reference's byte for byte. Resuming a
  finished run gives the same files again.
* Late SIGTERM: during refinement, during certification, while the run folder is written: exit
  130, a checkpoint with the whole search, and a resume that gives the reference front.
* Early SIGTERM: as the command starts and just after the header line (nothing to save yet).
* SIGINT and SIGTERM to the whole process group (workers included) during the search.
* A checkpoint with one byte flipped is refused as damaged; one from a run with another seed is
  refused naming the seed.

The file takes several minutes, so it is marked ``slow``.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from hexaplan.config import default_config_text
from hexaplan.optimize import checkpoint

pytestmark = pytest.mark.slow

GENERATIONS = 300
POPULATION = 24
SEED = 3
RNG_SEED = 20261213
RUN_TIMEOUT = 600          # s, an uninterrupted run (about 30 s here)
STOP_TIMEOUT = 60          # s, from a signal to the process's exit
CKPT = "checkpoint.bin"
RESULT_FILES = ("front.csv", "front.json", "history.csv")


# ---------------------------------------------------------------------------------------------
# running plan


def fast_config(folder: Path) -> Path:
    text, count = re.subn(r"(?m)^refine_iterations = \d+", "refine_iterations = 8",
                          default_config_text())
    assert count == 1, "the default config has no refine_iterations line"
    path = folder / "fast.toml"
    path.write_text(text, encoding="utf-8")
    return path


def plan_argv(config: Path, out: Path, *, seed: int = SEED, resume: bool = False) -> list[str]:
    argv = [sys.executable, "-m", "hexaplan.cli", "plan", "--config", str(config),
            "--out", str(out), "--generations", str(GENERATIONS), "--population",
            str(POPULATION), "--seed", str(seed), "--quiet"]
    return argv + (["--resume"] if resume else [])


@dataclass
class Finished:
    returncode: int
    stdout: str
    stderr: str
    header_s: float
    """From launch to the header line."""
    signal_s: float | None
    """From launch to the signal (None: not signalled)."""


class Run:
    """A ``hexaplan plan`` subprocess in its own session (so that its workers can be reached,
    and so that a hung one can always be cleaned up); ``at`` places a signal with the test hook
    (``"SIGTERM@generation=40"``)."""

    def __init__(self, argv: list[str], cwd: Path, at: str | None = None):
        self.t0 = time.monotonic()
        env = dict(os.environ)
        env.pop("HEXAPLAN_TEST_SIGNAL", None)
        if at is not None:
            env["HEXAPLAN_TEST_SIGNAL"] = at
        self.proc = subprocess.Popen(argv, cwd=cwd, stdout=subprocess.PIPE, env=env,
                                     stderr=subprocess.PIPE, text=True, start_new_session=True)
        self.header = ""
        self.header_s = float("nan")
        self.signal_s: float | None = None

    def elapsed(self) -> float:
        return time.monotonic() - self.t0

    def wait_header(self) -> str:
        self.header = self.proc.stdout.readline()
        self.header_s = self.elapsed()
        return self.header

    def send(self, sig: int = signal.SIGTERM, group: bool = False) -> None:
        if self.proc.poll() is not None:
            return
        self.signal_s = self.elapsed()
        if group:
            os.killpg(self.proc.pid, sig)
        else:
            self.proc.send_signal(sig)

    def finish(self, timeout: float) -> Finished:
        try:
            out, err = self.proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            out, err = self.proc.communicate()
            pytest.fail(f"hexaplan plan did not exit within {timeout:g} s "
                        f"(signalled at {self.signal_s}); stderr:\n{err}")
        return Finished(self.proc.returncode, self.header + out, err, self.header_s,
                        self.signal_s)

    def kill(self) -> None:
        try:
            os.killpg(self.proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def run_to_end(argv: list[str], cwd: Path, at: str | None = None) -> Finished:
    """Launch and wait for the end (``at``: a signal the run sends itself, see Run)."""
    run = Run(argv, cwd, at)
    try:
        run.wait_header()
        return run.finish(RUN_TIMEOUT)
    finally:
        run.kill()


# ---------------------------------------------------------------------------------------------
# checking what an interruption leaves


def checkpoint_header(path: Path) -> dict:
    """The header of a checkpoint file, after checking its format and its payload digest
    (independently of hexaplan's loader)."""
    raw = path.read_bytes()
    line, sep, body = raw.partition(b"\n")
    assert sep, f"{path}: no header line"
    header = json.loads(line)
    assert header["magic"] == "hexaplan-checkpoint", header
    assert hashlib.sha256(body).hexdigest() == header["payload_sha256"], f"{path}: bad digest"
    return header


def assert_clean_interrupt(done: Finished, folder: Path, identity: dict) -> int | None:
    """Exit status 130, one line on stderr, no traceback; when the line names the checkpoint,
    the checkpoint is valid (and loads with the run's identity). Returns its generation, or None
    when the run stopped before it had anything to save."""
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 130, (done.returncode, done.signal_s, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    ckpt = folder / CKPT
    if str(ckpt) not in lines[0]:
        assert re.search(r"nothing to resume", lines[0]), lines[0]
        assert not ckpt.exists(), "a checkpoint was left but the message does not name it"
        return None
    m = re.search(r"after generation (\d+)", lines[0])
    assert m, lines[0]
    generation = int(m.group(1))
    assert 0 <= generation <= GENERATIONS
    header = checkpoint_header(ckpt)
    assert header["generation"] == generation, (header["generation"], lines[0])
    assert header["identity"] == identity
    payload = checkpoint.load(ckpt, identity)
    assert len(payload["history"]) == generation + 1
    return generation


# ---------------------------------------------------------------------------------------------
# the reference run


@dataclass
class Reference:
    folder: Path
    config: Path
    header_s: float
    search_s: float
    refine_s: float
    certify_s: float
    files: dict[str, bytes]
    identity: dict


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Reference:
    root = tmp_path_factory.mktemp("interrupt")
    config = fast_config(root)
    folder = root / "reference"
    done = run_to_end(plan_argv(config, folder), root)
    assert done.returncode == 0, done.stderr
    assert done.stderr == "", done.stderr
    timings = json.loads((folder / "summary.json").read_text())["timings_s"]
    return Reference(folder=folder, config=config, header_s=done.header_s,
                     search_s=timings["search"], refine_s=timings["refine"],
                     certify_s=timings["certify"],
                     files={name: (folder / name).read_bytes() for name in RESULT_FILES},
                     identity=checkpoint_header(folder / CKPT)["identity"])


def assert_same_results(folder: Path, ref: Reference) -> None:
    assert (folder / "front.csv").read_bytes() == ref.files["front.csv"], \
        "front.csv differs from the uninterrupted run's"
    for name in RESULT_FILES[1:]:
        assert (folder / name).read_bytes() == ref.files[name], f"{name} differs"


# ---------------------------------------------------------------------------------------------
# interrupt, resume, interrupt, ...: the same front


def test_interrupted_and_resumed_run_gives_the_same_front(reference, tmp_path):
    ref = reference
    folder = tmp_path / "run"
    rng = np.random.default_rng(RNG_SEED)
    stops = np.sort(rng.choice(np.arange(1, GENERATIONS), size=3, replace=False))
    for k, stop in enumerate(stops):
        done = run_to_end(plan_argv(ref.config, folder, resume=k > 0), tmp_path,
                          at=f"SIGTERM@generation={int(stop)}")
        generation = assert_clean_interrupt(done, folder, ref.identity)
        assert done.stdout.count("\n") <= 1, "an interrupted run printed a summary"
        assert generation == stop, (stop, generation)

    done = run_to_end(plan_argv(ref.config, folder, resume=True), tmp_path)
    assert done.returncode == 0, done.stderr
    assert done.stderr == ""
    assert_same_results(folder, ref)


def test_resuming_a_finished_run_gives_the_same_front(reference, tmp_path):
    folder = tmp_path / "again"
    shutil.copytree(reference.folder, folder)
    def stamp():
        st = (folder / "front.csv").stat()
        return st.st_ino, st.st_mtime_ns

    before = stamp()
    done = run_to_end(plan_argv(reference.config, folder, resume=True), tmp_path)
    assert done.returncode == 0, done.stderr
    assert stamp() != before, "front.csv was not rewritten"
    assert_same_results(folder, reference)


# ---------------------------------------------------------------------------------------------
# late signals: after the search


def assert_clean_late_stop(done: Finished, folder: Path, ref: Reference, phase: str) -> None:
    """After the search a signal may stop the run (130, the complete search checkpointed) or
    come too late to matter (0); either way the checkpoint holds the whole search."""
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 130, (phase, done.returncode, done.stderr)
    generation = assert_clean_interrupt(done, folder, ref.identity)
    assert generation == GENERATIONS, "the search was complete when the signal came"
    assert checkpoint_header(folder / CKPT)["generation"] == GENERATIONS
    assert not (folder / "manifest.json").exists(), "an interrupted folder claims to be complete"
    if phase in ("refinement", "certification"):
        assert f"interrupted during {phase} (" in done.stderr, done.stderr
    if phase in ("writing", "before writing"):   # it said "after generation N", as if in
        # the search; and a signal just after plan() returned, "while starting"
        where = "while writing" if phase == "writing" else "before writing"
        assert f"interrupted {where} {folder}/ (incomplete: no manifest yet) after" in \
            done.stderr, done.stderr


def test_sigterm_in_refinement_and_in_certification_then_resume(reference, tmp_path):
    """A fresh run stopped during refinement; its resume stopped during certification; the
    next resume finishes with the reference front."""
    ref = reference
    folder = tmp_path / "late"
    k = np.random.default_rng([RNG_SEED, 1]).integers(1, 5, size=2)
    done = run_to_end(plan_argv(ref.config, folder), tmp_path, at=f"SIGTERM@stage=refine:{k[0]}")
    assert_clean_late_stop(done, folder, ref, "refinement")
    done = run_to_end(plan_argv(ref.config, folder, resume=True), tmp_path,
                      at=f"SIGTERM@stage=certify:{k[1]}")
    assert_clean_late_stop(done, folder, ref, "certification")
    done = run_to_end(plan_argv(ref.config, folder, resume=True), tmp_path)
    assert done.returncode == 0, done.stderr
    assert_same_results(folder, ref)


@pytest.mark.parametrize("event", ["planned", "file=front.csv", "file=summary.json"])
def test_sigterm_while_the_run_folder_is_written_then_resume(reference, tmp_path, event):
    ref = reference
    folder = tmp_path / "writing"
    done = run_to_end(plan_argv(ref.config, folder), tmp_path, at=f"SIGTERM@{event}")
    assert_clean_late_stop(done, folder, ref, "before writing" if event == "planned" else "writing")
    done = run_to_end(plan_argv(ref.config, folder, resume=True), tmp_path)
    assert done.returncode == 0, done.stderr
    assert_same_results(folder, ref)
    assert (folder / "manifest.json").is_file()


def test_sigterm_after_the_manifest_says_the_folder_is_complete(reference, tmp_path):
    """Once manifest.json is written the run is complete: a signal while the figures are
    drawn stops with 130 and says so (not "--resume"), and the folder opens as it is."""
    ref = reference
    folder = tmp_path / "late"
    done = run_to_end(plan_argv(ref.config, folder), tmp_path, at="SIGTERM@file=manifest.json")
    assert done.returncode == 130, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "is complete" in lines[0] and "hexaplan report" in lines[0], lines
    assert_same_results(folder, ref)
    assert main_status(["select", str(folder), "--by", "knee", "--out",
                        str(tmp_path / "knee.json")]) == 0


def test_a_signal_before_the_simulations_says_resume_simulates_them(reference, tmp_path):
    """``plan --simulate`` stopped once the folder is written but before its simulations: the
    folder is complete, the message says the simulations are missing and that --resume does
    them (``hexaplan report`` cannot), and the resume does."""
    folder = tmp_path / "sim"
    argv = plan_argv(reference.config, folder) + ["--simulate", "--no-report"]
    done = run_to_end(argv, tmp_path, at="SIGTERM@file=manifest.json")
    assert done.returncode == 130, done.stderr
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "is complete" in lines[0], lines
    assert "simulations are not all done" in lines[0] and "--resume" in lines[0], lines
    assert not (folder / "simulations").exists()
    done = run_to_end(argv + ["--resume"], tmp_path)
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in (folder / "simulations").iterdir()) == sorted(
        ["min_time", "min_energy", "min_jerk"])
    assert_same_results(folder, reference)


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_when_everything_is_written_changes_nothing(reference, tmp_path, sig):
    """After the last line is printed the work is done: a signal then (the interpreter is on
    its way out) must neither kill the process silently nor be reported as an interruption."""
    folder = tmp_path / "done"
    done = run_to_end(plan_argv(reference.config, folder), tmp_path, at=f"{sig}@finished")
    assert done.returncode == 0, (done.returncode, done.stderr)
    assert "interrupted" not in done.stderr and "Traceback" not in done.stderr, done.stderr
    assert_same_results(folder, reference)


def main_status(argv: list[str]) -> int:
    proc = subprocess.run([sys.executable, "-m", "hexaplan.cli", *argv], capture_output=True,
                          text=True)
    return proc.returncode


# ---------------------------------------------------------------------------------------------
# early signals: before the search


@pytest.mark.parametrize("moment", ["launch", "header"])
def test_sigterm_before_the_search_stops_cleanly(reference, tmp_path, moment):
    """'At any moment': also while the command starts and sets the search up. There is nothing
    to save yet; the run must still end with status 130 and one line."""
    folder = tmp_path / "early"
    run = Run(plan_argv(reference.config, folder), tmp_path, at=f"SIGTERM@{moment}")
    try:
        done = run.finish(STOP_TIMEOUT)
    finally:
        run.kill()
    assert done.returncode == 130, (moment, done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    assert "nothing to resume" in lines[0] or "interrupted" in lines[0], lines[0]
    assert not (folder / CKPT).exists()


# ---------------------------------------------------------------------------------------------
# signals to the whole process group (Ctrl-C in a terminal; a service manager stopping a job)


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
def test_signal_to_the_process_group_during_the_search(reference, tmp_path, sig):
    """Ctrl-C sends SIGINT to every process of the foreground group, the pool's workers too;
    ``kill -TERM -PGID``, systemd and ``docker stop`` do the same with SIGTERM. Either way the
    run must stop with status 130 and a valid checkpoint of the generation it reached. Sent at
    three seeded generations (whether a worker dies holding the pool's task-queue lock depends
    on where the workers are, so several points are tried)."""
    stops = np.random.default_rng([RNG_SEED, len(sig)]).integers(26, GENERATIONS, size=3)
    for k, stop in enumerate(stops):
        folder = tmp_path / f"group{k}"
        done = run_to_end(plan_argv(reference.config, folder), tmp_path,
                          at=f"{sig}@generation={int(stop)}@group")
        generation = assert_clean_interrupt(done, folder, reference.identity)
        assert generation == stop


# ---------------------------------------------------------------------------------------------
# checkpoints that must be refused


def files_in(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in folder.rglob("*") if p.is_file()}


def assert_refused(done: Finished, pattern: str) -> None:
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == 2, (done.returncode, done.stderr)
    lines = done.stderr.splitlines()
    assert len(lines) == 1, done.stderr
    assert re.search(pattern, lines[0]), lines[0]


@pytest.mark.parametrize("where", ["first payload byte", "middle", "last byte"])
def test_a_damaged_checkpoint_is_refused(reference, tmp_path, where):
    folder = tmp_path / "damaged"
    folder.mkdir()
    raw = bytearray((reference.folder / CKPT).read_bytes())
    body_start = raw.index(b"\n") + 1
    pos = {"first payload byte": body_start, "middle": (body_start + len(raw)) // 2,
           "last byte": len(raw) - 1}[where]
    raw[pos] ^= 0xFF
    (folder / CKPT).write_bytes(bytes(raw))
    before = files_in(folder)
    done = run_to_end(plan_argv(reference.config, folder, resume=True), tmp_path)
    assert_refused(done, rf"{re.escape(str(folder / CKPT))}: .*damaged")
    assert files_in(folder) == before, "the refused run wrote or changed files"


def test_a_checkpoint_from_another_seed_is_refused(reference, tmp_path):
    other = tmp_path / "seed4"
    done = run_to_end(plan_argv(reference.config, other, seed=SEED + 1), tmp_path,
                      at="SIGTERM@generation=30")
    assert done.returncode == 130, done.stderr
    assert checkpoint_header(other / CKPT)["identity"]["seed"] == SEED + 1

    folder = tmp_path / "mine"
    folder.mkdir()
    shutil.copy(other / CKPT, folder / CKPT)
    before = files_in(folder)
    done = run_to_end(plan_argv(reference.config, folder, resume=True), tmp_path)
    assert files_in(folder) == before
    assert_refused(done, r"checkpoint belongs to a different run \(.*\bseed\b.*\)")
    # only the seed differs: the message must not send the user looking for a config change
    differ = re.search(r"different run \((.*)\); use", done.stderr).group(1)
    assert differ == f"seed: {SEED + 1} in the checkpoint, {SEED} now", done.stderr
