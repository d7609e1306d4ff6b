"""Read a run folder back from its files alone (the layout of :mod:`hexaplan.output`).

Everything the report needs is loaded and checked here, before a single output file is
written, so that a bad or incomplete folder ends with one :class:`~hexaplan.errors.UserError`
naming the file and leaves nothing half-built behind. Besides what ``plan`` writes, a run
folder may hold solutions chosen with ``hexaplan select`` (``selected-*.json``, evaluated here
at 1 kHz on their own machine) and simulations (``simulations/<name>/tracking.png`` with its
``simulation.json``, and ``hexaplan simulate``'s own folders beside the run's solutions:
``trajectories/<extreme>.sim/``, ``selected-<kind>.sim/``); both are optional.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import UserError
from ..io import read_json
from .records import (MAX_PLOT_POINTS, LimitInfo, Trajectory, downsample, evaluate_record,
                      limit_info, solution_record)
from .style import SOLUTION_COLOURS, SOLUTION_LABELS

__all__ = ["RunData", "Trajectory", "Simulation", "load_run", "downsample", "EXTREMES",
           "OBJECTIVE_KEYS", "ACTUATOR_KEYS", "MAX_PLOT_POINTS", "LimitInfo", "load_selected",
           "load_simulations"]

EXTREMES = ("min_time", "min_energy", "min_jerk")
"""The three extreme solutions, in the order the report shows them."""
OBJECTIVE_KEYS = ("time_s", "energy_J", "max_jerk_mm_s3")
ACTUATOR_KEYS = ("stroke", "velocity", "acceleration", "jerk", "force")
"""The paper's five actuator limits, always present."""
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@dataclass(frozen=True)
class Simulation:
    """A simulation found in a run folder: its tracking figure and what it measured.

    Attributes
    ----------
    name : str
        The folder name under ``simulations/``; for one of ``hexaplan simulate``'s own folders
        beside a solution of the run, its path with ``-`` for ``/``
        (``trajectories-min_time.sim``).
    png : Path
        ``tracking.png``.
    info : dict
        ``simulation.json`` (empty when there is none).
    folder : str
        Its folder, relative to the run folder (``simulations/pd``).
    """

    name: str
    png: Path
    info: dict
    folder: str = ""


@dataclass
class RunData:
    """A run folder in memory.

    Attributes
    ----------
    run_dir : Path
        The folder.
    front : list of dict
        ``front.json``: solutions with ``objectives``, ``utilisation``, ``control_points``,
        ``knots`` and ``duration``.
    F : (n, k) array
        Objectives of the front (s, J, mm/s^3, then any ``[objectives] extra`` in its unit).
    U : (n, 5) array
        Utilisations of the front (stroke, velocity, acceleration, jerk, force).
    summary : dict
        ``summary.json``.
    config_text : str
        ``config.toml`` as written.
    config : hexaplan.config.Config
        The parsed config.
    stroke_zero_mm : (6,) array
        Leg lengths at the home pose (mm).
    extremes : dict of str to int
        Front index of each extreme present.
    trajectories : dict of str to Trajectory
        The exported trajectories of the extremes.
    selected : dict of str to Trajectory
        Solutions saved by ``hexaplan select`` into the folder, by name (``selected-knee``).
    simulations : list of Simulation
        Simulations found under ``simulations/``.
    util_keys : tuple of str
        The constraints of the run, one utilisation column each.
    limit_info : dict of str to LimitInfo
        Each constraint's setting, unit and label.
    reference : (k, 3) array
        The config's reference points (empty without any).
    """

    run_dir: Path
    front: list[dict[str, Any]]
    F: np.ndarray
    U: np.ndarray
    summary: dict[str, Any]
    config_text: str
    config: Any
    stroke_zero_mm: np.ndarray
    extremes: dict[str, int] = field(default_factory=dict)
    trajectories: dict[str, Trajectory] = field(default_factory=dict)
    util_keys: tuple = ACTUATOR_KEYS
    limit_info: dict = field(default_factory=dict)
    reference: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    selected: dict[str, Trajectory] = field(default_factory=dict)
    simulations: list[Simulation] = field(default_factory=list)

    @property
    def limits(self) -> dict[str, float]:
        """The limits' settings (interface units) keyed like the utilisations."""
        return {k: v.setting for k, v in self.limit_info.items()}

    @property
    def stage(self) -> str | None:
        """``"stage 2 of 3: insertion"`` when this folder is a stage of a sequence (its
        summary's ``config_source`` says so), else None: its figures and report name it."""
        import re

        found = re.search(r"\[(stage \d+ of \d+: .+)\]$", str(self.summary.get("config_source", "")))
        return found.group(1) if found else None

    @property
    def reference_label(self) -> str:
        ref = self.config.reference
        return ref.label if ref is not None and len(self.reference) else "reference"


