"""The one exception type for user errors, and how its messages name an input.

A :class:`UserError` is a problem with what the user gave (a file, a value, a command-line
argument): the CLI prints its message on one line and exits with status 2. Anything else that
escapes is a bug and keeps its traceback.

The library and the command line share their checks, so a message names an input as the
user gave it: :func:`option` gives the command line's flag (``--rate``) while a command runs
(:func:`command_line`, entered by ``hexaplan``'s ``main``) and the Python parameter
(``rate=``) otherwise.
"""

from contextlib import contextmanager

__all__ = ["UserError", "command_line", "option"]


class UserError(ValueError):
    """Bad input: the message names the problem and where it is."""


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
