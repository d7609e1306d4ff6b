"""Evaluation on both cores (hexaplan.optimize.parallel) gives the numbers of one process.

An evaluation depends on its decision vector alone, never on the other rows of its batch:
that is what lets the pool split a batch however its measured balance says, and the immune
search reuse the scores of an antibody it has seen, without changing a bit of the result.
"""

from __future__ import annotations

import numpy as np
import pytest

from hexaplan.optimize.parallel import Pool, _Balance


def _random_rows(problem, n, seed):
    lay = problem.layout
    rng = np.random.default_rng(seed)
    return lay.lower + rng.random((n, problem.n_var)) * (lay.upper - lay.lower)


def _assert_same(a, b):
    np.testing.assert_array_equal(a.F, b.F)
    np.testing.assert_array_equal(a.utilisation, b.utilisation)
    np.testing.assert_array_equal(a.energies, b.energies)


def test_an_evaluation_depends_on_its_row_alone(problem):
    X = _random_rows(problem, 40, 1)
    batch = problem.evaluate(X)
    for i in range(len(X)):
        alone = problem.evaluate(X[i:i + 1])
        np.testing.assert_array_equal(batch.F[i], alone.F[0])
        np.testing.assert_array_equal(batch.utilisation[i], alone.utilisation[0])
        np.testing.assert_array_equal(batch.energies[i], alone.energies[0])
    _assert_same(problem.evaluate(X[::-1]), batch.take(np.arange(len(X))[::-1]))


def test_the_pool_gives_the_serial_numbers_whatever_the_split(problem):
    serial = {n: problem.evaluate(_random_rows(problem, n, n)) for n in (7, 8, 9, 60, 181)}
    with Pool(problem, 2) as pool:
        for _ in range(3):                     # the split moves as the balance learns
            for n, expected in serial.items():
                _assert_same(pool.evaluate(_random_rows(problem, n, n)), expected)
        assert pool._balance.own is not None and pool._balance.other > 0


def test_more_processes_than_rows_give_the_serial_numbers(problem):
    """plan(workers=9) with a population of 8 crashed: a process got no row. A batch with fewer
    rows than processes is evaluated here; a larger one gives every process a row."""
    serial = {n: problem.evaluate(_random_rows(problem, n, n)) for n in (8, 9, 12)}
    with Pool(problem, 9) as pool:
        for _ in range(3):
            for n, expected in serial.items():
                _assert_same(pool.evaluate(_random_rows(problem, n, n)), expected)


class _Picky:
    """The problem, refusing rows whose first variable is -1 (in whichever process has them)."""

    def __init__(self, problem):
        self.problem = problem

    def evaluate(self, X):
        if (np.asarray(X)[:, 0] == -1.0).any():
            raise ValueError("a row this test marked")
        return self.problem.evaluate(X)

    def __getattr__(self, name):
        return getattr(self.problem, name)


def test_a_worker_error_is_raised_here_and_a_dead_worker_is_named(problem):
    X = _random_rows(problem, 20, 3)
    bad = X.copy()
    bad[-1, 0] = -1.0                                      # the last row: a worker's share
    with Pool(_Picky(problem), 2) as pool:
        with pytest.raises(ValueError, match="this test marked"):
            pool.evaluate(bad)
        # the pool goes on after an error (in this process alone), with the same numbers
        _assert_same(pool.evaluate(X), problem.evaluate(X))
    with Pool(problem, 2) as pool:
        for proc in pool._evaluators.procs:
            proc.kill()
            proc.join()
        with pytest.raises(RuntimeError, match="evaluation process died"):
            pool.evaluate(X)


def test_the_balance_splits_so_that_both_finish_together():
    b = _Balance(2)
    assert b.rows_here(101) == 51                          # nothing measured yet: halves
    # this process twice as fast per row as the worker, no delays: two thirds here
    b.measured(sent=0.0, rows_here=50, done_here=0.05, rows_there=50, began=0.0, ended=0.1,
               arrived=0.1)
    assert b.rows_here(90) == 60
    # equal speeds, the worker starting 2 ms late: 2 ms worth of rows more here
    b = _Balance(2)
    b.measured(sent=0.0, rows_here=50, done_here=0.05, rows_there=50, began=0.002,
               ended=0.052, arrived=0.052)
    assert b.rows_here(100) == 51
    assert 1 <= _Balance(3).rows_here(2) <= 2 and _Balance(2).rows_here(8) == 4


_LOADED_IN_A_WORKER = """
from hexaplan import kernels
from hexaplan.config import load_config
from hexaplan.optimize.parallel import Pool
from hexaplan.problem import make_problem


def loaded():
    return sorted(name for name in ("_profile", "_joint_angles", "_segment_distances",
                                    "_scaled_singular_extremes")
                  if getattr(kernels, name).signatures)


if __name__ == "__main__":
    print("before", loaded())
    with Pool(make_problem(load_config()), 2) as pool:
        print("worker", pool._pool.submit(loaded).result())
"""


