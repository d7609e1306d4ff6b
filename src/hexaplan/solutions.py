"""Opening a solution file on the machine it belongs to.

A solution written by hexaplan records the resolved config it was planned for;
:func:`open_solution` judges it on that config by default. Another config may be named (a
file or a shipped name): the solution is then judged on it, and ``note`` is told in one line
what differs (machine, limits ...). A config that differs in what defines the motion
(:data:`MOTION_KEYS`: the task's start, goal or stages, the spline's degree or size, the
Euler convention its angles are read in) is
refused, since the file's control points would be another motion there. A plain solution
without a config uses the named config or the embedded default.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .config import Config, load_config
from .errors import UserError, option
from .io import SolutionFile, config_differences, read_solution
from .mechanism import Mechanism, build_mechanism
from .problem import Problem, make_problem
from .task import validate_task
from .trajectory import Spline, make_layout

__all__ = ["OpenSolution", "open_solution"]


def _stderr_note(text: str) -> None:
    print(f"hexaplan: note: {text}", file=sys.stderr)


@dataclass(frozen=True)
class OpenSolution:
    """A solution file and everything needed to judge it."""

    file: SolutionFile
    config: Config
    mechanism: Mechanism
    problem: Problem
    spline: Spline
    """The motion exactly as the file gives it (a batch of one)."""
    differs: tuple[str, ...] = ()
    """Config keys in which the named config differs from the solution's own (empty: same)."""
    named: bool = False
    """The config was named (``--config``), not the file's own or the default."""

    @property
    def judged_on(self) -> str:
        """Which config the motion is judged on, in words: named, its own, or the embedded
        default (a file in SPEC's bare form, which records none)."""
        if self.named:
            return f"{self.config.source}, from {option('--config', 'config=')}"
        if self.file.config is not None:
            return "its own config, recorded in the file"
        return ("the embedded default: the file records no config; "
                f"{option('--config', 'config=')} names its own")

    def default_note(self) -> str | None:
        """One line for a file that records no config and was judged on the embedded default
        (None otherwise): a command that does not print its machine says so, or a user's
        motion is silently judged on the paper's machine."""
        if self.named or self.file.config is not None:
            return None
        return (f"{self.file.where} records no config: judged on the embedded default "
                f"({self.config.mechanism.name}); {option('--config', 'config=')} names its own")


MOTION_KEYS = ("task.start", "task.goal", "task.stages", "trajectory.degree",
               "trajectory.free_control_points", "mechanism.euler")
"""Config keys that, with the file's control points and times, define the motion itself: a
solution is never judged on a config that differs in one (it would be another motion; under
another Euler convention the same angles are another orientation, and the setpoints of a
trial's export ended 30 degrees from the planned goal)."""


def _same_motion(sol, cfg: Config) -> None:
    """Refuse to judge ``sol`` on ``cfg`` when ``cfg`` would rebuild another motion from it."""
    keys = [k for k in config_differences(sol.config, cfg, limit=10 ** 6)
            if k.startswith(MOTION_KEYS)]
    if keys:
        section, key = keys[0].split(".")[:2]
        shown = [_motion_value(getattr(getattr(c, section), key, None), key)
                 for c in (sol.config, cfg)]
        raise UserError(f"{sol.where}: {section}.{key} is {shown[0]} in the config it was "
                        f"planned for and {shown[1]} in {cfg.source}: the same control points "
                        "would give another motion there; plan the task on that config")


def _motion_value(value, key: str) -> str:
    """A :data:`MOTION_KEYS` value as the refusal shows it."""
    if value is None or value == ():
        return "none"
    if key in ("start", "goal"):
        return "[" + ", ".join(f"{float(x):g}" for x in value) + "]"
    if isinstance(value, tuple):
        return f"{len(value)} stages"
    if isinstance(value, str):
        return f'"{value}"'
    return str(value)


def open_solution(path: str | Path, config: str | Path | Config | None = None,
                  note: Callable[[str], None] = _stderr_note) -> OpenSolution:
    """Read a solution file and build the problem it is judged on.

    Parameters
    ----------
    path : path
        Solution JSON.
    config : path, shipped name, Config or None
        Judge it on this config instead of its own (None: its own, else the default).
    note : callable
        Receives one line when the named config differs from the solution's own.
    """
    untrusted: list[str] = []
    sol = read_solution(path, untrusted=untrusted if config is not None else None)
    differs: list[str] = []
    if config is not None:
        cfg = config if isinstance(config, Config) else load_config(config)
        if untrusted:
            note(f"{sol.where}: {untrusted[0]}; it is ignored, judging the motion on {cfg.source}")
        if sol.config is not None:
            _same_motion(sol, cfg)
            differs = config_differences(sol.config, cfg)
            if differs:
                note(f"{sol.where} was planned for another config than {cfg.source} "
                     f"(differs in {', '.join(differs)}); judging it on {cfg.source}")
    else:
        cfg = sol.config if sol.config is not None else load_config(None)
    # the file's own fields first: a malformed motion is refused at once, before the task's
    # checks start the compiled kernels (about a second in a new process)
    spline = sol.spline(make_layout(cfg))
    mech = build_mechanism(cfg)
    validate_task(cfg, mech)
    problem = make_problem(cfg, mech)
    return OpenSolution(file=sol, config=cfg, mechanism=mech, problem=problem,
                        spline=spline, differs=tuple(differs), named=config is not None)
