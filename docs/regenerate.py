#!/usr/bin/env python3
"""Run the code blocks of the documentation and write their output into the pages.

Usage::

    python docs/regenerate.py            # run the fast blocks, rewrite outputs that changed
    python docs/regenerate.py --slow     # the slow blocks too
    python docs/regenerate.py --check    # compare instead of writing; exit 1 on a difference
    python docs/regenerate.py --check --slow docs/guide/export.md   # one page, every block

Pages: ``README.md``, then ``docs/guide/*.md`` in name order (or the pages named on the command
line). Each page runs in a fresh temporary folder of its own, its blocks in order, so a later
block can use the files an earlier one made; nothing outside that folder is touched.

What runs
---------
* A ```` ```console ```` block whose lines start with ``$ ``: each ``$ `` line is a command
  (a line ending in ``\\`` continues on the next), run with ``bash -c`` in the page's folder
  (so every command starts in that folder: chain with ``&&`` to carry a ``cd``); the lines
  after it, up to the next ``$ `` line, are its output: stdout and stderr as one stream, as a
  terminal shows them. The exit status is not checked (a page may show an error on purpose),
  but output with a Python traceback is an error unless the page shows one.
* A ```` ```python ```` block is run as a script (``python BLOCK.py`` in the page's folder, so
  it can import modules that earlier blocks wrote there); it must exit with status 0. When the
  next block (blank lines between allowed) is a ```` ```text ```` block, that is its printed
  output.
* Other blocks (```` ```bash ````, ```` ```toml ````, a console block with no ``$ `` line ...)
  are not run, with one exception: a block right after the comment ``<!-- file: NAME -->`` is
  written to ``NAME`` in the page's folder at that point (a config or a module that later
  blocks use), and not run.
* ``<!-- slow -->`` right before a block marks it slow (more than ~30 s, such as a full
  default ``hexaplan plan``): it runs only with ``--slow``, and otherwise its shown output is
  left as it is. Later fast blocks must not need its files.

Commands run with ``hexaplan`` and ``python`` of the interpreter that runs this script (its
``bin`` folder first on ``PATH``), ``COLUMNS=80`` (rich's tables wrap as on an 80-column
terminal), ``PYTHONUNBUFFERED=1`` (stdout and stderr interleave as written), ``NO_COLOR=1``,
``TERM=dumb`` and ``MPLBACKEND=Agg``; stdin is empty. In their output the page's folder is
written ``.`` and trailing spaces and blank lines are dropped.

How outputs are compared
------------------------
A shown output matches when, line by line, it equals the new output after both are
normalised by these rules, and only these:

1. wall times: ``N s elapsed``, ``~N s left``, ``in N s``, ``N s wall``, ``; N s;`` and
   ``; N s on`` (a batch's summary), ``(N s)`` and clock times ``H:MM:SS`` become
   placeholders (the number only);
2. temporary paths: ``/tmp/NAME`` becomes ``/tmp/<tmp>``;
3. numba's compile-time warnings (a line with ``Numba...Warning`` and the indented lines
   after it), which only the first run on a machine may print, are dropped from the new
   output;
4. a shown line that is exactly ``...`` stands for any number of lines (a long output cut
   short in the page).

A block whose output matches is left as it is (no churn of wall times); one that does not
is rewritten with the new output (``...`` cuts are kept: as many lines before the first and
after the last as before). ``--check`` writes nothing and exits 1, naming the page, the block
and the first differing line, when any block differs or fails.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 1800
"""Longest a single command or script may run."""

FENCE = re.compile(r"^(?P<fence>`{3,}|~{3,})\s*(?P<info>[^`]*?)\s*$")
MARKER = re.compile(r"^<!--\s*(?P<text>.*?)\s*-->\s*$")
ELLIPSIS = "..."

# ---------------------------------------------------------------------------------------------
# normalisation (the documented rules, in order)

_WALL = [
    (re.compile(r"\b\d+(?:\.\d+)? s elapsed"), "<T> s elapsed"),
    (re.compile(r"~\d+(?:\.\d+)? s left"), "~<T> s left"),
    (re.compile(r"\bin \d+(?:\.\d+)? s\b"), "in <T> s"),
    (re.compile(r"\b\d+(?:\.\d+)? s wall\b"), "<T> s wall"),
    (re.compile(r"(?<=; )\d+(?:\.\d+)? s(?=;| on )"), "<T> s"),
    (re.compile(r"\(\d+(?:\.\d+)? s\)"), "(<T> s)"),
    (re.compile(r"\b\d+:\d\d:\d\d\b"), "<H:MM:SS>"),
]
_TMP = re.compile(r"/tmp/[A-Za-z0-9_.+-]+")
_NUMBA = re.compile(r"Numba\w*Warning")


def normalise_line(line: str) -> str:
    """A line with its volatile values (rules 1 and 2) replaced by placeholders."""
    for pattern, repl in _WALL:
        line = pattern.sub(repl, line)
    return _TMP.sub("/tmp/<tmp>", line)


def drop_numba_warnings(lines: list[str]) -> list[str]:
    """Rule 3: numba's warnings and their indented continuation lines."""
    out, skipping = [], False
    for line in lines:
        if _NUMBA.search(line):
            skipping = True
            continue
        if skipping and line[:1].isspace():
            continue
        skipping = False
        out.append(line)
    return out


