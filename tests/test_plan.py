"""Contract tests of a planning run (hexaplan.optimize.run.plan and ``hexaplan plan``).

Small budgets (population 20, a few generations) on the paper's task. What every run must
give, whatever the budget:

* the front is non-dominated and every member passes the certification (every instant within
  every limit) with the objectives the result reports, and a sampled 1 kHz check agrees;
* the same config and seed give the same front bit for bit, with one worker or two, and whether
  the run was interrupted and resumed or not (AIA and NSGA-II);
* a damaged, foreign or foreign-run checkpoint is refused with a UserError that says why;
* refinement never returns an infeasible or dominated point, and never loses hypervolume
  against the pure search;
* the command writes its run folder, and ``front.csv`` is byte-identical between two runs.

Refinement with its full settings costs ~45 s even on these budgets (its time-stretch sweep
sends ~150 long motions to the dense check), so the fast tests shrink the sweep and the
sub-problem list (``cheap_refinement``); the full settings run in the ``slow`` tests, with the
default-budget regression against the paper.
"""

from __future__ import annotations

import csv
import json
import os
import signal
import warnings
from pathlib import Path

import numpy as np
import pytest

import hexaplan.optimize.run as run_module
from hexaplan.cli import main
from hexaplan.config import load_config, parse_config, shipped_config_text
from hexaplan.errors import UserError
from hexaplan.front import CHOICES, choose, parse_choice
from hexaplan.io import TRAJECTORY_COLUMNS, front_header
from hexaplan.optimize import checkpoint, pareto
from hexaplan.optimize.refine import RefineSettings, refinement_tasks
from hexaplan.optimize.run import Interrupted, plan
from hexaplan.certify import certify_x
from hexaplan.problem import make_problem
from hexaplan.reference import dominating_members, reference_points

POP, GENS, SEED = 20, 4, 3
INTERRUPT_AT = 2

CHEAP_REFINE = {"maxiter": 10, "jerk_durations": (1.3,), "energy_durations": (2.0,), "sweep": 4}


def cheap_settings(**kw):
    """RefineSettings with a short sweep and few sub-problems (whatever run.py asks for)."""
    return RefineSettings(**(kw | CHEAP_REFINE))


@pytest.fixture
def cheap_refinement(monkeypatch):
    monkeypatch.setattr(run_module, "RefineSettings", cheap_settings)


def small(algorithm="aia", refine=False, **kw):
    return load_config().with_optimizer(algorithm=algorithm, population=POP, generations=GENS,
                                        seed=SEED, refine=refine, **kw)


_RUNS: dict = {}


def cached_plan(key, config, workers, cheap=False):
    """One plan() per key for the whole module (several tests look at the same run)."""
    if key not in _RUNS:
        if cheap:
            with pytest.MonkeyPatch.context() as mp:
                mp.setattr(run_module, "RefineSettings", cheap_settings)
                _RUNS[key] = plan(config, None, workers=workers)
        else:
            _RUNS[key] = plan(config, None, workers=workers)
    return _RUNS[key]


@pytest.fixture(scope="module")
def aia_w1():
    return cached_plan("aia_w1", small("aia"), workers=1)


@pytest.fixture(scope="module")
def aia_w2():
    return cached_plan("aia_w2", small("aia"), workers=2)


@pytest.fixture(scope="module")
def nsga2_w2():
    return cached_plan("nsga2_w2", small("nsga2"), workers=2)


@pytest.fixture(scope="module")
def aia_refined():
    return cached_plan("aia_refined", small("aia", refine=True, refine_iterations=10), workers=2,
                       cheap=True)


def assert_same_result(a, b):
    np.testing.assert_array_equal(a.X, b.X)
    np.testing.assert_array_equal(a.evaluation.F, b.evaluation.F)
    np.testing.assert_array_equal(a.evaluation.utilisation, b.evaluation.utilisation)
    np.testing.assert_array_equal(a.evaluation.energies, b.evaluation.energies)
    np.testing.assert_array_equal(a.certified, b.certified)
    np.testing.assert_array_equal(a.search_X, b.search_X)
    np.testing.assert_array_equal(a.search_evaluation.F, b.search_evaluation.F)
    assert a.evaluations == b.evaluations
    assert a.history == b.history


def assert_front_contract(result):
    """Non-dominated, feasible on the dense check, objectives as reported, sorted by time."""
    F = result.evaluation.F
    assert len(result.X) == len(F) > 0
    S = pareto.search_objectives(F)
    np.testing.assert_array_equal(pareto.nondominated(S), np.arange(len(F)))
    assert result.evaluation.feasible.all()
    assert np.all(np.diff(F[:, 0]) >= 0)
    lay = result.problem.layout
    assert np.all(np.diff(result.X[:, -lay.n_times:], axis=1) >= 0)     # times sorted


def assert_in_bounds(result):
    """SPEC: every decision value within its bounds (times in [0.1, 60] s), exactly."""
    lay = result.problem.layout
    low = np.argwhere(result.X < lay.lower)
    high = np.argwhere(result.X > lay.upper)
    assert len(low) == 0 and len(high) == 0, (
        f"members outside the bounds: {[(int(i), int(j), float(result.X[i, j])) for i, j in np.vstack([low, high])]}")


def assert_dense_feasible(result):
    """Every member certified with the numbers the result reports, and a plain 1 kHz sampling
    (independent of the certification grid) finds no limit exceeded."""
    problem = result.problem
    for i, x in enumerate(result.X):
        cert = certify_x(problem, x)
        assert cert.passed, f"member {i} is not certified: {cert.bound}"
        np.testing.assert_array_equal(cert.evaluation.F[0], result.evaluation.F[i])
        np.testing.assert_array_equal(cert.evaluation.utilisation[0], result.evaluation.utilisation[i])
        np.testing.assert_array_equal(cert.bound, result.certified[i])
        ev = problem.evaluate_dense(x, rate=1000.0, min_samples=2000)
        assert np.all(ev.utilisation[0] <= cert.bound * (1 + 1e-12)), (i, ev.utilisation, cert.bound)


# ---------------------------------------------------------------------------------------------
# the front


@pytest.mark.parametrize("name", ["aia_w1", "nsga2_w2", "aia_refined"])
def test_front_is_nondominated_and_feasible(name, request):
    result = request.getfixturevalue(name)
    assert_front_contract(result)
    assert result.algorithm == name.split("_")[0]
    assert result.evaluations >= POP * (GENS + 1) * (0.5 if result.algorithm == "nsga2" else 1)


@pytest.mark.parametrize("name", ["aia_w1", "nsga2_w2", "aia_refined"])
def test_every_member_is_within_the_decision_bounds(name, request):
    assert_in_bounds(request.getfixturevalue(name))


@pytest.mark.parametrize("name", ["aia_w1", "aia_refined"])
def test_every_member_passes_the_dense_check(name, request):
    assert_dense_feasible(request.getfixturevalue(name))


def test_same_seed_same_front_with_one_or_two_workers(aia_w1, aia_w2):
    assert_same_result(aia_w1, aia_w2)


def test_another_seed_gives_another_search(aia_w1):
    other = plan(small("aia").with_optimizer(seed=SEED + 1, generations=0), None, workers=1)
    assert not np.array_equal(other.search_X, aia_w1.search_X)


# ---------------------------------------------------------------------------------------------
# interruption and resume


def interrupt_at(generation):
    def progress(record):
        if record.get("generation") == generation and "stage" not in record:
            raise KeyboardInterrupt
    return progress


