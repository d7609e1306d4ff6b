"""Trajectory records: one solution's motion as the figures and animations draw it.

A :class:`Trajectory` holds the quantities of SPEC's trajectory CSV (interface units), thinned
to about :data:`MAX_PLOT_POINTS` samples for plotting, with the peak of each quantity taken over
every sample of the full-rate motion. It is built the same way from a solution evaluated at
1 kHz (:func:`evaluate_record`, what the report and ``hexaplan plot`` draw), from the rows a
run's trajectory CSV is written from (:func:`reducer`, fed by
:func:`hexaplan.io.write_trajectory`) and from a trajectory CSV itself
(:func:`read_trajectory_csv`): all feed full-rate rows through one reducer, so every figure
draws one kind of record with one piece of code.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

import numpy as np

from ..errors import UserError
from ..io import TRAJECTORY_COLUMNS

__all__ = ["Trajectory", "LimitInfo", "limit_info", "read_trajectory_csv", "evaluate_record", "evaluate_table",
           "table_blocks", "solution_record", "reducer", "solution_label", "downsample", "MAX_PLOT_POINTS", "RATE_HZ", "LEG_COLUMNS",
           "leg_quantities"]

MAX_PLOT_POINTS = 2000
"""Samples kept per trajectory for plotting (the motion itself is sampled at 1 kHz)."""
RATE_HZ = 1000.0
"""Rate at which a solution is evaluated for its figures (the run folder's rate)."""
LEG_COLUMNS = {"len": "len{i}_mm", "vel": "vel{i}_mm_s", "acc": "acc{i}_mm_s2",
               "jerk": "jerk{i}_mm_s3", "force": "force{i}_N", "power": "power{i}_W",
               "base_angle": "base_angle{i}_deg", "platform_angle": "platform_angle{i}_deg"}
"""Record key -> per-leg CSV column pattern."""
SINGLE_COLUMNS = {"clearance": "min_clearance_mm", "condition": "condition_number"}
"""Record key -> one CSV column (a single trace, not one per leg)."""


@dataclass(frozen=True)
class LimitInfo:
    """A constraint as the figures show it."""

    key: str
    label: str
    unit: str
    setting: object
    text: str
    """The limit in words (``leg velocity <= 15 mm/s``)."""


def limit_info(constraints) -> dict[str, LimitInfo]:
    """The figures' view of constraint objects (:mod:`hexaplan.constraints`), keyed like the
    utilisations, in their order."""
    return {c.key: LimitInfo(c.key, c.label, c.unit, c.setting, c.describe()) for c in constraints}


@dataclass
class Trajectory:
    """One solution's motion, downsampled for plotting (interface units).

    Attributes
    ----------
    name : str
        A key that names it in file names (``min_time``, ``selected-knee``, ``solution``).
    t : (n,) array
        Time (s).
    pose : (n, 6) array
        ``x, y, z`` (mm) and ``alpha, beta, gamma`` (deg).
    legs : dict of str to (n, k) array
        ``len`` (mm), ``stroke`` (mm, from the home pose), ``vel`` (mm/s), ``acc`` (mm/s^2),
        ``jerk`` (mm/s^3), ``force`` (N), ``power`` (W), ``base_angle`` and ``platform_angle``
        (deg), one column per leg; ``clearance`` (mm, smallest pair) and ``condition``, one
        column.
    peaks : dict of str to (k,) array
        ``max |value|`` of each quantity over every sample of the full-rate motion.
    lows : dict of str to (k,) array
        ``min value`` of each quantity over every sample (the least clearance).
    samples : int
        Samples of the full-rate motion.
    label : str
        For people (``min time``, ``selected (knee)``).
    colour : str
        The colour of its titles.
    objectives : tuple of float or None
        ``(t_f s, energy J, max leg jerk mm/s^3)``.
    extra_objectives : tuple
        ``(label, value, unit)`` of each ``[objectives] extra`` objective (a front member's).
    source : str
        Where it came from (a file name), for captions.
    limit_info : dict of str to LimitInfo
        The constraints it is judged against (its machine's).
    start : (6,) tuple or None
        The task's start pose (mm, deg): positions are drawn relative to it.
    euler : str
        The Euler convention of its orientation angles.
    front_index : int or None
        Its index in the run's front, when it is a front member.
    closest_pair : str or None
        The pair of legs at the least clearance (``legs 2-3``), when the machine was known.
    """

    name: str
    t: np.ndarray
    pose: np.ndarray
    legs: dict[str, np.ndarray]
    peaks: dict[str, np.ndarray]
    samples: int
    lows: dict[str, np.ndarray] = field(default_factory=dict)
    label: str = ""
    colour: str = "#1d2330"
    objectives: tuple[float, float, float] | None = None
    extra_objectives: tuple = ()
    source: str = ""
    limit_info: dict = field(default_factory=dict)
    start: tuple | None = None
    euler: str = "xyz"
    front_index: int | None = None
    closest_pair: str | None = None

    @property
    def limits(self) -> dict:
        """The limits' settings (interface units) keyed like the utilisations."""
        return {k: v.setting for k, v in self.limit_info.items()}

    @property
    def duration(self) -> float:
        """``t_f`` (s)."""
        return float(self.t[-1])


def downsample(n: int, target: int = MAX_PLOT_POINTS) -> np.ndarray:
    """Row indices that thin ``n`` samples to about ``target``, keeping the first and last."""
    if n <= target:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, target).round().astype(int))


