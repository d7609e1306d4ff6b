"""The one exception type for user errors.

A :class:`UserError` is a problem with what the user gave (a file, a value, a command-line
argument): the CLI prints its message on one line and exits with status 2. Anything else that
escapes is a bug and keeps its traceback.
"""

__all__ = ["UserError"]


class UserError(ValueError):
    """Bad input: the message names the problem and where it is."""