@pytest.mark.parametrize("algorithm, workers, baseline", [("aia", (1, 2), "aia_w1"),
                                                          ("nsga2", (2, 1), "nsga2_w2")])
def test_interrupted_and_resumed_equals_uninterrupted(algorithm, workers, baseline, tmp_path,
                                                      request):
    config = small(algorithm)
    with pytest.raises(Interrupted) as info:
        plan(config, tmp_path, progress=interrupt_at(INTERRUPT_AT), workers=workers[0])
    assert info.value.generation == INTERRUPT_AT
    assert info.value.path == tmp_path / checkpoint.FILENAME
    header = json.loads((tmp_path / checkpoint.FILENAME).read_bytes().partition(b"\n")[0])
    assert header["generation"] == INTERRUPT_AT
    seen = []
    resumed = plan(config, tmp_path, resume=True, progress=seen.append, workers=workers[1])
    gens = [r["generation"] for r in seen if "stage" not in r]
    assert gens == list(range(INTERRUPT_AT, GENS + 1))      # continues, does not start over
    assert_same_result(resumed, request.getfixturevalue(baseline))
    # its timings are the resuming process's, and it says so (a trial read "16040
    # evaluations in 2.1 s" of a run that had searched for minutes before)
    assert resumed.resumed_at == INTERRUPT_AT
    assert request.getfixturevalue(baseline).resumed_at is None
    from hexaplan.cli import _resumed_words
    from hexaplan.output import summary

    info = summary(resumed)
    assert info["resumed_at_generation"] == INTERRUPT_AT
    assert _resumed_words(info) == (f" (this process's: resumed at generation {INTERRUPT_AT}, "
                                    "the time before is not counted)")
    assert "resumed_at_generation" not in summary(request.getfixturevalue(baseline))


class RandomSearch:
    """The plainest search, as a module of one's own would add it
    (:mod:`hexaplan.optimize.algorithms`): a fresh uniform sample of the decision bounds each
    generation; the best set is the constrained non-dominated set of all it has seen."""

    name = "random"

    def __init__(self, problem, population, rng, evaluate):
        self.problem, self.population, self.rng, self._evaluate = problem, population, rng, evaluate
        self.generation = self.evaluations = 0
        self.X, self.ev = None, problem.empty()

    @classmethod
    def from_config(cls, problem, config, rng, evaluate):
        return cls(problem, config.optimizer.population, rng, evaluate)

    def _sample_and_keep(self):
        lay = self.problem.layout
        X = lay.lower + self.rng.random((self.population, lay.n_var)) * (lay.upper - lay.lower)
        ev = self._evaluate(X)
        self.evaluations += len(X)
        if self.X is not None:
            X = np.vstack([self.X, X])
            ev = self.problem.evaluation(*(np.vstack([a, b]) for a, b in (
                (self.ev.F, ev.F), (self.ev.utilisation, ev.utilisation),
                (self.ev.energies, ev.energies))))
        best = np.flatnonzero(pareto.constrained_ranks(ev.F, ev.violation,
                                                       self.problem.log_objectives) == 0)
        self.X, self.ev = X[best], ev.take(best)

    def start(self):
        self._sample_and_keep()
        self.generation = 0

    def step(self):
        self._sample_and_keep()
        self.generation += 1

    def front(self):
        return self.X.copy(), self.ev

    def state(self):
        return {"generation": self.generation, "evaluations": self.evaluations,
                "rng": self.rng.bit_generator.state, "X": self.X}

    def restore(self, state):
        self.rng.bit_generator.state = state["rng"]
        X = np.asarray(state["X"], dtype=float)
        self.X, self.ev = X, self._evaluate(X)
        self.generation, self.evaluations = int(state["generation"]), int(state["evaluations"])


def test_an_optimiser_of_one_s_own_is_one_class_and_one_registry_entry(tmp_path, monkeypatch):
    """An optimiser registered at run time (``ALGORITHMS[name] = "module:Class"``) is accepted by
    the config and ``--algorithm``, planned, checkpointed and resumed by the same loop: the
    same front with one or two processes, and an interrupted and resumed run equals an
    uninterrupted one."""
    from hexaplan.cli import build_parser
    from hexaplan.optimize.algorithms import ALGORITHMS, algorithm_names

    monkeypatch.setitem(ALGORITHMS, "random", f"{__name__}:RandomSearch")
    assert algorithm_names()[-1] == "random"
    assert build_parser().parse_args(["plan", "--algorithm", "random"]).algorithm == "random"
    config = small("random")
    one = plan(config, None, workers=1)
    assert one.algorithm == "random" and one.evaluations == POP * (GENS + 1)
    assert_front_contract(one)
    assert_same_result(one, plan(config, None, workers=2))
    with pytest.raises(Interrupted):
        plan(config, tmp_path, progress=interrupt_at(INTERRUPT_AT), workers=2)
    assert_same_result(plan(config, tmp_path, resume=True, workers=1), one)
    # a config file names it like the shipped ones; unregistered, it is refused naming them
    text = shipped_config_text().replace('algorithm = "aia"', 'algorithm = "random"')
    assert parse_config(text, "mine.toml").optimizer.algorithm == "random"
    monkeypatch.delitem(ALGORITHMS, "random")
    with pytest.raises(UserError, match=r"^mine\.toml: optimizer\.algorithm must be one of "
                                        r"'aia', 'nsga2', got 'random'$"):
        parse_config(text, "mine.toml")


class _InterruptingPool(run_module.Pool):
    """A Pool whose evaluate() raises KeyboardInterrupt once, in the middle of a generation
    (as a Ctrl-C during evaluation would)."""

    armed = False

    def evaluate(self, X):
        if _InterruptingPool.armed:
            _InterruptingPool.armed = False
            raise KeyboardInterrupt
        return super().evaluate(X)


def stop_before_refinement(record):
    if "stage" in record:
        raise KeyboardInterrupt


def search_state(path):
    """(generation, state, history) of a checkpoint file, read without identity checks."""
    header, _, body = Path(path).read_bytes().partition(b"\n")
    payload = checkpoint.unpack(body)
    return json.loads(header)["generation"], payload["state"], payload["history"]


def assert_same_state(a, b):
    assert a[0] == b[0]
    sa, sb = a[1], b[1]
    assert sa.keys() == sb.keys()
    for k in sa:
        if isinstance(sa[k], np.ndarray):
            np.testing.assert_array_equal(sa[k], sb[k])
        else:
            assert sa[k] == sb[k], k
    assert a[2] == b[2]


@pytest.mark.parametrize("algorithm", ["aia", "nsga2"])
def test_interrupt_in_the_middle_of_a_generation_resumes_exactly(algorithm, tmp_path,
                                                                  monkeypatch):
    """Ctrl-C inside an evaluation (not between generations): the checkpoint holds the last
    completed generation, and the resumed search ends in the uninterrupted search's state.
    (Both runs stop at the refinement stage: the search state is what is compared.)"""
    config = small(algorithm)
    fresh, cut = tmp_path / "fresh", tmp_path / "cut"
    with pytest.raises(Interrupted):
        plan(config, fresh, progress=stop_before_refinement, workers=1)

    monkeypatch.setattr(run_module, "Pool", _InterruptingPool)

    def arm(record):
        if record.get("generation") == INTERRUPT_AT:
            _InterruptingPool.armed = True      # the next evaluation (generation 3) fails
    with pytest.raises(Interrupted) as info:
        plan(config, cut, progress=arm, workers=1)
    assert info.value.generation == INTERRUPT_AT
    assert search_state(cut / checkpoint.FILENAME)[0] == INTERRUPT_AT
    with pytest.raises(Interrupted):
        plan(config, cut, resume=True, progress=stop_before_refinement, workers=1)
    assert_same_state(search_state(cut / checkpoint.FILENAME),
                      search_state(fresh / checkpoint.FILENAME))