def _read_json(path: Path) -> Any:
    return read_json(path, "missing (not a complete hexaplan run folder)")


def _front_arrays(front: Any, path: Path, keys, objective_keys=OBJECTIVE_KEYS
                  ) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(front, list):
        raise UserError(f"{path}: must be a list of solutions")
    F = np.zeros((len(front), len(objective_keys)))
    U = np.zeros((len(front), len(keys)))
    for i, sol in enumerate(front):
        if not isinstance(sol, dict):
            raise UserError(f"{path}: solution {i} must be a JSON object")
        missing = [k for k in ("objectives", "utilisation", "control_points", "knots", "duration")
                   if k not in sol]
        if missing:
            raise UserError(f"{path}: solution {i} has no {missing[0]}")
        try:
            F[i] = [float(sol["objectives"][k]) for k in objective_keys]
            U[i] = [float(sol["utilisation"][k]) for k in keys]
        except KeyError as exc:
            raise UserError(f"{path}: solution {i} has no {exc.args[0]}") from None
        except (TypeError, ValueError):
            raise UserError(f"{path}: solution {i}: objectives and utilisations must be "
                            "numbers") from None
    if not (np.isfinite(F).all() and np.isfinite(U).all()):
        raise UserError(f"{path}: objectives and utilisations must be finite numbers")
    return F, U


def load_run(run_dir: str | Path, records: dict[str, Trajectory] | None = None) -> RunData:
    """Load and check everything the report needs from a run folder.

    The extremes' records are their splines in ``front.json`` evaluated at 1 kHz on the run's
    config (what the trajectory CSVs hold, at full precision rather than the CSVs' 9 digits),
    so a folder without its CSVs still makes a report.

    Parameters
    ----------
    run_dir : str or Path
        A folder written by ``hexaplan plan``.
    records : dict or None
        Extremes' records already reduced from those rows (:func:`hexaplan.output.write_run`
        fills one while it writes the CSVs): they are not computed again.

    Returns
    -------
    RunData

    Raises
    ------
    UserError
        When a file is missing, unreadable or malformed; the message names it.
    """
    from ..config import parse_config
    from ..mechanism import build_mechanism
    from ..units import MM

    run_dir = Path(run_dir)
    if not run_dir.is_dir():
        raise UserError(f"{run_dir}: not a folder")
    front_path, summary_path = run_dir / "front.json", run_dir / "summary.json"
    front = _read_json(front_path)
    summary = _read_json(summary_path)
    if not isinstance(summary, dict):
        raise UserError(f"{summary_path}: must be a JSON object")
    cfg_path = run_dir / "config.toml"
    try:
        config_text = cfg_path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{cfg_path}: missing (not a complete hexaplan run folder)") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise UserError(f"{cfg_path}: cannot read: {exc}") from None
    config = parse_config(config_text, str(cfg_path))
    mech = build_mechanism(config)
    stroke_zero_mm = np.asarray(mech.stroke_zero) / MM
    from ..constraints import build_constraints
    from ..reference import reference_points

    constraints = build_constraints(config, mech)
    keys = tuple(c.key for c in constraints)
    info = limit_info(constraints)
    from ..objectives import make_objectives

    objectives = make_objectives(extra=config.objectives.extra)
    F, U = _front_arrays(front, front_path, keys, tuple(o.name for o in objectives))

    extremes: dict[str, int] = {}
    for name in (o.extreme for o in objectives):
        entry = (summary.get("extremes") or {}).get(name)
        if entry is None:
            continue
        i = entry.get("index") if isinstance(entry, dict) else None
        if not isinstance(i, int) or not 0 <= i < len(front):
            raise UserError(f"{summary_path}: extremes.{name}.index must be an index into "
                            f"front.json (0..{len(front) - 1}), got {i!r}")
        extremes[name] = i
    from ..problem import make_problem

    trajectories = {}
    problem = None
    for name, i in extremes.items():
        bare = (records or {}).get(name)
        if bare is None:
            problem = problem or make_problem(config, mech)
            bare = _extreme_record(front, front_path, i, name, config, problem)
        trajectories[name] = replace(
            bare, label=SOLUTION_LABELS[name], colour=SOLUTION_COLOURS[name],
            objectives=tuple(float(v) for v in F[i, :3]), front_index=i, limit_info=info,
            extra_objectives=tuple((o.label, float(F[i, k]), o.unit)
                                   for k, o in enumerate(objectives[3:], start=3)),
            start=tuple(config.task.start), euler=config.mechanism.euler)
    return RunData(run_dir=run_dir, front=front, F=F, U=U, summary=summary,
                   config_text=config_text, config=config, stroke_zero_mm=stroke_zero_mm,
                   extremes=extremes, trajectories=trajectories, util_keys=keys,
                   limit_info=info, reference=reference_points(config),
                   selected=load_selected(run_dir, config, len(front)),
                   simulations=load_simulations(run_dir))


