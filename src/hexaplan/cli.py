"""The ``hexaplan`` command: a thin layer over the library.

Exit status: 0 success; 1 a bug (the traceback is kept); 2 bad input (one line on stderr that
names the problem, no traceback, nothing half-written); 3 ``plan`` found no feasible motion
(the line names the limit the best candidates exceed); 130 interrupted (SIGINT or SIGTERM;
the line names the checkpoint to ``--resume`` from).
"""

from __future__ import annotations

import argparse
import contextlib
import errno
import math
import os
import sys
import threading
from importlib import import_module
from pathlib import Path

from .config import Config, load_config, shipped_config_text, shipped_configs
from .errors import UserError
from .optimize.algorithms import algorithm_names
from .progress import sequence_stage
from .text import apart, counted, decimals, expected_number, file_size, printable, sig

# numpy and the model are imported inside the commands, so that the process is ready to
# handle SIGTERM (as an interrupt) within a few tens of milliseconds of starting

__all__ = ["main", "build_parser", "NOTHING_FEASIBLE"]

NOTHING_FEASIBLE = 3
"""Exit status of ``plan`` when no feasible motion was found (2 is bad input)."""
LARGE_EXPORT_BYTES = 1e9
"""An export estimated larger than this (bytes) says so before it is written."""


def number_argument(kind: str = "positive", cast=float):
    """An argparse type for a finite number read by ``cast`` that is ``kind``: ``"positive"``,
    ``"nonnegative"`` or ``"fraction"`` (above -1, a relative change); anything else is refused
    with a message that names what it must be."""
    def parse(text: str):
        try:
            value = shown = cast(text)
        except ValueError:
            value, shown = math.nan, None
        ok = math.isfinite(value) and {"positive": value > 0, "nonnegative": value >= 0,
                                        "fraction": value > -1}[kind]
        if not ok:
            infinite = shown is not None and not math.isfinite(shown)
            want = (expected_number(kind, shown) if kind != "fraction" else
                    "a finite number greater than -1" if infinite else "a number greater than -1")
            raise argparse.ArgumentTypeError(f"must be {want}, got {text!r}")
        return value
    return parse


def _int_at_least(lo: int, hi: int | None = None):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        if hi is not None and value > hi:
            raise argparse.ArgumentTypeError(f"must be an integer <= {hi}, got {text!r}")
        return value
    return parse


def _path(text: str) -> str:
    if text.strip() == "":
        raise argparse.ArgumentTypeError("must not be empty")
    return text


class _Parser(argparse.ArgumentParser):
    """argparse that raises a one-line :class:`UserError` instead of printing usage and exiting."""

    def error(self, message: str):  # noqa: D401
        # the top level's own name is already the line's prefix ("hexaplan: error: ..."): a
        # command's error names the command alone ("hexaplan: error: export: argument ...")
        command = self.prog.split(" ", 1)[1] if self.prog.startswith("hexaplan ") else self.prog
        raise UserError(message if self.prog == "hexaplan" else f"{command}: {message}")


def _note(text: str) -> None:
    print(f"hexaplan: note: {text}", file=sys.stderr)


def _load(args, task: bool = True) -> tuple[Config, "object"]:
    """The config of ``--config`` and its machine, its task validated (``task``), or only the
    machine (a motion of one's own is judged on the machine whatever the config's task)."""
    from .mechanism import build_mechanism
    from .task import validate_machine, validate_task

    config = load_config(args.config)
    mech = build_mechanism(config)
    (validate_task if task else validate_machine)(config, mech)
    return config, mech


def _solution(args):
    """The solution file of ``args.solution`` and the config to judge it on: its own
    (embedded) config unless ``--config`` names another, which is then said on stderr."""
    from .solutions import open_solution

    return open_solution(args.solution, args.config, note=_note)


# ---------------------------------------------------------------------------------------------


def cmd_config(args) -> int:
    if args.list and args.name:
        raise UserError(f"config: --list lists the shipped configs; give it no name (or drop "
                        f"--list to print {args.name!r})")
    if args.list:
        for name, first in shipped_configs().items():
            print(f"{name:<12} {first}")
        return 0
    sys.stdout.write(shipped_config_text(args.name or "pap"))
    return 0


def cmd_check(args) -> int:
    if not getattr(args, "workspace", False):
        given = [f"--{name.replace('_', '-')}" for name in ("workspace_span",
                 "workspace_angle_span", "workspace_out") if getattr(args, name, None) is not None]
        if given:
            raise UserError(f"hexaplan check: {given[0]} needs --workspace")
    if getattr(args, "workspace_out", None) is None:
        args.workspace_out = "workspace.png"
    config, mech = _load(args)
    if getattr(args, "workspace", False):
        from .io import ensure_writable

        if Path(args.workspace_out).suffix.lower() != ".png":
            raise UserError(f"--workspace-out {args.workspace_out}: the workspace map is a PNG "
                            "image; give a name ending in .png")
        from .workspace import check_spans

        check_spans(getattr(args, "workspace_span", None),
                    getattr(args, "workspace_angle_span", None))
        ensure_writable(args.workspace_out)           # before any output, not after the maps
    print(f"{printable(config.mechanism.name)}  ({printable(config.source)})")
    print(f"euler convention: {config.mechanism.euler}; gravity {list(config.mechanism.gravity)} m/s^2")
    if config.is_sequence:
        from .config import stage_configs

        for k, (st, cfg) in enumerate(zip(config.task.stages, stage_configs(config))):
            print(f"\nstage {k + 1} of {len(config.task.stages)}: {printable(st.name)}"
                  + (f" (then {st.dwell:g} s at rest)" if st.dwell else "")
                  + (f"; limits overridden: {', '.join(f'{a} = {b}' for a, b in st.limits)}"
                     if st.limits else "")
                  + (f"; time bounds {_bounds_text(st.time_bounds)}" if st.time_bounds else ""))
            _check_task(cfg, mech, args, _bounds_key(k, st))
    else:
        _check_task(config, mech, args)
    from .plausibility import config_notes

    notes = config_notes(config, mech)
    if notes:
        print()
    for note in notes:
        print(f"note: {printable(note)}")
    print("task OK" + (f" ({len(notes)} note{'s' if len(notes) > 1 else ''} above)" if notes
                       else ""))
    return 0


NEAR_SINGULAR = 20.0
"""``check`` notes a straight path whose condition number exceeds this when no
``limits.condition_number`` is set (the shipped machines' paths stay below 5, their limits
are 10 to 20)."""
NEAR_FLOOR = 0.05
"""``check`` notes a longest allowed duration less than this fraction above the time floor."""


def _share(u: float) -> str:
    """A share of a limit as a percentage, one decimal (more where it takes them to read on
    its own side of 100 %: "99.995%", not "100.0%"), or two significant digits below 0.1 % (a
    micrometre move's stroke use read "0.0%")."""
    if u == 0 or u != u:
        return f"{u:.1%}"
    return apart(100 * u, 100.0) + "%" if abs(u) >= 1e-3 else f"{100 * u:.2g}%"


def _check_task(config, mech, args, bounds_key: str = "trajectory.time_bounds") -> None:
    """The demands of one single-move task, printed (``bounds_key``: where its time bounds
    were set)."""
    import numpy as np

    from .constraints import CONSTRAINT_TYPES
    from .task import analyse_task, nearest_limit
    from .units import MM

    rep = analyse_task(config, mech)
    lim = config.limits
    print()
    print(f"{'leg':<3} {'start_mm':>10} {'goal_mm':>10} {'travel_mm':>11} {'stroke_start_mm':>15} "
          f"{'stroke_goal_mm':>14} {'F_start_N':>11} {'F_goal_N':>10}")
    # decimals enough for five significant digits of each column's largest value (two at
    # least): a micrometre stage's travels are not all 0.00
    lengths = decimals(np.concatenate([rep.start_lengths, rep.goal_lengths]) / MM, 2)
    moves = decimals(np.concatenate([rep.travel, rep.stroke_start, rep.stroke_goal]) / MM, 2)
    forces = decimals(np.concatenate([rep.static_start, rep.static_goal]), 1)
    for i in range(6):
        print(f"{i + 1:>3} {rep.start_lengths[i] / MM:>10.{lengths}f} "
              f"{rep.goal_lengths[i] / MM:>10.{lengths}f} {rep.travel[i] / MM:>11.{moves}f} "
              f"{rep.stroke_start[i] / MM:>+15.{moves}f} {rep.stroke_goal[i] / MM:>+14.{moves}f} "
              f"{rep.static_start[i]:>11.{forces}f} {rep.static_goal[i]:>10.{forces}f}")
    stroke_use = max(np.abs(rep.stroke_start).max(), np.abs(rep.stroke_goal).max()) / MM / lim.stroke
    force_use = max(np.abs(rep.static_start).max(), np.abs(rep.static_goal).max()) / lim.force
    print()
    print(f"stroke use at the ends: {_share(stroke_use)} of {lim.stroke:g} mm; "
          f"static force use: {_share(force_use)} of {lim.force:g} N")
    from .problem import make_problem

    problem = make_problem(config, mech)
    labels = {c.key: c for c in problem.constraints}
    if rep.path_peaks:
        parts = []
        for key, (u, k, value) in rep.path_peaks.items():
            c = labels[key]
            parts.append(f"{c.label} {sig(value, 4, nearest_limit(c, value))} {c.unit}".rstrip()
                         + f" ({c.component_labels()[k]}, {_share(u)})")
        print("straight path peaks: " + "; ".join(parts))
        over = [k for k, (u, _, _) in rep.path_peaks.items() if u > 1.0]
        if over:
            print("  note: the straight path itself exceeds " + ", ".join(over)
                  + "; a planned motion must go around")
    unset = [c.key for c in CONSTRAINT_TYPES if lim.get(c.key) is None]
    if unset:
        print("not checked (no limit set): " + ", ".join(unset))
    if rep.timing_only:
        print("judged along a planned motion only (limits on rates that bound no duration of "
              "their own): " + ", ".join(rep.timing_only))
    kappa, where = rep.path_condition
    if lim.get("condition_number") is None and kappa > NEAR_SINGULAR:
        at = ("at the goal" if where == 1.0 else "at the start" if where == 0.0
              else f"at {100 * where:.0f}% of the way")
        print(f"  note: the straight path comes near a singular pose: the condition number of "
              f"the scaled Jacobian reaches {sig(kappa, 3)} {at}; there a small motion needs "
              f"large leg forces and the platform loses stiffness, and no "
              f"limits.condition_number keeps the motion away (the shipped machines set 10 to "
              f"20)")
    legs = (f"leg {rep.min_time_leg + 1} must travel "
            f"{sig(rep.travel[rep.min_time_leg] / MM, 5)} mm under {lim.velocity:g} mm/s, "
            f"{lim.acceleration:g} mm/s^2, {lim.jerk:g} mm/s^3")
    by = rep.min_time_by
    if by is None:
        print(f"lower bound on time: {sig(rep.min_time, 4)} s ({legs})")
    else:
        c = labels[by]
        print(f"lower bound on time: {sig(rep.min_time, 4)} s (the {c.label} limit, "
              f"{sig(c.setting, 6)} {c.unit}".rstrip() + f"; the legs alone need "
              f"{sig(float(rep.leg_min_times.max()), 4)} s: {legs})")
    if rep.max_duration < (1.0 + NEAR_FLOOR) * rep.min_time:
        print(f"  note: the longest duration allowed, {rep.max_duration:g} s, is only "
              f"{100 * (rep.max_duration / rep.min_time - 1):.2g} % above this bound: every motion "
              "must be nearly as fast as the limits allow, which a smooth spline seldom is; plan "
              "may find nothing feasible (a longer trajectory.time_bounds leaves room)")
    from .plausibility import time_bound_notes

    for note in time_bound_notes(config, rep.min_time, bounds_key):
        print(f"  note: {printable(note)}")
    print(f"lower bound on max leg jerk within {rep.max_duration:g} s: "
          f"{sig(rep.min_jerk / MM, 3)} mm/s^3 (32 * {sig(rep.travel.max() / MM, 5)} / "
          f"{rep.max_duration:g}^3)")
    if getattr(args, "workspace", False):
        from .workspace import workspace_report

        for line in workspace_report(config, mech, args):
            print(line)


