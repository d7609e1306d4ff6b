"""``hexaplan plot SOLUTION.json [--config FILE] [--out DIR]``: the figures of one solution.

The solution is opened on its own machine (the config it records; ``--config`` judges it on
another), evaluated at 1 kHz like a run folder's trajectories, and drawn with the report's own
figure functions (:mod:`hexaplan.report.histories`)::

    DIR/pose.{png,svg}     platform position and orientation over time
    DIR/legs.{png,svg}     leg stroke and jerk
    DIR/limits.{png,svg}   leg velocity, acceleration and force against their limits
    DIR/safety.{png,svg}   joint angles, clearance and conditioning against their limits

A sequence solution (``select`` on a sequence's folder) holds one move per stage: each gets
its four figures in ``DIR/NN-name/``, judged on its stage's limits.

Nothing heavy is imported until the command runs (the parser is built at every start).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

__all__ = ["add_arguments", "run", "STEMS"]

STEMS = ("pose", "legs", "limits", "safety")
"""The figures written, in order."""


def _path(text: str) -> str:
    if text.strip() == "":
        raise argparse.ArgumentTypeError("must not be empty")
    return text


def add_arguments(parser: argparse.ArgumentParser, config_help: str) -> None:
    """The options of ``hexaplan plot`` (``config_help``, the CLI's text for a config option,
    does not fit here: a solution is judged on the machine it records by default)."""
    parser.add_argument("solution", help="solution JSON (written by plan, select or by hand)")
    parser.add_argument("--config", help="judge it on this config (a TOML file or the name of "
                        "a shipped config) instead of the one it records")
    parser.add_argument("--out", type=_path, help="output folder (default: "
                        "<solution>-figures/ next to the solution)")


def _note(text: str) -> None:
    print(f"hexaplan: note: {text}", file=sys.stderr)


def _verdict(opened) -> str | None:
    """The certification's verdict on the motion (as ``evaluate`` prints it: ``INFEASIBLE:
    velocity reaches 1.333 of its limit``) when it is not within every limit, else None."""
    from ..certify import certify_spline
    from ..cli import _status

    cert = certify_spline(opened.problem, opened.spline, what=opened.file.where)
    return None if cert.passed else _status(cert)


def run(args) -> int:
    """Draw and write the four figures; returns the exit status (0)."""
    from ..cli import _default_note
    from ..errors import UserError
    from ..io import new_files_removed_on_failure
    from ..solutions import open_solution
    from .figures import render_jobs
    from .histories import solution_jobs
    from .records import opened_record

    out = Path(args.out) if args.out else Path(args.solution).with_name(
        Path(args.solution).stem + "-figures")
    if out.exists() and not out.is_dir():
        raise UserError(f"{out}: --out must be a folder, and this is a file")
    from ..sim.run import is_sequence_solution

    if is_sequence_solution(args.solution):
        return _plot_sequence(args, out)
    opened = open_solution(args.solution, args.config, note=_note)
    record = opened_record(opened, args.solution)
    verdict = _verdict(opened)
    if verdict is not None:
        print(f"hexaplan: warning: {verdict}: not safe to run on this machine "
              "(hexaplan evaluate says where)", file=sys.stderr)
        record = dataclasses.replace(record, label=f"{record.label} (INFEASIBLE)")
    with new_files_removed_on_failure(out):
        figures = render_jobs(solution_jobs(record, pose=True), out)
    print(f"{record.samples} samples (1 kHz, at least 2000); wrote {2 * len(figures)} files to {out}/ ("
          + ", ".join(f.stem for f in figures) + ", PNG and SVG)")
    _default_note(opened)
    return 0


def _plot_sequence(args, out: Path) -> int:
    """The four figures of every stage of a sequence solution, in ``out/NN-name/``."""
    from ..cli import _no_config_for_a_sequence
    from ..io import front_index, new_files_removed_on_failure, read_json
    from ..optimize.sequence import stage_configs, stage_folder
    from ..sequences import open_sequence
    from .figures import render_jobs
    from .histories import solution_jobs
    from .records import evaluate_record, solution_label

    _no_config_for_a_sequence(args)
    data = read_json(args.solution, "no such solution file")
    seq = open_sequence(args.solution, data)
    _, colour = solution_label(Path(args.solution).stem, data)
    folders = []
    with new_files_removed_on_failure(out):
        for k, (cfg, problem, spline, name, rec) in enumerate(zip(
                stage_configs(seq.config), seq.problems, seq.splines, seq.names,
                data["sequence"])):
            record = evaluate_record(cfg, problem, spline, Path(stage_folder(k, name)).name,
                                     label=f"stage {k + 1}: {name}", colour=colour,
                                     source=seq.where, front_index=front_index(rec))
            folder = out / Path(stage_folder(k, name)).name
            render_jobs(solution_jobs(record, pose=True), folder)
            folders.append(f"{folder.name}/")
    print(f"a sequence of {len(folders)} stages; wrote the pose, legs, limits and safety figures "
          f"(PNG and SVG) of each to {out}/: " + ", ".join(folders))
    return 0
