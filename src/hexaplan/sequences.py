"""Sequences on disk: the run folder of a sequence, sequence solutions, their setpoints.

A sequence's run folder holds one ordinary run folder per stage (``stages/NN-name/``, each
with its own front, report and checkpoint) and, at the top, the front of whole sequences::

    DIR/
      front.csv            time_s, energy_J, max_jerk_mm_s3 (then any extra objective's) of
                           each whole sequence, then the index of its member in every
                           stage's front
      front.json           the same, as records {"objectives", "members"}
      summary.json         kind "sequence", the stages, the extremes, the hypervolume
      config.toml          the resolved config with its [[task.stages]]
      trajectories/        min_time, min_energy, min_jerk (one per objective): sequence
                           solutions (.json) and their whole 1 kHz trajectory (.csv, dwells
                           included)
      stages/NN-name/      a complete run folder per stage
      manifest.json        written last

A *sequence solution* is a JSON object ``{"sequence": [stage records], "config": ...,
"config_digest": ...}`` whose stage records are ordinary solution records (control points,
knots, duration, objectives) plus ``name`` and ``dwell``. ``select`` writes one, ``evaluate``
and ``export`` read one: its stages are judged on the stage configs of its own config, and
``export`` writes one continuous setpoint file, at rest at each way-pose during its dwell.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import numpy as np

from .config import Config, config_digest, config_to_toml, stage_configs
from .errors import UserError, option
from .io import (atomic_writer, format_trajectory, read_json, solution_to_dict, trajectory_rows,
                 write_csv, write_json, TRAJECTORY_COLUMNS)
from .mechanism import build_mechanism
from .problem import make_problem
from .profile import profile_blocks
from .text import counted, printable
from .trajectory import samples_at

__all__ = ["write_sequence_run", "sequence_solution", "open_sequence", "OpenSequence",
           "sequence_rows", "sequence_trajectory", "write_sequence_trajectory",
           "write_sequence_setpoints", "is_sequence_file"]


def _stage_problems(config: Config):
    mech = build_mechanism(config)
    return [make_problem(cfg, mech) for cfg in stage_configs(config)], mech


def sequence_solution(result, i: int) -> dict:
    """The sequence solution record of member ``i`` of a planned sequence."""
    stages = []
    for k, (run, stage) in enumerate(zip(result.stages, result.config.task.stages)):
        m = int(result.members[i, k])
        rec = solution_to_dict(run.problem, run.X[m], run.evaluation, m,
                               certified=run.certified[m])
        stages.append({"name": stage.name, "dwell": stage.dwell, "front_index": m, **rec})
    F = result.objectives_out[i]
    return {"sequence": stages,
            "objectives": dict(zip(result.objective_names, map(float, F))),
            "config": config_to_toml(result.config), "config_digest": config_digest(result.config)}


def write_sequence_run(result, out_dir: str | Path) -> dict:
    """Write the run folder of a planned sequence (see the module docstring); returns its
    summary."""
    from .front import choose
    from .optimize.pareto import hypervolume
    from .optimize.sequence import stage_folder
    from .objectives import extreme_names
    from .output import summary as run_summary, trajectory_rate, versions, write_run
    from .rundir import clear_run, write_manifest

    out = Path(out_dir)
    clear_run(out, stages=[stage_folder(k, s.name) for k, s in enumerate(result.config.task.stages)])
    files = []
    stage_info = []
    for k, (run, stage) in enumerate(zip(result.stages, result.config.task.stages)):
        folder = stage_folder(k, stage.name)
        write_run(run, out / folder)
        s = run_summary(run)
        stage_info.append({"name": stage.name, "folder": folder, "dwell_s": stage.dwell,
                           "front_size": s["front_size"], "lower_bounds": s["lower_bounds"],
                           "limits_overridden": dict(stage.limits),
                           "time_bounds_s": (list(stage.time_bounds) if stage.time_bounds
                                             else None)})
    F = result.objectives_out
    objectives, names = result.objectives, result.objective_names
    k_cols = [f"stage{k + 1}_index" for k in range(len(result.stages))]
    write_csv(out / "front.csv", names + k_cols,
              np.hstack([F, result.members]) if len(F) else np.zeros((0, len(names) + len(k_cols))),
              fmt="%.17g")
    write_json(out / "front.json", [{"objectives": dict(zip(names, map(float, f))),
                                     "members": [int(v) for v in m]}
                                    for f, m in zip(F, result.members)])
    from .config import config_dict
    from .io import atomic_write

    atomic_write(out / "config.toml", config_to_toml(result.config))
    files += ["front.csv", "front.json", "config.toml"]
    extremes = {}
    problems, _ = _stage_problems(result.config)
    for name in extreme_names(objectives):
        if not len(F):
            break
        i = choose(F, name.replace("_", "-"), objectives=objectives)
        extremes[name] = {"index": i, **dict(zip(names, map(float, F[i])))}
        sol = sequence_solution(result, i)
        write_json(out / "trajectories" / f"{name}.json", sol)
        write_sequence_trajectory(out / "trajectories" / f"{name}.csv", sol, problems,
                                  trajectory_rate(F[i, 0]))
        files += [f"trajectories/{name}.json", f"trajectories/{name}.csv"]
    box = sequence_box(result)
    info = {"hexaplan": "plan", "kind": "sequence", "mechanism": result.config.mechanism.name,
            "stages": stage_info, "front_size": int(len(F)), "extremes": extremes,
            "hypervolume": hypervolume(F, box) if len(F) else 0.0, "hypervolume_box": box,
            "lower_bounds": sequence_floors(result),
            "dwell_s": list(result.dwell), "timings_s": {k.replace("_s", ""): round(v, 3)
                                                         for k, v in result.timings.items()},
            "versions": versions(), "config_source": result.config.source,
            "config": config_dict(result.config)}
    if result.empty:
        info["nothing_feasible"] = {"stages_without_front": [
            s["name"] for s in stage_info if s["front_size"] == 0],
            "why": nothing_found_words(result)}
    write_json(out / "summary.json", info)
    stage_files = [f"{s['folder']}/manifest.json" for s in stage_info]
    write_manifest(out, files + stage_files + ["summary.json"], {"kind": "sequence"})
    return info


def nothing_found_words(result) -> str:
    """Why a planned sequence has no whole sequence: each stage without a certified motion,
    by its number and name, with what stopped it (:func:`hexaplan.output.nothing_found`):
    ``"stage 3 (insert): the least-violating candidates exceed jerk (utilisation 11.2)"``.
    The reason was only in the stage's summary.json."""
    from .output import nothing_found, summary

    head, words = "no feasible motion found: ", []
    for k, (run, stage) in enumerate(zip(result.stages, result.config.task.stages)):
        info = summary(run)
        if not info["front_size"]:
            words.append(f"stage {k + 1} ({printable(stage.name)}): "
                         + nothing_found(info).removeprefix(head))
    return "; ".join(words)