def _bounds_key(k: int, stage) -> str:
    """Where stage ``k``'s time bounds are set: its own ``time_bounds``, or the sequence's
    (a trial's note named trajectory.time_bounds for a stage's own)."""
    return f"stage {k + 1}'s time_bounds" if stage.time_bounds else "trajectory.time_bounds"


def _time_bound_notes(config) -> list[str]:
    """``check``'s note on a lower time bound that crowds the knots, for ``plan`` to repeat
    (each stage's, for a sequence); none for a config whose task ``plan`` refuses anyway."""
    from .config import stage_configs
    from .mechanism import build_mechanism
    from .plausibility import time_bound_notes
    from .task import analyse_task

    try:
        mech = build_mechanism(config)
        configs = stage_configs(config) if config.is_sequence else [config]
        notes = []
        for k, cfg in enumerate(configs):
            lead, key = "", "trajectory.time_bounds"
            if config.is_sequence:
                key = _bounds_key(k, config.task.stages[k])
                lead = "" if key.startswith("stage") else f"stage {k + 1}: "
            notes += [lead + n for n in time_bound_notes(cfg, analyse_task(cfg, mech).min_time,
                                                         key)]
        return notes
    except UserError:
        return []


def _print_objectives(problem, ev) -> None:
    """The objectives of the first motion of ``ev``: duration, the three energies, max leg
    jerk, then any extra objective by its label."""
    values = dict(zip(problem.objective_names, ev.objectives_out[0]))
    en = ev.energies[0]
    print(f"duration        {sig(values['time_s'], 6)} s")
    print(f"energy          {sig(en[0])} J absolute, {sig(en[1])} J net, {sig(en[2])} J regenerative")
    print(f"max leg jerk    {sig(values['max_jerk_mm_s3'], 6)} mm/s^3")
    for o in problem.objectives[3:]:
        print(f"{o.label:<15} {sig(values[o.name], 6)} {o.unit}")


def _print_evaluation(problem, cert) -> None:
    ev = cert.evaluation
    _print_objectives(problem, ev)
    print("utilisation     " + ", ".join(f"{n} {u:.3f}" for n, u in zip(ev.names, ev.utilisation[0]))
          + " (peak on the grid)")
    print("certified       " + ", ".join(f"{n} {u:.3f}" for n, u in zip(ev.names, cert.bound))
          + f" (every instant; {cert.samples} samples)")
    print(_status(cert))


def _status(cert) -> str:
    """The verdict line of a certificate. A limit *binds* when the motion's sampled peak
    reaches :data:`~hexaplan.problem.BINDING` of it (the certified bound above it can be loose
    where a limit is far from binding, so it does not decide); the figure shown is the
    certified bound. Several binding limits are all named, the closest first; where the
    largest certified bound is not on the limit of the largest sampled peak (a loose bound),
    both are named."""
    import numpy as np

    from .problem import BINDING, binding_order

    name, bound = cert.worst()
    util = cert.evaluation.utilisation[0]
    names = list(cert.evaluation.names)
    sampled = float(util[names.index(name)])
    if cert.passed:
        top = int(np.argmax(util))
        binding = binding_order(util)
        if binding:
            bind = (("binding limit: " if len(binding) == 1 else "binding limits: ")
                    + ", ".join(f"{names[k]} ({float(cert.bound[k]):.3f})" for k in binding))
        elif bound < BINDING and names[top] == name:
            bind = f"no limit binds (largest: {name} {bound:.3f} < {BINDING})"
        else:
            bind = (f"no limit binds (largest sampled peak: {names[top]} {float(util[top]):.3f} "
                    f"< {BINDING}; largest certified bound: {name} {bound:.3f})")
        return f"feasible (certified); {bind}"
    if float(util.max()) > 1.0:
        worst = cert.evaluation.worst()[0]
        return f"INFEASIBLE: {worst[0]} reaches {apart(worst[1], 1.0, 3)} of its limit"
    return (f"NOT CERTIFIED: between samples {name} may reach {apart(bound, 1.0, 4)} of its "
            f"limit (sampled peak {apart(sampled, 1.0, 4)})")


def _no_config_for_a_sequence(args) -> None:
    """Refuse ``--config`` with a sequence solution, as every command that reads one does: its
    stages are judged on the config it records (export had ignored it without a word)."""
    if getattr(args, "config", None) is not None:
        raise UserError(f"{Path(args.solution).name}: a sequence solution is judged on the "
                        "machine and the stages of the config it records; --config does not apply")


def _sequence_data(args):
    """The JSON of ``args.solution`` when it is a sequence solution, else None."""
    from .io import read_json
    from .sequences import is_sequence_file

    data = read_json(args.solution, "no such solution file")
    return data if is_sequence_file(data) else None