def leg_quantities(table: np.ndarray, header: list[str], stroke_zero_mm: np.ndarray,
                   where: str = "trajectory") -> tuple[np.ndarray, np.ndarray, dict]:
    """Time, pose and the record's quantities of full-rate rows of a trajectory table.

    Parameters
    ----------
    table : (s, c) array
        Rows in SPEC's trajectory CSV layout (``header`` names the columns).
    header : list of str
    stroke_zero_mm : (6,) array
        Leg lengths at the home pose (mm).
    where : str
        Named in the error for a missing column.

    Returns
    -------
    t : (s,) array
    pose : (s, 6) array
    legs : dict of str to (s, k) array
        As :attr:`Trajectory.legs`.
    """
    missing = [c for c in TRAJECTORY_COLUMNS if c not in header]
    if missing:
        raise UserError(f"{where}: missing column {missing[0]}")
    col = {c: j for j, c in enumerate(header)}
    legs = {k: table[:, [col[p.format(i=i)] for i in range(1, 7)]] for k, p in LEG_COLUMNS.items()}
    legs.update({k: table[:, [col[c]]] for k, c in SINGLE_COLUMNS.items()})
    legs["stroke"] = legs["len"] - stroke_zero_mm
    pose = table[:, [col[c] for c in TRAJECTORY_COLUMNS[1:7]]]
    return table[:, col["t_s"]], pose, legs


class _Reducer:
    """Full-rate rows in, a :class:`Trajectory` out: peaks over every row, a thinned copy for
    plotting; rows may come in blocks (bounded memory for long motions)."""

    def __init__(self, header: list[str], total: int, stroke_zero_mm: np.ndarray, where: str,
                 mechanism=None):
        self.header, self.zero, self.where = header, stroke_zero_mm, where
        self.mechanism = mechanism
        self.least = (np.inf, None)            # the least clearance (mm) and its pose
        self.keep = downsample(total)
        self.offset = 0
        self.parts: list[tuple[np.ndarray, np.ndarray, dict]] = []
        self.peaks: dict[str, np.ndarray] = {}
        self.lows: dict[str, np.ndarray] = {}

    def add(self, table: np.ndarray) -> None:
        t, pose, legs = leg_quantities(table, self.header, self.zero, self.where)
        for k, v in legs.items():
            hi, lo = np.abs(v).max(axis=0), v.min(axis=0)
            self.peaks[k] = np.maximum(self.peaks[k], hi) if k in self.peaks else hi
            self.lows[k] = np.minimum(self.lows[k], lo) if k in self.lows else lo
        if "clearance" in legs and len(table):
            k = int(np.argmin(legs["clearance"][:, 0]))
            if legs["clearance"][k, 0] < self.least[0]:
                self.least = (float(legs["clearance"][k, 0]), pose[k].copy())
        rows = self.keep[(self.keep >= self.offset) & (self.keep < self.offset + len(table))] - self.offset
        self.parts.append((t[rows], pose[rows], {k: v[rows] for k, v in legs.items()}))
        self.offset += len(table)

    def record(self, name: str, **info) -> Trajectory:
        t = np.concatenate([p[0] for p in self.parts])
        pose = np.concatenate([p[1] for p in self.parts])
        legs = {k: np.concatenate([p[2][k] for p in self.parts]) for k in self.parts[0][2]}
        pair = (closest_pair(self.mechanism, self.least[1])
                if self.mechanism is not None and self.least[1] is not None else None)
        return Trajectory(name=name, t=t, pose=pose, legs=legs, peaks=self.peaks, lows=self.lows,
                          samples=self.offset, closest_pair=pair, **info)


