"""One planning run: search (AIA or NSGA-II), refinement, dense certification.

The loop owns progress, checkpoints and interruption; the algorithms are steppers with
``start``, ``step``, ``front``, ``state`` and ``restore``. The same config and seed give the
same front bit for bit, whether the run was interrupted and resumed or not: the state saved is
the state at the end of a generation (group, memory and the random generator's state), and
every later stage is deterministic.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ..config import Config, config_dict, config_digest
from ..errors import Interrupted, UserError, option
from ..mechanism import build_mechanism
from ..problem import Evaluation, Problem, make_problem
from ..certify import certify_front, closest_failure
from ..signals import interruptible
from ..task import TaskReport, analyse_task, hypervolume_box, validate_task
from . import checkpoint
from .algorithms import make_stepper
from .parallel import Pool
from .pareto import epsilon_screen, final_front, nondominated, search_objectives
from .refine import RefineSettings, canonical, refinement_tasks, sweep

__all__ = ["RunResult", "Interrupted", "plan", "make_algorithm", "terminate_as_interrupt"]

FRONT_LIMIT = 140
"""Largest certified front kept (crowding truncation beyond it)."""
FINAL_SCREEN = 0.01
"""Relative epsilon-box width used to thin near-duplicate candidates before certification."""


@dataclass(frozen=True)
class RunResult:
    """Everything a run found and how."""

    X: np.ndarray
    """(n, n_var) certified Pareto solutions (SI decision vectors, times sorted)."""
    evaluation: Evaluation
    """Their evaluation on the certification grid (sampled peaks)."""
    certified: np.ndarray
    """(n, n_con) certified utilisations: no instant of a member's motion exceeds them."""
    search_X: np.ndarray
    search_evaluation: Evaluation
    """The search's own front (coarse grid), before refinement and certification."""
    history: list[dict]
    config: Config
    seed: int
    algorithm: str
    evaluations: int
    timings: dict
    task: TaskReport
    refined: int
    """Refinement sub-problems solved."""
    problem: Problem = field(repr=False)
    box: list = field(default_factory=list)
    """The hypervolume box of the task (:func:`hexaplan.task.hypervolume_box`)."""
    certificates: list = field(default_factory=list, repr=False)
    """The certificate record of each member (:meth:`hexaplan.certify.Certificate.to_dict`:
    its grid, sampled peaks and bounds), in the order of :attr:`X`."""
    resumed_at: int | None = None
    """The generation a resumed run continued from (None: planned in one process); its
    :attr:`timings` are then those of the resuming process only."""
    certification_miss: tuple[str, float] | None = None
    """For an empty front whose search had feasible candidates: the limit the least-failing
    candidate's certificate exceeds most, and its certified bound
    (:func:`hexaplan.certify.closest_failure`)."""

    @property
    def empty(self) -> bool:
        return len(self.X) == 0

    def closest_miss(self) -> tuple[str, float] | None:
        """For an empty front: the constraint the least-violating search candidate exceeds
        most, and its utilisation (None when the search had feasible candidates; see
        :attr:`certification_miss` for why those failed)."""
        ev = self.search_evaluation
        if len(ev.F) == 0:
            return None
        if ev.feasible.any():
            return None
        best = int(np.argmin(ev.violation))
        return ev.worst()[best]


def make_algorithm(problem: Problem, config: Config, rng: np.random.Generator, pool: Pool):
    """The stepper of ``[optimizer] algorithm`` (:mod:`hexaplan.optimize.algorithms`),
    evaluating on the pool's processes."""
    return make_stepper(config.optimizer.algorithm, problem, config, rng, pool.evaluate)


_NOT_IDENTITY = ("generations", "refine", "refine_iterations", "checkpoint_every", "seed",
                 "algorithm", "population")
"""Optimizer keys left out of the config's digest in a checkpoint: a resumed run may change the
first four; the last three are compared on their own, so a refusal can name them."""


def _identity(config: Config) -> dict:
    opt = config.optimizer
    return {"config": config_digest(config, ignore=_NOT_IDENTITY),
            "algorithm": opt.algorithm, "seed": opt.seed, "population": opt.population}