def first_difference(shown: list[str], actual: list[str]) -> tuple[int, int] | None:
    """None when ``actual`` matches ``shown`` (rule 4: ``...`` lines match anything), else the
    indices (shown line, actual line) of the first difference (either may be past the end)."""
    exp = [normalise_line(x) for x in shown]
    act = [normalise_line(x) for x in actual]
    segments: list[list[int]] = [[]]
    for k, line in enumerate(exp):
        if line.strip() == ELLIPSIS:
            segments.append([])
        else:
            segments[-1].append(k)
    if len(segments) == 1:                              # no ellipsis: exact, line by line
        for k in range(max(len(exp), len(act))):
            if k >= len(exp) or k >= len(act) or exp[k] != act[k]:
                return (k, k)
        return None

    def agree(seg: list[int], at: int) -> int:
        """How many lines of ``seg`` agree with ``act`` from ``at`` on."""
        n = 0
        for k in seg:
            if at + n < len(act) and act[at + n] == exp[k]:
                n += 1
            else:
                break
        return n

    head, *middle, tail = segments
    n = agree(head, 0)
    if n < len(head):
        return (head[n], n)
    pos = len(head)
    for seg in middle:
        if not seg:
            continue
        found = next((at for at in range(pos, len(act) - len(seg) + 1)
                      if agree(seg, at) == len(seg)), None)
        if found is None:
            return (seg[0], pos)
        pos = found + len(seg)
    if tail:
        at = len(act) - len(tail)
        if at < pos:
            return (tail[0], pos)
        n = agree(tail, at)
        if n < len(tail):
            return (tail[n], at + n)
    return None


def cut_like(shown: list[str], actual: list[str]) -> list[str]:
    """New output for a block that showed ``shown``: ``actual``, cut as ``shown`` was."""
    marks = [k for k, line in enumerate(shown) if line.strip() == ELLIPSIS]
    if not marks:
        return actual
    head, tail = marks[0], len(shown) - marks[-1] - 1
    if len(actual) <= head + tail:
        return actual
    return actual[:head] + [ELLIPSIS] + (actual[len(actual) - tail:] if tail else [])


# ---------------------------------------------------------------------------------------------
# pages and their blocks


@dataclass
class Command:
    text: str                      # the command, continuation lines joined by newlines
    lines: list[str]               # its lines in the page ("$ ..." and continuations)
    output: list[str]              # the output shown in the page


@dataclass
class Block:
    lang: str
    open_line: int                 # index of the opening fence line
    close_line: int                # index of the closing fence line
    body: list[str]
    markers: list[str] = field(default_factory=list)
    commands: list[Command] = field(default_factory=list)
    output_block: "Block | None" = None     # the ```text block after a python block

    @property
    def slow(self) -> bool:
        return "slow" in self.markers

    @property
    def file(self) -> str | None:
        for m in self.markers:
            if m.startswith("file:"):
                return m[5:].strip()
        return None

    @property
    def runs(self) -> bool:
        return self.file is None and (self.lang == "python" or bool(self.commands))