def test_interrupt_during_certification_resumes_to_the_same_front(tmp_path, aia_w1):
    def progress(record):
        if record.get("stage") == "certify":
            raise KeyboardInterrupt
    with pytest.raises(Interrupted) as info:
        plan(small("aia"), tmp_path, progress=progress, workers=1)
    assert info.value.generation == GENS          # the search was complete and checkpointed
    seen = []
    resumed = plan(small("aia"), tmp_path, resume=True, progress=seen.append, workers=1)
    assert [r["generation"] for r in seen if "stage" not in r] == [GENS]   # no search redone
    assert_same_result(resumed, aia_w1)


def test_an_interrupted_refinement_keeps_its_finished_sub_problems(tmp_path, aia_refined,
                                                                   cheap_refinement):
    """Interrupted after 2 refinement sub-problems: the checkpoint keeps them, --resume starts
    the refinement at 2 of its total (nothing redone) and ends on the uninterrupted front."""
    config = small("aia", refine=True, refine_iterations=10)

    def progress(record):
        if record.get("stage") == "refine" and record.get("done") == 2:
            raise KeyboardInterrupt
    with pytest.raises(Interrupted) as info:
        plan(config, tmp_path, progress=progress, workers=2)
    assert info.value.generation == GENS
    # a resume interrupted again before it finishes a sub-problem keeps the two too (it wrote
    # the search's checkpoint again, without them, when the generations were not a multiple
    # of checkpoint_every: a trial's next resume redid the whole refinement)
    assert GENS % config.optimizer.checkpoint_every

    def at_its_start(record):
        if record.get("stage") == "refine":
            raise KeyboardInterrupt
    with pytest.raises(Interrupted):
        plan(config, tmp_path, resume=True, progress=at_its_start, workers=1)
    seen = []
    resumed = plan(config, tmp_path, resume=True, progress=seen.append, workers=1)
    refine = [r for r in seen if r.get("stage") == "refine"]
    assert refine[0]["done"] == 2 and refine[-1]["done"] == refine[-1]["total"] > 2
    assert resumed.refined == aia_refined.refined
    assert_same_result(resumed, aia_refined)
    # stored sub-problems serve only the same sub-problems (their digest): another seed
    # motion, duration or setting is another key
    tasks = refinement_tasks(resumed.problem, resumed.search_X[:3],
                             resumed.search_evaluation.F[:3], resumed.task.min_time,
                             RefineSettings(maxiter=10))
    key = run_module._refinement_key(tasks)
    nudged = [(fn, tuple(a + 1e-12 if isinstance(a, np.ndarray) else a for a in args))
              for fn, args in tasks]
    assert run_module._refinement_key(nudged) != key
    assert run_module._refinement_key(tasks[:-1]) != key
    assert run_module._refinement_key(list(tasks)) == key


def _pool_interrupted_as_it_closes(monkeypatch):
    """Make the run's worker pool raise KeyboardInterrupt once as it closes: a signal that
    comes after the certification, while the processes are stopped."""
    class Closing(run_module.Pool):
        raised = False

        def __exit__(self, *exc):
            super().__exit__(*exc)
            if not Closing.raised:
                Closing.raised = True
                raise KeyboardInterrupt
    monkeypatch.setattr(run_module, "Pool", Closing)


def test_a_signal_as_the_run_s_processes_close_keeps_the_checkpoint(tmp_path, aia_refined,
                                                                    cheap_refinement,
                                                                    monkeypatch, capsys):
    """A signal just after the certification said "interrupted while starting; the checkpoint
    is unchanged" (a trial hit it in 6 of 11 tries): now it says the search and refinement are
    in the checkpoint, and --resume ends on the uninterrupted front."""
    config = small("aia", refine=True, refine_iterations=10)
    _pool_interrupted_as_it_closes(monkeypatch)
    with pytest.raises(Interrupted) as info:
        plan(config, tmp_path, workers=2)
    assert info.value.generation == GENS and info.value.path == tmp_path / "checkpoint.bin"
    assert str(info.value).startswith("interrupted after certification, before the run was "
                                      f"written (the search and the refinement are in the "
                                      f"checkpoint, the certification starts again) after "
                                      f"generation {GENS}; the checkpoint ")
    seen = []
    resumed = plan(config, tmp_path, resume=True, progress=seen.append, workers=1)
    refine = [r for r in seen if r.get("stage") == "refine"]
    assert refine[0]["done"] == refine[0]["total"]          # nothing of it redone
    assert_same_result(resumed, aia_refined)
    # the command line: one line, status 130, the folder not yet written
    _pool_interrupted_as_it_closes(monkeypatch)
    out = tmp_path / "cli"
    assert main(["plan", "--out", str(out), "--generations", "1", "--population", "8",
                 "--no-refine", "--quiet", "--no-report"]) == 130
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "after certification, before the run was written" in err[0], err
    assert "continue with the same command and --resume" in err[0]
    assert (out / "checkpoint.bin").is_file() and not (out / "front.json").exists()


def test_a_finished_run_extended_by_resume_equals_the_longer_run(tmp_path, aia_w1):
    plan(small("aia").with_optimizer(generations=GENS - 2), tmp_path, workers=2)
    longer = plan(small("aia"), tmp_path, resume=True, workers=1)
    assert_same_result(longer, aia_w1)


def test_resuming_with_fewer_generations_than_the_checkpoint_is_refused(tmp_path):
    """The folder would record a budget of 2 generations beside a front searched for 4: the
    config it writes would not reproduce it. Refused in one line, the checkpoint untouched."""
    plan(small("aia").with_optimizer(generations=4), tmp_path, workers=1)
    ckpt = tmp_path / checkpoint.FILENAME
    before = ckpt.read_bytes()
    with pytest.raises(UserError, match="at generation 4, past the 2 generations asked for"):
        plan(small("aia").with_optimizer(generations=2), tmp_path, resume=True, workers=1)
    assert ckpt.read_bytes() == before


def test_sigterm_stops_the_run_with_a_valid_checkpoint(tmp_path):
    def progress(record):
        if record.get("generation") == 1 and "stage" not in record:
            os.kill(os.getpid(), signal.SIGTERM)
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(Interrupted) as info:
        plan(small("aia"), tmp_path, progress=progress, workers=2)
    assert info.value.generation == 1
    assert signal.getsignal(signal.SIGTERM) is before        # the handler is put back
    gen, state, history = search_state(tmp_path / checkpoint.FILENAME)
    assert gen == 1 and [h["generation"] for h in history] == [0, 1]


def test_interrupt_at_generation_zero_is_an_interruption(tmp_path):
    with pytest.raises(Interrupted):
        plan(small("aia"), tmp_path, progress=interrupt_at(0), workers=1)


# ---------------------------------------------------------------------------------------------
# checkpoints that must be refused


@pytest.fixture(scope="module")
def saved_checkpoint(tmp_path_factory):
    """A valid checkpoint of the small AIA run, interrupted at generation 1."""
    folder = tmp_path_factory.mktemp("ckpt")
    with pytest.raises(Interrupted):
        plan(small("aia"), folder, progress=interrupt_at(1), workers=1)
    return (folder / checkpoint.FILENAME).read_bytes()


def with_checkpoint(folder: Path, data: bytes) -> Path:
    path = folder / checkpoint.FILENAME
    path.write_bytes(data)
    return path