def _settings(config: Config) -> dict:
    """The digested config's values by dotted key: a refusal to resume names those that differ."""
    data = config_dict(config)
    for key in _NOT_IDENTITY:
        data["optimizer"].pop(key, None)
    return checkpoint.flat_settings(json.loads(json.dumps(data)))     # as read back


def _record(alg) -> dict:
    X, ev = alg.front()
    names = alg.problem.objective_names
    F = ev.objectives_out[ev.feasible] if ev.feasible.any() else np.full((1, len(names)), np.nan)
    out = {"generation": alg.generation, "evaluations": alg.evaluations,
           "front": int(ev.feasible.sum())}
    out.update({f"best_{n}": float(F[:, j].min()) for j, n in enumerate(names)})
    if not ev.feasible.any() and len(ev.F):
        name, u = ev.worst()[int(np.argmin(ev.violation))]
        out["closest_miss"] = f"{name} {u:.3g}"
    return out


def resumed_payload(config: Config, out_dir: str | Path) -> dict:
    """The search state of ``out_dir``'s checkpoint, refused (one-line :class:`UserError`)
    unless it is this run's (:func:`_identity`: its config, algorithm, seed and population)
    and at most at ``config``'s generations: what a resumed :func:`plan` continues from, and
    what a resumed sequence checks of every stage before it plans or clears anything."""
    ckpt = Path(out_dir) / checkpoint.FILENAME
    payload = checkpoint.load(ckpt, _identity(config), _settings(config))
    done = payload["state"].get("generation")        # load() checked the payload's form
    generations = config.optimizer.generations
    if isinstance(done, int) and done > generations:
        # the folder would record a budget its front did not have
        more = option(f"--generations {done}", f"generations={done}")
        raise UserError(f"{ckpt}: the checkpoint is at generation {done}, past the "
                        f"{generations} generations asked for; resume with {more} or "
                        f"more, or plan afresh into another {option('--out', 'out=')}")
    return payload


def terminate_as_interrupt():
    """Context manager: SIGINT and SIGTERM raise KeyboardInterrupt, once (see
    :mod:`hexaplan.signals`), so a terminated run checkpoints and stops cleanly."""
    return interruptible()