def sequence_box(result) -> list[dict]:
    """The hypervolume box of a planned sequence's whole motions, from its stages' boxes
    (:func:`_stages_box`)."""
    return [_stages_box(o, k, result.stages, sum(result.dwell))
            for k, o in enumerate(result.objectives)]


def sequence_floors(result) -> dict:
    """No whole sequence is faster or smoother: ``time_s`` the stages' time floors and the
    dwells added up, ``max_jerk_mm_s3`` the largest stage's jerk floor."""
    from .units import MM

    return {"time_s": sum(r.task.min_time for r in result.stages) + sum(result.dwell),
            "max_jerk_mm_s3": max(r.task.min_jerk / MM for r in result.stages)}


def _stages_box(objective, k: int, stages, dwell: float) -> dict:
    """A sequence's hypervolume range of objective ``k`` from its stages' ranges (each a single
    move's, :meth:`hexaplan.objectives.Objective.box`), by the objective's rule: added up
    (``"sum"``: the time, plus the ``dwell`` seconds, the energy) or the widest (``"max"``:
    the jerk, from the largest floor to the largest limit, the peak force)."""
    boxes = [r.box[k] for r in stages]
    pick = sum if objective.across_stages() == "sum" else max
    shift = dwell if objective.name == "time_s" else 0.0
    return {"name": objective.name, "lo": pick(float(b["lo"]) for b in boxes) + shift,
            "hi": pick(float(b["hi"]) for b in boxes) + shift, "log": objective.log}


def is_sequence_file(data) -> bool:
    return isinstance(data, dict) and "sequence" in data


@dataclass(frozen=True)
class OpenSequence:
    """A sequence solution and what judges it: one problem and spline per stage."""

    where: str
    config: Config
    problems: list
    splines: list
    dwell: list[float]
    names: list[str]

    @property
    def duration(self) -> float:
        return float(sum(float(s.duration[0]) for s in self.splines) + sum(self.dwell))