def _evaluate_measured(args) -> int:
    """``evaluate --poses`` / ``--legs``: a sampled motion of one's own (hexaplan.measured)."""
    import numpy as np

    from .io import TRAJECTORY_COLUMNS, atomic_writer, format_trajectory, trajectory_rows
    from .measured import fit_pose, measured_profile, read_leg_csv, read_pose_csv
    from .problem import make_problem
    from .units import MM

    config, mech = _load(args, task=False)
    own = [f"{k + 1} ({printable(st.name)})" for k, st in enumerate(config.task.stages)
           if st.limits]
    if own:
        # a trial's insertion at three times its stage's velocity limit was judged within
        # every limit, on the sequence's [limits]: a file's samples name no stage
        words = (f"stage {own[0]} sets its" if len(own) == 1
                 else f"stages {', '.join(own)} set their")
        raise UserError(f"{config.source}: a sequence whose {words} own limits; a sampled "
                        "motion is judged on one set of limits: give --config a single move's "
                        "config, such as a stage's own (SEQDIR/stages/NN-name/config.toml)")
    problem = make_problem(config, mech)
    path = args.poses or args.legs
    motion = read_pose_csv(path) if args.poses else read_leg_csv(path, mech)
    t = motion.t
    if args.poses:
        try:
            _refuse_other_assembly_mode(path, mech, motion)
        except UserError as exc:
            if args.config is not None:
                raise
            raise UserError(f"{exc} (judged on the embedded default machine, "
                            f"{printable(config.mechanism.name)}; --config names your own)") from None
    n = int(max((t[-1] - t[0]) * 1000.0, 1.0))      # the 1 kHz grid between samples
    judged = len(t) + (n + 1 if motion.derivs is None else 0)
    if judged > MAX_JUDGED:
        raise UserError(f"{path}: judging it takes {judged:,} samples (its {len(t):,} rows"
                        + ("" if motion.derivs is not None else
                           f" and a 1 kHz grid over its {sig(t[-1] - t[0], 4)} s")
                        + f"); at most {MAX_JUDGED:,} are judged at once (about 6 GB): split the "
                        "file into parts, or thin its rows")
    if motion.derivs is not None and args.smooth:
        # the derivatives are used as given: a smoothing fit would be ignored without a word
        raise UserError(f"{path}: --smooth fits a spline to the poses, but the file gives its "
                        "own derivative columns, which are used as given; drop --smooth, or the "
                        "derivative columns to have the poses fitted")
    if motion.derivs is not None:
        how = "derivatives as given in the file"
        at_samples = motion.derivs
        grid, derivs = t, motion.derivs
    else:
        fitted = fit_pose(t, motion.poses, args.smooth, motion.source)
        at_samples = fitted(t)
        how = "an interpolating quintic spline"
        if args.smooth > 0:
            how, warning = _smoothing_words(t, motion.poses, at_samples[:, 0], args.smooth)
            if warning:
                print(f"hexaplan: warning: {warning}", file=sys.stderr)
        grid = np.union1d(t, np.linspace(t[0], t[-1], n + 1))
        derivs = fitted(grid)
    prof = measured_profile(problem.machine, grid - t[0], derivs)
    ev = problem.score_motion(prof, [t[-1] - t[0]])
    out = _output(args.out, Path(path).with_suffix(".evaluated.csv"), path)
    at_file = measured_profile(problem.machine, t, at_samples)
    rows = trajectory_rows(problem, at_file)
    with atomic_writer(out) as fh:
        fh.write(",".join(TRAJECTORY_COLUMNS) + "\n")
        fh.write(format_trajectory(rows))
    print(f"{len(rows)} samples from {motion.source} -> {out} ({how})")
    where = ("the embedded default; --config names another" if args.config is None
             else str(config.source))
    print(f"machine         {printable(config.mechanism.name)} ({printable(where)})")
    _print_objectives(problem, ev)
    print("utilisation     " + ", ".join(f"{n} {u:.3f}" for n, u in zip(ev.names, ev.utilisation[0]))
          + f" (peak on {len(grid)} samples; sampled, not certified)")
    name, u = ev.worst()[0]
    print(("within every limit at the samples" if u <= 1.0
           else f"INFEASIBLE: {name} reaches {apart(u, 1.0, 3)}")
          + f"; largest utilisation {name} {apart(u, 1.0, 3)}")
    for line in _exceeded_where(problem, prof, grid, ev.utilisation[0]):
        print(f"  exceeded      {line}")
    metres = _looks_like_metres(mech, motion.poses) if args.poses and u > 1.0 else None
    if metres:
        reach, home = (v / MM for v in metres)                           # poses are SI here
        print(f"note: the positions of {printable(motion.source)} are all within "
              f"{sig(reach, 3)} mm of the base frame's origin and the machine's home pose is "
              f"{sig(home, 4)} mm from it: they look like metres, and the columns are mm")
    low, high = config.trajectory.time_bounds
    span = float(t[-1] - t[0])
    if span > high and low <= span * 1e-3 <= high:
        # a trial's file in ms was a 500 s motion, at ease within every limit, without a word
        print(f"note: {printable(motion.source)} lasts {span:.6g} s, beyond the config's "
              f"trajectory.time_bounds [{low:g}, {high:g}] s: are its times in ms? the t_s "
              f"column is in s ({span:.6g} ms would be {span * 1e-3:.6g} s)")
    for line in _not_at_rest(problem, prof):
        print(f"note: {line}")
    if motion.derivs is None and not args.smooth:
        line = _oscillation_note(problem, at_file, motion, ev.utilisation[0])
        if line:
            print(f"note: {line}")
    return 0


OSCILLATING = 0.25
"""A fitted motion whose leg jerk changes sign between more than this share of the file's
consecutive samples oscillates at the sampling rate: the signature of rounding or noise in
an interpolating fit (a motion's own jerk changes sign a few times per move)."""


def _oscillation_note(problem, at_file, motion, utilisation) -> str | None:
    """When an interpolated sampled motion exceeds its acceleration or jerk limit and its leg
    jerk oscillates at the sampling rate (:data:`OSCILLATING`), a note that this is what an
    interpolating fit makes of rounded or noisy samples, with the file's rounding step when
    it has one (:attr:`hexaplan.measured.MeasuredMotion.resolution`); else None."""
    import numpy as np

    over = {c.key for c, u in zip(problem.constraints, utilisation) if u > 1.0}
    if not over & {"acceleration", "jerk"} or len(motion.t) < 8:
        return None
    jerk = at_file.lengths[0, :, 3, :]                                    # (s, legs)
    flips = np.mean(np.signbit(jerk[1:]) != np.signbit(jerk[:-1]), axis=0)
    share = float(flips.max())
    if not share > OSCILLATING:
        return None
    spacing = float(np.median(np.diff(motion.t)))
    text = (f"the leg jerk changes sign between {100 * share:.0f}% of the file's samples: an "
            "oscillation at the sampling rate, which is what an interpolating fit makes of "
            "rounded or measured samples (its jerk multiplies their error by about "
            f"1/spacing^3, {spacing ** -3:.2g} /s^3 at {spacing * 1e3:.3g} ms); fit "
            "them with --smooth S at the size of that error, or thin the file")
    if motion.resolution is not None:
        name, step = motion.resolution
        unit = name.rsplit("_", 1)[-1]
        text += (f" (its {name} is written to steps of {step:g} {unit}: rounding alone is "
                 f"{sig(step / np.sqrt(12.0), 2)} {unit} RMS)")
    return text


AT_REST = 0.1
"""A sampled motion whose leg velocity at its first or last sample exceeds this fraction of
the velocity limit is noted as not starting or ending at rest."""


def _not_at_rest(problem, prof) -> list[str]:
    """Notes for a sampled motion that does not start or end at rest (a plan from or to rest
    would need a step in velocity there): the leg, its speed and the share of the limit."""
    import numpy as np

    vel = next((c for c in problem.constraints if c.key == "velocity"), None)
    if vel is None:
        return []
    ends = np.array([0, prof.samples.t.shape[1] - 1])
    v = np.abs(vel.values(prof.take(ends))[0])             # (2, legs) mm/s: first and last
    out = []
    for where, row in (("start", v[0]), ("end", v[-1])):
        k = int(np.argmax(row))
        if row[k] > AT_REST * vel.setting:
            out.append(f"the motion does not {where} at rest: leg {k + 1} moves at "
                       f"{sig(float(row[k]), 3)} mm/s at its {'first' if where == 'start' else 'last'}"
                       f" sample ({100 * row[k] / vel.setting:.0f}% of the velocity limit)")
    return out


MAX_JUDGED = 2_000_000
"""Most samples ``evaluate --poses/--legs`` judges in one go (the file's rows and the 1 kHz
grid between them; about 3 kB of working memory each): a 1e6-row file took 6 GB, and 12 rows
over 20,000 s ran out of memory with a traceback."""


def _refuse_other_assembly_mode(path, mech, motion) -> None:
    """Refuse a pose file whose poses are in another assembly mode than the machine's home
    pose (no motion of the machine reaches them; the legs' lengths alone would pass), with a
    hint when its positions look like metres in the mm columns."""
    import numpy as np

    from .task import assembly_crossing

    crossing = assembly_crossing(mech, motion.poses, np.asarray(mech.home, dtype=float))
    if crossing is None:
        return
    s, what, i, plane = crossing
    raise UserError(f"{path}: row {s + 2} (t = {motion.t[s]:g} s): the pose is in another "
                    f"assembly mode than the machine's home pose ({what} {i + 1} is on the other "
                    f"side of {plane}): no motion of the machine reaches it"
                    + ("; the positions look like metres, and the columns are mm"
                       if _looks_like_metres(mech, motion.poses) else ""))


def _looks_like_metres(mech, poses) -> tuple[float, float] | None:
    """``(largest |position|, the home pose's distance from the origin)`` (SI) when a pose
    file's positions (mm columns) are all within 1 % of that distance: a file written in
    metres; else None."""
    from .task import metres_reach

    return metres_reach(poses, mech.home)


SMOOTHED_AWAY = 0.05
"""A smoothing fit farther than this fraction of a coordinate's range of motion from one of
its samples is warned about: it removed motion, not only noise."""


def _smoothing_words(t, poses, fitted, smooth: float) -> tuple[str, str | None]:
    """How a ``--smooth`` fit came out, measured (its residuals' RMS and largest, mm and deg),
    and a warning when it strays from the samples by more than :data:`SMOOTHED_AWAY` of a
    coordinate's range (a ``--smooth`` as large as the motion fits it away)."""
    import numpy as np

    from .measured import POSE_NAMES
    from .units import POSE_SCALE

    res = (fitted - poses) / POSE_SCALE                       # mm, deg
    rms = float(np.sqrt(np.mean(res**2)))
    i, c = np.unravel_index(int(np.argmax(np.abs(res))), res.shape)
    how = (f"a quintic smoothing spline for --smooth {smooth:g}: residuals {sig(rms, 3)} RMS, at "
           f"most {sig(abs(res[i, c]), 3)} ({POSE_NAMES[c]} at t = {sig(t[i], 6)} s)")
    span = np.ptp(poses / POSE_SCALE, axis=0)
    share = np.abs(res).max(axis=0) / np.where(span > 0, span, np.inf)
    c = int(np.argmax(share))
    if share[c] <= SMOOTHED_AWAY:
        return how, None
    unit = POSE_NAMES[c].split("_")[1]
    return how, (f"the fit strays {sig(float(np.abs(res[:, c]).max()), 3)} {unit} from the "
                 f"samples of {POSE_NAMES[c]}, {100 * share[c]:.0f}% of its "
                 f"{sig(float(span[c]), 4)} {unit} range: "
                 "--smooth removed motion, not only noise, and the verdict is on the fit; give "
                 "the size of the noise")