def plan(config: Config, out_dir: str | Path | None = None, *, resume: bool = False,
         progress: Callable[[dict], None] | None = None, workers: int | None = None) -> RunResult:
    """Run the whole study of ``config``: search, refinement, certification.

    Parameters
    ----------
    config : Config
        Resolved config (the optimiser section gives algorithm, budget and seed).
    out_dir : path, optional
        Folder for the checkpoint (``checkpoint.bin``); None: no checkpoints.
    resume : bool
        Continue from the checkpoint in ``out_dir``.
    progress : callable, optional
        Called with the history record after every generation and with
        ``{"stage": ...}`` records at the later stages (``done`` of ``total``; while
        refinement sub-problems run, ``running``: the sum of their shares done).
    workers : int, optional
        Processes (default: up to 2 cores).

    Raises
    ------
    Interrupted
        On SIGINT/SIGTERM; the checkpoint holds the last completed generation.
    """
    t0 = time.perf_counter()
    mech = build_mechanism(config)
    validate_task(config, mech)
    problem = make_problem(config, mech)
    task = analyse_task(config, mech)
    opt = config.optimizer
    ckpt = Path(out_dir) / checkpoint.FILENAME if out_dir is not None else None
    identity = _identity(config)
    settings = _settings(config)
    stage: dict = {}

    def notify(record: dict) -> None:
        if "stage" in record:
            stage.update(record)                 # where an interruption after the search was
        if progress is not None:
            progress(record)

    payload = None
    if resume:
        if ckpt is None:
            raise UserError(option("--resume needs an output folder",
                                   "resume=True needs the run's output folder (out=)"))
        payload = resumed_payload(config, out_dir)     # refused before any process starts

    result = None
    try:
        with Pool(problem, workers) as pool, interruptible(fresh=True):
            rng = np.random.default_rng(opt.seed)
            alg = make_algorithm(problem, config, rng, pool)
            history: list[dict] = []
            kept: dict = {}           # a finished search's refined sub-problems, from the checkpoint
            if payload is not None:
                kept = {k: payload["state"][k] for k in (REFINED_KEY, REFINED_X)
                        if k in payload["state"]}
                try:
                    alg.restore(payload["state"])
                except (KeyError, TypeError, ValueError, AttributeError) as exc:
                    raise UserError(f"{ckpt}: checkpoint state does not fit this "
                                    f"{opt.algorithm} run ({type(exc).__name__}: {exc})") from None
                history = payload["history"]
            else:
                try:
                    alg.start()
                except KeyboardInterrupt:
                    raise Interrupted(-1, None) from None
                history.append(_record(alg))
            # what a save now keeps: the search as it is, with the refined sub-problems of a
            # resumed finished search (a save without them lost them: the refinement redone)
            last = {"state": alg.state() | kept, "history": list(history)}
            try:
                notify(history[-1] | {"target": opt.generations})
                while alg.generation < opt.generations:
                    alg.step()
                    history.append(_record(alg))
                    last = {"state": alg.state(), "history": list(history)}
                    if ckpt is not None and (alg.generation % opt.checkpoint_every == 0
                                             or alg.generation == opt.generations):
                        checkpoint.save(ckpt, identity, alg.generation, last, settings)
                    notify(history[-1] | {"target": opt.generations})
            except KeyboardInterrupt:
                if ckpt is not None:
                    checkpoint.save(ckpt, identity, last["state"]["generation"], last, settings)
                raise Interrupted(last["state"]["generation"], ckpt) from None
            if ckpt is not None and (not ckpt.exists() or alg.generation % opt.checkpoint_every):
                checkpoint.save(ckpt, identity, alg.generation, last, settings)

            def save_refined(key: str, X: np.ndarray) -> None:
                # each finished refinement sub-problem is kept: --resume redoes only the others
                if ckpt is not None:
                    state = last["state"] | {REFINED_KEY: key, REFINED_X: X}
                    checkpoint.save(ckpt, identity, alg.generation,
                                    {"state": state, "history": last["history"]}, settings)
            try:
                result = _finish(problem, config, task, alg, history, pool, notify, t0,
                                 stored=payload["state"] if payload is not None else {},
                                 save_refined=save_refined,
                                 resumed_at=payload["state"].get("generation")
                                 if payload is not None else None)
            except KeyboardInterrupt:
                # the search is complete and checkpointed: --resume redoes only what follows
                raise Interrupted(alg.generation, ckpt, stage=_stage_text(stage)) from None
    except KeyboardInterrupt:
        if result is None:
            raise
        # the signal came as the work was done (the processes closing): everything is in
        # the checkpoint, and --resume redoes only the certification
        raise Interrupted(alg.generation, ckpt, stage=(
            "after certification, before the run was written (the search and the refinement "
            "are in the checkpoint, the certification starts again)")) from None
    return result


def _stage_text(record: dict) -> str | None:
    """How far the stage after the search got, from its last progress record."""
    done, total = record.get("done"), record.get("total")
    if record.get("stage") == "refine" and done is not None and done == total:
        return (f"after the refinement's {total} sub-problems, kept in the checkpoint, before "
                "the certification")
    if record.get("stage") == "refine":
        return (f"during refinement ({done} of {total} sub-problems done and kept in the "
                "checkpoint)")
    if record.get("stage") == "certify":
        return (f"during certification ({done} of {total} members; the search and the "
                "refinement are in the checkpoint, the certification starts again)")
    return None


REFINED_KEY, REFINED_X = "refined_key", "refined_x"
"""Checkpoint state entries of the refinement sub-problems finished so far: the digest of the
sub-problems (:func:`_refinement_key`) and their refined decision vectors, in order."""


def _refinement_key(tasks: list) -> str:
    """A digest of the refinement sub-problems (their kind, seeds, durations and settings): the
    stored results of an interrupted refinement are used only for the same sub-problems."""
    h = hashlib.sha256()
    for fn, args in tasks:
        h.update(fn.__name__.encode())
        for a in args:
            h.update(np.ascontiguousarray(a, dtype=float).tobytes() if isinstance(a, np.ndarray)
                     else repr(a).encode())
    return h.hexdigest()


