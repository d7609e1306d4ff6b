"""The exception types for user errors and interruptions, and how messages name an input.

A :class:`UserError` is a problem with what the user gave (a file, a value, a command-line
argument): the CLI prints its message on one line and exits with status 2. An
:class:`Interrupted` run (Ctrl-C, SIGTERM) says what was kept, and the CLI exits with status
130. Anything else that escapes is a bug and keeps its traceback. This module imports nothing
heavy: a signal that lands while numpy is being imported is still reported in one line.

The library and the command line share their checks, so a message names an input as the
user gave it: :func:`option` gives the command line's flag (``--rate``) while a command runs
(:func:`command_line`, entered by ``hexaplan``'s ``main``) and the Python parameter
(``rate=``) otherwise.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

__all__ = ["UserError", "Interrupted", "command_line", "option"]


class UserError(ValueError):
    """Bad input: the message names the problem and where it is."""


class Interrupted(Exception):
    """The run was stopped (SIGINT/SIGTERM, Ctrl-C); its last checkpoint is valid, and planning
    again with ``resume=True`` (``--resume``) gives the front an uninterrupted run gives."""

    def __init__(self, generation: int, path: Path | None, message: str | None = None,
                 stage: str | None = None):
        super().__init__(generation, path)
        self.generation = generation
        self.path = path
        self.message = message
        """What to tell the user instead of the generation and the checkpoint, if given."""
        self.stage = stage
        """How far the stage after the search got, when the signal came after it (``"during
        refinement (4 of 11 sub-problems done and kept)"``), else None."""

    def describe(self, resume: str = "plan again with resume=True (--resume) to continue") -> str:
        """One line for the user: what was kept and, where there is something to resume,
        ``resume`` (how to: the command line says it in its own words)."""
        if self.message:
            return self.message
        where = f" {self.stage}" if self.stage else ""
        if self.path is None and self.generation >= 0:
            return (f"interrupted{where} after generation {self.generation}; nothing was kept "
                    "(the run had no output folder for a checkpoint)")
        if self.path is None:
            return "interrupted before the first generation was complete; nothing to resume"
        if self.generation < 0:
            return f"interrupted while starting; the checkpoint {self.path} is unchanged: {resume}"
        return (f"interrupted{where} after generation {self.generation}; the checkpoint "
                f"{self.path} is valid: {resume}")

    def __str__(self) -> str:
        return self.describe()


_COMMAND_LINE = False
"""True while a ``hexaplan`` command runs (a plain flag, not a context variable: the forked
processes of a command inherit it)."""


@contextmanager
def command_line():
    """Messages raised inside name inputs by their command-line flags (:func:`option`)."""
    global _COMMAND_LINE
    before, _COMMAND_LINE = _COMMAND_LINE, True
    try:
        yield
    finally:
        _COMMAND_LINE = before


def option(flag: str, parameter: str) -> str:
    """How a message names an input: ``flag`` (``"--rate"``) inside :func:`command_line`,
    else ``parameter`` (``"rate="``, as a Python caller writes it)."""
    return flag if _COMMAND_LINE else parameter