def test_the_workers_are_forked_with_the_kernels_loaded(tmp_path):
    """numba's first call in a process (its compiler context, each kernel's cache entry) costs
    about a second; the pool loads the kernels before it forks, so that no worker pays again
    when the refinement starts."""
    import subprocess
    import sys

    from hexaplan import kernels

    if not kernels.enabled():
        pytest.skip("the numpy path has no kernels to load")
    script = tmp_path / "loaded.py"
    script.write_text(_LOADED_IN_A_WORKER, encoding="utf-8")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    names = ["_joint_angles", "_profile", "_scaled_singular_extremes", "_segment_distances"]
    assert out == [f"before {[]}", f"worker {names}"]


def _reports_half_then_waits(problem, flag: str):
    """A long task: reports half done, then waits (at most 60 s) until the caller has seen it
    (the caller's ``running`` callback writes ``flag``)."""
    import os
    import time

    from hexaplan.optimize.parallel import task_progress

    task_progress(0.5)
    end = time.monotonic() + 60
    while not os.path.exists(flag) and time.monotonic() < end:
        time.sleep(0.01)
    return os.path.exists(flag)


@pytest.mark.parametrize("workers", [1, 2])
def test_a_long_task_moves_the_caller_s_progress_before_it_ends(problem, tmp_path, workers):
    """The refinement's bar sat frozen through a long SLSQP sub-problem (30 free control
    points: minutes): a task reports its share done, and the caller sees it while it waits.
    The task ends only once the share was seen, so this is deterministic."""
    flag = tmp_path / "seen"
    shares = []

    def running(share):
        shares.append(share)
        if share >= 0.5:
            flag.touch()
    with Pool(problem, workers) as pool:
        results = list(pool.imap(_reports_half_then_waits, [(str(flag),)] * 2, running=running))
    assert results == [True, True]
    assert shares and all(0.0 <= s <= 2.0 for s in shares) and max(shares) >= 0.5


def test_the_refinement_reports_its_sub_problems_under_way(problem, monkeypatch):
    """Each SLSQP iteration of a sub-problem moves the stage's progress: ``running`` (its
    share done) grows within it and stays below 1 until it ends (reports not thinned to one
    every POLL_S here, so that every iteration's arrives)."""
    from hexaplan.optimize import parallel
    from hexaplan.optimize.parallel import Pool
    from hexaplan.optimize.refine import RefineSettings, refinement_tasks

    settings = RefineSettings(maxiter=8, sweep=4)
    tasks = refinement_tasks(problem, np.zeros((0, problem.n_var)), np.zeros((0, 3)), 10.0,
                             settings)[:2]
    shares = []
    monkeypatch.setattr(parallel, "POLL_S", 0.0)
    with Pool(problem, 1) as pool:                  # in this process: every report arrives
        done = list(pool.imap(lambda p, fn, args: fn(p, *args), tasks, running=shares.append))
    assert len(done) == 2 and len(shares) >= 2
    assert all(0.0 < s < 1.0 for s in shares)
    assert any(b > a for a, b in zip(shares, shares[1:]))
    # one iteration of those planned: the solve's 8 and a re-solve's (at least 10, at most 8)
    assert shares[0] == pytest.approx(1 / (8 + 8))


def test_plain_progress_lines_of_work_under_way_come_only_when_a_stage_is_slow(monkeypatch):
    """Off a terminal, a line comes at every tenth of the finished sub-problems, as before:
    a quick run's log has the same lines every time. The share under way gets a line of its
    own only once no line has come for PARTIAL_LINE_S (a long sub-problem's log moves)."""
    import io

    from hexaplan import progress

    out = io.StringIO()
    bar = progress.RunProgress(stream=out)
    bar({"stage": "refine", "done": 0, "total": 4})
    bar({"stage": "refine", "done": 0, "total": 4, "running": 0.5})
    bar({"stage": "refine", "done": 1, "total": 4})
    assert [line.split("  ")[0] for line in out.getvalue().splitlines()] == [
        "refine (SLSQP sub-problems) 0/4", "refine (SLSQP sub-problems) 1/4"]
    bar({"stage": "refine", "done": 1, "total": 4, "running": 1.8})   # shares of two
    bar({"stage": "refine", "done": 2, "total": 4})
    assert [line.split("  ")[0] for line in out.getvalue().splitlines()][-1] == \
        "refine (SLSQP sub-problems) 2/4"                 # finished work, as it is
    monkeypatch.setattr(progress, "PARTIAL_LINE_S", 0.0)           # as if 30 s had passed
    bar({"stage": "refine", "done": 2, "total": 4, "running": 0.5})
    assert out.getvalue().splitlines()[-1].startswith("refine (SLSQP sub-problems) 2.5/4")
    bar({"stage": "refine", "done": 3, "total": 4})          # the next finished one: a line
    assert out.getvalue().splitlines()[-1].startswith("refine (SLSQP sub-problems) 3/4")