def _finish(problem: Problem, config: Config, task: TaskReport, alg, history, pool: Pool,
            notify, t0: float, stored: dict | None = None, save_refined=None,
            resumed_at: int | None = None) -> RunResult:
    """Refine the search front, certify it, and assemble the result. ``stored`` is the
    checkpoint's state (its :data:`REFINED_KEY` and :data:`REFINED_X`: an interrupted
    refinement's finished sub-problems); ``save_refined(key, X)`` keeps each one."""
    opt = config.optimizer
    t_search = time.perf_counter()
    search_X, search_ev = alg.front()
    log = problem.log_objectives

    candidates = [canonical(problem, search_X)]
    feasible = search_ev.feasible
    refined_count = 0
    refined = np.zeros((0, problem.n_var))
    if opt.refine:
        settings = RefineSettings(maxiter=opt.refine_iterations)
        tasks = refinement_tasks(problem, search_X[feasible], search_ev.F[feasible],
                                 task.min_time, settings)
        key = _refinement_key(tasks)
        results = []
        stored = stored or {}
        if stored.get(REFINED_KEY) == key and stored.get(REFINED_X) is not None:
            results = list(np.atleast_2d(np.asarray(stored[REFINED_X], dtype=float)))[:len(tasks)]
        notify({"stage": "refine", "done": len(results), "total": len(tasks)})

        def running(shares: float) -> None:     # within sub-problems, by SLSQP iterations
            notify({"stage": "refine", "done": len(results), "total": len(tasks),
                    "running": shares})

        for r in pool.imap(_apply, tasks[len(results):], running=running):
            results.append(r.x)
            if save_refined is not None:
                save_refined(key, np.array(results))
            notify({"stage": "refine", "done": len(results), "total": len(tasks)})
        refined = np.array(results).reshape(-1, problem.n_var)
        refined_count = len(refined)
        candidates.append(sweep(problem, np.vstack([refined, search_X[feasible]]),
                                task.min_time, settings.sweep))
    t_refine = time.perf_counter()

    X = np.vstack(candidates)
    ev = pool.evaluate(X)
    X, F = X[ev.feasible], ev.F[ev.feasible]
    if opt.refine and len(refined):
        # refined points go to the certification whatever the coarse grid says: it repairs
        # small excesses by stretching time, and drops what it cannot repair
        ref_ev = pool.evaluate(refined)
        X, F = np.vstack([X, refined]), np.vstack([F, ref_ev.F])
    S = search_objectives(F, log)
    keep = nondominated(S)
    keep = keep[epsilon_screen(S[keep], FINAL_SCREEN, FRONT_LIMIT + FRONT_LIMIT // 4, log)]
    notify({"stage": "certify", "done": 0, "total": len(keep)})
    failed: list = []
    records: list = []
    Xc, dense, bounds = certify_front(
        problem, X[keep], pool,
        progress=lambda done, total: notify({"stage": "certify", "done": done, "total": total}),
        failed=failed, records=records)
    S = search_objectives(dense.F, log)
    keep = final_front(dense.F, problem.objectives)
    keep = keep[epsilon_screen(S[keep], 0.0, FRONT_LIMIT, log)]
    t_col, j_col = problem.objective_index("time_s"), problem.objective_index("max_jerk_mm_s3")
    order = keep[np.lexsort((dense.F[keep, j_col], dense.F[keep, t_col]))]
    t_end = time.perf_counter()
    timings = {"search_s": t_search - t0, "refine_s": t_refine - t_search,
               "certify_s": t_end - t_refine, "total_s": t_end - t0}
    # canonical: the time values are the knots and the duration the motion has (a refined
    # member's were not), so that SPEC's plain sort of front.csv's values decodes it exactly
    return RunResult(X=canonical(problem, Xc[order]), evaluation=dense.take(order),
                     certified=bounds[order],
                     search_X=search_X, search_evaluation=search_ev,
                     history=history, config=config, seed=opt.seed, algorithm=opt.algorithm,
                     evaluations=alg.evaluations, timings=timings, task=task,
                     refined=refined_count, problem=problem, box=hypervolume_box(task, config),
                     certificates=[records[i] for i in order], resumed_at=resumed_at,
                     certification_miss=closest_failure(problem, failed) if len(Xc) == 0 else None)


def _apply(problem: Problem, fn, args):
    return fn(problem, *args)