def refused(config, folder, *needles):
    path = folder / checkpoint.FILENAME
    before = path.read_bytes() if path.exists() else None
    with pytest.raises(UserError) as info:
        plan(config, folder, resume=True, workers=1)
    message = str(info.value)
    for needle in needles:
        assert needle in message, f"{needle!r} not in {message!r}"
    assert "\n" not in message
    if before is not None:
        assert path.read_bytes() == before, "a refused checkpoint was overwritten"
    return message


def test_a_valid_checkpoint_is_accepted(saved_checkpoint, tmp_path):
    with_checkpoint(tmp_path, saved_checkpoint)
    # generations, refine and checkpoint_every may change between the run and its resume
    config = small("aia").with_optimizer(generations=2, checkpoint_every=7)
    with pytest.raises(Interrupted) as info:
        plan(config, tmp_path, resume=True, progress=stop_before_refinement, workers=1)
    assert info.value.generation == 2


def test_damaged_checkpoint_is_refused(saved_checkpoint, tmp_path):
    data = bytearray(saved_checkpoint)
    at = data.index(b"\n") + 1 + (len(data) - data.index(b"\n")) // 2
    data[at] ^= 0x01
    with_checkpoint(tmp_path, bytes(data))
    msg = refused(small("aia"), tmp_path, "damaged", str(tmp_path / checkpoint.FILENAME))
    assert "digest" in msg


def test_truncated_checkpoint_is_refused(saved_checkpoint, tmp_path):
    with_checkpoint(tmp_path, saved_checkpoint[:-100])
    refused(small("aia"), tmp_path, "damaged")


@pytest.mark.parametrize("content", [b"", b"hello world\n", b"PK\x03\x04\x14\x00\x00\x00",
                                     b'{"magic": "something-else"}\n\x80\x05',
                                     b"\xff\xfe\x00garbage\nmore"])
def test_foreign_file_is_refused(content, tmp_path):
    with_checkpoint(tmp_path, content)
    refused(small("aia"), tmp_path, "not a hexaplan checkpoint")


def test_unsupported_checkpoint_version_is_refused(saved_checkpoint, tmp_path):
    line, _, body = saved_checkpoint.partition(b"\n")
    header = json.loads(line)
    header["version"] = 999
    with_checkpoint(tmp_path, json.dumps(header).encode() + b"\n" + body)
    refused(small("aia"), tmp_path, "format", "999")


def rewritten(saved: bytes, header_changes: dict | None = None, payload=None) -> bytes:
    """A checkpoint rebuilt with some header fields or its payload replaced, and a digest that
    matches (as a hand-edited file, or one from another program, would have)."""
    import hashlib

    line, _, body = saved.partition(b"\n")
    if payload is not None:
        body = payload if isinstance(payload, bytes) else json.dumps(payload).encode()
    header = json.loads(line) | {"payload_sha256": hashlib.sha256(body).hexdigest()}
    header |= header_changes or {}
    return json.dumps(header).encode() + b"\n" + body


@pytest.mark.parametrize("identity", [[1, 2], "aia", None, 7])
def test_checkpoint_with_a_malformed_header_is_refused(identity, saved_checkpoint, tmp_path):
    """A well-formed JSON header whose identity is not an object: refused, not a traceback."""
    with_checkpoint(tmp_path, rewritten(saved_checkpoint, {"identity": identity}))
    refused(small("aia"), tmp_path, str(tmp_path / checkpoint.FILENAME))


def test_checkpoint_whose_header_and_contents_disagree_is_refused(saved_checkpoint, tmp_path):
    """The header's generation is outside the payload's digest: a trial's edit of it was
    resumed (the payload's own generation was used, the messages told the header's)."""
    header = json.loads(saved_checkpoint.partition(b"\n")[0])
    with_checkpoint(tmp_path, rewritten(saved_checkpoint,
                                        {"generation": header["generation"] + 5}))
    refused(small("aia"), tmp_path, "header says generation")


@pytest.mark.parametrize("payload", [[1, 2, 3], {"history": []}, "state", b"PK\x03\x04junk",
                                     b"\x93NUMPY\x01\x00"])
def test_checkpoint_with_a_payload_of_the_wrong_shape_is_refused(payload, saved_checkpoint,
                                                                  tmp_path):
    with_checkpoint(tmp_path, rewritten(saved_checkpoint, payload=payload))
    refused(small("aia"), tmp_path, str(tmp_path / checkpoint.FILENAME))


@pytest.mark.parametrize("change, needle", [({"seed": SEED + 1}, "seed"),
                                            ({"population": POP + 2}, "population"),
                                            ({"algorithm": "nsga2"}, "algorithm"),
                                            ({"mutation": 0.3}, "optimizer.mutation: ")])
def test_checkpoint_of_another_run_is_refused(change, needle, saved_checkpoint, tmp_path):
    with_checkpoint(tmp_path, saved_checkpoint)
    refused(small("aia").with_optimizer(**change), tmp_path, "different run", needle)


def test_checkpoint_of_another_task_is_refused(saved_checkpoint, tmp_path):
    import dataclasses

    with_checkpoint(tmp_path, saved_checkpoint)
    config = small("aia")
    config = dataclasses.replace(config, limits=dataclasses.replace(config.limits, force=3400.0))
    refused(config, tmp_path, "different run",
            "(limits.force: 3500.0 in the checkpoint, 3400.0 now)")


@pytest.mark.parametrize("settings", [None, "not a table", {}])
def test_a_checkpoint_without_its_config_values_still_says_the_config_differs(
        settings, saved_checkpoint, tmp_path):
    """A checkpoint of an earlier release records no config values (or a hand-edited one bad
    ones): the refusal says the config differs, without naming keys it cannot know."""
    header = json.loads(saved_checkpoint.partition(b"\n")[0])
    assert header["settings"]["optimizer.mutation"] == small("aia").optimizer.mutation
    changes = {"settings": settings} if settings is not None else {}
    data = rewritten(saved_checkpoint, changes)
    if settings is None:
        line, _, body = data.partition(b"\n")
        data = json.dumps({k: v for k, v in json.loads(line).items() if k != "settings"}
                          ).encode() + b"\n" + body
    with_checkpoint(tmp_path, data)
    message = refused(small("aia").with_optimizer(mutation=0.3), tmp_path, "different run")
    assert "(config differs)" in message


def test_missing_checkpoint_is_refused(tmp_path):
    refused(small("aia"), tmp_path, "no checkpoint")
    with pytest.raises(UserError, match="output folder"):
        plan(small("aia"), None, resume=True, workers=1)


# ---------------------------------------------------------------------------------------------
# refinement


def test_refinement_returns_only_feasible_nondominated_points(aia_refined):
    assert aia_refined.refined > 0
    assert_front_contract(aia_refined)       # non-dominated; the dense check is tested above


def test_refinement_is_the_same_with_one_or_two_workers(aia_refined, cheap_refinement):
    again = plan(small("aia", refine=True, refine_iterations=10), None, workers=1)
    assert_same_result(again, aia_refined)
    assert again.refined == aia_refined.refined


def test_time_stretch_sweep_stays_within_the_time_bounds(problem):
    """refine.sweep stretches every shape to durations up to the largest allowed one (60 s);
    none of its rows may end past 60 s, not even by rounding (they are exported as is)."""
    from hexaplan.optimize.refine import sweep

    lay = problem.layout
    rng = np.random.default_rng(0)
    X = lay.lower + rng.random((200, problem.n_var)) * (lay.upper - lay.lower)
    out = sweep(problem, X, 9.745, 48)
    assert len(out) > 0
    over = out[:, -lay.n_times:] > lay.upper[-1]
    assert not over.any(), (f"{int(over.any(axis=1).sum())} of {len(out)} swept rows end past "
                            f"{lay.upper[-1]:g} s, e.g. at {out[over.any(axis=1)][0, -1]!r} s")
    assert np.all(out >= lay.lower)