def _exceeded_where(problem, prof, times, utilisation) -> list[str]:
    """For each limit a sampled motion exceeds: its peak, where (the leg, joint or pair) and
    when, and the stretches of samples over it (``"velocity reaches 18.744 mm/s, 1.250 of the
    limit, on leg 4 at t = 5.61 s; over it in 2 stretches from t = 0.62 s, 6.1 s in all"``)."""
    import numpy as np

    out = []
    with np.errstate(invalid="ignore"):
        # only the limits the evaluation found exceeded (``utilisation``, one per constraint)
        for c, u in zip(problem.constraints, utilisation):
            if not u > 1.0:
                continue
            r = np.abs(c.ratio(prof)[0])
            r = np.where(np.isnan(r), np.inf, r)
            s, k = np.unravel_index(int(np.argmax(r)), r.shape)
            over = (r > 1.0).any(axis=1)
            if not over.any():                   # over it only between these samples
                continue
            edges = np.diff(np.concatenate([[0], over.astype(np.int8), [0]]))
            starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
            total = float(np.sum(times[ends] - times[starts]))
            value = float(c.values(prof)[0, s, k])
            runs = "1 stretch" if len(starts) == 1 else f"{len(starts)} stretches"
            amount = f"{sig(value, 5)} {c.unit}".rstrip()
            out.append(f"{c.key} reaches {amount}, {r[s, k]:.3f} of the limit, on "
                       f"{c.component_labels()[k]} at t = {sig(times[s], 6)} s; over it in {runs} "
                       f"from t = {sig(times[starts[0]], 6)} s, {sig(total, 4)} s in all")
    return out


def cmd_evaluate(args) -> int:
    from .certify import certify_spline, check_sample_count
    from .io import write_trajectory
    from .trajectory import repeated_knot_words, sampling_words, uniform_samples

    source = args.solution or args.poses or args.legs
    if (args.out is not None and Path(args.out).suffix.lower() == ".json"
            and not (source and Path(args.out).resolve() == Path(source).resolve())):
        # a trial's --out e.json was written as CSV under that name (export's --out of a
        # .json is JSON); the input itself is refused as such below
        raise UserError(f"{args.out}: evaluate writes its trajectory table as CSV: give --out "
                        "a .csv name (hexaplan export writes JSON setpoints)")
    if args.poses or args.legs:
        if args.solution:
            raise UserError("evaluate takes a SOLUTION.json or --poses/--legs, not both")
        if args.rate is not None:
            raise UserError("--rate samples a SOLUTION.json; --poses and --legs are judged at "
                            "the file's own samples and a 1 kHz grid between them")
        return _evaluate_measured(args)
    args.rate = 1000.0 if args.rate is None else args.rate
    if not args.solution:
        raise UserError("evaluate needs a SOLUTION.json, or --poses FILE.csv or --legs FILE.csv")
    if args.smooth:
        raise UserError("--smooth fits a spline to --poses or --legs; a SOLUTION.json is "
                        "already a spline")
    data = _sequence_data(args)
    if data is not None:
        return _evaluate_sequence(args, data)
    opened = _solution(args)
    sol, config, problem, spline = opened.file, opened.config, opened.problem, opened.spline
    check_sample_count(spline, args.rate, sol.where)
    out = _output(args.out, Path(args.solution).with_suffix(".csv"), args.solution)
    rows = write_trajectory(out, problem, spline, uniform_samples(spline, args.rate, 2))
    print(f"{sampling_words(rows, float(spline.knots[0, -1]), args.rate)} -> {out}")
    # a file without its config (SPEC's bare form) is judged on the default: say which machine
    print(f"machine         {printable(config.mechanism.name)} ({printable(opened.judged_on)})")
    # the summary is certified (every instant), whatever --rate
    cert = certify_spline(problem, spline, what=sol.where)
    _print_evaluation(problem, cert)
    why = repeated_knot_words(spline)
    if why is not None:
        print(f"note: {why}")
    low, high = config.trajectory.time_bounds
    duration = float(spline.duration[0])
    if not low <= duration <= high:
        print(f"note: the motion lasts {sig(duration, 6)} s, outside the config's "
              f"trajectory.time_bounds [{low:g}, {high:g}] s, which bound the "
              "search only: it is judged on the machine's limits")
    _print_exceeded(problem, spline, cert)
    return 0


def _print_exceeded(problem, spline, cert, indent: str = "  ") -> None:
    """Where and when a motion that its certificate's samples find beyond a limit exceeds it:
    each limit's ``exceeded`` line, on a grid of at most :data:`WHERE_SAMPLES`."""
    if not float(cert.evaluation.utilisation[0].max()) > 1.0:
        return
    from .profile import sample_profile
    from .trajectory import uniform_samples

    duration = float(spline.duration[0])
    grid = uniform_samples(spline, min(1000.0, WHERE_SAMPLES / max(duration, 1e-9)), 2)
    for line in _exceeded_where(problem, sample_profile(problem.machine, spline, grid),
                                grid.t[0], cert.evaluation.utilisation[0]):
        print(f"{indent}exceeded      {line}")


WHERE_SAMPLES = 200_000
"""Most samples of the grid on which ``evaluate`` says where an infeasible solution exceeds
its limits (1 kHz up to 200 s, coarser beyond: bounded memory)."""


def cmd_plan(args) -> int:
    from .testhooks import signal_hook

    out = Path(args.out)
    try:
        signal_hook()({"launch": True})
        return _plan(args, out)
    except KeyboardInterrupt:          # while starting, before plan() could take it over
        from .errors import Interrupted     # nothing heavy: numpy may be half imported

        ckpt = out / "checkpoint.bin"
        stages = sorted(out.glob("stages/*/checkpoint.bin"))
        if not ckpt.exists() and stages:            # a sequence's, one per stage
            return _report_interrupt(Interrupted(-1, None, message=(
                f"interrupted while starting; the stages' checkpoints under {out}/stages/ are "
                "unchanged: continue with the same command and --resume")))
        return _report_interrupt(Interrupted(-1, ckpt if ckpt.exists() else None))


def _plan(args, out: Path) -> int:
    from .mechanism import build_mechanism
    from .rundir import RunLock
    from .task import validate_task

    config = load_config(args.config)
    changes = {k: v for k, v in (("algorithm", args.algorithm), ("population", args.population),
                                 ("generations", args.generations), ("seed", args.seed))
               if v is not None}
    if args.no_refine:
        changes["refine"] = False
    config = config.with_optimizer(**changes)
    if config.is_sequence and args.simulate:
        # it was ignored without a word
        raise UserError("plan --simulate runs a single move's extremes; a sequence's are whole "
                        "sequences: select one and run hexaplan simulate on it (stage by stage)")
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: --out must be a folder, and this is a file")
    _refuse_replacing_the_config(args.config, out, config)
    validate_task(config, build_mechanism(config))      # bad input is refused before any file
    with RunLock(out, what="hexaplan plan", notice=_note):
        return _plan_locked(args, out, config)


def _refuse_replacing_the_config(given, out: Path, config) -> None:
    """Refuse a ``--config`` file that is the run folder's own ``config.toml`` unless it already
    holds exactly the resolved config that the run writes there (re-planning a run folder in
    place with its own config is fine; a hand-written config, or one the options change, would
    be replaced without a word)."""
    import os

    from .config import config_to_toml

    target = out / "config.toml"
    if not given or not Path(given).is_file() or not target.is_file():
        return
    if not os.path.samefile(given, target):
        return
    if Path(given).read_text(encoding="utf-8") != config_to_toml(config):
        raise UserError(f"{given}: is the config.toml that plan --out {out} writes, and the run "
                        f"would replace it with the resolved config; give another --out or keep "
                        f"the config elsewhere")


def _plan_locked(args, out: Path, config) -> int:
    from .optimize.run import Interrupted, plan, terminate_as_interrupt
    from .output import write_run
    from .progress import RunProgress
    from .rundir import clear_as_it_starts
    from .signals import finished
    from .testhooks import signal_hook

    hook = signal_hook()
    opt = config.optimizer
    if args.resume and not config.is_sequence:
        from .optimize.checkpoint import require

        require(out / "checkpoint.bin")         # before the header: one line, nothing else
    print(f"hexaplan plan: {printable(config.mechanism.name)}; {opt.algorithm}, population "
          f"{opt.population}, {counted(opt.generations, 'generation')}, seed {opt.seed}, refine "
          f"{'on' if opt.refine else 'off'} -> {out}/", flush=True)
    from .plausibility import config_notes

    for note in config_notes(config) + _time_bound_notes(config):
        _note(note)                             # a unit mistake plans a machine that isn't
    if config.is_sequence:
        return _plan_sequence(args, out, config, hook)
    result = None
    writing = simulating = False
    try:
        with terminate_as_interrupt():
            hook({"header": True})
            warm = _ReportWarmUp(enabled=not args.no_report)
            replaced: list = []
            start = clear_as_it_starts(out, cleared=replaced.append)
            try:
                with RunProgress(enabled=not args.quiet) as bar:
                    def progress(rec):
                        start(rec)
                        bar(rec)
                        hook(rec)
                        if "stage" in rec:                  # the search is over
                            warm.start()
                    try:
                        result = plan(config, out, resume=args.resume, progress=progress)
                    finally:
                        warm.join()
                    hook({"planned": True})
                records: dict = {}
                writing, simulating = True, args.simulate
                try:
                    info = write_run(result, out, on_file=lambda name: hook({"file": name}),
                                     records=records)
                except UserError as exc:
                    # a full disk: the checkpoint (written whole) holds the search
                    raise _unwritten(exc, out, "the checkpoint") from None
                if result.empty:
                    code = _report_nothing(result, info, out)
                    finished()
                    return code
                _print_plan_summary(result, info, out)
                _note_replaced([] if args.resume else replaced)
                if simulating:
                    _simulate_extremes(out, quiet=args.quiet)
                    simulating = False
                if not args.no_report:
                    _build_report(out, records, quiet=args.quiet)
                finished()
                hook({"finished": True})
            except KeyboardInterrupt:
                if result is None:          # before plan() took over the signals
                    raise
                raise _interrupted_after_plan(out, result, writing, simulating) from None
    except Interrupted as exc:
        return _report_interrupt(exc)
    return 0


