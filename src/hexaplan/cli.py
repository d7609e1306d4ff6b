"""The ``hexaplan`` command: a thin layer over the library.

Every user error (a bad file, value or argument) ends with one line on stderr and exit status
2, with no traceback and no partial output; a bug keeps its traceback (status 1).
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
from pathlib import Path

from .config import ALGORITHMS, Config, default_config_text, load_config
from .errors import UserError

# numpy and the model are imported inside the commands, so that the process is ready to
# handle SIGTERM (as an interrupt) within a few tens of milliseconds of starting

__all__ = ["main"]


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


def _int_at_least(lo: int):
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}") from None
        if value < lo:
            raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
        return value
    return parse


class _Parser(argparse.ArgumentParser):
    """argparse that raises a one-line :class:`UserError` instead of printing usage and exiting."""

    def error(self, message: str):  # noqa: D401
        raise UserError(f"{self.prog}: {message}")


def _load(args) -> tuple[Config, "object"]:
    from .mechanism import build_mechanism
    from .task import validate_task

    config = load_config(args.config)
    mech = build_mechanism(config)
    validate_task(config, mech)
    return config, mech


# ---------------------------------------------------------------------------------------------


def cmd_config(args) -> int:
    sys.stdout.write(default_config_text())
    return 0


def cmd_check(args) -> int:
    import numpy as np

    from .task import analyse_task
    from .units import MM

    config, mech = _load(args)
    rep = analyse_task(config, mech)
    lim = config.limits
    print(f"{config.mechanism.name}  ({config.source})")
    print(f"euler convention: {config.mechanism.euler}; gravity {list(config.mechanism.gravity)} m/s^2")
    print()
    print("leg   start_mm    goal_mm   travel_mm  stroke_start  stroke_goal   F_start_N   F_goal_N")
    for i in range(6):
        print(f"{i + 1:>3} {rep.start_lengths[i] / MM:>10.2f} {rep.goal_lengths[i] / MM:>10.2f} "
              f"{rep.travel[i] / MM:>11.2f} {rep.stroke_start[i] / MM:>+10.2f}mm "
              f"{rep.stroke_goal[i] / MM:>+10.2f}mm {rep.static_start[i]:>11.1f} "
              f"{rep.static_goal[i]:>10.1f}")
    stroke_use = max(np.abs(rep.stroke_start).max(), np.abs(rep.stroke_goal).max()) / MM / lim.stroke
    force_use = max(np.abs(rep.static_start).max(), np.abs(rep.static_goal).max()) / lim.force
    print()
    print(f"stroke use at the ends: {stroke_use:.1%} of {lim.stroke:g} mm; "
          f"static force use: {force_use:.1%} of {lim.force:g} N")
    print(f"lower bound on time: {rep.min_time:.3f} s (leg {rep.min_time_leg + 1} must travel "
          f"{rep.travel[rep.min_time_leg] / MM:.2f} mm under {lim.velocity:g} mm/s, "
          f"{lim.acceleration:g} mm/s^2, {lim.jerk:g} mm/s^3)")
    print(f"lower bound on max leg jerk within {rep.max_duration:g} s: "
          f"{rep.min_jerk / MM:.4f} mm/s^3 (32 * {rep.travel.max() / MM:.2f} / {rep.max_duration:g}^3)")
    print("task OK")
    return 0


MAX_SAMPLES = 50_000_000
"""Largest number of samples a command will compute for one trajectory (about 20 GB of work
arrays would be needed well before this; a typo in --rate or a solution's duration should be
an error, not an out-of-memory crash)."""


def _check_samples(x, rate: float, what: str) -> None:
    import numpy as np

    duration = float(x[-1])
    count = duration * rate
    if not np.isfinite(count) or count > MAX_SAMPLES:
        raise UserError(f"{what}: duration {duration:g} s at --rate {rate:g} Hz would need "
                        f"{count:.3g} samples; at most {MAX_SAMPLES:.0e} are allowed")


def _print_evaluation(ev, row: int = 0) -> None:
    import numpy as np

    from .problem import UTILISATIONS

    t, e, j = ev.objectives_out[row]
    print(f"duration        {t:.4f} s")
    print(f"energy          {ev.energies[row, 0]:.2f} J absolute, {ev.energies[row, 1]:.2f} J net, "
          f"{ev.energies[row, 2]:.2f} J regenerative")
    print(f"max leg jerk    {j:.6g} mm/s^3")
    print("utilisation     " + ", ".join(f"{n} {u:.3f}" for n, u in zip(UTILISATIONS, ev.utilisation[row])))
    worst = int(np.argmax(ev.utilisation[row]))
    status = "feasible" if ev.feasible[row] else "INFEASIBLE"
    print(f"{status}; binding limit: {UTILISATIONS[worst]} ({ev.utilisation[row, worst]:.3f})")


def cmd_evaluate(args) -> int:
    from .io import TRAJECTORY_COLUMNS, read_solution, trajectory_table, write_csv
    from .problem import make_problem

    config, mech = _load(args)
    problem = make_problem(config, mech)
    x = read_solution(args.solution, problem.layout)
    _check_samples(x, max(args.rate, 1000.0), args.solution)
    table, _ = trajectory_table(problem, x, args.rate)
    out = Path(args.out) if args.out else Path(args.solution).with_suffix(".csv")
    write_csv(out, TRAJECTORY_COLUMNS, table, fmt="%.9g")
    print(f"{len(table)} samples at {args.rate:g} Hz -> {out}")
    # the summary is scored on the dense check grid (>= 1 kHz, >= 2000 samples) whatever --rate
    _print_evaluation(problem.evaluate_dense(x, rate=max(args.rate, 1000.0)))
    return 0


def cmd_plan(args) -> int:
    out = Path(args.out)
    try:
        return _plan(args, out)
    except KeyboardInterrupt:          # while starting, before plan() could take it over
        from .optimize.run import Interrupted

        ckpt = out / "checkpoint.bin"
        return _report_interrupt(Interrupted(-1, ckpt if ckpt.exists() else None))


def _plan(args, out: Path) -> int:
    from .optimize.run import Interrupted, plan, terminate_as_interrupt
    from .output import write_run
    from .progress import RunProgress

    config = load_config(args.config)
    changes = {k: v for k, v in (("algorithm", args.algorithm), ("population", args.population),
                                 ("generations", args.generations), ("seed", args.seed))
               if v is not None}
    if args.no_refine:
        changes["refine"] = False
    config = config.with_optimizer(**changes)
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: --out must be a folder, and this is a file")
    opt = config.optimizer
    print(f"hexaplan plan: {config.mechanism.name}; {opt.algorithm}, population {opt.population}, "
          f"{opt.generations} generations, seed {opt.seed}, refine {'on' if opt.refine else 'off'}"
          f" -> {out}/", flush=True)
    try:
        with terminate_as_interrupt():
            with RunProgress(enabled=not args.quiet) as progress:
                result = plan(config, out, resume=args.resume, progress=progress)
            try:
                info = write_run(result, out)
                _print_plan_summary(result, info, out)
                _build_report(out)
            except KeyboardInterrupt:
                # every file is written whole or not at all; the checkpoint holds the search
                raise Interrupted(result.history[-1]["generation"], out / "checkpoint.bin") from None
    except Interrupted as exc:
        return _report_interrupt(exc)
    return 0


def _report_interrupt(exc) -> int:
    if exc.path is None:
        print("hexaplan: interrupted before the first generation was complete; nothing to "
              "resume", file=sys.stderr)
    elif exc.generation < 0:
        print(f"hexaplan: interrupted while starting; the checkpoint {exc.path} is unchanged: "
              "continue with the same command and --resume", file=sys.stderr)
    else:
        print(f"hexaplan: interrupted after generation {exc.generation}; the checkpoint "
              f"{exc.path} is valid: continue with the same command and --resume",
              file=sys.stderr)
    return 130


def _build_report(out: Path) -> None:
    """Figures and report.html of a run folder (hexaplan.report), if that layer is present."""
    try:
        from .report import build_report
    except ImportError:
        return
    written = build_report(out)
    print(f"wrote {len(written)} figure and report files to {out}/")


def _run_folder(path: str) -> tuple[Path, list, Config]:
    """A saved run folder's front (list of solution records) and resolved config."""
    from .io import read_json

    out = Path(path)
    front_file, config_file = out / "front.json", out / "config.toml"
    if not front_file.is_file() or not config_file.is_file():
        raise UserError(f"{out}: not a hexaplan run folder (front.json or config.toml is missing)")
    front = read_json(front_file)
    if not isinstance(front, list):
        raise UserError(f"{front_file}: must hold a list of solutions")
    return out, front, load_config(config_file)


