"""The Python interface: plan, choose, judge and export motions in a few lines.

Like pymoo's ``minimize``, :func:`plan` is a small front door that returns a result object::

    >>> import hexaplan as hp
    >>> config = hp.load_config()                        # or hp.make_config(machine, limits, task)
    >>> result = hp.plan(config, generations=20)         # doctest: +SKIP
    >>> knee = result.select("knee")                     # doctest: +SKIP
    >>> knee.export("knee.csv", rate=250)                # doctest: +SKIP

Units: every argument and every value a user meets here is in interface units -- mm, degrees,
s, kg, N, J (inertias kg m^2) -- as in the TOML files; SI is inside only. A machine, its
limits and a task can be built in Python (:class:`~hexaplan.config.MechanismConfig` as
``hexaplan.Machine``, :func:`limits`, :class:`~hexaplan.config.Task`) and turned into a checked
config by :func:`make_config`, which validates them exactly as the TOML loader does (the
result equals the config loaded from the equivalent file).
"""

from __future__ import annotations

import functools
import math
import os
import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .config import (BodyConfig, Config, Limits, MechanismConfig, Objectives, OptimizerSettings,
                     Reference, SegmentConfig, Task, TrajectorySettings, config_to_toml,
                     load_config, parse_config)
from .errors import UserError

__all__ = ["plan", "make_config", "limits", "PlanResult", "Solution", "load_solution",
           "plan_sequence", "SequencePlanResult", "SequenceSolution"]


def limits(stroke: float | None = None, velocity: float | None = None,
           acceleration: float | None = None, jerk: float | None = None,
           force: float | None = None, **optional: Any) -> Limits:
    """The limits of a machine (the ``[limits]`` section), interface units.

    Parameters
    ----------
    stroke : float
        Largest ``|l_i - l_i(home)|`` (mm).
    velocity, acceleration, jerk : float
        Largest leg rates (mm/s, mm/s^2, mm/s^3).
    force : float
        Largest actuator force (N).
    **optional
        Mechanism-safety limits: ``leg_length=(min, max)`` (mm), ``base_joint_angle``,
        ``platform_joint_angle`` (cone half-angles, deg), ``leg_clearance`` (mm),
        ``condition_number``; checked by :func:`make_config`.

    Raises
    ------
    hexaplan.UserError
        A required limit that is missing or not a number, or an unknown optional one (a
        misspelt limit must not vanish: ``velocty=`` is refused with "did you mean
        limits.velocity?"); ranges (a positive stroke ...) are checked by :func:`make_config`.
    """
    from .config import _make_limits, _unknown
    from .constraints import limit_specs

    for key in optional:
        if key not in limit_specs():
            raise _unknown("hexaplan.limits", f"limits.{key}")
    for name, value in (("stroke", stroke), ("velocity", velocity),
                        ("acceleration", acceleration), ("jerk", jerk), ("force", force)):
        if value is None:
            raise UserError(f"hexaplan.limits: {name} is missing (stroke, velocity, "
                            "acceleration, jerk and force are required)")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
            raise UserError(f"hexaplan.limits: {name} must be a number, got "
                            f"{type(value).__name__} {value!r}"[:200])
    return _make_limits({"stroke": stroke, "velocity": velocity, "acceleration": acceleration,
                         "jerk": jerk, "force": force} | optional)


def make_config(machine: MechanismConfig, limits: Limits, task: Task, *,
                trajectory: TrajectorySettings | None = None,
                objectives: Objectives | None = None,
                optimizer: OptimizerSettings | None = None,
                reference: Reference | None = None, source: str = "python") -> Config:
    """A checked config from Python objects (interface units).

    The objects are written out as the TOML text they stand for and read back by the same
    loader as a file (:func:`hexaplan.config.parse_config`): every value is checked, and a
    bad one raises :class:`~hexaplan.errors.UserError` naming it. The result equals the config
    loaded from the equivalent TOML file.
    """
    given = {"machine": (machine, MechanismConfig, "hexaplan.Machine(...)"),
             "limits": (limits, Limits, "hexaplan.limits(...)"),
             "task": (task, Task, "hexaplan.Task(...)"),
             "trajectory": (trajectory, TrajectorySettings, "hexaplan.TrajectorySettings(...)"),
             "objectives": (objectives, Objectives, "hexaplan.Objectives(...)"),
             "optimizer": (optimizer, OptimizerSettings, "hexaplan.OptimizerSettings(...)"),
             "reference": (reference, Reference, "hexaplan.Reference(...)")}
    parts = {f"machine.{name}": (getattr(machine, name, None), kind, make)
             for name, kind, make in (("platform", BodyConfig, "hexaplan.Body(...)"),
                                      ("lower_segment", SegmentConfig, "hexaplan.Segment(...)"),
                                      ("upper_segment", SegmentConfig, "hexaplan.Segment(...)"),
                                      ("payload", BodyConfig, "hexaplan.Body(...)"))}
    for name, (value, kind, make) in (given | parts).items():
        optional = name not in ("machine", "limits", "task", "machine.platform",
                                "machine.lower_segment", "machine.upper_segment")
        if not isinstance(value, kind) and not (optional and value is None):
            raise UserError(f"{source}: {name} must be made by {make}"
                            + (" or None" if optional else "") + f", got {type(value).__name__}")
    draft = Config(mechanism=machine, limits=limits, task=task,
                   trajectory=trajectory or TrajectorySettings(),
                   objectives=objectives or Objectives(),
                   optimizer=optimizer or OptimizerSettings(), reference=reference)
    try:
        text = config_to_toml(draft)
    except (TypeError, AttributeError, ValueError) as exc:
        raise UserError(f"{source}: cannot describe this config: {exc}") from None
    return parse_config(text, source)