def _note_replaced(folders: list) -> None:
    """Say that a plan replaced an earlier run in its folder: its selections, setpoints and
    simulations went with it (a trial lost its exported setpoints without a word; the library
    warns, see :func:`hexaplan.api._clearing`). Not said on ``--resume``: that continues the
    folder's own run, whose outputs are the ones it writes again."""
    for folder in folders:
        _note(f"{folder}/ held an earlier run: its front, trajectories, figures, report, "
              "selections, setpoints and simulations were removed as this run started")


def _unwritten(exc: UserError, out: Path, kept: str) -> UserError:
    """A plan's folder that could not be written (a full disk): ``exc`` and how --resume
    writes it again from what ``kept`` holds."""
    return UserError(f"{exc}; {out}/ is incomplete (it has no manifest): the same command with "
                     f"--resume writes it again from {kept}, without searching again")


def _interrupted_after_plan(out: Path, result, writing: bool, simulating: bool):
    """The interruption of ``plan`` once its search, refinement and certification are done:
    before or while the run folder is written (``writing``: write_run was called), or after:
    before its ``--simulate`` simulations were all done (``simulating``), or in the report."""
    from .optimize.run import Interrupted

    generation = result.history[-1]["generation"]
    # write_run clears an earlier manifest first and writes its own last: with one, the run
    # folder is complete, and only the simulations, figures and report are lost
    if writing and (out / "manifest.json").is_file():
        if simulating:
            then = ("its simulations are not all done: the same command with --resume runs "
                    "them (hexaplan report does not simulate)")
        else:
            then = f"`hexaplan report {out}` draws its figures and report"
        return Interrupted(generation, out, message=(
            f"interrupted after the run was written: {out}/ is complete (its manifest lists "
            f"every file); {then}"))
    # every file is written whole or not at all; the checkpoint holds the search
    where = f"while writing {out}/" if writing else f"before writing {out}/"
    return Interrupted(generation, out / "checkpoint.bin",
                       stage=f"{where} (incomplete: no manifest yet)")


def _plan_sequence(args, out: Path, config, hook) -> int:
    from .optimize.run import Interrupted, terminate_as_interrupt
    from .optimize.sequence import plan_sequence, stage_folder
    from .progress import RunProgress
    from .rundir import clear_as_it_starts
    from .sequences import write_sequence_run
    from .signals import finished

    names = [s.name for s in config.task.stages]
    print(f"a sequence of {len(names)} stages: " + " -> ".join(printable(n) for n in names),
          flush=True)
    result = None
    writing = False
    try:
        with terminate_as_interrupt():
            try:
                hook({"header": True})
                replaced: list = []
                start = clear_as_it_starts(out, [stage_folder(k, n) for k, n in enumerate(names)],
                                           cleared=replaced.append)
                with RunProgress(enabled=not args.quiet) as bar:
                    def progress(rec):
                        start(rec)
                        bar(rec)
                        hook(rec)
                    result = plan_sequence(config, out, resume=args.resume, progress=progress)
                hook({"planned": True})
                writing = True          # write_sequence_run clears an earlier manifest first
                try:
                    info = write_sequence_run(result, out)
                except UserError as exc:
                    # a full disk: each stage's checkpoint (written whole) holds its search
                    raise _unwritten(exc, out, "the stages' checkpoints") from None
                if result.empty:
                    print(f"hexaplan: no feasible sequence found: "
                          f"{info['nothing_feasible']['why']}; see {out}/stages/*/summary.json",
                          file=sys.stderr)
                    return NOTHING_FEASIBLE
                if not args.no_report:
                    for k, name in enumerate(names):
                        _build_report(out / stage_folder(k, name), quiet=args.quiet,
                                      label=sequence_stage(k, name, len(names)))
                    _build_report(out, quiet=args.quiet, sequence=True)
                _print_sequence_summary(result, info, out)
                _note_replaced([] if args.resume else replaced[:1])
                finished()
                hook({"finished": True})
            except KeyboardInterrupt:
                if result is None:          # before plan_sequence() took over the signals
                    raise
                if writing and (out / "manifest.json").is_file():
                    raise Interrupted(0, out, message=(
                        f"interrupted after the sequence was written: {out}/ is complete (its "
                        f"manifest lists every file); `hexaplan report {out}` draws its "
                        "figures and reports")) from None
                raise Interrupted(0, out, message=(
                    f"interrupted while writing {out}/; every stage's checkpoint is kept "
                    f"(under {out}/stages/): continue with the same command and --resume")) from None
    except Interrupted as exc:
        return _report_interrupt(exc)
    return 0


def _bounds_text(bounds) -> str:
    """``[0.5, 2] s`` of a stage's own ``time_bounds``."""
    return f"[{float(bounds[0]):g}, {float(bounds[1]):g}] s"