def closest_pair(mechanism, pose_mm_deg: np.ndarray) -> str:
    """The pair of legs whose axes come closest at a pose (mm, deg): ``"legs 2-3"``."""
    from ..constraints import LegClearance
    from ..task import static_profile
    from ..units import pose_to_si

    clearance = LegClearance(0.0, mechanism)
    prof = static_profile(mechanism, pose_to_si(np.asarray(pose_mm_deg, dtype=float))[None])
    return clearance.component_labels()[int(np.argmin(clearance.values(prof)[0, 0]))]


def read_trajectory_csv(path: Path, name: str, stroke_zero_mm: np.ndarray, **info) -> Trajectory:
    """The record of a trajectory CSV (SPEC "Files").

    Parameters
    ----------
    path : Path
    name : str
        The record's name (``min_time`` ...).
    stroke_zero_mm : (6,) array
        Leg lengths at the home pose (mm).
    **info
        ``label``, ``colour``, ``objectives``, ``source`` of the record.

    Raises
    ------
    UserError
        When the file is missing, unreadable, lacks a column or holds a non-finite number.
    """
    try:
        with path.open(encoding="utf-8") as fh:
            header = fh.readline().strip().split(",")
            table = np.loadtxt(fh, delimiter=",", ndmin=2)
    except FileNotFoundError:
        raise UserError(f"{path}: missing (the run folder lists {name} among its extremes)") from None
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise UserError(f"{path}: not a trajectory CSV: {exc}") from None
    missing = [c for c in TRAJECTORY_COLUMNS if c not in header]
    if missing:
        raise UserError(f"{path}: missing column {missing[0]}")
    if table.shape[1] != len(header) or len(table) < 2 or not np.isfinite(table).all():
        raise UserError(f"{path}: needs at least two rows of {len(header)} finite numbers")
    reducer = _Reducer(header, len(table), stroke_zero_mm, str(path))
    reducer.add(table)
    return reducer.record(name, source=path.name, **info)


def table_blocks(problem, spline, samples) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """SPEC trajectory rows of one spline at ``samples``, block by block without overlap:
    ``(rows (m, c), quadrature weights (m,))`` pairs (bounded memory)."""
    from ..io import trajectory_rows
    from ..profile import profile_blocks

    for part, prof in profile_blocks(problem.machine, spline, samples):
        rows, weights = trajectory_rows(problem, prof), samples.weights[0, part]
        if part.start > 0:                 # blocks overlap by one sample
            rows, weights = rows[1:], weights[1:]
        yield rows, weights


def evaluate_table(problem, spline, t) -> np.ndarray:
    """SPEC trajectory rows (interface units, :data:`~hexaplan.io.TRAJECTORY_COLUMNS`) of one
    spline at the times ``t (s,)``."""
    from ..trajectory import samples_at

    return np.concatenate([rows for rows, _ in table_blocks(problem, spline, samples_at(spline, t))])