def test_jerk_limited_seed_is_the_timed_straight_path(problem):
    """The fastest-motion seed: in the bounds, rest to rest, on the straight path, as long as
    ruckig's profile of the most demanding leg (at least the floor), and nearly that fast: its
    leg velocity reaches the limit and none exceeds it by much."""
    from hexaplan.optimize.refine import jerk_limited_seed
    from hexaplan.task import analyse_task
    from hexaplan.trajectory import decode, uniform_samples

    lay = problem.layout
    floor = analyse_task(load_config(), problem.mechanism).min_time
    x = jerk_limited_seed(problem, float(lay.upper[-1]))
    assert x is not None and np.all(x >= lay.lower) and np.all(x <= lay.upper)
    assert floor <= x[-1] <= 1.05 * floor
    spline = decode(lay, x)
    prof = problem.profile(spline, uniform_samples(spline, 200.0))
    pose = prof.pose[0, :, 0, :]
    np.testing.assert_allclose(pose[0], lay.start, atol=1e-12)
    np.testing.assert_allclose(pose[-1], lay.goal, atol=1e-12)
    # on the straight line: every pose is start + u (goal - start) for one u
    delta = lay.goal - lay.start
    u = (pose - lay.start) @ delta / (delta @ delta)
    assert np.abs(pose - lay.start - u[:, None] * delta).max() <= 1e-3 * np.abs(delta).max()
    speed = np.abs(prof.lengths[0, :, 1, :]).max() / problem.constraint("velocity").limit
    assert 0.95 <= speed <= 1.1


def test_smoothest_seed_is_the_bang_bang_move_on_the_straight_path(problem):
    """The smallest-jerk seed: rest to rest, on the straight path, and its peak leg jerk close
    to the bang-bang bound 32 D / T^3 of the longest leg travel."""
    from hexaplan.optimize.refine import smoothest_seed
    from hexaplan.trajectory import decode, uniform_samples

    lay = problem.layout
    x = smoothest_seed(problem, 60.0)
    assert np.all(x >= lay.lower) and np.all(x <= lay.upper) and x[-1] == 60.0
    spline = decode(lay, x)
    prof = problem.profile(spline, uniform_samples(spline, 50.0))
    np.testing.assert_allclose(prof.pose[0, [0, -1], 0, :], [lay.start, lay.goal], atol=1e-12)
    travel = np.abs(prof.lengths[0, -1, 0, :] - prof.lengths[0, 0, 0, :]).max()
    floor = 32 * travel / 60.0 ** 3
    jerk = np.abs(prof.lengths[0, :, 3, :]).max()
    assert floor <= jerk <= 1.6 * floor


def test_jerk_limited_seed_needs_the_rate_limits(problem):
    from dataclasses import replace as dc_replace

    from hexaplan.optimize.refine import jerk_limited_seed

    no_jerk = dc_replace(problem, constraints=tuple(c for c in problem.constraints if c.key != "jerk"))
    assert jerk_limited_seed(no_jerk, 60.0) is None
    assert jerk_limited_seed(problem, 1.0) is None            # longer than the largest duration


def test_refinement_never_loses_hypervolume(aia_refined, aia_w1):
    hv_refined = pareto.hypervolume(aia_refined.evaluation.objectives_out, aia_refined.box)
    hv_search = pareto.hypervolume(aia_w1.evaluation.objectives_out, aia_w1.box)
    assert aia_refined.box == aia_w1.box and 0.0 <= hv_search <= hv_refined <= 1.0
    np.testing.assert_array_equal(aia_refined.search_X, aia_w1.search_X)   # same search
    assert hv_refined >= hv_search
    # and it moves the extremes towards the floors
    F, G = aia_refined.evaluation.objectives_out, aia_w1.evaluation.objectives_out
    assert F[:, 0].min() <= G[:, 0].min() and F[:, 2].min() <= G[:, 2].min()


# ---------------------------------------------------------------------------------------------
# the command


def cli_plan(out: Path) -> int:
    return main(["plan", "--out", str(out), "--generations", "3", "--population", "20",
                 "--quiet"])


@pytest.mark.parametrize("no_report", [False, True], ids=["report", "no-report"])
def test_the_report_layer_warms_up_after_the_search_and_before_any_fork(tmp_path, monkeypatch,
                                                                        no_report):
    """``hexaplan plan`` imports the report layer in a thread once the search is over (its own
    process only waits on the workers then), and that thread has ended before the run folder
    is written (which forks); with --no-report there is nothing to warm up."""
    import threading

    import hexaplan.cli
    import hexaplan.output
    import hexaplan.report

    seen = []
    monkeypatch.setattr(hexaplan.report, "warm_up",
                        lambda: seen.append(("warm", threading.current_thread().name)))
    real = hexaplan.output.write_run

    def write_run(*args, **kwargs):
        seen.append(("write", [t.name for t in threading.enumerate() if t.name.startswith("hexaplan")]))
        return real(*args, **{**kwargs, "trajectories": False})      # (the 1 kHz CSVs: slow)

    monkeypatch.setattr(hexaplan.output, "write_run", write_run)
    monkeypatch.setattr(hexaplan.cli, "_build_report", lambda out, records=None, **kw: None)
    # without refinement the search is followed by the certification stage alone
    argv = ["plan", "--out", str(tmp_path / "run"), "--generations", "1", "--population", "8",
            "--no-refine", "--quiet"] + (["--no-report"] if no_report else [])
    assert main(argv) == 0
    assert seen == ([] if no_report else [("warm", "hexaplan-report-warm-up")]) + [("write", [])]


@pytest.fixture(scope="module")
def cli_runs(tmp_path_factory):
    """Two identical ``hexaplan plan`` runs, without their figures and report.html (several
    seconds each; only the run files are looked at here: the report of a plan's own records is
    test_report's, and the guide's full default plan, run by the slow suite, draws its own).
    The second leaves out the 1 kHz trajectory CSVs, as a batch's runs do (formatting them is
    the slow part of writing a run): only its front files are compared, and select reads them."""
    import hexaplan.cli
    import hexaplan.output

    real = hexaplan.output.write_run
    outs = []
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(run_module, "RefineSettings", cheap_settings)
        mp.setattr(hexaplan.cli, "_build_report", lambda out, records=None, **kw: None)
        for k in range(2):
            if k == 1:
                mp.setattr(hexaplan.output, "write_run",
                           lambda *args, **kw: real(*args, **{**kw, "trajectories": False}))
            out = tmp_path_factory.mktemp(f"cli{k}") / "run"
            assert cli_plan(out) == 0
            outs.append(out)
    assert (outs[0] / "trajectories" / "min_time.csv").is_file()
    assert not (outs[1] / "trajectories" / "min_time.csv").exists()
    return outs


