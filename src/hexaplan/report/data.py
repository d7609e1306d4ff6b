"""Read a run folder back from its files alone (the layout of :mod:`hexaplan.output`).

Everything the report needs is loaded and checked here, before a single output file is
written, so that a bad or incomplete folder ends with one :class:`~hexaplan.errors.UserError`
naming the file and leaves nothing half-built behind.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..io import read_json
from ..errors import UserError
from ..io import TRAJECTORY_COLUMNS

__all__ = ["RunData", "Trajectory", "load_run", "downsample", "EXTREMES", "OBJECTIVE_KEYS",
           "ACTUATOR_KEYS", "MAX_PLOT_POINTS", "LimitInfo"]

EXTREMES = ("min_time", "min_energy", "min_jerk")
"""The three extreme solutions, in the order the report shows them."""
OBJECTIVE_KEYS = ("time_s", "energy_J", "max_jerk_mm_s3")
ACTUATOR_KEYS = ("stroke", "velocity", "acceleration", "jerk", "force")
"""The paper's five actuator limits, always present."""
MAX_PLOT_POINTS = 2000
"""Samples kept per trajectory for plotting (the CSVs are 1 kHz)."""


@dataclass
class Trajectory:
    """One exported trajectory, downsampled for plotting (interface units).

    Attributes
    ----------
    name : str
        ``min_time``, ``min_energy`` or ``min_jerk``.
    t : (n,) array
        Time (s).
    pose : (n, 6) array
        ``x, y, z`` (mm) and ``alpha, beta, gamma`` (deg).
    legs : dict of str to (n, 6) array
        ``len`` (mm), ``stroke`` (mm, from the home pose), ``vel`` (mm/s), ``acc`` (mm/s^2),
        ``jerk`` (mm/s^3), ``force`` (N), ``power`` (W), one column per leg.
    peaks : dict of str to (6,) array
        ``max |value|`` of each leg quantity over the full-rate file (not the downsample).
    samples : int
        Rows of the full-rate file.
    """

    name: str
    t: np.ndarray
    pose: np.ndarray
    legs: dict[str, np.ndarray]
    peaks: dict[str, np.ndarray]
    samples: int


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
    F : (n, 3) array
        Objectives of the front (s, J, mm/s^3).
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

    @property
    def limits(self) -> dict[str, float]:
        """The limits' settings (interface units) keyed like the utilisations."""
        return {k: v.setting for k, v in self.limit_info.items()}

    @property
    def reference_label(self) -> str:
        ref = self.config.reference
        return ref.label if ref is not None else "reference"


@dataclass(frozen=True)
class LimitInfo:
    """A constraint as the report shows it."""

    key: str
    label: str
    unit: str
    setting: object
    text: str
    """The limit in words (``leg velocity <= 15 mm/s``)."""


def _read_json(path: Path) -> Any:
    return read_json(path, "missing (not a complete hexaplan run folder)")


def _front_arrays(front: Any, path: Path, keys) -> tuple[np.ndarray, np.ndarray]:
    if not isinstance(front, list):
        raise UserError(f"{path}: must be a list of solutions")
    F = np.zeros((len(front), 3))
    U = np.zeros((len(front), len(keys)))
    for i, sol in enumerate(front):
        if not isinstance(sol, dict):
            raise UserError(f"{path}: solution {i} must be a JSON object")
        missing = [k for k in ("objectives", "utilisation", "control_points", "knots", "duration")
                   if k not in sol]
        if missing:
            raise UserError(f"{path}: solution {i} has no {missing[0]}")
        try:
            F[i] = [float(sol["objectives"][k]) for k in OBJECTIVE_KEYS]
            U[i] = [float(sol["utilisation"][k]) for k in keys]
        except KeyError as exc:
            raise UserError(f"{path}: solution {i} has no {exc.args[0]}") from None
        except (TypeError, ValueError):
            raise UserError(f"{path}: solution {i}: objectives and utilisations must be "
                            "numbers") from None
    if not (np.isfinite(F).all() and np.isfinite(U).all()):
        raise UserError(f"{path}: objectives and utilisations must be finite numbers")
    return F, U


def downsample(n: int, target: int = MAX_PLOT_POINTS) -> np.ndarray:
    """Row indices that thin ``n`` samples to about ``target``, keeping the first and last."""
    if n <= target:
        return np.arange(n)
    idx = np.unique(np.linspace(0, n - 1, target).round().astype(int))
    return idx


def _read_trajectory(path: Path, name: str, stroke_zero_mm: np.ndarray) -> Trajectory:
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
    col = {c: j for j, c in enumerate(header)}

    def block(pattern: str) -> np.ndarray:
        return table[:, [col[pattern.format(i=i)] for i in range(1, 7)]]

    full = {"len": block("len{i}_mm"), "vel": block("vel{i}_mm_s"), "acc": block("acc{i}_mm_s2"),
            "jerk": block("jerk{i}_mm_s3"), "force": block("force{i}_N"),
            "power": block("power{i}_W"), "base_angle": block("base_angle{i}_deg"),
            "platform_angle": block("platform_angle{i}_deg"),
            "clearance": table[:, [col["min_clearance_mm"]]],
            "condition": table[:, [col["condition_number"]]]}
    full["stroke"] = full["len"] - stroke_zero_mm
    peaks = {k: np.abs(v).max(axis=0) for k, v in full.items()}
    keep = downsample(len(table))
    pose_cols = [col[c] for c in TRAJECTORY_COLUMNS[1:7]]
    return Trajectory(name=name, t=table[keep, col["t_s"]], pose=table[np.ix_(keep, pose_cols)],
                      legs={k: v[keep] for k, v in full.items()}, peaks=peaks,
                      samples=len(table))


def load_run(run_dir: str | Path) -> RunData:
    """Load and check everything the report needs from a run folder.

    Parameters
    ----------
    run_dir : str or Path
        A folder written by ``hexaplan plan``.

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
    info = {c.key: LimitInfo(c.key, c.label, c.unit, c.setting, c.describe()) for c in constraints}
    F, U = _front_arrays(front, front_path, keys)

    extremes: dict[str, int] = {}
    for name in EXTREMES:
        entry = (summary.get("extremes") or {}).get(name)
        if entry is None:
            continue
        i = entry.get("index") if isinstance(entry, dict) else None
        if not isinstance(i, int) or not 0 <= i < len(front):
            raise UserError(f"{summary_path}: extremes.{name}.index must be an index into "
                            f"front.json (0..{len(front) - 1}), got {i!r}")
        extremes[name] = i
    trajectories = {name: _read_trajectory(run_dir / "trajectories" / f"{name}.csv", name,
                                           stroke_zero_mm) for name in extremes}
    return RunData(run_dir=run_dir, front=front, F=F, U=U, summary=summary,
                   config_text=config_text, config=config, stroke_zero_mm=stroke_zero_mm,
                   extremes=extremes, trajectories=trajectories, util_keys=keys,
                   limit_info=info, reference=reference_points(config))