def evaluate_record(config, problem, spline, name: str, rate: float = RATE_HZ,
                    **info) -> Trajectory:
    """The record of a spline evaluated at ``rate`` Hz (at least 2000 samples), like the
    trajectories of a run folder, with its objectives (the energy under the config's
    definition, integrated over every sample).

    Parameters
    ----------
    config : hexaplan.config.Config
        The resolved config it is judged on.
    problem : hexaplan.problem.Problem
        That config's problem (machine, task, constraints).
    spline : hexaplan.trajectory.Spline
        A batch of one.
    name : str
    rate : float
        Samples per second.
    **info
        ``label``, ``colour``, ``source`` of the record.

    Raises
    ------
    UserError
        When the motion is too long to sample at ``rate``.
    """
    from ..certify import MAX_SAMPLES
    from ..objectives import ENERGIES, energy_integrals
    from ..trajectory import uniform_samples

    duration = float(spline.duration[0])
    if not np.isfinite(duration) or duration * rate > MAX_SAMPLES:
        raise UserError(f"{info.get('source') or name}: duration {duration:g} s at {rate:g} Hz "
                        f"would need more than {MAX_SAMPLES:.0e} samples")
    samples = uniform_samples(spline, rate, min_samples=2000)
    reduce = reducer(problem, samples.t.shape[1], name)
    energies = np.zeros(3)
    power_cols = [TRAJECTORY_COLUMNS.index(f"power{i}_W") for i in range(1, 7)]
    for rows, weights in table_blocks(problem, spline, samples):
        reduce.add(rows)
        energies += energy_integrals(rows[None, :, power_cols], weights[None])[0]
    objectives = (duration, float(energies[ENERGIES.index(config.objectives.energy)]),
                  float(reduce.peaks["jerk"].max()))
    return reduce.record(name, objectives=objectives, limit_info=limit_info(problem.constraints),
                         start=tuple(config.task.start), euler=config.mechanism.euler, **info)


def reducer(problem, samples: int, where: str) -> _Reducer:
    """A reducer of ``samples`` full-rate rows of SPEC's trajectory table (the columns
    :func:`~hexaplan.io.trajectory_rows` computes) on ``problem``'s machine: ``add(rows)``
    block by block, then ``record(name, **info)``. ``where`` names it in errors."""
    from ..units import MM

    zero = np.asarray(problem.mechanism.stroke_zero) / MM
    return _Reducer(list(TRAJECTORY_COLUMNS), samples, zero, where, problem.mechanism)


def solution_label(stem: str, data: dict) -> tuple[str, str]:
    """``(label, colour)`` of a solution file: what chose it (``selected (knee)``), else an
    extreme's name (``min time``, for ``trajectories/min_time.json``), else its file stem."""
    from .style import SELECTED_COLOUR, SOLUTION_COLOURS, SOLUTION_LABELS

    by = data.get("selected_by")
    if isinstance(by, str):
        return f"selected ({by})", SELECTED_COLOUR
    if stem in SOLUTION_LABELS or stem.startswith("min_"):
        return SOLUTION_LABELS[stem], SOLUTION_COLOURS[stem]
    return stem, SELECTED_COLOUR


def solution_record(path: str | Path, config=None, fallback=None, note=None) -> Trajectory:
    """A solution file evaluated at 1 kHz on its own machine, as a figure record.

    Parameters
    ----------
    path : path
        Solution JSON.
    config : path, shipped name, Config or None
        Judge it on this config instead of the one it records.
    fallback : Config or None
        The config of a file that records none (None: the embedded default).
    note : callable or None
        Told in one line when ``config`` differs from the solution's own.

    Returns
    -------
    Trajectory
        Named by the file's stem, labelled by what chose it (``selected (knee)``), an
        extreme's name or the file's stem; ``front_index`` as the file records it.
    """
    from ..io import front_index, read_solution
    from ..solutions import open_solution

    path = Path(path)
    if config is None and fallback is not None and read_solution(path).config is None:
        config = fallback
    return opened_record(open_solution(path, config, note=note or (lambda _: None)), path)


def opened_record(opened, path: str | Path) -> Trajectory:
    """The figure record of an opened solution file (:func:`hexaplan.solutions.open_solution`)
    at ``path``: :func:`solution_record` once the file is open."""
    from ..io import front_index

    path = Path(path)
    data, stem = opened.file.data, path.stem
    label, colour = solution_label(stem, data)
    return evaluate_record(opened.config, opened.problem, opened.spline, stem, label=label,
                           colour=colour, source=path.name, front_index=front_index(data))