def open_sequence(path: str | Path, data: dict | None = None) -> OpenSequence:
    """Read a sequence solution file (its own config decides the machine and the stages)."""
    from .config import parse_config
    from .io import check_config_digest, solution_from_dict
    from .trajectory import make_spline

    where = Path(path).name
    data = read_json(path, "no such solution file") if data is None else data
    if not is_sequence_file(data) or not isinstance(data.get("sequence"), list):
        raise UserError(f"{where}: not a sequence solution (no \"sequence\" list)")
    if not isinstance(data.get("config"), str):
        raise UserError(f"{where}: a sequence solution must carry its config (the TOML text)")
    config = parse_config(data["config"], f"{where} (its config)")
    # a sequence plays on its own config alone (no --config): its stages are that config's
    check_config_digest(data, config, where, remedy="select it again from its run folder "
                        "(hexaplan select SEQDIR --by ...), or judge each stage's own solution, "
                        "SEQDIR/stages/NN-name/trajectories/*.json, on a config of your own")
    stages = data["sequence"]
    if len(stages) != len(config.task.stages):
        raise UserError(f"{where}: a sequence solution of {counted(len(stages), 'stage')}, but "
                        f"its config has {counted(len(config.task.stages), 'stage')} "
                        "(task.stages)")
    problems, _ = _stage_problems(config)
    splines, dwell, names = [], [], []
    for k, (rec, problem, st) in enumerate(zip(stages, problems, config.task.stages)):
        x = solution_from_dict(problem.layout, rec, f"{where}: sequence[{k}]")
        # the stage's name and dwell are its config's: an edited one was ignored without a word
        for key, own in (("name", st.name), ("dwell", float(st.dwell))):
            if key in rec and not _same_value(rec[key], own):
                raise UserError(f"{where}: sequence[{k}].{key} is {printable(repr(rec[key]))}, "
                                f"but its config's stage {k + 1} has {key} "
                                f"{printable(repr(own))} (task.stages): the config the file "
                                "records decides; select it again from its run folder, or "
                                "change the config")
        nf = 6 * problem.layout.n_free
        splines.append(make_spline(problem.layout, x[None, :nf].reshape(1, -1, 6),
                                   x[None, nf:-1], x[-1:]))
        dwell.append(float(st.dwell))
        names.append(st.name)
    return OpenSequence(where=where, config=config, problems=problems, splines=splines,
                        dwell=dwell, names=names)


def _same_value(given, own) -> bool:
    """A stage record's ``name`` or ``dwell`` is its config's (a number as a number)."""
    if isinstance(own, float):
        return (isinstance(given, (int, float)) and not isinstance(given, bool)
                and float(given) == own)
    return given == own


def _segments(seq: OpenSequence):
    """``(start time, kind, k)``: motion k then dwell k, in order."""
    t = 0.0
    out = []
    for k, sp in enumerate(seq.splines):
        out.append((t, "motion", k))
        t += float(sp.duration[0])
        if seq.dwell[k] > 0:
            out.append((t, "dwell", k))
            t += seq.dwell[k]
    return out, t


def sequence_rows(seq: OpenSequence, times: np.ndarray, rows_of) -> Iterator[np.ndarray]:
    """Rows at global ``times`` (sorted), segment by segment: ``rows_of(problem, prof, t)``
    turns one stage's profile at local times into rows whose first column is replaced by the
    global time. During a dwell, and past the end, the motion's last sample (at rest at the
    way-pose: zero rates, jerk included, and the static force) repeats."""
    segments, total = _segments(seq)
    bounds = [s[0] for s in segments[1:]] + [np.inf]
    at = np.minimum(times, total)
    for (t0, kind, k), t1 in zip(segments, bounds):
        mask = (at >= t0) & (at < t1)
        if not mask.any():
            continue
        tg = times[mask]
        sp, problem = seq.splines[k], seq.problems[k]
        tf = float(sp.duration[0])
        local = np.clip(at[mask] - t0, 0.0, tf) if kind == "motion" else np.full(len(tg), tf)
        for part, prof in profile_blocks(problem.machine, sp, samples_at(sp, local)):
            if kind == "dwell":
                # at rest: the spline's jerk at its end (a left limit) is not the dwell's
                prof.pose[..., 3, :] = 0.0
                prof.lengths[..., 3, :] = 0.0
            rows = rows_of(problem, prof, local[part])
            rows[:, 0] = tg[part]
            yield rows[1:] if part.start > 0 else rows