def test_cli_plan_writes_the_run_folder(cli_runs):
    out = cli_runs[0]
    for name in ("front.csv", "front.json", "summary.json", "config.toml", "history.csv",
                 "checkpoint.bin"):
        assert (out / name).is_file(), name
    for stem in ("min_time", "min_energy", "min_jerk"):
        for ext in ("csv", "json"):
            assert (out / "trajectories" / f"{stem}.{ext}").is_file(), f"{stem}.{ext}"
    assert not list(out.rglob("*.tmp")), "a temporary file was left behind"

    problem = make_problem(load_config())
    with open(out / "front.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    header = rows[0]
    assert header == front_header(problem)
    body = np.array(rows[1:], dtype=float)
    front = json.loads((out / "front.json").read_text())
    assert len(body) == len(front) > 0
    F = body[:, :3]
    np.testing.assert_array_equal(pareto.nondominated(pareto.search_objectives(F)),
                                  np.arange(len(F)))

    def columns(prefix):
        return body[:, [header.index(f"{prefix}_{k}") for k in problem.names]]

    util, certified = columns("util"), columns("certified")
    assert np.all(util <= 1.0)
    assert all(max(s["certified_utilisation"].values()) <= 1.0 for s in front)
    # SPEC's layout by position: three objectives, the five actuator utilisations, the 36
    # decision values (control points 3..7, then the six time values); added columns after
    assert header[3:8] == [f"util_{k}" for k in ("stroke", "velocity", "acceleration", "jerk",
                                                  "force")]
    assert header[8] == "d3_x_mm" and header[43] == "time6_s"
    for row, s in zip(body, front):
        np.testing.assert_allclose(row[8:38].reshape(5, 6), s["control_points"], rtol=1e-12)
        # SPEC's decoding, a plain sort (the largest is t_f), gives the knots the motion has
        times = np.sort(row[38:44])
        assert times[:-1].tolist() == s["knots"] and times[-1] == s["duration"]
    # the last columns are the certified bounds, each at least the sampled peak
    assert header[-len(problem.names):] == [f"certified_{k}" for k in problem.names]
    np.testing.assert_array_equal(certified, [[s["certified_utilisation"][k] for k in problem.names]
                                              for s in front])
    np.testing.assert_array_equal(util, [[s["utilisation"][k] for k in problem.names]
                                         for s in front])
    assert np.all(certified >= util) and np.all(certified <= 1.0)
    np.testing.assert_allclose(F[:, 0], [s["duration"] for s in front], rtol=1e-12)

    summary = json.loads((out / "summary.json").read_text())
    assert summary["population"] == 20 and summary["generations"] == 3
    assert summary["algorithm"] == "aia" and summary["front_size"] == len(front)
    box = summary["hypervolume_box"]
    assert summary["hypervolume"] == pytest.approx(pareto.hypervolume(F, box), rel=1e-12)
    assert 0.0 <= summary["hypervolume"] <= 1.0
    assert len(summary["reference"]["points"]) == len(reference_points(load_config()))
    assert summary["extremes"]["min_time"]["time_s"] == pytest.approx(F[:, 0].min())

    config = load_config(out / "config.toml")
    assert config.optimizer.generations == 3 and config.optimizer.population == 20
    assert config == load_config().with_optimizer(generations=3, population=20)

    for stem, k in (("min_time", 0), ("min_energy", 1), ("min_jerk", 2)):
        with open(out / "trajectories" / f"{stem}.csv", newline="") as fh:
            reader = csv.reader(fh)
            assert next(reader) == TRAJECTORY_COLUMNS
            table = np.array(list(reader), dtype=float)
        sol = json.loads((out / "trajectories" / f"{stem}.json").read_text())
        assert sol["objectives"][["time_s", "energy_J", "max_jerk_mm_s3"][k]] == pytest.approx(
            F[:, k].min(), rel=1e-9)
        assert load_config(out / "config.toml") == load_config().with_optimizer(
            generations=3, population=20)
        assert "config" in sol and len(sol["config_digest"]) == 64
        assert table[-1, 0] == pytest.approx(sol["duration"], abs=1e-3)
        assert len(table) >= 2000


def test_cli_front_is_byte_identical_across_runs(cli_runs):
    a, b = cli_runs
    assert (a / "front.csv").read_bytes() == (b / "front.csv").read_bytes()
    assert (a / "front.json").read_bytes() == (b / "front.json").read_bytes()


@pytest.mark.parametrize("extra, needle", [([], "damaged"), (["--seed", "9"], "seed")])
def test_cli_refuses_a_bad_checkpoint_with_status_2(extra, needle, saved_checkpoint, tmp_path,
                                                    capsys):
    data = bytearray(saved_checkpoint)
    if needle == "damaged":
        data[-1] ^= 0xFF
    with_checkpoint(tmp_path, bytes(data))
    args = ["plan", "--out", str(tmp_path), "--population", str(POP), "--seed", str(SEED),
            "--generations", str(GENS), "--no-refine", "--resume", "--quiet"]
    capsys.readouterr()
    assert main(args + extra) == 2
    err = capsys.readouterr().err
    assert err.startswith("hexaplan: error: ") and err.count("\n") == 1, err
    assert needle in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == [checkpoint.FILENAME]   # nothing written


# ---------------------------------------------------------------------------------------------
# choosing a member of the front


FRONT = np.array([[10.0, 700.0, 100.0],
                  [12.0, 560.0, 10.0],
                  [20.0, 540.0, 1.0],
                  [40.0, 600.0, 0.05],
                  [10.0, 650.0, 120.0]])


@pytest.mark.parametrize("kind, expected", [("min-time", 4), ("min-energy", 2), ("min-jerk", 3)])
def test_choose_extremes(kind, expected):
    assert choose(FRONT, kind) == expected


def test_choose_extreme_ties_are_broken_by_the_next_objectives():
    F = np.array([[10.0, 600.0, 5.0], [10.0, 600.0, 4.0], [10.0, 590.0, 9.0]])
    assert choose(F, "min-time") == 2
    F = np.array([[10.0, 600.0, 5.0], [10.0, 600.0, 4.0]])
    assert choose(F, "min-time") == 1
    assert choose(F, "min-energy") == 1


def test_the_least_energy_among_energies_that_tie_is_the_fastest():
    """Energies within 1e-6 of the least are a tie, as the final front has them: the least
    energy was picked on its last digits alone, 8.26 s where a 2.12 s member needed 158.2153
    J to the same 1e-6 (a trial of a new machine); the next objectives decide, time first. A
    difference above the tie still decides, and a time tie stays exact."""
    e = 158.2153
    F = np.array([[8.26, e, 4986.0], [2.12, e * (1 + 0.9e-6), 47.7], [4.24, e * (1 + 1e-5), 30.0],
                  [2.12, e * (1 + 0.5e-6), 40.0]])
    assert choose(F, "min-energy") == 3
    assert choose(F[:3], "min-energy") == 1
    assert choose(F[[0, 2]], "min-energy") == 0
    assert choose(np.array([[10.0, 1.0, 2.0], [10.0 + 1e-9, 0.5, 1.0]]), "min-time") == 0
    net = np.array([[5.0, -100.0, 1.0], [3.0, -100.0 + 5e-5, 2.0]])   # a net energy below 0
    assert choose(net, "min-energy") == 1


def test_choose_knee_is_nearest_the_normalised_ideal_point():
    i = choose(FRONT, "knee")
    # normalised (t, E, log10 jerk): member 1 (0.07, 0.13, 0.67), distance 0.69; member 2
    # (0.33, 0, 0.38), distance 0.51; the others are farther
    assert i == 2
    # by hand: normalise time, energy and log10 jerk over the front
    N = FRONT.copy()
    N[:, 2] = np.log10(N[:, 2])
    N = (N - N.min(0)) / (N.max(0) - N.min(0))
    assert i == int(np.argmin(np.linalg.norm(N, axis=1)))


def test_choose_weights():
    kind, w = parse_choice("weights=1,0,0")
    assert kind == "weights"
    np.testing.assert_array_equal(w, [1.0, 0.0, 0.0])
    assert FRONT[choose(FRONT, kind, w), 0] == FRONT[:, 0].min()
    assert choose(FRONT, *parse_choice("weights=0,1,0")) == 2
    assert choose(FRONT, *parse_choice("weights=0,0,2.5")) == 3
    # weights need not sum to one: scaling them changes nothing
    assert choose(FRONT, *parse_choice("weights=1,2,3")) == choose(FRONT, *parse_choice("weights=2,4,6"))
    # nor does the largest finite scale (it overflowed, with numpy warnings on stderr)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert choose(FRONT, *parse_choice("weights=1e308,1e308,1e308")) == \
            choose(FRONT, *parse_choice("weights=1,1,1"))


def test_choose_on_a_single_member_and_an_empty_front():
    one = FRONT[:1]
    for kind in CHOICES:
        assert choose(one, kind) == 0
    assert choose(one, *parse_choice("weights=1,1,1")) == 0
    with pytest.raises(UserError, match="empty"):
        choose(np.zeros((0, 3)), "knee")


def test_parse_choice_accepts_every_named_choice():
    for kind in CHOICES:
        assert parse_choice(kind) == (kind, None)
    assert set(CHOICES) == {"min-time", "min-energy", "min-jerk", "knee"}


def test_parse_choice_takes_the_extremes_as_the_run_files_name_them():
    assert parse_choice("min_time") == ("min-time", None)
    assert parse_choice("min_jerk") == ("min-jerk", None)


@pytest.mark.parametrize("text", ["", "fastest", "MIN-TIME", " min-time", "min__time", "knee ",
                                  "weights=", "weights=1,2", "weights=1,2,3,4", "weights=a,b,c",
                                  "weights=-1,1,1", "weights=0,0,0", "weights=nan,1,1",
                                  "weights=inf,1,1", "weight=1,1,1"])
def test_parse_choice_rejects_bad_input(text):
    with pytest.raises(UserError) as info:
        parse_choice(text)
    message = str(info.value)
    assert "--by" in message and repr(text) in message


# ---------------------------------------------------------------------------------------------
# slow: full refinement settings, and the default-budget regression against the paper


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["aia", "nsga2"])
def test_full_refinement_is_feasible_and_never_loses_hypervolume(algorithm, aia_w1, nsga2_w2):
    refined = cached_plan(f"{algorithm}_full_refine", small(algorithm, refine=True), workers=2)
    pure = aia_w1 if algorithm == "aia" else nsga2_w2
    assert_front_contract(refined)
    assert_dense_feasible(refined)
    assert pareto.hypervolume(refined.evaluation.objectives_out, refined.box) >= pareto.hypervolume(
        pure.evaluation.objectives_out, pure.box)