def cmd_select(args) -> int:
    import numpy as np

    from .export import certify_or_refuse
    from .front import choose, parse_choice
    from .io import solution_from_dict, solution_to_dict, write_json
    from .mechanism import build_mechanism
    from .problem import OBJECTIVES, make_problem

    kind, weights = parse_choice(args.by)
    out_dir, front, config = _run_folder(args.dir)
    problem = make_problem(config, build_mechanism(config))
    X, F = [], []
    for i, rec in enumerate(front):
        where = f"{out_dir / 'front.json'}[{i}]"
        X.append(solution_from_dict(problem.layout, rec, where))
        obj = rec.get("objectives") if isinstance(rec, dict) else None
        if not isinstance(obj, dict) or any(not isinstance(obj.get(k), (int, float)) for k in OBJECTIVES):
            raise UserError(f"{where}: objectives must give {', '.join(OBJECTIVES)}")
        F.append([float(obj[k]) for k in OBJECTIVES])
    i = choose(np.array(F).reshape(-1, 3), kind, weights)
    cert = certify_or_refuse(problem, X[i], f"front member {i}")
    target = Path(args.out) if args.out else out_dir / f"selected-{kind}.json"
    write_json(target, solution_to_dict(problem.layout, X[i], cert.evaluation, 0,
                                        extra={"front_index": i, "selected_by": args.by,
                                               "certification": cert.to_dict()}))
    print(f"selected front member {i} by {args.by} -> {target}")
    _print_evaluation(cert.evaluation)
    return 0