def sequence_trajectory(seq: OpenSequence, rate: float = 1000.0) -> Iterator[np.ndarray]:
    """Blocks of rows of the whole sequence's trajectory (SPEC's trajectory columns) at
    ``rate`` Hz or a little faster (evenly over the whole, its ends included), dwells
    included; refused in one line, before anything is allocated, when it would need more
    than :data:`hexaplan.certify.MAX_SAMPLES` samples (10 MHz over a sequence had asked numpy
    for 29 GiB)."""
    from .certify import MAX_SAMPLES

    _, total = _segments(seq)
    count = total * rate
    if not np.isfinite(count) or count > MAX_SAMPLES:
        raise UserError(f"{seq.where}: the whole sequence, {total:g} s at "
                        f"{option('--rate', 'rate')} {rate:g} Hz, would need {count:.3g} "
                        f"samples; at most {MAX_SAMPLES:.0e} are allowed")
    times = np.linspace(0.0, total, max(int(np.ceil(count - 1e-9)) + 1, 2))
    return sequence_rows(seq, times, lambda p, prof, t: trajectory_rows(p, prof))


def write_sequence_trajectory(path: str | Path, sol: dict | OpenSequence, problems=None,
                              rate: float = 1000.0) -> int:
    """The whole sequence's trajectory CSV (SPEC columns) at ``rate`` Hz, dwells included
    (:func:`sequence_trajectory`)."""
    seq = sol if isinstance(sol, OpenSequence) else open_sequence(path, sol)
    blocks = sequence_trajectory(seq, rate)
    count = 0
    with atomic_writer(path) as fh:
        fh.write(",".join(TRAJECTORY_COLUMNS) + "\n")
        for rows in blocks:
            fh.write(format_trajectory(rows))
            count += len(rows)
    return count


def write_sequence_setpoints(path: str | Path, seq: OpenSequence, rate: float, fmt: str) -> tuple[int, list]:
    """Certify every stage, then write one continuous setpoint file (CSV or JSON) at
    ``t_k = k / rate``; returns the rows and the stage certificates."""
    from .export import _rows, certify_or_refuse, check_setpoint_rate, export_columns

    total = seq.duration
    n = check_setpoint_rate(total, rate, seq.where, path, fmt)
    for k in sorted(range(len(seq.splines)), key=lambda k: float(seq.splines[k].duration[0])):
        sp = seq.splines[k]
        # as for a single move: a stage's motion needs two setpoints within it (at 0.25 Hz a
        # 0.5 s lift fell between two of them, and the controller stepped over it); the
        # shortest stage is named (a trial's refusal named the first that fell short)
        try:
            check_setpoint_rate(float(sp.duration[0]), rate, seq.where)
        except UserError as exc:
            raise UserError(f"stage {k + 1} ({seq.names[k]}): {exc}") from None
    certs = [certify_or_refuse(p, sp, f"{seq.where}: stage {k + 1} ({seq.names[k]})")
             for k, (p, sp) in enumerate(zip(seq.problems, seq.splines))]
    times = np.arange(n) / rate
    # where each stage's motion starts in the file's time (its rows: start_s <= t_s <
    # start_s + duration_s, then its dwell)
    starts = [t0 for t0, kind, _ in _segments(seq)[0] if kind == "motion"]
    meta = {"hexaplan": "export", "solution": seq.where, "kind": "sequence", "rate_hz": rate,
            "samples": n, "duration_s": total,
            "stages": [{"name": name, "start_s": t0, "duration_s": float(sp.duration[0]),
                        "dwell_s": d,
                        "limits": {c.key: {"value": c.setting, "unit": c.unit}
                                   for c in p.constraints},
                        "certification": c.to_dict()}
                       for name, t0, sp, d, p, c in zip(seq.names, starts, seq.splines,
                                                        seq.dwell, seq.problems, certs)],
            "home_leg_lengths_mm": (seq.problems[0].machine.home_lengths * 1000.0).tolist(),
            "config_source": seq.config.source, "config_digest": config_digest(seq.config)}
    cols = export_columns()
    first = True
    with atomic_writer(path) as fh:
        if fmt == "json":
            meta["config"] = config_to_toml(seq.config)
            fh.write('{"metadata": ' + json.dumps(meta, allow_nan=False) + ', "columns": '
                     + json.dumps(cols) + ', "samples": [')
        else:
            fh.write("# " + json.dumps(meta, allow_nan=False) + "\n")
            fh.write("".join("# config: " + line + "\n"
                             for line in config_to_toml(seq.config).splitlines() if line))
            fh.write(",".join(cols) + "\n")
        for rows in sequence_rows(seq, times, _rows):
            if fmt == "json":
                fh.write(("" if first else ",") + ",".join(json.dumps(r) for r in rows.tolist()))
            else:
                fh.write(format_trajectory(rows, cols))
            first = False
        if fmt == "json":
            fh.write("]}\n")
    return n, certs