def _extreme_record(front: list, front_path: Path, i: int, name: str, config, problem) -> Trajectory:
    """The record of front member ``i`` (an extreme), evaluated at the run folder's rate."""
    from ..io import SolutionFile

    spline = SolutionFile(front[i], f"{front_path.name}: solution {i}", None).spline(problem.layout)
    return evaluate_record(config, problem, spline, name, source=f"{name}.json")


def load_selected(run_dir: Path, config, front_size: int | None = None) -> dict[str, Trajectory]:
    """The solutions saved into a run folder by ``hexaplan select`` (``selected-*.json``),
    each evaluated at 1 kHz on its own machine (the config it records, else the run's).

    Parameters
    ----------
    run_dir : Path
    config : hexaplan.config.Config
        The run's config, for a solution file that records none.
    front_size : int or None
        A ``front_index`` outside ``0..front_size - 1`` is dropped (the file then stands alone).

    Returns
    -------
    dict of str to Trajectory
        By file stem, in name order.

    Raises
    ------
    UserError
        When a file is not a valid solution (the message names it).
    """
    out: dict[str, Trajectory] = {}
    for path in sorted(run_dir.glob("selected-*.json")):
        if not path.is_file():
            continue
        record = solution_record(path, fallback=config)
        if record.front_index is not None and front_size is not None and \
                not 0 <= record.front_index < front_size:
            record.front_index = None
        out[path.stem] = record
    return out


def load_simulations(run_dir: Path) -> list[Simulation]:
    """The simulations of a run folder: ``simulations/<name>/tracking.png`` (``plan
    --simulate``'s), then those ``hexaplan simulate`` wrote beside the folder's own solutions
    by default (``trajectories/<extreme>.sim/``, ``selected-<kind>.sim/``), each with its
    ``simulation.json`` when present (a folder without ``tracking.png`` is skipped).

    Raises
    ------
    UserError
        When a ``tracking.png`` is not a PNG or a ``simulation.json`` is not a JSON object.
    """
    # the extremes in the order every other section gives them, then the rest by name
    def order(p: Path):
        stem = p.name.removesuffix(".sim").removesuffix(".json")
        return (EXTREMES.index(stem) if stem in EXTREMES else len(EXTREMES), p.name)

    folders = []
    if (run_dir / "simulations").is_dir():
        folders += sorted((p for p in (run_dir / "simulations").iterdir() if p.is_dir()), key=order)
    beside = [p.with_suffix(".sim")
              for p in sorted((run_dir / "trajectories").glob("*.json"), key=order)]
    beside += [p.with_suffix(".sim") for p in sorted(run_dir.glob("selected-*.json"))]
    folders += [p for p in beside if p.is_dir()]
    out = []
    for sub in folders:
        rel = sub.relative_to(run_dir).as_posix()
        name = sub.name if rel.startswith("simulations/") else rel.replace("/", "-")
        png = sub / "tracking.png"
        if not png.is_file():
            continue
        try:
            with png.open("rb") as fh:
                head = fh.read(len(PNG_SIGNATURE))
        except OSError as exc:
            raise UserError(f"{png}: cannot read: {exc.strerror or exc}") from None
        if head != PNG_SIGNATURE:
            raise UserError(f"{png}: not a PNG image")
        info: Any = {}
        meta = sub / "simulation.json"
        if meta.exists():
            info = read_json(meta)
            if not isinstance(info, dict):
                raise UserError(f"{meta}: must be a JSON object")
        out.append(Simulation(name=name, png=png, info=info, folder=rel))
    return out