def test_the_bar_never_goes_backwards():
    """A finished sub-problem's report (its count alone) came before the next look at the
    shares still under way: the bar fell back a little, five times in a trial's run."""
    import io

    from hexaplan import progress

    class Bar:                                 # rich's Progress, as the bar uses it
        def __init__(self):
            self.completed = []

        def add_task(self, label, total, completed, stats):
            return 0

        def update(self, task, completed, total, stats):
            self.completed.append(completed)
    bar = progress.RunProgress(stream=io.StringIO())
    bar._bar = Bar()
    for rec in ({"done": 0}, {"done": 0, "running": 1.6}, {"done": 1}, {"done": 1, "running": 0.9},
                {"done": 2}, {"done": 2, "running": 0.2}):
        bar({"stage": "refine", "total": 4, **rec})
    assert bar._bar.completed == [0, 1.6, 1.6, 1.9, 2.0, 2.2]


def test_shares_under_way_in_this_process_are_reported_every_poll(monkeypatch):
    """A trial: with one worker, plan's progress callback got a "running" record every SLSQP
    iteration (716 in 8 s, 11 ms apart), though the guide says every half second, as the
    workers' path reports. The in-process path now reports at most once every POLL_S (a clock
    stepped by hand: no wall time)."""
    from hexaplan.optimize import parallel

    now = [0.0]
    monkeypatch.setattr(parallel.time, "monotonic", lambda: now[0])
    seen = []

    def task(problem, steps):
        for k in range(steps):
            now[0] += 0.1
            parallel.task_progress((k + 1) / steps)
        return steps

    pool = Pool.__new__(Pool)
    pool._pool, pool.problem = None, None
    assert list(pool.imap(task, [(20,), (10,)], running=seen.append)) == [20, 10]
    assert len(seen) == 6                          # 3 s of shares, one record per 0.5 s
    assert seen[0] == pytest.approx(0.05)           # the first share at once


def test_hexaplan_workers_sets_the_processes_and_the_result_stays_the_same(tmp_path,
                                                                           monkeypatch):
    """The environment's HEXAPLAN_WORKERS sets the default count; unset, a plan forks up to
    2 processes (its search, certification and tables; its figures by the same fork_map);
    either way the same front."""
    import os

    from hexaplan.cli import main
    from hexaplan.config import default_config_text
    from hexaplan.optimize import parallel
    from tomltext import with_time_bound

    short = tmp_path / "short.toml"             # motions of at most 20 s: smaller 1 kHz tables
    short.write_text(with_time_bound(default_config_text(), 20.0))
    argv = ["--config", str(short), "--population", "12", "--generations", "2", "--no-refine",
            "--quiet", "--no-report"]          # the figures fork as the tables do (test_report)
    forked = []
    real = parallel.fork_pool
    monkeypatch.setattr(parallel, "fork_pool",
                        lambda n, *a, **k: forked.append(n) or real(n, *a, **k))
    monkeypatch.delenv("HEXAPLAN_WORKERS", raising=False)
    cores = len(os.sched_getaffinity(0))
    assert parallel.default_workers() == min(cores, 2)
    assert main(["plan", "--out", str(tmp_path / "two")] + argv) == 0
    assert (max(forked) == 2) if cores > 1 else not forked
    monkeypatch.setenv("HEXAPLAN_WORKERS", "1")
    forked.clear()
    assert main(["plan", "--out", str(tmp_path / "one")] + argv) == 0
    assert not forked
    for name in ("front.csv", "front.json"):
        assert (tmp_path / "one" / name).read_bytes() == (tmp_path / "two" / name).read_bytes()
    monkeypatch.setenv("HEXAPLAN_WORKERS", "3")
    assert parallel.default_workers() == 3


@pytest.mark.parametrize("value", ["0", "-2", "two", "1.5"])
def test_a_bad_hexaplan_workers_is_one_line_before_any_file(value, tmp_path, monkeypatch,
                                                            capsys):
    from hexaplan.cli import main
    from hexaplan.errors import UserError
    from hexaplan.optimize import parallel

    monkeypatch.setenv("HEXAPLAN_WORKERS", value)
    with pytest.raises(UserError, match="HEXAPLAN_WORKERS"):
        parallel.default_workers()
    out = tmp_path / "run"
    assert main(["plan", "--out", str(out), "--population", "8", "--generations", "1",
                 "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"HEXAPLAN_WORKERS={value!r}" in err, err
    assert "positive whole number" in err and not out.exists()