def parse_blocks(lines: list[str]) -> list[Block]:
    """The fenced blocks of a Markdown page (top level, in order)."""
    blocks: list[Block] = []
    k = 0
    while k < len(lines):
        m = FENCE.match(lines[k])
        if not m:
            k += 1
            continue
        fence, info = m.group("fence"), m.group("info")
        end = k + 1
        while end < len(lines):
            close = lines[end].strip()
            if close and set(close) == {fence[0]} and len(close) >= len(fence):
                break
            end += 1
        markers = []
        j = k - 1
        while j >= 0 and MARKER.match(lines[j]):
            markers.insert(0, MARKER.match(lines[j]).group("text"))
            j -= 1
        lang = info.split()[0] if info else ""
        block = Block(lang=lang, open_line=k, close_line=end, body=lines[k + 1:end],
                      markers=markers)
        if lang == "console":
            block.commands = parse_console(block.body)
        blocks.append(block)
        k = end + 1
    for a, b in zip(blocks, blocks[1:]):
        between = lines[a.close_line + 1:b.open_line]
        if a.lang == "python" and b.lang == "text" and all(not x.strip() for x in between):
            a.output_block = b
    return blocks


def parse_console(body: list[str]) -> list[Command]:
    commands: list[Command] = []
    k = 0
    while k < len(body) and not body[k].startswith("$ "):
        k += 1                      # text before the first command is not a command's output
    while k < len(body):
        lines = [body[k]]
        text = [body[k][2:]]
        while text[-1].endswith("\\") and k + 1 < len(body):
            k += 1
            lines.append(body[k])
            text.append(body[k])
        k += 1
        out = []
        while k < len(body) and not body[k].startswith("$ "):
            out.append(body[k])
            k += 1
        while out and not out[-1].strip():
            out.pop()
        commands.append(Command(text="\n".join(text), lines=lines, output=out))
    return commands


# ---------------------------------------------------------------------------------------------
# running


def environment() -> dict[str, str]:
    from hexaplan import _numerics

    env = _numerics.settings() | dict(os.environ)       # the pinned numerics, as the CLI has them
    bindir = str(Path(sys.executable).parent)
    env.update(COLUMNS="80", LINES="40", PYTHONUNBUFFERED="1", NO_COLOR="1", TERM="dumb",
               MPLBACKEND="Agg", PATH=bindir + os.pathsep + env.get("PATH", ""))
    for key in ("FORCE_COLOR", "HEXAPLAN_TEST_SIGNAL", "PYTHONSTARTUP"):
        env.pop(key, None)
    return env


def run(argv: list[str], folder: Path, env: dict[str, str]) -> tuple[int, list[str]]:
    """Exit status and output lines (stdout and stderr together) of one command."""
    try:
        proc = subprocess.run(argv, cwd=folder, env=env, stdin=subprocess.DEVNULL,
                              stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                              timeout=TIMEOUT_S)
        code, raw = proc.returncode, proc.stdout
    except subprocess.TimeoutExpired as exc:
        code, raw = -1, (exc.stdout or b"") + f"\n[timed out after {TIMEOUT_S} s]".encode()
    text = raw.decode("utf-8", errors="replace")
    for path in {str(folder), os.path.realpath(folder)}:
        text = text.replace(path + "/", "./").replace(path, ".")
    lines = drop_numba_warnings([line.rstrip() for line in text.splitlines()])
    while lines and not lines[-1].strip():
        lines.pop()
    return code, lines


@dataclass
class Problem:
    page: str
    block: int
    line: int
    what: str
    detail: str

    def __str__(self) -> str:
        return f"{self.page}: block {self.block} (line {self.line}, {self.what}): {self.detail}"


def _difference(shown: list[str], actual: list[str], where: tuple[int, int]) -> str:
    i, j = where
    exp = shown[i] if i < len(shown) else "<end of the shown output>"
    act = actual[j] if j < len(actual) else "<end of the output>"
    return (f"output line {i + 1} differs\n    shown:  {exp}\n    actual: {act}")


def _has_traceback(lines: list[str]) -> bool:
    return any(line.startswith("Traceback (most recent call last)") for line in lines)


