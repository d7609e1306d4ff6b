"""The run folder: everything a planning run leaves behind, each file written atomically.

::

    DIR/
      front.csv            one row a Pareto solution, SPEC's columns first (three objectives, five
                           actuator utilisations, decision values), then any further objective,
                           the further limits' utilisations, the certified utilisations
      front.json           the same solutions in SPEC's solution form, with objectives and utilisations
      summary.json         resolved config, seed, versions, algorithm, evaluations, timings (of
                           this process; resumed_at_generation after a resume),
                           extremes, hypervolume and its box, lower bounds, the reference comparison
      config.toml          the resolved config (re-run with ``hexaplan plan --config DIR/config.toml``)
      history.csv          per generation: evaluations, front size, best of each objective
      trajectories/        min_time, min_energy, min_jerk: .json solution (with its config and
                           certificate) and .csv trajectory at 1 kHz (at least 2000
                           samples; at most 200,000, spread over a motion beyond 200 s)
      checkpoint.bin       the search state (``--resume``)
      manifest.json        written last: every data file with its size and SHA-256
                           (:mod:`hexaplan.rundir`); without it the folder is incomplete

An empty front (nothing feasible found) writes front.csv, front.json (empty), summary.json,
config.toml and history.csv, and no trajectories.
"""

from __future__ import annotations

import platform
from importlib import metadata
from pathlib import Path

import numpy as np

from .config import config_to_toml
from .front import choose
from .io import (as_written, atomic_write, decision_to_interface, front_header, front_order,
                 solution_to_dict, write_csv, write_json, write_trajectory)
from .optimize.pareto import hypervolume
from .optimize.run import RunResult
from .reference import comparison
from .trajectory import decode, uniform_samples
from .units import MM

__all__ = ["write_run", "summary", "EXTREMES", "versions", "front_rows", "TRAJECTORY_RATE",
           "MAX_TRAJECTORY_ROWS", "trajectory_rate"]

EXTREMES = ("min_time", "min_energy", "min_jerk")
"""The extremes of the default three objectives (a problem with more has one per objective:
:func:`hexaplan.objectives.extreme_names`)."""
TRAJECTORY_RATE = 1000.0
"""Samples per second of a run folder's trajectory tables, up to :data:`MAX_TRAJECTORY_ROWS`."""
MAX_TRAJECTORY_ROWS = 200_000
"""Most rows of a run folder's trajectory table: a motion longer than 200 s is sampled at
``MAX_TRAJECTORY_ROWS / duration`` (a 1e4 s smoothest motion wrote 9.3 GB at 1 kHz; ``hexaplan
evaluate --rate`` and ``export`` give any rate)."""


def trajectory_rate(duration: float) -> float:
    """The rate (Hz) of a run folder's trajectory table of a motion of ``duration`` s."""
    return min(TRAJECTORY_RATE, MAX_TRAJECTORY_ROWS / max(float(duration), 1e-12))


