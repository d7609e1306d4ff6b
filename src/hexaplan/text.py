"""Text for people: numbers with enough significant digits, names safe to print.

A 5 kg precision hexapod spends 0.4 J and a simulator 40 kJ; a fixed number of decimals is
wrong for one of them. :func:`sig` keeps a fixed number of significant digits instead.
"""

from __future__ import annotations

import math

__all__ = ["sig", "apart", "percent", "decimals", "printable", "expected_number", "file_size", "counted"]


def sig(value: float, digits: int = 5, limit: float | None = None) -> str:
    """``value`` with ``digits`` significant digits (no exponent between 1e-4 and 1e9); with
    ``limit``, as many more as it takes to read on its own side of it (a jerk of 1499.55
    against a limit of 1500 is "1499.6", not "1500")."""
    if value is None:
        return "-"
    value = float(value)
    if not math.isfinite(value):
        return "inf" if value > 0 else ("-inf" if value < 0 else "nan")
    if value == 0:
        return "0"
    text = _significant(value, digits)
    if limit is None or not math.isfinite(limit) or value == limit:
        return text
    while digits < 17 and not _on_its_side(text, value, limit):
        digits += 1
        text = _significant(value, digits)
    return text


def _significant(value: float, digits: int) -> str:
    mag = math.floor(math.log10(abs(value)))
    if -4 <= mag < 9:
        return f"{value:.{decimals(value, 0, digits, max(12, digits))}f}"
    return f"{value:.{digits - 1}e}"


def file_size(n_bytes: int) -> str:
    """A file's size for people, in decimal units: ``512 B``, ``48.2 kB``, ``790 MB``."""
    value = float(n_bytes)
    for unit in ("B", "kB", "MB", "GB"):
        if value < 999.5 or unit == "GB":
            return f"{value:.0f} {unit}" if unit == "B" else f"{sig(value, 3)} {unit}"
        value /= 1000.0
    raise AssertionError("unreachable")


def counted(n: int, noun: str) -> str:
    """``1 file``, ``23 files``: a count and its noun, plural unless the count is one."""
    return f"{n} {noun}" if n == 1 else f"{n} {noun}s"


def decimals(values, least: int = 0, digits: int = 5, most: int = 12) -> int:
    """Decimals of a fixed-point format that show ``digits`` significant digits of the largest
    of ``values`` (at least ``least``, at most ``most``): one format for a column of numbers."""
    import numpy as np

    top = float(np.max(np.abs(np.asarray(values, dtype=float)), initial=0.0))
    if not math.isfinite(top) or top == 0.0:
        return least
    return int(min(max(digits - 1 - math.floor(math.log10(top)), least), most))


def apart(value: float, limit: float, least: int = 1, kind: str = "f") -> str:
    """``value`` with ``least`` digits (decimals for ``kind`` ``"f"``, significant digits for
    ``"g"``) or as many more as it takes to read on its own side of ``limit``: a margin of
    0.03 % shown as "100.0 %" reads as a motion at its limit, an excess of 0.03 % as one
    within it, and a refusal that shows "300.0 mm; the limit is 300 mm" contradicts itself. A
    value equal to the limit, or not finite, keeps ``least`` digits."""
    value, limit = float(value), float(limit)
    if value == limit or not (math.isfinite(value) and math.isfinite(limit)):
        return f"{value:.{least}{kind}}"
    for digits in range(least, 18):
        text = f"{value:.{digits}{kind}}"
        if _on_its_side(text, value, limit):
            return text
    return repr(value)


def _on_its_side(text: str, value: float, limit: float) -> bool:
    """Whether ``text`` (``value`` written) reads on the same side of ``limit`` as ``value``."""
    return (float(text) > limit) == (value > limit) and float(text) != limit


def percent(u: float, least: int = 1) -> str:
    """A utilisation (1 at the limit) as a percentage: ``least`` decimals, more where they are
    needed to read on the right side of 100 % (:func:`apart`), two decimals below 1 %
    (``"< 0.01 %"`` below that, ``"0 %"`` at zero): ``"99.97 %"``, ``"100.02 %"``,
    ``"0.42 %"``. The report's ``HexaModel.pct`` writes the same text."""
    pct = 100.0 * float(u)
    if pct == 0:
        return "0 %"
    if math.isfinite(pct) and abs(pct) < 1:
        return f"{pct:.2f} %" if abs(pct) >= 0.01 else "< 0.01 %"
    return f"{apart(pct, 100.0, least)} %"


def exact(value: float) -> str:
    """``value`` as ``%g`` writes it when that reads back as the same number, else as the
    shortest text that does: a limit of 99.99996 is not "100" beside a value past it."""
    short = f"{value:g}"
    return short if float(short) == value else repr(float(value))


def beside(value: float, limit: float) -> str:
    """``value`` to 10 significant digits, or to as many as :func:`exact` gives ``limit`` when
    that takes more: a value on a limit of 16 digits is not shown to 10 beside it."""
    digits = len(exact(limit).lstrip("-").split("e")[0].replace(".", "").lstrip("0"))
    return f"{value:.{max(10, digits)}g}"


def printable(text: str) -> str:
    """``text`` with control characters (ANSI escapes, newlines, ...) shown escaped, so that
    a name or a value echoed to a terminal cannot drive it."""
    return "".join(ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
                   for ch in str(text))


def shortened(text: str, width: int = 60) -> str:
    """``text`` cut to at most ``width`` characters, with ``...`` where it was cut (a cut
    that is not shown reads as the whole: "[2260, 3300] m" for "... mm")."""
    return text if len(text) <= width else text[:max(width - 3, 0)] + "..."


NUMBER_KINDS = {"positive": "positive number", "nonnegative": "non-negative number",
                "finite": "finite number"}
"""What a number of each kind is, in words (without the article)."""


def expected_number(kind: str, value=None) -> str:
    """What a number of ``kind`` (:data:`NUMBER_KINDS`) must be, for an error message about
    ``value``: ``"a positive number"``, or ``"a finite positive number"`` when ``value`` is an
    infinity or NaN (wrong for being infinite, not for its sign)."""
    words = NUMBER_KINDS[kind]
    try:
        infinite = not math.isfinite(float(value))
    except (TypeError, ValueError, OverflowError):
        infinite = False
    if infinite and kind != "finite":
        words = "finite " + words
    return f"a {words}"