def process_page(path: Path, check: bool, slow: bool, env: dict[str, str],
                 log=print) -> tuple[list[Problem], int, int]:
    """Run one page; rewrite it unless ``check``. Returns (problems, blocks run, skipped)."""
    name = str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)
    lines = path.read_text(encoding="utf-8").splitlines()
    blocks = parse_blocks(lines)
    problems: list[Problem] = []
    replace: dict[tuple[int, int], list[str]] = {}     # (first, last) body lines -> new lines
    ran = skipped = 0
    folder = Path(tempfile.mkdtemp(prefix="hexaplan-doc-"))
    try:
        for number, block in enumerate(blocks, start=1):
            if block.file is not None:
                target = folder / block.file
                target.parent.mkdir(parents=True, exist_ok=True)
                target.write_text("\n".join(block.body) + "\n", encoding="utf-8")
                continue
            if not block.runs:
                continue
            if block.slow and not slow:
                skipped += 1
                continue
            ran += 1
            where = dict(page=name, block=number, line=block.open_line + 1)
            if block.lang == "python":
                script = folder / f".block-{number}.py"
                script.write_text("\n".join(block.body) + "\n", encoding="utf-8")
                t0 = time.perf_counter()
                code, out = run([sys.executable, script.name], folder, env)
                script.unlink(missing_ok=True)
                log(f"  block {number} (python, line {block.open_line + 1}): "
                    f"{time.perf_counter() - t0:.1f} s")
                if code != 0:
                    problems.append(Problem(**where, what="python",
                                            detail=f"exit status {code}:\n" + "\n".join(out[-15:])))
                    continue
                if block.output_block is None:
                    continue
                shown = [x.rstrip() for x in block.output_block.body]
                while shown and not shown[-1].strip():
                    shown.pop()
                diff = first_difference(shown, out)
                if diff is not None:
                    if check:
                        problems.append(Problem(**where, what="python",
                                                detail=_difference(shown, out, diff)))
                    else:
                        ob = block.output_block
                        replace[(ob.open_line + 1, ob.close_line)] = cut_like(shown, out)
                continue
            new_body: list[str] = []
            changed = False
            for cmd in block.commands:
                t0 = time.perf_counter()
                code, out = run(["bash", "-c", cmd.text], folder, env)
                log(f"  block {number} line {block.open_line + 1}: $ {cmd.text.splitlines()[0]}"
                    f"  [{code}] {time.perf_counter() - t0:.1f} s")
                what = "$ " + cmd.text.splitlines()[0]
                shown = [x.rstrip() for x in cmd.output]
                if _has_traceback(out) and not _has_traceback(shown):
                    problems.append(Problem(**where, what=what, detail=f"exit status {code}, "
                                            "a traceback:\n" + "\n".join(out[-15:])))
                    new_body += cmd.lines + cmd.output
                    continue
                diff = first_difference(shown, out)
                if diff is None:
                    new_body += cmd.lines + cmd.output
                    continue
                if check:
                    problems.append(Problem(**where, what=what,
                                            detail=_difference(shown, out, diff)))
                new_body += cmd.lines + cut_like(shown, out)
                changed = True
            if changed and not check:
                first = next(k for k, x in enumerate(block.body) if x.startswith("$ "))
                replace[(block.open_line + 1 + first, block.close_line)] = new_body
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    if replace and not check and not problems:
        for (a, b), new in sorted(replace.items(), reverse=True):
            lines[a:b] = new
        path.write_text("\n".join(lines) + "\n", encoding="utf-8")
        log(f"  rewrote {len(replace)} block(s) of {name}")
    elif replace and not check:
        log(f"  {name} not rewritten: it has errors")
    return problems, ran, skipped


def default_pages() -> list[Path]:
    pages = [ROOT / "README.md"] if (ROOT / "README.md").is_file() else []
    return pages + sorted((ROOT / "docs" / "guide").glob("*.md"))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("pages", nargs="*", type=Path, help="pages (default: README.md and "
                        "docs/guide/*.md)")
    parser.add_argument("--check", action="store_true", help="compare, do not write")
    parser.add_argument("--slow", action="store_true", help="run the slow blocks too")
    parser.add_argument("--quiet", action="store_true", help="print only the problems")
    args = parser.parse_args(argv)
    pages = [p.resolve() for p in args.pages] or default_pages()
    env = environment()
    log = (lambda *a: None) if args.quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    problems: list[Problem] = []
    ran = skipped = 0
    for page in pages:
        log(f"{page.relative_to(ROOT) if page.is_relative_to(ROOT) else page}")
        p, r, s = process_page(page, args.check, args.slow, env, log)
        problems += p
        ran += r
        skipped += s
    for p in problems:
        print(p, file=sys.stderr)
    verb = "checked" if args.check else "ran"
    print(f"{verb} {ran} blocks of {len(pages)} pages in {time.perf_counter() - t0:.0f} s"
          + (f"; {skipped} slow blocks skipped (--slow runs them)" if skipped else "")
          + (f"; {len(problems)} problem(s)" if problems else "; all outputs match"
             if args.check else ""), file=sys.stderr if problems else sys.stdout)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