@pytest.mark.slow
@pytest.mark.parametrize("algorithm", ["aia", "nsga2"])
def test_full_refinement_stays_within_the_decision_bounds(algorithm):
    assert_in_bounds(cached_plan(f"{algorithm}_full_refine", small(algorithm, refine=True),
                                 workers=2))


@pytest.mark.slow
def test_default_plan_matches_the_paper(tmp_path):
    out = tmp_path / "run"
    assert main(["plan", "--out", str(out), "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["population"] == 180 and summary["generations"] == 500
    with open(out / "front.csv", newline="") as fh:
        body = np.array(list(csv.reader(fh))[1:], dtype=float)
    F = body[:, :3]
    n_util = len(summary["constraints"])
    assert np.all(body[:, -n_util:] <= 1.0)         # the certified utilisations
    np.testing.assert_array_equal(pareto.nondominated(pareto.search_objectives(F)),
                                  np.arange(len(F)))
    assert len(F) >= 100
    assert F[:, 0].min() <= 9.94                      # within 2 % of the 9.745 s floor
    assert F[:, 2].min() <= 0.0215
    matches = dominating_members(F, reference_points(load_config()))
    assert all(m is not None for m in matches), [i + 1 for i, m in enumerate(matches) if m is None]
    assert all(entry["matched_by"] is not None for entry in summary["reference"]["points"])


@pytest.mark.slow
def test_default_study_with_eight_free_control_points_comes_within_1_percent(tmp_path):
    """More free control points reach closer to the floor: within 1 % (9.84 s) with 8."""
    text = shipped_config_text().replace("free_control_points = 5", "free_control_points = 8")
    assert "free_control_points = 8" in text
    cfg = tmp_path / "eight.toml"
    cfg.write_text(text, encoding="utf-8")
    out = tmp_path / "run"
    assert main(["plan", "--config", str(cfg), "--out", str(out), "--quiet", "--no-report"]) == 0
    with open(out / "front.csv", newline="") as fh:
        F = np.array(list(csv.reader(fh))[1:], dtype=float)[:, :3]
    assert F[:, 0].min() <= 9.84
    assert F[:, 2].min() <= 0.0215


def test_fork_map_gives_the_serial_results_in_order_and_passes_errors_on():
    from hexaplan.optimize.parallel import fork_map

    data = np.arange(7.0)
    square = lambda i: float(data[i]) ** 2  # noqa: E731 (a closure: it could not be pickled)
    assert fork_map(square, range(7), workers=2) == fork_map(square, range(7), workers=1) \
        == [float(i) ** 2 for i in range(7)]

    def fail(i):
        if i == 3:
            raise UserError("item 3 is bad")
        return i

    with pytest.raises(UserError, match="item 3 is bad"):
        fork_map(fail, range(5), workers=2)


# ---------------------------------------------------------------------------------------------
# energies within rounding are ties


def test_dominated_within_takes_differences_inside_the_tolerance_as_ties():
    S = np.array([[1.0, 10.0, 0.0], [2.0, 10.0 - 1e-9, 0.0], [3.0, 9.0, 0.0], [1.0, 10.0, 0.0]])
    tol = np.array([0.0, 1e-6, 0.0])
    assert list(pareto.nondominated(S)) == [0, 1, 2, 3]            # strictly, all four are kept
    # row 1 is only "better" than row 0 by 1e-9 J; rows 0 and 3 are equal (neither dominates)
    assert list(pareto.dominated_within(S, tol)) == [False, True, False, False]



def test_the_final_front_reads_each_objective_s_tie():
    """The final front drops a member whose only advantage lies within its objective's tie:
    the energy's 1e-6 of the value, an own objective's tie too (on a log scale as a fraction
    of its value as well), and nothing where the ties are 0."""
    from dataclasses import replace

    from hexaplan.objectives import ENERGY_TIE, make_objectives

    objs = make_objectives()
    F = np.array([[10.0, 600.0, 5.0], [11.0, 600.0 * (1 - 0.5 * ENERGY_TIE), 5.0],
                  [12.0, 590.0, 4.0]])
    assert list(pareto.final_front(F, objs)) == [0, 2]          # row 1: only 3e-4 J less
    F[1, 1] = 600.0 * (1 - 2 * ENERGY_TIE)
    assert list(pareto.final_front(F, objs)) == [0, 1, 2]       # beyond the tie: a trade-off
    exact = [replace(o, tie=0.0) for o in objs]
    F[1, 1] = 600.0 * (1 - 0.5 * ENERGY_TIE)
    assert list(pareto.final_front(F, exact)) == [0, 1, 2]
    jerk = objs[2]
    assert jerk.log                                               # the jerk is log-scaled
    loose = [objs[0], objs[1], replace(jerk, tie=0.01)]
    G = np.array([[10.0, 600.0, 5.0], [11.0, 600.0, 5.0 * (1 - 0.005)], [12.0, 590.0, 9.0]])
    assert list(pareto.final_front(G, objs)) == [0, 1, 2]
    assert list(pareto.final_front(G, loose)) == [0, 2]         # 0.5 % less jerk: within 1 %
    G[1, 2] = 5.0 * (1 - 0.02)
    assert list(pareto.final_front(G, loose)) == [0, 1, 2]
    G[2, 2] = np.inf                                              # an infinite value: no nan
    assert list(pareto.final_front(G, loose)) == [0, 1, 2]

LIFT = """
[mechanism]
name = "paired-joint hexapod, Z up"
euler = "xyz"
gravity = [0.0, 0.0, -9.81]
base_joints = [[295.442, 52.094, 0.0], [-102.606, 281.908, 0.0], [-192.836, 229.813, 0.0],
               [-192.836, -229.813, 0.0], [-102.606, -281.908, 0.0], [295.442, -52.094, 0.0]]
platform_joints = [[-79.488, -127.207, 0.0], [-70.421, -132.442, 0.0], [149.909, -5.235, 0.0],
                   [149.909, 5.235, 0.0], [-70.421, 132.442, 0.0], [-79.488, 127.207, 0.0]]
[mechanism.platform]
mass = 20.0
center_of_mass = [0.0, 0.0, 30.0]
inertia = [0.12, 0.12, 0.22]
[mechanism.lower_segment]
mass = 2.0
center_of_mass = 120.0
inertia = 0.01
[mechanism.upper_segment]
mass = 1.0
center_of_mass = 100.0
inertia = 0.004
[limits]
stroke = 100.0
velocity = 50.0
acceleration = 500.0
jerk = 10000.0
force = 1000.0
[task]
home = [0.0, 0.0, 400.0, 0.0, 0.0, 180.0]
start = [0.0, 0.0, 400.0, 0.0, 0.0, 180.0]
goal = [0.0, 0.0, 480.0, 0.0, 0.0, 180.0]
[trajectory]
time_bounds = [0.05, 5.0]
"""
"""A pure vertical lift of a light machine (from a user's trial): every motion of it needs the
same energy, m g h, to about 1e-12 of itself (slow, light, monotone: the power stays positive)."""


def test_a_pure_lift_has_no_member_that_wins_on_rounding_alone():
    """The front of the lift is the time-jerk trade-off: no member is kept only because its
    energy is lower in the last digits (before the energies were taken as ties within 1e-6,
    a third of this front was such members)."""
    from hexaplan.config import parse_config

    config = parse_config(LIFT, "lift.toml").with_optimizer(population=24, generations=8,
                                                            refine=False)
    result = plan(config, None, workers=1)
    F = result.evaluation.F
    assert len(F) > 3
    energy = F[:, 1]
    assert np.ptp(energy) <= 1e-6 * energy.max(), np.ptp(energy)
    t, j = F[:, 0], F[:, 2]
    for i in range(len(F)):
        beaten = (t <= t[i]) & (j <= j[i]) & ((t < t[i]) | (j < j[i]))
        assert not beaten.any(), (i, F[i], F[beaten][:3])


def test_two_weight_sets_select_into_two_files(cli_runs, tmp_path, capsys):
    """select --by weights=... without --out names the file by the (scaled) weights: a second
    set does not overwrite the first, and the same choice scaled (2,2,2) is the same file."""
    import shutil

    run = tmp_path / "run"
    shutil.copytree(cli_runs[1], run)
    for by in ("weights=1,1,1", "weights=1,0,3", "weights=2,2,2"):
        assert main(["select", str(run), "--by", by]) == 0, capsys.readouterr().err
    names = sorted(p.name for p in run.glob("selected-*.json"))
    assert names == ["selected-weights-0.333333-0-1.json", "selected-weights-1-1-1.json"], names


def test_a_report_that_cannot_be_drawn_says_the_data_is_complete(tmp_path, capsys, monkeypatch):
    """A figures/ folder the user cannot write failed at the very end with only the file's
    name; the run's data is complete by then, and the message says how to draw it later."""
    import hexaplan.report

    def unwritable(out, records=None, progress=None):
        raise UserError(f"{out}/figures/pareto.png: cannot write: Permission denied")

    from hexaplan.config import default_config_text
    from tomltext import with_time_bound

    monkeypatch.setattr(hexaplan.report, "build_report", unwritable)
    out = tmp_path / "run"
    # motions of at most 20 s: at the default's 60 s the tiny search's 1 kHz tables were most
    # of the test (only the folder's completeness is looked at, not the motion)
    short = tmp_path / "short.toml"
    short.write_text(with_time_bound(default_config_text(), 20.0))
    assert main(["plan", "--config", str(short), "--out", str(out), "--population", "8",
                 "--generations", "1", "--no-refine", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert err == (f"hexaplan: error: {out}/figures/pareto.png: cannot write: Permission denied; "
                   f"the run's data files are complete, and `hexaplan report {out}` draws the "
                   "figures and report once that is mended")
    from hexaplan.rundir import check_complete

    check_complete(out)


def test_an_out_folder_that_cannot_be_created_is_named_so(tmp_path, capsys):
    """Under a file (or a read-only folder) the refusal said "cannot lock the run folder"."""
    (tmp_path / "afile").write_text("")
    out = tmp_path / "afile" / "run"
    assert main(["plan", "--out", str(out), "--population", "8", "--generations", "1",
                 "--quiet"]) == 2
    assert capsys.readouterr().err.strip() == (f"hexaplan: error: {out}: cannot create the run "
                                               f"folder: {tmp_path / 'afile'} is a file, not a "
                                               "folder")


def test_a_long_motions_trajectory_table_is_capped_not_gigabytes(tmp_path, monkeypatch):
    """A run folder's trajectory tables are at 1 kHz up to 200 s; a longer motion (a 1e4 s
    smoothest motion wrote 9.3 GB, a trial) gets MAX_TRAJECTORY_ROWS rows spread over it, and
    its solution file records the rate."""
    from hexaplan import output
    from hexaplan.output import write_run

    monkeypatch.setattr(output, "MAX_TRAJECTORY_ROWS", 20_000)      # 20 s at 1 kHz, kept small
    config = parse_config(shipped_config_text().replace("time_bounds = [0.1, 60.0]",
                                                        "time_bounds = [0.1, 45.0]"), "long.toml")
    result = plan(config.with_optimizer(population=POP, generations=2, seed=SEED, refine=False),
                  workers=1)
    folder = tmp_path / "run"
    write_run(result, folder)
    for name in ("min_time", "min_jerk"):
        meta = json.loads((folder / "trajectories" / f"{name}.json").read_text())
        duration = float(np.ravel(meta["duration"])[0])
        with open(folder / "trajectories" / f"{name}.csv") as fh:
            rows = sum(1 for line in fh if line[:1].isdigit())
        rate = meta["trajectory_csv"]["rate_hz"]
        assert meta["trajectory_csv"]["samples"] == rows
        times = np.loadtxt(folder / "trajectories" / f"{name}.csv", delimiter=",",
                           comments="#", usecols=0, skiprows=1)
        assert rate == pytest.approx(1.0 / np.diff(times).mean(), rel=1e-9)   # as written
        if duration * 1000 > 20_000:                               # the smoothest: 45 s
            assert rate == pytest.approx(20_000 / duration) and rows == 20_001
        else:
            assert rows == max(int(np.ceil(duration * 1000 - 1e-9)) + 1, 2000)
            assert rate >= 1000.0 * (1 - 1e-9)
