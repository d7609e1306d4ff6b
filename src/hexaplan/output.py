"""The run folder: everything a planning run leaves behind, each file written atomically.

::

    DIR/
      front.csv            one row a Pareto solution (SPEC): objectives, utilisations, decision values
      front.json           the same solutions in SPEC's solution form, with objectives and utilisations
      summary.json         resolved config, seed, versions, algorithm, evaluations, timings,
                           extremes, hypervolume, lower bounds, the paper comparison
      config.toml          the resolved config (re-run with ``hexaplan plan --config DIR/config.toml``)
      history.csv          per generation: evaluations, front size, best of each objective
      trajectories/        min_time, min_energy, min_jerk: .json solution and 1 kHz .csv trajectory
      checkpoint.bin       the search state (``--resume``)
"""

from __future__ import annotations

import platform
from importlib import metadata
from pathlib import Path

import numpy as np

from .config import config_to_toml
from .front import choose
from .io import (TRAJECTORY_COLUMNS, decision_to_interface, front_header, solution_to_dict,
                 trajectory_table, write_csv, write_json, atomic_write)
from .optimize.pareto import HV_BOUNDS, hypervolume
from .optimize.run import RunResult
from .paper import TABLE_III, dominating_members
from .problem import OBJECTIVES
from .units import MM

__all__ = ["write_run", "summary", "EXTREMES", "versions", "front_rows"]

EXTREMES = ("min_time", "min_energy", "min_jerk")
TRAJECTORY_RATE = 1000.0


def versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("hexaplan", "numpy", "scipy", "pymoo", "ruckig", "matplotlib", "rich"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def front_rows(result: RunResult) -> np.ndarray:
    """The front CSV rows: objectives (s, J, mm/s^3), utilisations, decision values."""
    ev = result.evaluation
    return np.hstack([ev.objectives_out, ev.utilisation,
                      decision_to_interface(result.problem.layout, result.X)])


def summary(result: RunResult) -> dict:
    ev = result.evaluation
    F = ev.objectives_out
    task = result.task
    extremes = {}
    for name in EXTREMES:
        if len(F):
            i = choose(F, name.replace("_", "-"))
            extremes[name] = {"index": i, **dict(zip(OBJECTIVES, map(float, F[i])))}
    matches = dominating_members(F) if len(F) else [None] * len(TABLE_III)
    return {
        "hexaplan": "plan",
        "algorithm": result.algorithm,
        "seed": result.seed,
        "refine": result.config.optimizer.refine,
        "population": result.config.optimizer.population,
        "generations": result.config.optimizer.generations,
        "evaluations": result.evaluations,
        "refinement_subproblems": result.refined,
        "front_size": int(len(F)),
        "search_front_size": int(result.search_evaluation.feasible.sum()),
        "timings_s": {k.replace("_s", ""): round(v, 3) for k, v in result.timings.items()},
        "extremes": extremes,
        "hypervolume": hypervolume(F) if len(F) else 0.0,
        "hypervolume_space": {"time_s": HV_BOUNDS["time_s"], "energy_J": HV_BOUNDS["energy_J"],
                              "log10_jerk_mm_s3": [float(v) for v in HV_BOUNDS["log10_jerk"]],
                              "reference_point": [1.0, 1.0, 1.0]},
        "lower_bounds": {"time_s": task.min_time, "time_leg": task.min_time_leg + 1,
                         "max_jerk_mm_s3": task.min_jerk / MM},
        "paper_table_iii": [
            {"paper": dict(zip(OBJECTIVES, map(float, row))),
             "matched_by": None if m is None else {"index": m, **dict(zip(OBJECTIVES, map(float, F[m])))}}
            for row, m in zip(TABLE_III, matches)],
        "versions": versions(),
        "config_source": result.config.source,
    }


def write_run(result: RunResult, out_dir: str | Path) -> dict:
    """Write the run folder; returns the summary."""
    out = Path(out_dir)
    problem = result.problem
    ev = result.evaluation
    write_csv(out / "front.csv", front_header(problem.layout), front_rows(result), fmt="%.17g")
    write_json(out / "front.json", [solution_to_dict(problem.layout, x, ev, i)
                                    for i, x in enumerate(result.X)])
    atomic_write(out / "config.toml", config_to_toml(result.config))
    hist_keys = list(result.history[0]) if result.history else []
    write_csv(out / "history.csv", hist_keys,
              np.array([[h[k] for k in hist_keys] for h in result.history]), fmt="%.10g")
    info = summary(result)
    for name, entry in info["extremes"].items():
        i = entry["index"]
        x = result.X[i]
        table, dense = trajectory_table(problem, x, TRAJECTORY_RATE, min_samples=2000)
        write_csv(out / "trajectories" / f"{name}.csv", TRAJECTORY_COLUMNS, table, fmt="%.9g")
        write_json(out / "trajectories" / f"{name}.json", solution_to_dict(
            problem.layout, x, dense, 0, extra={"certified": {
                "rate_hz": TRAJECTORY_RATE, "samples": int(len(table)),
                "max_utilisation": float(dense.utilisation.max())}}))
    write_json(out / "summary.json", info | {"config": _config_dict(result)})
    return info


def _config_dict(result: RunResult) -> dict:
    import tomllib

    return tomllib.loads(config_to_toml(result.config))


def table_rows(result: RunResult) -> list[tuple]:
    """Rows for a Table III-style comparison: (label, paper objectives, ours)."""
    F = result.evaluation.objectives_out
    rows = []
    for k, (row, m) in enumerate(zip(TABLE_III, dominating_members(F) if len(F) else [None] * 10)):
        rows.append((f"{k + 1}", row, None if m is None else F[m]))
    return rows