@dataclass(frozen=True, eq=False)
class Solution:
    """One motion on its machine: a planned front member, a selection, or a file.

    Attributes
    ----------
    config : Config
        The machine, limits and task it is judged on.
    objectives : dict
        ``time_s``, ``energy_J``, ``max_jerk_mm_s3`` (certified grid; interface units).
    """

    config: Config
    problem: Any = field(repr=False)
    spline: Any = field(repr=False)
    objectives: dict = field(default_factory=dict)
    index: int | None = None
    """Its index in the front it came from, if any."""
    source: str | None = None
    """How it is named in messages and export metadata when it came from a file (the
    file's name, as the command line names it)."""
    file: str | None = None
    """The file it was read from (:func:`load_solution`): :meth:`save` and :meth:`export`
    do not write over it."""
    selected_by: str | None = None
    """What chose it (``"knee"``, ``"min-time"``, ``"weights=1,0,2"``: :meth:`PlanResult.select`
    or the file's ``selected_by``), written by :meth:`save` as ``hexaplan select`` writes it."""

    # -- what it is ------------------------------------------------------------------------
    @property
    def duration(self) -> float:
        """t_f (s)."""
        return float(self.spline.duration[0])

    def certify(self):
        """The certificate (:class:`hexaplan.certify.Certificate`): the bound of every
        limit at every instant, and whether it passed."""
        from .certify import certify_spline

        return certify_spline(self.problem, self.spline)

    def trajectory(self, rate: float = 1000.0) -> dict[str, np.ndarray]:
        """The motion sampled at ``rate`` Hz as columns of the trajectory CSV (interface
        units: ``t_s``, ``x_mm`` ... ``len1_mm``, ``vel1_mm_s`` ... ``condition_number``)."""
        from .certify import check_sample_count
        from .io import TRAJECTORY_COLUMNS, trajectory_rows
        from .trajectory import uniform_samples

        rate = _rate(rate)
        check_sample_count(self.spline, rate, self._name)
        prof = self.problem.profile(self.spline, uniform_samples(self.spline, rate, 2))
        rows = trajectory_rows(self.problem, prof)
        return {name: rows[:, k] for k, name in enumerate(TRAJECTORY_COLUMNS)}

    def record(self) -> dict:
        """The solution record (SPEC's JSON form) as ``hexaplan select`` writes it: the
        spline, the objectives, sampled and certified utilisation of every limit and the
        energies on the certification's grid, the certificate, the front index (when it came
        from a front) and the config."""
        from .io import spline_record

        cert = self.certify()
        extra = {"front_index": int(self.index)} if self.index is not None else {}
        if self.selected_by is not None:
            extra["selected_by"] = self.selected_by
        out = spline_record(self.problem, self.spline, cert.evaluation, 0,
                            extra | {"certification": cert.to_dict()}, self.config, cert.bound)
        out["feasible"] = bool(cert.passed)    # certified, not only on the samples
        return out

    # -- writing ---------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Certify, then write the solution JSON (:meth:`record`), atomically. A motion that
        fails its certificate is written too, marked ``"feasible": false`` (``export``
        refuses it), with a :class:`UserWarning` naming the limit."""
        import warnings

        from .io import write_json

        target = self._target(path)
        record = self.record()
        if not record["feasible"]:
            worst = max(record["certified_utilisation"].items(), key=lambda kv: kv[1])
            warnings.warn(f"{self._name} fails its certificate on its config ({worst[0]} may "
                          f"reach {worst[1]:.4g} of its limit): written to {path}, marked "
                          "feasible false; export refuses it", UserWarning, stacklevel=2)
        return write_json(target, record)

    def export(self, path: str | Path, rate: float, fmt: str | None = None) -> Path:
        """Certify, then write controller setpoints at ``rate`` Hz (CSV, or JSON when
        ``fmt="json"`` or the path ends in ``.json``); a motion that fails is not written
        (:class:`~hexaplan.errors.UserError`)."""
        from .export import write_setpoints

        rate, fmt = _rate(rate), _setpoint_format(path, fmt)
        write_setpoints(self._target(path), self.problem, self.config, self.spline, rate, fmt,
                        self._name)
        _warn_few_periods([self.duration], rate)
        return Path(path)

    def _target(self, path) -> Path:
        return _target(path, self.file)

    @property
    def _name(self) -> str:
        """How messages and export metadata name this solution."""
        if self.source is not None:
            return self.source
        return f"front member {self.index}" if self.index is not None else "solution"


def _warn_few_periods(durations: list[float], rate: float, stages=None) -> None:
    """Warn (:class:`UserWarning`) as ``hexaplan export`` does when the shortest motion (of a
    sequence: its shortest stage's) lasts too few setpoint periods at ``rate``."""
    import warnings

    from .export import shortest_stage_warning

    warning = shortest_stage_warning(durations, rate, stages)
    if warning:
        warnings.warn(warning, UserWarning, stacklevel=3)


def _rate(rate) -> float:
    """A sampling or setpoint rate (Hz) given in Python, checked as the command line does."""
    real = isinstance(rate, (int, float, np.integer, np.floating)) and not isinstance(rate, bool)
    if not real or not math.isfinite(rate) or rate <= 0:
        raise UserError(f"rate must be a positive number (Hz), got {rate!r}")
    return float(rate)


def _setpoint_format(path, fmt: str | None) -> str:
    """The setpoint file's format: ``fmt`` (``"csv"`` or ``"json"``) when given, else the
    path's (:func:`hexaplan.export.file_format`)."""
    from .export import file_format

    if fmt is not None and (not isinstance(fmt, str) or fmt.lower() not in ("csv", "json")):
        raise UserError(f"fmt must be 'csv' or 'json', got {fmt!r}")
    return file_format(path, fmt)


def load_solution(path: str | Path, config: Config | str | None = None) -> Solution:
    """A solution file on its own machine (or on ``config``, a Config, file or shipped name).
    Its ``objectives`` are the motion's own, on the certification's grid (as ``select`` writes
    them), not the numbers the file states: an edited file's stated ones can be anything.

    A ``UserWarning`` says what the command line says in a note: that ``config`` differs from
    the one the file records (or that the file's own was ignored), or that a file recording no
    config (SPEC's bare form) was judged on the embedded default.

    Raises
    ------
    hexaplan.UserError
        When the file is missing or malformed, when ``config`` cannot be loaded, or when
        ``config`` describes another motion than the file's own: a different task (start,
        goal, stages), spline settings (degree, free control points) or Euler convention,
        which the file's control points and times do not fit (the message names the key).
        Different limits, objectives or a different name only warn.
    """
    import warnings

    if not isinstance(path, (str, os.PathLike)):
        raise UserError(f"a solution is a file path, got {type(path).__name__} {path!r}"[:200])

    from .certify import certify_spline
    from .io import front_index
    from .solutions import open_solution

    # what the command line says in notes on stderr, a library says as warnings
    notes: list[str] = []
    opened = open_solution(path, config, note=notes.append)
    for text in notes + [t for t in [opened.default_note()] if t]:
        warnings.warn(text, UserWarning, stacklevel=2)

    data = opened.file.data if isinstance(opened.file.data, dict) else {}
    cert = certify_spline(opened.problem, opened.spline, what=opened.file.where)
    objectives = dict(zip(opened.problem.objective_names,
                          map(float, cert.evaluation.objectives_out[0])))
    by = data.get("selected_by")
    return Solution(config=opened.config, problem=opened.problem, spline=opened.spline,
                    objectives=objectives, index=front_index(data), source=opened.file.where,
                    file=str(path), selected_by=by if isinstance(by, str) else None)


@dataclass(frozen=True, eq=False)
class PlanResult:
    """What :func:`plan` found (interface units throughout).

    Attributes
    ----------
    config : Config
        The resolved config of the run.
    front : (n, 3) array
        Objectives of the certified Pareto solutions: time (s), energy (J), max leg jerk
        (mm/s^3), sorted by time.
    certified : (n, n_constraints) array
        Certified utilisation of every limit (``constraints`` names them).
    history : list of dict
        Per generation: evaluations, front size, best of each objective.
    timings : dict
        Wall time of each stage (s).
    lower_bounds : dict
        ``time_s`` and ``max_jerk_mm_s3`` no motion can beat.
    hypervolume : float
        In the task's own box, in [0, 1].
    """

    run: Any = field(repr=False)
    folder: Path | None = field(default=None, repr=False)
    """The folder it was planned in (``plan(out=...)``), which holds its checkpoint."""

    @property
    def config(self) -> Config:
        return self.run.config

    @property
    def front(self) -> np.ndarray:
        return self.run.evaluation.objectives_out

    @property
    def certified(self) -> np.ndarray:
        """A copy: changing it changes neither the run nor what :meth:`save` writes."""
        return np.array(self.run.certified)

    @property
    def constraints(self) -> tuple[str, ...]:
        return self.run.problem.names

    @property
    def history(self) -> list[dict]:
        """A copy, as :attr:`certified`."""
        import copy

        return copy.deepcopy(self.run.history)

    @property
    def timings(self) -> dict:
        return {k.replace("_s", ""): v for k, v in self.run.timings.items()}

    @property
    def lower_bounds(self) -> dict:
        from .units import MM

        return {"time_s": self.run.task.min_time, "max_jerk_mm_s3": self.run.task.min_jerk / MM}

    @property
    def hypervolume(self) -> float:
        from .optimize.pareto import hypervolume

        return hypervolume(self.front, self.run.box) if len(self) else 0.0

    def __len__(self) -> int:
        return len(self.run.X)

    def __getitem__(self, i: int) -> Solution:
        """Front member ``i`` as a :class:`Solution`."""
        from .io import as_written
        from .trajectory import decode

        i = _member(i, len(self))
        names = self.run.problem.objective_names
        layout = self.run.problem.layout
        # the motion as its saved file reads back (hexaplan.io.as_written): exported here or
        # from the file by the command line, the same numbers
        return Solution(config=self.config, problem=self.run.problem,
                        spline=as_written(layout, decode(layout, self.run.X[i])),
                        objectives=dict(zip(names, map(float, self.front[i]))), index=i)

    @property
    def extremes(self) -> dict[str, Solution]:
        """``min_time``, ``min_energy`` and ``min_jerk`` members (and one per extra
        objective: ``min_force``)."""
        return {o.extreme: self.select(o.extreme.replace("_", "-"))
                for o in self.run.problem.objectives} if len(self) else {}

    def select(self, by: str | None = None, weights=None) -> Solution:
        """One member: ``"min-time"``, ``"min-energy"``, ``"min-jerk"`` (``"min-force"`` when
        the run minimised it too), ``"knee"`` (the default) or ``"weights"`` with
        ``weights=(w_time, w_energy, w_jerk)``, one weight per objective (``weights=`` alone
        means ``by="weights"``; or ``by="weights=1,0,2"``); see :mod:`hexaplan.front`."""
        member = self[_choose(self.front, by, weights, self.run.problem.objectives)]
        return dataclasses.replace(member, selected_by=_chosen_by(by, weights))

    def save(self, folder: str | Path, report: bool = True) -> Path:
        """Write the run folder (as ``hexaplan plan`` does: front, summary, trajectories,
        manifest; and the figures and report.html unless ``report=False``)."""
        from .output import write_run

        _flag(report, "report")
        folder = _folder(folder)
        records: dict = {}
        with _locked(folder, "hexaplan PlanResult.save()"):
            _replacing(folder, self.folder)
            write_run(self.run, folder, records=records)
            if report and len(self):
                from .report import build_report

                build_report(folder, records)
        return folder


def _flag(value, name: str) -> bool:
    """``value`` if it is True or False, else a :class:`UserError` naming ``name``: "no" is a
    true string (report="no" drew the report, resume="no" resumed)."""
    if not isinstance(value, (bool, np.bool_)):
        raise UserError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def _member(i: int, n: int) -> int:
    """Index ``i`` (negative from the end, as a list's) of a front of ``n`` members."""
    import operator

    try:
        i = operator.index(i)
    except TypeError:
        hint = f" (select({i!r}) chooses by name)" if isinstance(i, str) else ""
        raise TypeError(f"a front member is picked by its index, an integer, not "
                        f"{type(i).__name__} {i!r}{hint}"[:200]) from None
    if not -n <= i < n:
        raise IndexError(f"the front has {n} members")
    return i % n


def _chosen_by(by: str | None, weights) -> str:
    """A selection's ``selected_by``, as the command line records its ``--by``: ``knee`` by
    default, ``weights=1,0,2`` with the weights given."""
    if weights is not None and by in (None, "weights"):
        try:
            return "weights=" + ",".join(f"{float(w):g}" for w in weights)
        except (TypeError, ValueError):
            return "weights"
    return by or "knee"


def _choose(front: np.ndarray, by: str | None, weights, objectives=None) -> int:
    """The index of the member of ``front`` (n, k) that ``by`` and ``weights`` choose, checked
    as ``hexaplan select`` checks ``--by`` (see :meth:`PlanResult.select`); ``objectives``
    are the problem's (default: time, energy, jerk)."""
    from .front import check_weights, choices, choose, number_word, parse_choice
    from .objectives import make_objectives

    objectives = tuple(objectives or make_objectives())
    shorts = ", ".join(f"w_{o.short or o.name}" for o in objectives)
    if by is None:
        by = "knee" if weights is None else "weights"
    if not isinstance(by, str):
        raise UserError(f"by must be one of {', '.join(choices(objectives))} or 'weights', "
                        f"got {by!r}")
    if by == "weights" and weights is None:
        raise UserError(f"by='weights' needs weights=({shorts})")
    if weights is not None:
        if by != "weights":
            raise UserError(f"weights go with by='weights' (or no by), not by={by!r}")
        values = [weights] if isinstance(weights, str) else weights
        kind, w = "weights", check_weights(
            values, weights, f"weights must be {number_word(len(objectives))} non-negative numbers "
                             f"({', '.join(o.short or o.name for o in objectives)}), not all "
                             "zero", len(objectives))
    else:
        kind, w = parse_choice(by, name="by", objectives=objectives)
    return choose(front, kind, w, objectives)


def plan(config: Config | str | Path | None = None, *, out: str | Path | None = None,
         algorithm: str | None = None, population: int | None = None,
         generations: int | None = None, seed: int | None = None, refine: bool | None = None,
         resume: bool = False, progress: Callable[[dict], None] | None = None,
         workers: int | None = None) -> PlanResult:
    """Plan a task: search, refine, certify (:func:`hexaplan.optimize.run.plan`).

    The front is the certified non-dominated set of the search's final population, of the
    refined motions and of their time-stretched copies, thinned to at most 140 members
    (``hexaplan.optimize.run.FRONT_LIMIT``): with refinement on (the default)
    it is usually larger than the population (140 members for a population of 20); without it
    it is the search's own front, which with the immune algorithm (its memory of the best)
    may hold more members than the population.

    Parameters
    ----------
    config : Config, path, shipped name or None
        The machine, limits, task and settings (None: the paper's case).
    out : path, optional
        Folder for the checkpoint (``--resume``); :meth:`PlanResult.save` writes the rest.
        It is locked while the run works in it, as ``hexaplan plan`` locks its folder: a
        folder in use by another run is refused (:class:`UserError` naming the holder). An
        earlier run's outputs there are removed as the run starts, with a warning (its
        ``config.toml`` stays), as the command does.
    algorithm, population, generations, seed, refine
        Override the config's optimiser settings.
    progress : callable, optional
        Called with a record after every generation (``generation``, ``target``, ``front``,
        ``best_time_s`` ...) and with ``{"stage": "refine" | "certify", "done", "total"}``
        (and, while refinement sub-problems run, ``"running"``: the sum of the shares of
        them done, by their SLSQP iterations, so that a bar moves within a long one).
    workers : int, optional
        Processes (default: up to 2 cores).

    Raises
    ------
    hexaplan.Interrupted
        On Ctrl-C (SIGINT) or SIGTERM. With ``out``, its checkpoint is valid: the same call
        with ``resume=True`` continues, to the front an uninterrupted run gives (its message
        says how far the run got).

    Warns
    -----
    UserWarning
        What ``hexaplan plan`` notes about the config, and, when no motion is certified (an
        empty result), why: ``"no feasible motion found: ..."`` naming the limit that
        stopped it, as the command says.
    """
    from .optimize.run import plan as run_plan

    config = _planned_config(config, progress, workers, algorithm=algorithm,
                             population=population, generations=generations, seed=seed,
                             refine=refine)
    _flag(resume, "resume")
    if config.is_sequence:
        raise UserError(f"{config.source}: a sequence of stages: plan it with "
                        "hexaplan.plan_sequence")
    folder = _folder(out, "out")
    with _locked(folder, "hexaplan.plan()"):
        result = PlanResult(run=run_plan(config, folder, resume=resume,
                                         progress=_clearing(folder, progress, resume=resume),
                                         workers=workers), folder=folder)
    if not len(result):
        _warn_nothing_found(result.run)
    return result


def _clearing(folder: Path | None, progress, stages: list[str] | None = None,
              resume: bool = False):
    """``progress``, which first clears an earlier run's outputs in ``folder`` as the run
    starts, as ``hexaplan plan`` does (:func:`hexaplan.rundir.clear_as_it_starts`), with a
    warning when there was one: an interrupted ``plan(out=...)`` left the earlier run passing
    for complete beside its checkpoint (a trial's select handed out its motion). Not warned
    on ``resume``, as the command says nothing then: the run continues the folder's own."""
    if folder is None:
        return progress
    import warnings

    from .rundir import clear_as_it_starts

    def cleared(where) -> None:
        if not resume:
            warnings.warn(f"{where}: held an earlier run, whose outputs are removed as this run "
                          "starts (its config.toml stays); save() writes this run's",
                          UserWarning, stacklevel=5)

    start = clear_as_it_starts(folder, stages, cleared=cleared)

    def each(record: dict) -> None:
        start(record)
        if progress is not None:
            progress(record)
    return each


def _warn_nothing_found(run) -> None:
    """Warn (:class:`UserWarning`) what ``hexaplan plan`` says of a run that found no
    certified motion: the limit that stopped it (an empty result was silent in Python)."""
    import warnings

    from .output import nothing_found, summary

    warnings.warn(nothing_found(summary(run)), UserWarning, stacklevel=3)


def _planned_config(config, progress, workers, **changes) -> Config:
    """The config :func:`plan` and :func:`plan_sequence` run, its arguments checked, with the
    optimiser settings that are not None changed; what ``hexaplan plan`` notes about it is
    warned (:class:`UserWarning`)."""
    import warnings

    from .plausibility import config_notes

    if not isinstance(config, (Config, str, Path)) and config is not None:
        raise UserError(f"config must be a Config, a file, a shipped config's name or None, got "
                        f"{type(config).__name__}")
    if progress is not None and not callable(progress):
        raise UserError(f"progress must be a function of one record, got {progress!r}")
    if workers is not None:
        import operator

        try:                                     # numpy's integers too, as population's
            whole = None if isinstance(workers, bool) else operator.index(workers)
        except TypeError:
            whole = None
        if whole is None or whole < 1:
            raise UserError(f"workers must be a positive whole number, got {workers!r}")
        workers = whole
    given = isinstance(config, Config)
    if not given:
        config = load_config(config)
    changes = {k: v for k, v in changes.items() if v is not None}
    if changes or given:
        # a Config object is checked as a file is (dataclasses.replace builds one that no
        # check has seen: a negative population reached numpy, a negative velocity ruckig)
        try:
            config = parse_config(config_to_toml(config.with_optimizer(**changes)),
                                  config.source)
        except UserError as exc:
            # an argument of the call, not the file: name it as the caller wrote it (it read
            # "precision.toml: optimizer.population must be ..." for population="20")
            text = str(exc)
            for key in changes:
                head = f"{config.source}: optimizer.{key} "
                if text.startswith(head):
                    raise UserError(f"{key} " + text[len(head):]) from None
            raise
    for note in config_notes(config):            # what hexaplan plan prints as notes
        warnings.warn(note, UserWarning, stacklevel=3)
    return config


# ---------------------------------------------------------------------------------------------
# sequences: a motion per stage, with dwells between them


@dataclass(frozen=True, eq=False)
class SequenceSolution:
    """One member of a planned sequence's front: a motion per stage, each certified on its
    stage's limits, with the stages' dwells between them.

    Attributes
    ----------
    config : Config
        The sequence's config (machine, stages).
    objectives : dict
        Of the whole sequence, dwells included: ``time_s``, ``energy_J``, ``max_jerk_mm_s3``
        (then any extra objective's, as ``max_force_N``).
    members : list of int
        The index of each stage's motion in that stage's front.
    """

    config: Config
    record_: dict = field(repr=False)
    objectives: dict = field(default_factory=dict)
    members: tuple[int, ...] = ()
    index: int | None = None
    """Its index in the front of whole sequences."""
    file: str | None = None
    """The file it was read from (:func:`load_sequence`): :meth:`save` and :meth:`export`
    do not write over it."""

    @property
    def duration(self) -> float:
        """The whole sequence's duration (s), dwells included."""
        return float(self.objectives["time_s"])

    @functools.cached_property
    def _sequence(self):
        """The stages' problems and splines (:func:`hexaplan.sequences.open_sequence`)."""
        from .sequences import open_sequence

        return open_sequence(self._name, self.record_)

    @functools.cached_property
    def _certificates(self) -> tuple:
        from .certify import certify_spline

        seq = self._sequence
        return tuple(certify_spline(p, sp, what=f"stage {k + 1} ({seq.names[k]})")
                     for k, (p, sp) in enumerate(zip(seq.problems, seq.splines)))

    @property
    def stages(self) -> tuple[Solution, ...]:
        """Each stage's motion as a :class:`Solution` on that stage's own config (the machine,
        the stage's limits and time bounds, from the pose before it to its own), to certify,
        sample, save or export one stage as a single move. Its ``objectives`` are the stage's
        own on the certification's grid, its ``index`` its member of the stage's front."""
        from .config import stage_configs

        seq = self._sequence
        out = []
        for k, (cfg, problem, spline, cert) in enumerate(zip(
                stage_configs(seq.config), seq.problems, seq.splines, self._certificates)):
            rec = self.record_["sequence"][k]
            member = rec.get("front_index")
            out.append(Solution(
                config=cfg, problem=problem, spline=spline,
                objectives=dict(zip(problem.objective_names,
                                    map(float, cert.evaluation.objectives_out[0]))),
                index=member if isinstance(member, int) else None,
                source=f"{self._name}: stage {k + 1} ({seq.names[k]})"))
        return tuple(out)

    def certify(self) -> list:
        """Each stage's certificate (:class:`hexaplan.certify.Certificate`), in order, on its
        stage's limits, as ``hexaplan evaluate`` judges a sequence; the sequence is certified
        when every one passed."""
        return list(self._certificates)

    def trajectory(self, rate: float = 1000.0) -> dict[str, np.ndarray]:
        """The whole sequence sampled at ``rate`` Hz (evenly over the whole, its ends
        included), at rest at each way-pose during its dwell: the columns of the trajectory
        CSV ``hexaplan evaluate`` writes of a sequence solution (``t_s`` from the start of
        the first stage, ``x_mm`` ... ``condition_number``)."""
        from .io import TRAJECTORY_COLUMNS
        from .sequences import sequence_trajectory

        rows = np.concatenate(list(sequence_trajectory(self._sequence, _rate(rate))))
        return {name: rows[:, k] for k, name in enumerate(TRAJECTORY_COLUMNS)}

    def record(self) -> dict:
        """The sequence solution record as ``hexaplan select`` writes it for a sequence run:
        each stage's motion, front index and certified utilisations, the objectives of the
        whole sequence, its config. The certified utilisations are those of each stage's
        motion as the record gives it (:meth:`certify`), as ``select`` certifies them: the
        run's own, of its motion before the record's rounding to interface units, differed
        in their last digits."""
        out = dict(self.record_)
        seq = self._sequence
        out["sequence"] = [dict(rec, certified_utilisation=dict(zip(p.names, map(float, c.bound))))
                           for rec, p, c in zip(out["sequence"], seq.problems,
                                                self._certificates)]
        return out

    def save(self, path: str | Path) -> Path:
        """Write the sequence solution JSON (:meth:`record`), atomically; ``hexaplan
        evaluate``, ``export`` and ``plot`` take it."""
        from .io import write_json

        return write_json(_target(path, self.file), self.record())

    def export(self, path: str | Path, rate: float, fmt: str | None = None) -> Path:
        """Certify every stage, then write the whole sequence's setpoints at ``rate`` Hz as one
        continuous file, at rest during each dwell (CSV, or JSON when ``fmt="json"`` or the
        path ends in ``.json``): what ``hexaplan export`` writes from the saved file."""
        from .sequences import write_sequence_setpoints

        rate, fmt = _rate(rate), _setpoint_format(path, fmt)
        seq = self._sequence
        write_sequence_setpoints(_target(path, self.file), seq, rate, fmt)
        _warn_few_periods([float(s.duration[0]) for s in seq.splines], rate, seq.names)
        return Path(path)

    @property
    def _name(self) -> str:
        """How messages and export metadata name this sequence (its file's name, when read
        from one)."""
        if self.file is not None:
            return Path(self.file).name
        return f"sequence {self.index}" if self.index is not None else "sequence"


def load_sequence(path: str | Path) -> SequenceSolution:
    """A sequence solution file (``hexaplan select`` of a sequence's run folder, or
    :meth:`SequenceSolution.save`) on the machine and the stages of the config it records, as
    ``hexaplan evaluate`` judges it (a sequence takes no other config). Its ``objectives`` are
    the whole sequence's own, from its stages' on the certification's grid (time and energy
    summed, dwells added to the time; the jerk the largest), not the numbers the file states.

    Raises
    ------
    hexaplan.UserError
        When the file is missing, is not a sequence solution (:func:`load_solution` reads a
        single move), or is malformed: its config missing or edited (the digest), a stage's
        record out of shape, or fewer or more stages than its config has.
    """
    from .io import front_index, read_json
    from .optimize.sequence import sequence_objectives
    from .sequences import is_sequence_file, open_sequence

    if not isinstance(path, (str, os.PathLike)):
        raise UserError(f"a sequence solution is a file path, got {type(path).__name__} "
                        f"{path!r}"[:200])
    data = read_json(path, "no such solution file")
    if not is_sequence_file(data):
        raise UserError(f"{Path(path).name}: not a sequence solution (no \"sequence\" list); "
                        "hexaplan.load_solution reads a single move")
    seq = open_sequence(path, data)
    members = tuple(int(r["front_index"]) if isinstance(r.get("front_index"), int) else -1
                    for r in data["sequence"])
    sol = SequenceSolution(config=seq.config, record_=data, members=members,
                           index=front_index(data), file=str(path))
    problem = seq.problems[0]
    whole = sequence_objectives([c.evaluation.objectives_out[0] for c in sol._certificates],
                                sum(seq.dwell), problem.objectives)
    loaded = dataclasses.replace(sol, objectives=dict(zip(problem.objective_names,
                                                          map(float, whole))))
    # the copy keeps the stages and certificates just computed (cached_property's values)
    loaded.__dict__.update(_sequence=sol._sequence, _certificates=sol._certificates)
    return loaded


def _folder(folder, name: str = "folder") -> Path | None:
    """A run folder given in Python (None stays None), refused in one line unless a path: a
    number reached pathlib, whose TypeError was the message."""
    if folder is None:
        return None
    if not isinstance(folder, (str, os.PathLike)) or str(folder) == "":
        raise UserError(f"{name} must be a folder path, got {folder!r}"[:200])
    return Path(folder)


def _locked(folder: Path | None, what: str):
    """The run folder's lock (:class:`hexaplan.rundir.RunLock`) while ``what`` works in it, as
    the command line holds it: a second run into a folder in use is refused in one line naming
    the holder, and a stale lock is taken over with a warning (a trial's ``plan(out=...)`` and
    ``save`` ran into a folder that ``hexaplan plan`` held, and two runs shared one checkpoint).
    Nothing is locked without a folder."""
    import contextlib
    import warnings

    from .rundir import RunLock

    if folder is None:
        return contextlib.nullcontext()
    return RunLock(folder, what=what,
                   notice=lambda text: warnings.warn(text, UserWarning, stacklevel=4))


def _replacing(folder: Path, own: Path | None) -> None:
    """Before ``save`` writes a run into ``folder``: when the folder holds another run than
    the one saved (not the ``out`` it was planned in), warn (:class:`UserWarning`), as
    ``hexaplan plan`` notes it, that its outputs go, and remove its checkpoints (the top
    folder's and its stage folders'), which a resume would have continued beside the new
    front. A trial's ``save`` into an earlier run's folder removed its selections, setpoints
    and figures without a word, and left its checkpoint of another seed and population."""
    import warnings

    from .rundir import holds_a_run

    if own is not None and folder.resolve() == own.resolve():
        return
    if not folder.is_dir() or not holds_a_run(folder):
        return
    warnings.warn(f"{folder}: held an earlier run, whose outputs save() removes (its front, "
                  "trajectories, figures, report, simulations and selections, with the "
                  "setpoints written beside them) with its checkpoint; files of other names "
                  "stay", UserWarning, stacklevel=3)
    try:
        for path in [folder / "checkpoint.bin", *folder.glob("stages/*/checkpoint.bin")]:
            path.unlink(missing_ok=True)
    except OSError as exc:
        raise UserError(f"{folder}: cannot clear the earlier run's checkpoint: "
                        f"{exc.strerror or exc}") from None


def _target(path, source: str | None = None) -> Path:
    """``path``, refused as the command line refuses it: the file ``source`` a solution was
    read from, or a file a run folder's manifest lists (writing it would break that run)."""
    from .rundir import refuse_overwrite

    if not isinstance(path, (str, os.PathLike)) or str(path) == "":
        raise UserError(f"path must be a file path, got {path!r}"[:200])
    return refuse_overwrite(path, source, elsewhere="write it to another path")


@dataclass(frozen=True, eq=False)
class SequencePlanResult:
    """What :func:`plan_sequence` found: each stage's front and the front of whole sequences
    (interface units throughout).

    Attributes
    ----------
    config : Config
    front : (n, m) array
        Objectives of the whole sequences (dwells included): time (s), energy (J), max leg jerk
        (mm/s^3), then any ``[objectives] extra`` (the peak force in N: the largest of the
        stages'), sorted by time.
    members : (n, k) array
        For each, the index of its motion in each stage's front.
    stages : list of PlanResult
        Each stage's own run.
    """

    run: Any = field(repr=False)
    folder: Path | None = field(default=None, repr=False)
    """The folder it was planned in (``plan_sequence(out=...)``), which holds its stages'
    checkpoints."""

    @property
    def config(self) -> Config:
        return self.run.config

    @property
    def front(self) -> np.ndarray:
        return self.run.objectives_out.copy()

    @property
    def members(self) -> np.ndarray:
        return np.asarray(self.run.members).copy()

    @property
    def stages(self) -> list[PlanResult]:
        return [PlanResult(run=r) for r in self.run.stages]

    @property
    def lower_bounds(self) -> dict:
        """``time_s`` (the stages' floors and the dwells added up) and ``max_jerk_mm_s3`` (the
        largest stage's) no whole sequence can beat, as ``summary.json`` has them."""
        from .sequences import sequence_floors

        return sequence_floors(self.run)

    @property
    def hypervolume(self) -> float:
        """Of the whole sequences, in the box of ``summary.json`` (from the stages' boxes)."""
        from .optimize.pareto import hypervolume
        from .sequences import sequence_box

        return hypervolume(self.front, sequence_box(self.run)) if len(self) else 0.0

    @property
    def extremes(self) -> dict[str, SequenceSolution]:
        """``min_time``, ``min_energy``, ``min_jerk`` (and one per extra objective) members of
        the whole sequences, as :attr:`PlanResult.extremes`."""
        return {o.extreme: self.select(o.extreme.replace("_", "-"))
                for o in self.run.objectives} if len(self) else {}

    def __len__(self) -> int:
        return len(self.run.F)

    def __getitem__(self, i: int) -> SequenceSolution:
        """Member ``i`` of the front of whole sequences."""
        from .sequences import sequence_solution

        i = _member(i, len(self))
        record = sequence_solution(self.run, i) | {"front_index": i}
        return SequenceSolution(config=self.config, record_=record,
                                objectives=dict(record["objectives"]),
                                members=tuple(int(m) for m in self.run.members[i]), index=i)

    def select(self, by: str | None = None, weights=None) -> SequenceSolution:
        """One member, chosen as :meth:`PlanResult.select` chooses (on the whole sequences'
        objectives)."""

        member = self[_choose(self.front, by, weights, self.run.objectives)]
        return dataclasses.replace(member, record_=member.record_
                                   | {"selected_by": _chosen_by(by, weights)})

    def save(self, folder: str | Path, report: bool = True) -> Path:
        """Write the sequence's run folder as ``hexaplan plan`` does (each stage's run folder
        under ``stages/``, the front of whole sequences, its extremes' trajectories), and each
        stage's figures and report.html, and the whole sequences' (the top folder's
        ``report.html``), unless ``report=False``."""
        from .optimize.sequence import stage_folder
        from .sequences import write_sequence_run

        _flag(report, "report")
        folder = _folder(folder)
        with _locked(folder, "hexaplan SequencePlanResult.save()"):
            _replacing(folder, self.folder)
            write_sequence_run(self.run, folder)
            if report and len(self):
                from .report import build_report, build_sequence_report

                for k, stage in enumerate(self.config.task.stages):
                    build_report(folder / stage_folder(k, stage.name))
                build_sequence_report(folder)
        return folder


def plan_sequence(config: Config | str | Path | None = None, *, out: str | Path | None = None,
                  algorithm: str | None = None, population: int | None = None,
                  generations: int | None = None, seed: int | None = None,
                  refine: bool | None = None, resume: bool = False,
                  progress: Callable[[dict], None] | None = None,
                  workers: int | None = None) -> SequencePlanResult:
    """Plan every stage of a sequence config (``[[task.stages]]``) and combine their fronts
    into the front of whole sequences (:func:`hexaplan.optimize.sequence.plan_sequence`). The
    arguments are :func:`plan`'s; ``progress`` records carry ``sequence_stage`` (0-based) and
    ``stage_name``; with ``out``, each stage keeps its checkpoint in
    ``out/stages/NN-name/``."""
    from .optimize.sequence import plan_sequence as run_sequence

    config = _planned_config(config, progress, workers, algorithm=algorithm,
                             population=population, generations=generations, seed=seed,
                             refine=refine)
    _flag(resume, "resume")
    if not config.is_sequence:
        raise UserError(f"{config.source}: a single move, not a sequence: plan it with "
                        "hexaplan.plan")
    from .optimize.sequence import stage_folder

    folder = _folder(out, "out")
    stages = [stage_folder(k, s.name) for k, s in enumerate(config.task.stages)]
    with _locked(folder, "hexaplan.plan_sequence()"):
        result = SequencePlanResult(run=run_sequence(
            config, folder, resume=resume,
            progress=_clearing(folder, progress, stages, resume=resume),
            workers=workers), folder=folder)
    if not len(result):
        import warnings

        from .sequences import nothing_found_words

        # what hexaplan plan says of it (an empty result was silent in Python)
        warnings.warn(f"no feasible sequence found: {nothing_found_words(result.run)}",
                      UserWarning, stacklevel=2)
    return result