def cmd_export(args) -> int:
    from .export import write_setpoints
    from .io import read_solution
    from .problem import make_problem

    config, mech = _load(args)
    problem = make_problem(config, mech)
    x = read_solution(args.solution, problem.layout)
    _check_samples(x, max(args.rate, 1000.0), args.solution)
    suffix = ".setpoints.json" if args.format == "json" else ".setpoints.csv"
    out = Path(args.out) if args.out else Path(args.solution).with_suffix(suffix)
    n, cert = write_setpoints(out, problem, config, x, args.rate, args.format, Path(args.solution).name)
    print(f"{n} setpoints at {args.rate:g} Hz -> {out} (certified at {cert.rate_hz:g} Hz on "
          f"{cert.samples} samples; highest certified utilisation {cert.bound.max():.4f})")
    return 0


def cmd_report(args) -> int:
    from .report import build_report

    out = Path(args.dir)
    if not (out / "front.json").is_file() or not (out / "summary.json").is_file():
        raise UserError(f"{out}: not a hexaplan run folder (front.json and summary.json are missing)")
    written = build_report(out)
    print(f"wrote {len(written)} files to {out}/")
    return 0


def _print_plan_summary(result, info: dict, out: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    from .output import table_rows

    console = Console(highlight=False)
    table = Table(title="Paper Table III beside hexaplan: for each paper solution, the front member "
                  "that matches or beats it on time and jerk (least energy among them)")
    for col in ("sol", "paper t (s)", "paper E (J)", "paper jerk (mm/s^3)", "ours t (s)", "ours E (J)",
                "ours jerk (mm/s^3)"):
        table.add_column(col, justify="right")
    for label, paper, ours in table_rows(result):
        cells = [f"{paper[0]:.3f}", f"{paper[1]:.1f}", f"{paper[2]:.4g}"]
        cells += ["-", "-", "-"] if ours is None else [f"{ours[0]:.3f}", f"{ours[1]:.1f}", f"{ours[2]:.4g}"]
        table.add_row(label, *cells)
    console.print(table)
    ext = Table(title="Extremes of the certified front (1 kHz check)")
    for col in ("solution", "t (s)", "E (J)", "max jerk (mm/s^3)", "binding limit"):
        ext.add_column(col, justify="right")
    ev = result.evaluation
    for name, entry in info["extremes"].items():
        i = entry["index"]
        ext.add_row(name, f"{entry['time_s']:.3f}", f"{entry['energy_J']:.1f}",
                    f"{entry['max_jerk_mm_s3']:.4g}",
                    f"{ev.binding()[i]} {ev.utilisation[i].max():.3f}")
    console.print(ext)
    lb = info["lower_bounds"]
    console.print(f"front: {info['front_size']} certified Pareto solutions; hypervolume "
                  f"{info['hypervolume']:.4f}; floors: time {lb['time_s']:.3f} s, jerk "
                  f"{lb['max_jerk_mm_s3']:.4f} mm/s^3; {info['evaluations']} evaluations in "
                  f"{info['timings_s']['total']:.1f} s")
    console.print(f"wrote {out}/front.csv, front.json, summary.json, config.toml, history.csv, "
                  f"trajectories/")


# ---------------------------------------------------------------------------------------------


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="hexaplan", description="Multi-objective trajectory planning for "
                     "6-DOF parallel manipulators. With no --config, the paper's machine and task.")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    p = sub.add_parser("config", help="print the default config, to copy and edit")
    p.set_defaults(func=cmd_config)

    p = sub.add_parser("check", help="validate a config and its task; print what it demands")
    p.add_argument("--config", help="TOML config (default: the embedded paper case)")
    p.set_defaults(func=cmd_check)

    p = sub.add_parser("evaluate", help="sample one trajectory densely and score it")
    p.add_argument("solution", help="solution JSON")
    p.add_argument("--config")
    p.add_argument("--rate", type=_positive_float, default=1000.0, help="samples per second (1000)")
    p.add_argument("--out", help="trajectory CSV (default: the solution's name with .csv)")
    p.set_defaults(func=cmd_evaluate)

    p = sub.add_parser("plan", help="optimise: find the Pareto front and write it to a folder")
    p.add_argument("--config")
    p.add_argument("--out", default="hexaplan-out", help="output folder (hexaplan-out)")
    p.add_argument("--algorithm", choices=ALGORITHMS)
    p.add_argument("--population", type=_int_at_least(4))
    p.add_argument("--generations", type=_int_at_least(0))
    p.add_argument("--seed", type=_int_at_least(0))
    p.add_argument("--no-refine", action="store_true", help="the paper's pure algorithm")
    p.add_argument("--resume", action="store_true", help="continue from the folder's checkpoint")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=cmd_plan)

    p = sub.add_parser("select", help="choose one solution from a saved front")
    p.add_argument("dir", help="run folder written by hexaplan plan")
    p.add_argument("--by", required=True,
                   help="min-time | min-energy | min-jerk | knee | weights=W1,W2,W3")
    p.add_argument("--out", help="solution JSON (default DIR/selected-KIND.json)")
    p.set_defaults(func=cmd_select)

    p = sub.add_parser("export", help="actuator setpoints at a controller rate, certified")
    p.add_argument("solution", help="solution JSON")
    p.add_argument("--config")
    p.add_argument("--rate", type=_positive_float, required=True, help="controller rate (Hz)")
    p.add_argument("--format", choices=("csv", "json"), default="csv")
    p.add_argument("--out", help="output file (default: the solution's name with .setpoints.csv/.json)")
    p.set_defaults(func=cmd_export)

    p = sub.add_parser("report", help="rebuild the figures and report.html of a saved run")
    p.add_argument("dir", help="run folder written by hexaplan plan")
    p.set_defaults(func=cmd_report)
    return parser


def _terminate(signum, frame):
    raise KeyboardInterrupt


def main(argv: list[str] | None = None) -> int:
    try:
        previous = signal.signal(signal.SIGTERM, _terminate)     # SIGTERM stops like Ctrl-C
    except ValueError:                                          # not the main thread
        previous = None
    try:
        args = build_parser().parse_args(argv)
        return args.func(args)
    except UserError as exc:
        print(f"hexaplan: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("hexaplan: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