def versions() -> dict:
    out = {"python": platform.python_version()}
    for pkg in ("hexaplan", "numpy", "scipy", "pymoo", "ruckig", "matplotlib", "rich", "numba"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def front_rows(result: RunResult) -> np.ndarray:
    """The front CSV rows (:func:`~hexaplan.io.front_order`): objectives (s, J, mm/s^3),
    utilisations (the peaks on the certification grid), decision values, the certified
    utilisations (bounds over every instant)."""
    ev = result.evaluation
    certified = np.asarray(result.certified, dtype=float).reshape(len(result.X),
                                                                  len(result.problem.names))
    rows = np.hstack([ev.objectives_out, ev.utilisation,
                      decision_to_interface(result.problem.layout, result.X), certified])
    return rows[:, front_order(result.problem)]


def summary(result: RunResult) -> dict:
    ev = result.evaluation
    F = ev.objectives_out
    task = result.task
    names = result.problem.objective_names
    extremes = {}
    binding = ev.binding_all()
    for o in result.problem.objectives:
        name = o.extreme
        if len(F):
            i = choose(F, name.replace("_", "-"), objectives=result.problem.objectives)
            extremes[name] = {"index": i, **dict(zip(names, map(float, F[i]))),
                              "binding": binding[i][0] if binding[i] else None,
                              "binding_limits": binding[i]}
    out = {
        "hexaplan": "plan",
        "mechanism": result.config.mechanism.name,
        "algorithm": result.algorithm,
        "seed": result.seed,
        "refine": result.config.optimizer.refine,
        "population": result.config.optimizer.population,
        "generations": result.config.optimizer.generations,
        "evaluations": result.evaluations,
        "refinement_subproblems": result.refined,
        "front_size": int(len(F)),
        "search_front_size": int(result.search_evaluation.feasible.sum()),
        "constraints": list(result.problem.names),
        "timings_s": {k.replace("_s", ""): round(v, 3) for k, v in result.timings.items()},
        **({"resumed_at_generation": result.resumed_at} if result.resumed_at is not None else {}),
        "extremes": extremes,
        "hypervolume": hypervolume(F, result.box) if len(F) else 0.0,
        "hypervolume_box": result.box,
        "lower_bounds": {"time_s": task.min_time, "time_leg": task.min_time_leg + 1,
                         **({"time_limit": task.min_time_by} if task.min_time_by else {}),
                         "max_jerk_mm_s3": task.min_jerk / MM},
        "energy_scale_J": task.energy_scale,
        "versions": versions(),
        "config_source": result.config.source,
    }
    ref = comparison(result.config, F)
    if ref is not None:
        out["reference"] = ref
    if result.empty:
        miss, stage = result.closest_miss(), "search"
        if miss is None and result.certification_miss is not None:
            miss, stage = result.certification_miss, "certification"
        # a utilisation that is not finite (a singular pose, a bound that is not defined) is
        # written as null: JSON has no infinity
        out["nothing_feasible"] = ({"constraint": miss[0], "stage": stage,
                                    "utilisation": float(miss[1]) if np.isfinite(miss[1]) else None}
                                   if miss else {"constraint": None, "utilisation": None,
                                                 "stage": None})
    return out


def write_run(result: RunResult, out_dir: str | Path, on_file=None,
              trajectories: bool = True, workers: int | None = None,
              records: dict | None = None) -> dict:
    """Write the run folder, the manifest last; returns the summary. ``on_file(name)`` is
    called after each file is written (a test hook); ``trajectories=False`` leaves out the
    1 kHz trajectory CSVs (their solution JSONs are still written; a batch of many tasks
    saves most of its disk that way); ``workers`` processes write them (default: up to 2
    cores). A ``records`` dict is filled with each extreme's figure record
    (:class:`hexaplan.report.records.Trajectory`, bare: no label or objectives) reduced from
    the rows its CSV is written from, so that the report need not compute them again
    (:func:`hexaplan.report.build_report`)."""
    done = on_file or (lambda name: None)
    from .rundir import clear_run, write_manifest

    out = Path(out_dir)
    clear_run(out)
    problem = result.problem
    ev = result.evaluation
    files = ["front.csv", "front.json", "config.toml", "history.csv"]
    write_csv(out / "front.csv", front_header(problem), front_rows(result), fmt="%.17g")
    done("front.csv")
    write_json(out / "front.json", [solution_to_dict(problem, x, ev, i, certified=result.certified[i])
                                    for i, x in enumerate(result.X)])
    atomic_write(out / "config.toml", config_to_toml(result.config))
    hist_keys = list(dict.fromkeys(k for h in result.history for k in h if k != "closest_miss"))
    write_csv(out / "history.csv", hist_keys,
              np.array([[h.get(k, np.nan) for k in hist_keys] for h in result.history]),
              fmt="%.10g")
    info = summary(result)
    # each table is written from the motion as its JSON reads back, so that evaluate of the
    # JSON gives the table to the last digit
    extremes = {name: (entry["index"], as_written(problem.layout,
                                                  decode(problem.layout, result.X[entry["index"]])))
                for name, entry in info["extremes"].items()}
    written = (_write_trajectories(out / "trajectories", problem, extremes, workers,
                                   keep=records is not None) if trajectories else {})
    rows = {name: n for name, (n, _) in written.items()}
    if records is not None:
        records.update({name: rec for name, (_, rec) in written.items()})
    for name, (i, spline) in extremes.items():
        x = result.X[i]
        extra = {"front_index": i}
        if result.certificates:
            extra["certification"] = result.certificates[i]
        if trajectories:
            # the rate of the rows as written: evenly spaced from 0 to t_f, at least 2000 of
            # them (a motion shorter than 2 s is sampled more densely than 1 kHz)
            duration = float(spline.duration[0])
            extra["trajectory_csv"] = {"rate_hz": (rows[name] - 1) / duration,
                                       "samples": rows[name]}
            files.append(f"trajectories/{name}.csv")
        write_json(out / "trajectories" / f"{name}.json", solution_to_dict(
            problem, x, ev, i, certified=result.certified[i], config=result.config, extra=extra))
        files.append(f"trajectories/{name}.json")
    write_json(out / "summary.json", info | {"config": _config_dict(result)})
    done("summary.json")
    write_manifest(out, files + ["summary.json"], {"front_size": info["front_size"]})
    done("manifest.json")
    return info


def _write_trajectories(folder: Path, problem, splines: dict, workers: int | None,
                        keep: bool = False) -> dict[str, tuple]:
    """Write ``folder/<name>.csv`` of each ``name: (index, spline)`` at :func:`trajectory_rate`,
    the files on both cores (formatting a million numbers is the slow part); returns the rows
    of each and, with ``keep``, its figure record (else None). If the work is interrupted, no
    temporary file of it is left behind."""
    from .optimize.parallel import fork_map

    def write(item):
        name, (_, spline) = item
        samples = uniform_samples(spline, trajectory_rate(spline.duration[0]), min_samples=2000)
        reduce = None
        if keep:
            from .report.records import reducer

            reduce = reducer(problem, samples.t.shape[1], name)
        n = write_trajectory(folder / f"{name}.csv", problem, spline, samples,
                             sink=reduce.add if reduce else None)
        return n, reduce.record(name, source=f"{name}.json") if reduce else None

    # longest first: the processes then finish at about the same time
    items = sorted(splines.items(), key=lambda item: -float(item[1][1].duration[0]))
    try:
        done = fork_map(write, items, workers)
    except BaseException:
        # a process killed while writing leaves its temporary file (io.atomic_writer)
        for name in splines:
            for tmp in folder.glob(f".{name}.csv.*.tmp"):
                tmp.unlink(missing_ok=True)
        raise
    return {name: out for (name, _), out in zip(items, done)}


def nothing_found(info: dict) -> str:
    """Why a run found no certified motion, from its summary's ``nothing_feasible``:
    ``"no feasible motion found: ..."`` naming the limit that stopped it and where."""
    miss = info.get("nothing_feasible") or {}
    u = miss.get("utilisation")
    if miss.get("constraint") and miss.get("stage") == "certification":
        bound = (f"certified bound {_above_one(float(u))} of the limit" if u is not None
                 else "no finite bound between samples")
        why = (f"the search's feasible candidates all failed the certification, the closest on "
               f"{miss['constraint']} ({bound})")
    elif miss.get("constraint"):
        why = (f"the least-violating candidates exceed {miss['constraint']} "
               + (f"(utilisation {float(u):.3g})" if u is not None
                  else "(its ratio is not finite: a singular pose on the way?)"))
    else:
        why = "the search's feasible candidates all failed the certification"
    return f"no feasible motion found: {why}"


def _above_one(u: float) -> str:
    """``u > 1`` with as many digits as it takes to show that it is above 1 (at least 4)."""
    from .text import apart

    return apart(u, 1.0, 4, "g")


def _config_dict(result: RunResult) -> dict:
    from .config import config_dict

    return config_dict(result.config)


def table_rows(result: RunResult) -> list[tuple]:
    """Rows of the reference comparison: (label, reference objectives, ours or None)."""
    ref = comparison(result.config, result.evaluation.objectives_out)
    if ref is None:
        return []
    rows = []
    for k, row in enumerate(ref["points"]):
        r = row["reference"]
        m = row["matched_by"]
        rows.append((f"{k + 1}", [r["time_s"], r["energy_J"], r["max_jerk_mm_s3"]],
                     None if m is None else [m["time_s"], m["energy_J"], m["max_jerk_mm_s3"]]))
    return rows