def _print_sequence_summary(result, info: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(highlight=False)
    table = Table(title="Stages of the sequence")
    for col in ("stage", "dwell (s)", "front", "time floor (s)", "limits overridden"):
        table.add_column(col, justify="right")
    for s in info["stages"]:
        overrides = [f"{k} {v}" for k, v in s["limits_overridden"].items()]
        if s.get("time_bounds_s"):          # a trajectory setting, not a limit, but the stage's
            overrides.append(f"time bounds {_bounds_text(s['time_bounds_s'])}")
        table.add_row(printable(s["name"]), f"{s['dwell_s']:g}", str(s["front_size"]),
                      sig(s["lower_bounds"]["time_s"]), ", ".join(overrides) or "-")
    console.print(table)
    ext = Table(title="Extremes of the front of whole sequences")
    extra = result.objectives[3:]
    for col in ("solution", "t (s)", "E (J)", "max jerk (mm/s^3)") + tuple(
            f"{o.label} ({o.unit})" for o in extra):
        ext.add_column(col, justify="right")
    for name, e in info["extremes"].items():
        ext.add_row(name, sig(e["time_s"]), sig(e["energy_J"]), sig(e["max_jerk_mm_s3"], 4),
                    *(sig(e[o.name], 5) for o in extra))
    console.print(ext)
    rules = "".join(f", {o.label} the {'sum' if o.across_stages() == 'sum' else 'largest'}"
                    for o in extra)
    console.print(f"front: {info['front_size']} whole sequences (time and energy add over the "
                  f"stages and dwells, jerk is the largest{rules}); hypervolume "
                  f"{info['hypervolume']:.4f}; wrote {out}/front.csv, front.json, summary.json, "
                  "trajectories/, stages/")


def _simulate_extremes(out: Path, quiet: bool = False) -> None:
    """``plan --simulate``: the extremes on the MuJoCo model (hexaplan.sim)."""
    from .progress import RunProgress
    from .sim import simulate_run_folder

    from .sim.run import end_stop_words, quiet_simulation

    with RunProgress(enabled=not quiet) as progress, quiet_simulation():
        written = simulate_run_folder(
            out, progress=lambda name, done, total: progress(
                {"stage": "simulate", "done": done, "total": total}))
    from .sim.command import lowered_bandwidth_words, model_floor_words

    for name, result in written.items():
        summary = result.summary()
        print(f"simulated {name}: max position error {sig(summary['max_position_error_mm'], 3)} mm, "
              f"feedback ratio {sig(summary['feedback_ratio'], 3)} -> {out}/simulations/{name}/")
        for note in (model_floor_words(summary), lowered_bandwidth_words(result)):
            if note:
                print(f"  note: {note}")
        if summary["saturated"]:
            print(f"hexaplan: warning: simulating {name}, the commanded force reached the force "
                  f"limit ({summary['force_limit_N']:g} N)", file=sys.stderr)
        if summary["reached_end_stop"]:
            print(f"hexaplan: warning: simulating {name}, {end_stop_words(summary)}",
                  file=sys.stderr)


def _report_nothing(result, info: dict, out: Path) -> int:
    from .output import nothing_found

    miss = info.get("nothing_feasible") or {}
    limit = result.problem.constraint(miss.get("constraint") or "")
    # a trial: a control_margin of 100 swept the stroke 37 times over, and the advice was only
    # a longer duration
    margin = result.config.trajectory.control_margin
    wider = (f"a smaller trajectory.control_margin (now {margin:g}: it widens the control "
             "points' box), " if margin > 0 else "")
    if limit is not None and limit.time_exponent == 0:
        budget = "a larger budget, " if miss.get("stage") != "certification" else ""
        advice = (f"{limit.label} is a limit of the pose, which a longer duration does not "
                  f"relax: try {wider}{budget}move task.start or task.goal away from it, or "
                  "relax the limit")
    else:
        advice = (f"try a longer duration (trajectory.time_bounds), {wider}a larger budget or "
                  "other limits")
    print(f"hexaplan: {nothing_found(info)}; wrote {out}/front.csv (empty), "
          f"summary.json, config.toml, history.csv; {advice}", file=sys.stderr)
    return NOTHING_FEASIBLE


def _report_interrupt(exc) -> int:
    print(f"hexaplan: {exc.describe('continue with the same command and --resume')}",
          file=sys.stderr)
    return 130


class _ReportWarmUp:
    """The report layer imported and matplotlib warmed (about 0.9 s) in a thread of this
    process, started once the search is over: from then on the workers refine and certify
    while this process only waits on them. Joined before anything forks again (a process forked
    while a thread imports could inherit a held import lock)."""

    def __init__(self, enabled: bool = True):
        self.enabled = enabled
        self._thread: threading.Thread | None = None

    def start(self) -> None:
        if self.enabled and self._thread is None:
            self._thread = threading.Thread(target=self._run, name="hexaplan-report-warm-up",
                                            daemon=True)
            self._thread.start()

    @staticmethod
    def _run() -> None:
        try:
            from .report import warm_up

            warm_up()
        except Exception:                 # the report itself will say what is wrong
            pass

    def join(self) -> None:
        if self._thread is not None:
            self._thread.join()


def _build_report(out: Path, records: dict | None = None, quiet: bool = False,
                  sequence: bool = False, label: dict | None = None) -> None:
    """Figures and report.html of a run folder (hexaplan.report; with ``sequence``, of a
    sequence's folder, the front of whole sequences), if that layer is present, with a bar of
    the figures drawn; ``records``: the extremes' records as write_run reduced them;
    ``label``: what the progress records add (a sequence's stage)."""
    try:
        from .report import build_report, build_sequence_report
    except ImportError:
        return
    try:
        written = _report_with_progress(
            lambda progress: build_sequence_report(out, progress) if sequence
            else build_report(out, records, progress=progress), quiet,
            "sequence report" if sequence else "report", label)
    except UserError as exc:
        # the run's data is complete (its manifest is written): only the drawing failed
        raise UserError(f"{exc}; the run's data files are complete, and `hexaplan report "
                        f"{out}` draws the figures and report once that is mended") from None
    print(f"wrote {counted(len(written), 'figure and report file')} to {out}/")


def _report_with_progress(build, quiet: bool, stage: str = "report",
                          label: dict | None = None) -> list:
    """``build(progress)`` (a report) under a bar of the figures drawn (seconds of work: a
    silent pause after the certification's bar looked like a hang); the progress records
    are of ``stage``, with ``label``'s entries (a sequence's stage)."""
    from .progress import RunProgress

    with RunProgress(enabled=not quiet) as bar:
        return build(lambda done, total: bar({"stage": stage, "done": done, "total": total}
                                             | (label or {})))


def _output(given: str | None, default: Path, *inputs) -> Path:
    """The output file of a command: ``--out`` or ``default``, refused when it is an input
    or a file of a run folder (:func:`hexaplan.rundir.refuse_overwrite`)."""
    from .rundir import refuse_overwrite

    if given == "-":
        raise UserError("--out -: the output is a file (standard output is not written to); "
                        "give its name")
    return refuse_overwrite(Path(given) if given else default, *inputs)


def _run_folder(path: str):
    """A saved, complete run folder's front (list of solution records) and resolved config."""
    from .io import read_json
    from .rundir import check_complete

    if not str(path).strip():
        raise UserError("the run folder is empty text; give the folder that plan wrote")
    out = Path(path)
    front_file, config_file = out / "front.json", out / "config.toml"
    check_complete(out)
    front = read_json(front_file)
    if not isinstance(front, list):
        raise UserError(f"{front_file}: must hold a list of solutions")
    try:
        config = load_config(config_file)
    except UserError as exc:                # named as the file alone: say whose it is
        text = str(exc)
        own = f"{config_file.name}: "
        raise UserError(f"{config_file}: {text[len(own):]}" if text.startswith(own) else text) \
            from None
    return out, front, config


def cmd_select(args) -> int:
    from .export import certify_or_refuse
    from .front import choice_stem, choose, parse_choice
    from .io import solution_from_dict, solution_to_dict, write_json
    from .mechanism import build_mechanism
    from .objectives import make_objectives
    from .problem import make_problem
    from .trajectory import decode

    out_dir, front, config = _run_folder(args.dir)
    objectives = make_objectives(config.objectives.energy, config.objectives.extra)
    kind, weights = parse_choice(args.by, objectives=objectives)
    if not front:
        raise UserError(f"{out_dir}: the front is empty (its run found no feasible motion): "
                        "there is nothing to choose from")
    if config.is_sequence:
        return _select_sequence(args, out_dir, front, config, objectives, kind, weights)
    problem = make_problem(config, build_mechanism(config))
    where_of = lambda i: f"{out_dir / 'front.json'}[{i}]"          # noqa: E731
    X = [solution_from_dict(problem.layout, rec, where_of(i)) for i, rec in enumerate(front)]
    F = _front_objectives(front, where_of, problem.objective_names)
    i = choose(F, kind, weights, problem.objectives)
    spline = decode(problem.layout, X[i])
    cert = certify_or_refuse(problem, spline, f"{out_dir}: front member {i}")
    target = _output(args.out, out_dir / f"selected-{choice_stem(kind, weights)}.json")
    write_json(target, solution_to_dict(problem, X[i], cert.evaluation, 0, config=config,
                                        certified=cert.bound,
                                        extra={"front_index": i, "selected_by": args.by,
                                               "certification": cert.to_dict()}))
    print(f"selected front member {i} by {args.by} -> {target}")
    _print_evaluation(problem, cert)
    return 0


def _front_objectives(front: list, where_of, names) -> "object":
    import numpy as np

    F = []
    for i, rec in enumerate(front):
        obj = rec.get("objectives") if isinstance(rec, dict) else None
        if not isinstance(obj, dict) or any(
                not isinstance(obj.get(k), (int, float)) or isinstance(obj.get(k), bool)
                for k in names):
            raise UserError(f"{where_of(i)}: objectives must give {', '.join(names)}")
        values = [float(obj[k]) for k in names]
        if not all(math.isfinite(v) for v in values):
            raise UserError(f"{where_of(i)}: objectives must be finite numbers, got {values}")
        F.append(values)
    return np.array(F).reshape(-1, len(names))


def _select_sequence(args, out_dir: Path, front: list, config, objectives, kind,
                     weights) -> int:
    from .config import config_digest, config_to_toml, stage_configs
    from .export import certify_or_refuse
    from .front import choice_stem, choose
    from .io import read_json, solution_from_dict, write_json
    from .mechanism import build_mechanism
    from .optimize.sequence import stage_folder
    from .problem import make_problem
    from .rundir import check_complete
    from .trajectory import decode

    names = [o.name for o in objectives]
    F = _front_objectives(front, lambda i: f"{out_dir / 'front.json'}[{i}]", names)
    i = choose(F, kind, weights, objectives)
    members = front[i].get("members")
    if not isinstance(members, list) or len(members) != len(config.task.stages):
        raise UserError(f"{out_dir / 'front.json'}[{i}]: members must list one index per stage")
    mech = build_mechanism(config)
    folders = [out_dir / stage_folder(k, st.name) for k, st in enumerate(config.task.stages)]
    for folder in folders:
        # each stage's folder is checked as a single move's is (a changed stage's front or
        # config was read without a word, or refused as an infeasible member)
        check_complete(folder)
    stages = []
    for k, (st, cfg, m, folder) in enumerate(zip(config.task.stages, stage_configs(config),
                                                 members, folders)):
        stage_front = read_json(folder / "front.json")
        if not isinstance(stage_front, list) or not isinstance(m, int) or not 0 <= m < len(stage_front):
            raise UserError(f"{folder / 'front.json'}: has no member {m}")
        problem = make_problem(cfg, mech)
        x = solution_from_dict(problem.layout, stage_front[m], f"{folder / 'front.json'}[{m}]")
        cert = certify_or_refuse(problem, decode(problem.layout, x), f"stage {k + 1} member {m}")
        rec = {k2: v for k2, v in stage_front[m].items() if k2 not in ("config", "config_digest")}
        stages.append({"name": st.name, "dwell": st.dwell, "front_index": m, **rec,
                       "certified_utilisation": dict(zip(problem.names, map(float, cert.bound)))})
    target = _output(args.out, out_dir / f"selected-{choice_stem(kind, weights)}.json")
    sol = {"sequence": stages, "objectives": dict(zip(names, map(float, F[i]))),
           "front_index": i, "selected_by": args.by, "config": config_to_toml(config),
           "config_digest": config_digest(config)}
    write_json(target, sol)
    t, e, j = F[i][:3]
    print(f"selected sequence {i} by {args.by} -> {target}")
    print(f"duration        {sig(t, 6)} s ({len(stages)} stages, dwells included)")
    print(f"energy          {sig(e)} J")
    print(f"max leg jerk    {sig(j, 6)} mm/s^3")
    for o, v in zip(objectives[3:], F[i][3:]):
        print(f"{o.label:<15} {sig(v, 6)} {o.unit}".rstrip())
    print("feasible (certified, every stage within its own limits)")
    return 0


def _evaluate_sequence(args, data) -> int:
    from .certify import certify_spline
    from .sequences import open_sequence, write_sequence_trajectory
    from .trajectory import sampling_words

    _no_config_for_a_sequence(args)
    seq = open_sequence(args.solution, data)
    out = _output(args.out, Path(args.solution).with_suffix(".csv"), args.solution)
    rows = write_sequence_trajectory(out, seq, rate=args.rate)
    print(f"{sampling_words(rows, seq.duration, args.rate)} -> {out} (the whole sequence, "
          "dwells included)")
    ok = True
    for k, (p, sp) in enumerate(zip(seq.problems, seq.splines)):
        cert = certify_spline(p, sp, what=f"stage {k + 1}")
        ok &= cert.passed
        print(f"stage {k + 1} ({printable(seq.names[k])}): {sig(float(sp.duration[0]), 6)} s, "
              f"then {sig(seq.dwell[k], 4)} s at rest; {_status(cert)}")
        _print_exceeded(p, sp, cert)           # where and when, as for a single move
    print(f"sequence        {sig(seq.duration, 6)} s; "
          + ("feasible (every stage certified)" if ok else "NOT feasible (a stage is not certified)"))
    return 0


def cmd_export(args) -> int:
    from .certify import check_sample_count
    from .export import (check_setpoint_rate, file_format, few_periods_warning,
                         shortest_stage_warning, write_setpoints)

    args.format = file_format(args.out, args.format)
    data = _sequence_data(args)
    if data is not None:
        from .sequences import open_sequence, write_sequence_setpoints

        _no_config_for_a_sequence(args)
        seq = open_sequence(args.solution, data)
        suffix = ".setpoints.json" if args.format == "json" else ".setpoints.csv"
        out = _output(args.out, Path(args.solution).with_suffix(suffix), args.solution)
        _large_export_note(check_setpoint_rate(seq.duration, args.rate, seq.where), args)
        n, certs = write_sequence_setpoints(out, seq, args.rate, args.format)
        print(f"{n} setpoints at {args.rate:g} Hz -> {out} ({file_size(out.stat().st_size)}; "
              "one continuous file: "
              f"{len(certs)} stages, each certified, at rest during its dwell)")
        warning = shortest_stage_warning([float(s.duration[0]) for s in seq.splines],
                                         args.rate, seq.names)
        if warning:
            print(f"hexaplan: warning: {warning}", file=sys.stderr)
        return 0
    opened = _solution(args)
    sol, config, problem, spline = opened.file, opened.config, opened.problem, opened.spline
    check_sample_count(spline, args.rate, sol.where)
    suffix = ".setpoints.json" if args.format == "json" else ".setpoints.csv"
    out = _output(args.out, Path(args.solution).with_suffix(suffix), args.solution)
    n = check_setpoint_rate(float(spline.duration[0]), args.rate, sol.where, out, args.format)
    _large_export_note(n, args)
    try:
        n, cert = write_setpoints(out, problem, config, spline, args.rate, args.format, sol.where)
    except UserError as exc:
        # a refusal is the whole output: it names the machine a bare file was judged on
        # ("jerk reaches 10872 of its limit" told a user who forgot --config nothing of it)
        note = opened.default_note()
        if note is None:
            raise
        raise UserError(f"{exc}; {note}") from None
    print(f"{n} setpoints at {args.rate:g} Hz -> {out} ({file_size(out.stat().st_size)}; "
          f"certified on {cert.samples} samples, "
          f"every instant; highest certified utilisation {cert.bound.max():.4f})")
    warning = few_periods_warning(float(spline.duration[0]), args.rate)
    if warning:
        print(f"hexaplan: warning: {warning}", file=sys.stderr)
    _default_note(opened)
    return 0


def _large_export_note(rows: int, args) -> None:
    """Before a large export (a rate typed in kHz as Hz writes gigabytes): its size, about."""
    from .export import estimated_size

    size = estimated_size(rows, args.format)
    if size > LARGE_EXPORT_BYTES:
        _note(f"{rows} setpoints at {args.rate:g} Hz: writing about {file_size(size)}")


def _default_note(opened) -> None:
    """After a command's work: the note that a file recording no config was judged on the
    embedded default (:meth:`hexaplan.solutions.OpenSolution.default_note`), on stderr. Said
    after the work, so that a refusal is still the one line of the error."""
    text = opened.default_note()
    if text:
        _note(printable(text))


def cmd_report(args) -> int:
    out = Path(args.dir)
    try:
        return _report(args, out)
    except KeyboardInterrupt:
        # the run's data are untouched; a figure or the page may be half new, half old
        where = printable(str(out))
        print(f"hexaplan: interrupted while drawing the report of {where}/: its figures and "
              f"report.html may be incomplete (the run's data are not); `hexaplan report "
              f"{where}` draws them again", file=sys.stderr)
        return 130


def _report(args, out: Path) -> int:
    from .rundir import LOCK, RunLock, check_complete

    check_complete(out)
    # the folder's lock while the figures are drawn, so that a plan into it is refused (a
    # trial's report, started first, wrote the earlier run's figures and page into the new
    # one); a sequence's stage folder is written by the plan of its sequence, whose lock it is
    owner = out.parent.parent if out.parent.name == "stages" and any(
        (out.parent.parent / name).exists()                 # (a plan keeps its config.toml)
        for name in ("summary.json", "config.toml", LOCK)) else None
    with contextlib.ExitStack() as locks:
        for folder in ([owner] if owner is not None else []) + [out]:
            locks.enter_context(RunLock(folder, what="hexaplan report", notice=_note))
        check_complete(out)                     # as it is now that nothing else writes it
        return _report_locked(args, out)


def _report_locked(args, out: Path) -> int:
    from .io import read_json
    from .report import build_report, build_sequence_report
    from .rundir import check_complete

    summary = read_json(out / "summary.json")
    if isinstance(summary, dict) and summary.get("kind") == "sequence":
        # a sequence's figures and reports are its stages', then the whole sequences'
        stages = summary.get("stages", [])
        folders = []
        for stage in stages:
            name = str(stage.get("folder", "")) if isinstance(stage, dict) else ""
            if not name.startswith("stages/") or ".." in Path(name).parts:
                raise UserError(f"{out}/summary.json: a stage folder must be under stages/, "
                                f"got {printable(repr(name))}")
            # every stage checked before any is drawn: a changed third stage was refused
            # after the first two's reports had been drawn again
            check_complete(out / name)
            folders.append(out / name)
        for k, (stage, folder) in enumerate(zip(stages, folders)):
            written = _report_with_progress(
                lambda progress: build_report(folder, progress=progress), args.quiet,
                label=sequence_stage(k, str(stage.get("name", "")), len(stages)))
            print(f"wrote {counted(len(written), 'file')} to {folder}/")
        written = _report_with_progress(lambda progress: build_sequence_report(out, progress),
                                        args.quiet, "sequence report")
        print(f"wrote {counted(len(written), 'file')} to {out}/ (the front of whole sequences)")
        return 0
    written = _report_with_progress(lambda progress: build_report(out, progress=progress),
                                    args.quiet)
    print(f"wrote {counted(len(written), 'file')} to {out}/")
    return 0


def _print_plan_summary(result, info: dict, out: Path) -> None:
    import numpy as np
    from rich.console import Console
    from rich.table import Table

    from .output import table_rows
    from .problem import BINDING

    console = Console(highlight=False)
    rows = table_rows(result)
    if rows:
        label = printable(result.config.reference.label)
        table = Table(title=f"{label} beside hexaplan: for each reference solution, the front "
                      "member that matches or beats it on time and jerk (least energy among them)")
        for col in ("ref", "ref t (s)", "ref E (J)", "ref jerk (mm/s^3)", "ours t (s)",
                    "ours E (J)", "ours jerk (mm/s^3)"):
            table.add_column(col, justify="right")
        for k, ref, ours in rows:
            cells = [sig(ref[0]), sig(ref[1]), sig(ref[2], 4)]
            cells += ["-", "-", "-"] if ours is None else [sig(ours[0]), sig(ours[1]), sig(ours[2], 4)]
            table.add_row(k, *cells)
        console.print(table)
    ext = Table(title="Extremes of the certified front")
    extra = result.problem.objectives[3:]
    for col in ("solution", "t (s)", "E (J)", "max jerk (mm/s^3)",
                *(f"{o.label} ({o.unit})" for o in extra), "binding (certified)"):
        ext.add_column(col, justify="right")
    names = result.problem.names
    for name, entry in info["extremes"].items():
        i = entry["index"]
        binds = entry.get("binding_limits") or []     # judged on the sampled peak
        bound = result.certified[i]
        worst = names[int(np.argmax(bound))]
        if binds:
            cell = ", ".join(f"{b} {bound[names.index(b)]:.3f}" for b in binds)
        elif bound.max() < BINDING:
            cell = f"none ({worst} {bound.max():.3f})"
        else:                     # a bound past the threshold over a sampled peak below it
            sampled = result.evaluation.utilisation[i]
            cell = (f"none (sampled {names[int(np.argmax(sampled))]} {sampled.max():.3f}; "
                    f"bound {worst} {bound.max():.3f})")
        ext.add_row(name, sig(entry["time_s"]), sig(entry["energy_J"]),
                    sig(entry["max_jerk_mm_s3"], 4), *(sig(entry[o.name], 6) for o in extra),
                    cell)
    console.print(ext)
    lb = info["lower_bounds"]
    n = info["front_size"]
    from .optimize.pareto import beyond_box

    units = {o.name: o.unit for o in result.problem.objectives}
    beyond = "".join(f"; {k} of {n} beyond its {name} end, {sig(hi, 4)} {units.get(name, '')}"
                     for name, hi, k in beyond_box(result.evaluation.objectives_out, result.box))
    console.print(f"front: {n} certified Pareto solution{'s' if n != 1 else ''}; hypervolume "
                  f"{info['hypervolume']:.4f} (task box{beyond}); floors: time "
                  f"{sig(lb['time_s'], 4)} s, jerk "
                  f"{sig(lb['max_jerk_mm_s3'], 3)} mm/s^3; {info['evaluations']} evaluations in "
                  f"{info['timings_s']['total']:.1f} s" + _resumed_words(info))
    console.print(f"wrote {out}/front.csv, front.json, summary.json, config.toml, history.csv, "
                  f"trajectories/")


def _resumed_words(summary: dict) -> str:
    """`` (this process's, resumed at generation N ...)`` for a resumed run's timings."""
    at = summary.get("resumed_at_generation")
    return ("" if at is None else f" (this process's: resumed at generation {at}, the time "
            "before is not counted)")


# ---------------------------------------------------------------------------------------------


class _Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that shows every default (once: a help text that states its own is left alone)."""

    def _get_help_string(self, action):
        text = action.help or ""
        if "default" in text or action.default in (None, False, argparse.SUPPRESS):
            return text
        return super()._get_help_string(action)


def build_parser() -> argparse.ArgumentParser:
    from . import __version__

    parser = _Parser(prog="hexaplan", formatter_class=_Formatter,
                     description="Multi-objective trajectory planning for 6-DOF parallel "
                     "manipulators. With no --config, the paper's machine and task.")
    parser.add_argument("--version", action="version", version=f"hexaplan {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    config_help = ("TOML config file, or the name of a shipped config (hexaplan config --list); "
                   "default: the paper's machine and task")

    def add(name, help_text):
        return sub.add_parser(name, help=help_text, description=help_text,
                              formatter_class=_Formatter)

    p = add("config", "print a shipped config (default: the paper's), to copy and edit")
    p.add_argument("name", nargs="?", default=None, help="shipped config name (default: pap)")
    p.add_argument("--list", action="store_true", help="list the shipped configs")
    p.set_defaults(func=cmd_config)

    p = add("check", "validate a config and its task; print what it demands")
    p.add_argument("--config", help=config_help)
    p.add_argument("--workspace", action="store_true",
                   help="also map the reachable region around the goal and draw it")
    p.add_argument("--workspace-out", type=_path, default=None,
                   help="figure of the workspace map (default: workspace.png)")
    p.add_argument("--workspace-span", type=number_argument(), default=None,
                   help="half-width of the position grid (mm; default: from the task)")
    p.add_argument("--workspace-angle-span", type=number_argument(), default=None,
                   help="half-width of the orientation grid (deg; default: from the task and "
                        "the machine's tilt reach)")
    p.set_defaults(func=cmd_check)

    p = add("evaluate", "sample one trajectory densely, write it as CSV and certify it")
    p.add_argument("solution", nargs="?", default=None, help="solution JSON")
    group = p.add_mutually_exclusive_group()
    group.add_argument("--poses", type=_path, help="a sampled pose trajectory CSV (t_s, x_mm, ... "
                       "gamma_deg; optional derivative columns) instead of a solution")
    group.add_argument("--legs", type=_path, help="a sampled leg-length trajectory CSV (t_s, "
                       "len1_mm .. len6_mm), poses by forward kinematics")
    p.add_argument("--smooth", type=number_argument("nonnegative"), default=0.0,
                   help="with --poses/--legs: RMS noise of the samples (mm, deg) for a "
                   "smoothing spline; 0 interpolates")
    p.add_argument("--config", help="judge it on this config instead of its own "
                   "(default: the config it records, else the paper's)")
    p.add_argument("--rate", type=number_argument(), default=None,
                   help="samples per second of a SOLUTION.json's table (default 1000)")
    p.add_argument("--out", type=_path, help="trajectory CSV (default: the solution's name with .csv)")
    p.set_defaults(func=cmd_evaluate)

    p = add("plan", "optimise: find the Pareto front and write it to a folder")
    p.add_argument("--config", help=config_help)
    p.add_argument("--out", type=_path, default="hexaplan-out", help="output folder")
    p.add_argument("--algorithm", choices=algorithm_names(),
                   help="search algorithm (default: the config's)")
    p.add_argument("--population", type=_int_at_least(4, 5_000), help="population (default: the config's)")
    p.add_argument("--generations", type=_int_at_least(0, 10**7), help="generations (default: the config's)")
    p.add_argument("--seed", type=_int_at_least(0, 2**63 - 1), help="random seed (default: the config's)")
    p.add_argument("--no-refine", action="store_true", help="the paper's pure algorithm")
    p.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--simulate", action="store_true",
                   help="also run the three extremes on a MuJoCo model of the machine "
                   "(DIR/simulations/), shown in the report")
    p.add_argument("--no-report", action="store_true",
                   help="skip the figures and report.html (hexaplan report DIR builds them later)")
    p.set_defaults(func=cmd_plan)

    p = add("select", "choose one solution from a saved front")
    p.add_argument("dir", help="run folder written by hexaplan plan")
    p.add_argument("--by", required=True,
                   help="min-time | min-energy | min-jerk | knee | weights=W1,W2,W3 (one weight "
                        "per objective; for a run that also minimised an [objectives] extra "
                        "objective, its extreme and one more weight: min-force for max_force_N, "
                        "min-SHORT for an objective of one's own)")
    p.add_argument("--out", type=_path, help="solution JSON (default DIR/selected-KIND.json)")
    p.set_defaults(func=cmd_select)

    p = add("export", "actuator setpoints at a controller rate, certified")
    p.add_argument("solution", help="solution JSON")
    p.add_argument("--config", help="judge it on this config instead of its own")
    p.add_argument("--rate", type=number_argument(), required=True, help="controller rate (Hz)")
    p.add_argument("--format", choices=("csv", "json"), default=None,
                   help="file format (default: JSON when --out ends in .json, else CSV)")
    p.add_argument("--out", type=_path, help="output file (default: the solution's name with "
                   ".setpoints.csv/.json)")
    p.set_defaults(func=cmd_export)

    p = add("report", "rebuild the figures and report.html of a saved run")
    p.add_argument("dir", help="run folder written by hexaplan plan")
    p.add_argument("--quiet", action="store_true", help="no progress")
    p.set_defaults(func=cmd_report)

    for name, (module, help_text) in EXTRA_COMMANDS.items():
        try:
            command = import_module(module)
        except ImportError:             # the module is not part of this installation
            continue
        p = add(name, help_text)
        command.add_arguments(p, config_help)
        p.set_defaults(func=command.run)
    return parser


EXTRA_COMMANDS = {
    "simulate": ("hexaplan.sim.command", "run a solution on a MuJoCo model of its machine under "
                 "a tracking controller"),
    "plot": ("hexaplan.report.plot_command", "draw the pose, leg, limit and safety figures of one "
             "solution"),
    "animate": ("hexaplan.report.animate_command", "render the machine playing a solution to "
                "MP4 or GIF"),
    "batch": ("hexaplan.batch.command", "plan many tasks (a CSV or a grid) on a Dask cluster"),
}
"""Commands whose code lives in their own package: ``{name: (module, help)}``. A module gives
``add_arguments(parser, config_help)`` and ``run(args) -> exit status``, and imports nothing
heavy at import time (the parser is built at every start)."""


def main(argv: list[str] | None = None) -> int:
    """Run one command; returns the exit status. Called without ``argv`` (the console
    script), a second SIGINT/SIGTERM after the first stays ignored until the process exits."""
    from .signals import interruptible

    from .errors import command_line

    if argv is None and sys.stdout is not None and not isinstance(sys.stdout, _PipeSafe):
        sys.stdout = _PipeSafe(sys.stdout)
    with interruptible(final=argv is None, fresh=True), command_line():
        try:
            args = build_parser().parse_args(argv)
            if os.environ.get("HEXAPLAN_WORKERS"):      # refused before any file is touched
                from .optimize.workers import env_workers

                env_workers()
            code = args.func(args)
            if sys.stdout is not None:          # none at all: hexaplan plan >&-
                sys.stdout.flush()             # a full disk behind stdout is seen here
            return code
        except UserError as exc:
            print(f"hexaplan: error: {_shortened(printable(str(exc)))}", file=sys.stderr)
            return 2
        except KeyboardInterrupt:
            print("hexaplan: interrupted", file=sys.stderr)
            return 130
        except BrokenPipeError:
            _drop_stdout()
            return 0
        except OSError as exc:
            # files are written through hexaplan.io (a named UserError); a path the system
            # refuses as it stands (a name too long, a link loop) can fail before that, and a
            # write error with no file name is the standard output's: a full disk or a
            # failing device
            if exc.filename is not None and exc.errno in _PATH_ERRORS:
                print(f"hexaplan: error: {_shortened(printable(str(exc.filename)), 160)}: "
                      f"{exc.strerror or exc}", file=sys.stderr)
                return 2
            if exc.filename is not None or exc.errno not in _OUTPUT_ERRORS:
                raise
            _drop_stdout()
            print(f"hexaplan: error: cannot write the output: {exc.strerror or exc}",
                  file=sys.stderr)
            return 2


MAX_ERROR = 2000
"""Longest error line: a longer one keeps its start and its end (a trial's unknown key of
100,000 characters made a line as long)."""


def _shortened(text: str, width: int = MAX_ERROR) -> str:
    """``text``, or its start and end with how much was left out between them, in about
    ``width`` characters."""
    if len(text) <= width:
        return text
    tail = width // 8
    head = width - tail - 50
    return f"{text[:head]} ... ({len(text) - head - tail} characters left out) ... {text[-tail:]}"


_OUTPUT_ERRORS = {errno.ENOSPC, errno.EDQUOT, errno.EIO, errno.EFBIG, errno.EROFS}
_PATH_ERRORS = {errno.ENAMETOOLONG, errno.ELOOP, errno.ENOTDIR, errno.EACCES, errno.EPERM,
                errno.EROFS, errno.ENOSPC, errno.EDQUOT}
"""Errors of a path as the system sees it: said in one line naming it (status 2)."""


class _PipeSafe:
    """The standard output of the console script: once its reader has gone (``hexaplan plan |
    head``), what is printed goes to the null device and the command carries on, so that a
    run folder is still written whole (its report too) and the exit status is the
    command's, not a broken pipe's."""

    def __init__(self, stream):
        self._stream = stream

    def write(self, text):
        try:
            return self._stream.write(text)
        except BrokenPipeError:
            _drop_stdout()
            return len(text)

    def flush(self):
        try:
            self._stream.flush()
        except BrokenPipeError:
            _drop_stdout()
            try:
                self._stream.flush()           # what was pending, now to the null device
            except (OSError, ValueError):
                pass

    def __getattr__(self, name):
        return getattr(self._stream, name)


def _drop_stdout() -> None:
    """Point the standard output at the null device, so that the exit's flush of what is
    still pending does not fail again."""
    try:
        null = os.open(os.devnull, os.O_WRONLY)
        os.dup2(null, sys.stdout.fileno())
        os.close(null)
    except (OSError, ValueError, AttributeError):
        pass


if __name__ == "__main__":
    sys.exit(main())
