"""A run folder's integrity: one run at a time, and complete or marked incomplete.

* **Lock.** ``plan`` holds ``DIR/.hexaplan.lock`` for as long as it runs: an advisory lock
  (``fcntl.flock``) on that file, which the operating system releases when the process ends,
  however it ends. A second ``plan`` into the same folder is refused in one line that names
  the process holding it; a lock file left by a process that no longer runs is taken over
  with a notice.
* **Manifest.** ``DIR/manifest.json`` is written last, after every data file, and lists each
  one with its size and SHA-256; it is removed before a run starts writing. ``select``,
  ``report``, ``simulate`` and ``batch --resume`` check it (:func:`check_complete`) and refuse
  a folder without one (an interrupted write, a full disk, a run still going) or whose files
  do not match it, naming what is missing.
* **No leftovers.** When a run starts in a folder that holds an earlier run's results, and
  again when it writes its own, the earlier run's outputs (:data:`RUN_FILES`,
  :data:`RUN_FOLDERS`, :data:`RUN_PATTERNS`, :data:`SELECTION_OUTPUTS`: its front,
  trajectories, figures, report, simulations and selections) are removed (:func:`clear_run`),
  so that a report never shows another run's figures or simulations, and an interrupted run
  never leaves the earlier one passing for complete. Files of other names are left alone.
"""

from __future__ import annotations

import hashlib
import json
import os
import socket
import sys
import time
from pathlib import Path
from typing import Callable

from .errors import UserError, option
from .io import blocked_folder, read_json, write_json

__all__ = ["RunLock", "write_manifest", "check_complete", "clear_manifest", "clear_run",
           "holds_a_run", "MANIFEST", "LOCK", "RUN_FILES", "RUN_FOLDERS", "refuse_overwrite"]

MANIFEST = "manifest.json"
LOCK = ".hexaplan.lock"
RUN_FILES = ("front.csv", "front.json", "config.toml", "history.csv", "summary.json",
             "report.html")
"""The files a run folder's writers make (besides the manifest and the checkpoint)."""
RUN_FOLDERS = ("trajectories", "figures", "simulations")
"""The folders they make (a sequence's ``stages/`` is cleared stage by stage; see
:func:`clear_run`)."""
RUN_PATTERNS = ("selected-*.json", "selected-*.sim")
"""Files that commands add to a run folder (``hexaplan select``'s default output, and the
folder ``hexaplan simulate`` writes beside one by default): they belong to that run's front
and go with it."""
SELECTION_OUTPUTS = (".csv", ".setpoints.csv", "-figures")
"""What ``evaluate``, ``export`` and ``plot`` write beside a selection ``selected-K.json`` by
default (``selected-K.csv``, ``selected-K.setpoints.csv``, ``selected-K-figures/``; the
``.setpoints.json`` is one of :data:`RUN_PATTERNS`): they go with the selection (a trial found
an earlier run's setpoints left in a folder that then held another run). Files of those
names without their selection beside them are not hexaplan's to remove, and stay."""


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _runs_here(record: dict) -> bool:
    """Whether a lock file's record names a process still running on this host. A lock file is
    data another process wrote: a pid that is not a plausible one (a string, a list, a number
    past any pid) names no process."""
    pid = record.get("pid")
    valid = isinstance(pid, int) and not isinstance(pid, bool) and 0 < pid < 2 ** 31
    return valid and record.get("host") == socket.gethostname() and _alive(pid)


class RunLock:
    """Context manager holding the lock of a run folder (created if needed)."""

    def __init__(self, folder: str | Path, what: str = "hexaplan plan",
                 notice=lambda text: print(f"hexaplan: note: {text}", file=sys.stderr)):
        self.folder = Path(folder)
        self.what = what
        self.notice = notice
        self._fd: int | None = None

    def __enter__(self) -> "RunLock":
        import fcntl

        self._created = not self.folder.exists()
        try:
            self.folder.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise UserError(f"{self.folder}: cannot create the run folder: "
                            f"{blocked_folder(self.folder) or exc.strerror or exc}") from None
        try:
            fd = os.open(self.folder / LOCK, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:                  # out of inodes, a read-only folder
            self._remove_created()
            raise UserError(f"{self.folder}: cannot lock the run folder: {exc.strerror or exc}") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = self._read(fd)
            os.close(fd)
            who = (f"{holder.get('command', 'another run')} (pid {holder.get('pid', '?')} on "
                   f"{holder.get('host', '?')}, since {holder.get('started', '?')})"
                   if holder else "another process")
            raise UserError(f"{self.folder}: is in use by {who}; wait for it to finish or use "
                            f"another {option('--out', 'folder')}") from None
        old = self._read(fd)
        pid = old.get("pid")
        if pid is not None and pid != os.getpid():
            state = "no longer holding it" if _runs_here(old) else "no longer running"
            self.notice(f"{self.folder}: taking over the lock of "
                        f"{str(old.get('command', 'a run'))[:80]} (pid {str(pid)[:40]}, {state})")
        record = {"pid": os.getpid(), "host": socket.gethostname(), "command": self.what,
                  "started": time.strftime("%Y-%m-%d %H:%M:%S")}
        self._fd = fd
        try:
            os.ftruncate(fd, 0)
            os.pwrite(fd, json.dumps(record).encode(), 0)
        except OSError as exc:                  # a full disk: no lock, no folder left behind
            self.__exit__()
            raise UserError(f"{self.folder}: cannot lock the run folder (writing {LOCK}): "
                            f"{exc.strerror or exc}") from None
        return self

    @staticmethod
    def _read(fd: int) -> dict:
        try:
            data = os.pread(fd, 4096, 0)
            value = json.loads(data.decode("utf-8")) if data else {}
            return value if isinstance(value, dict) else {}
        except (OSError, ValueError):
            return {}

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            try:
                os.ftruncate(self._fd, 0)
                (self.folder / LOCK).unlink(missing_ok=True)
            except OSError:
                pass
            os.close(self._fd)             # releases the flock
            self._fd = None
            self._remove_created()

    def _remove_created(self) -> None:
        if self._created:
            try:
                self.folder.rmdir()            # a folder this run made and left empty
            except OSError:
                pass


DIGEST_CHECKED = 16_000_000
"""Files up to this size (bytes) are checked against their manifest digest whenever a run
folder is read (the front, the summary, the config, the solutions, the figures); larger ones,
the long trajectory tables, by their size (hashing a run's 88 MB of them took 0.1 s each
time)."""


def _digest(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def clear_manifest(folder: str | Path) -> None:
    """Mark a folder incomplete before its files are (re)written."""
    try:
        (Path(folder) / MANIFEST).unlink(missing_ok=True)
    except OSError as exc:
        raise UserError(f"{folder}: cannot write: {exc.strerror or exc}") from None


def clear_run(folder: str | Path, stages: list[str] | None = None,
              keep: tuple[str, ...] = ()) -> bool:
    """Mark ``folder`` incomplete and, when it holds an earlier run (a manifest, a summary or a
    front), remove that run's outputs (:data:`RUN_FILES`, :data:`RUN_FOLDERS`,
    :data:`RUN_PATTERNS`: a solution selected from the old front is not on the new one)
    before new ones are written; the checkpoint and files of other names stay, inside those
    folders too (a folder is removed once it holds nothing else).

    ``stages`` is None for a single move's folder, else the stage folders of the sequence
    about to be written (``stages/NN-name``). Whatever the folder held before, a single move's
    folder keeps no stage folder, and a sequence's keeps no top-level checkpoint (a single
    move's) and only its own stage folders: hexaplan's stage folders of another sequence go.
    The :data:`RUN_FILES` named in ``keep`` stay (a plan clears the folder as it starts, and
    keeps ``config.toml``, which its own command may read again to resume). Returns whether
    the folder held an earlier run."""
    import shutil

    folder = Path(folder)
    earlier = holds_a_run(folder)
    listed = _listed(folder)
    clear_manifest(folder)
    try:
        _clear_other_kind(folder, stages)
        if not earlier:
            return False
        for name in RUN_FILES:
            if name not in keep:
                (folder / name).unlink(missing_ok=True)
        def remove(path: Path) -> None:          # a folder with its files, a file, a link
            if path.is_dir() and not path.is_symlink():
                shutil.rmtree(path)
            else:
                path.unlink(missing_ok=True)
        for selection in folder.glob("selected-*.json"):
            stem = selection.name[:-len(".json")]
            for suffix in SELECTION_OUTPUTS:
                remove(folder / f"{stem}{suffix}")
        for pattern in RUN_PATTERNS:
            for path in folder.glob(pattern):
                remove(path)
        for name in RUN_FOLDERS:
            path = folder / name
            if path.is_symlink():
                path.unlink()
            elif path.is_dir():
                # hexaplan's files in it (its names, or the manifest's): a file of the user's
                # there stays, and so does the folder then
                for child in path.iterdir():
                    if (f"{name}/{child.name}" in listed or child.is_dir() and
                            any(f.startswith(f"{name}/{child.name}/") for f in listed)
                            or _written_here(name, child)):
                        remove(child)
                if not any(path.iterdir()):
                    path.rmdir()
    except OSError as exc:
        raise UserError(f"{folder}: cannot clear the earlier run's files: "
                        f"{exc.strerror or exc}") from None
    return True


def holds_a_run(folder: Path) -> bool:
    """Whether ``folder`` holds a hexaplan run, complete or not: its manifest, its checkpoint,
    or a ``summary.json`` or ``front.json`` that hexaplan wrote (a file of one of those names
    that is not hexaplan's makes no run: nothing of the folder is removed for it)."""
    import json

    if (folder / "checkpoint.bin").is_file():
        return True
    for name, mark in ((MANIFEST, "files"), ("summary.json", "hexaplan")):
        try:
            data = json.loads((folder / name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        if isinstance(data, dict) and mark in data:
            return True
    try:
        front = json.loads((folder / "front.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return False
    return isinstance(front, list) and (not front or isinstance(front[0], dict)
                                        and ("control_points" in front[0]       # a move's
                                             or "members" in front[0]))         # a sequence's


def _listed(folder: Path) -> set[str]:
    """The paths ``folder``'s manifest lists (none without a readable one)."""
    if not (folder / MANIFEST).is_file():
        return set()
    try:
        data = read_json(folder / MANIFEST)
    except UserError:                      # a damaged manifest lists nothing
        return set()
    files = data.get("files") if isinstance(data, dict) else None
    return {str(k) for k in files} if isinstance(files, dict) else set()


_WRITTEN = {"trajectories": ("min_*.csv", "min_*.json", "min_*.sim", "min_*-figures",
                             "min_*.setpoints.csv", "min_*.setpoints.json"),
            "figures": tuple(f"{stem}.{ext}" for stem in ("pareto", "pareto_extra", "pose",
                                                           "pose_*", "legs_*", "limits_*",
                                                           "safety_*")
                             for ext in ("png", "svg")),
            "simulations": ("min_*",)}
"""The names hexaplan writes in each of :data:`RUN_FOLDERS` (an earlier run's are removed
even where its manifest is gone: a run interrupted as it wrote its folder)."""


def _written_here(folder: str, path: Path) -> bool:
    import fnmatch

    return any(fnmatch.fnmatchcase(path.name, pattern) for pattern in _WRITTEN[folder])


def clear_as_it_starts(out: Path, stages: list[str] | None = None,
                       cleared: Callable[[Path], None] | None = None):
    """A function of a plan's progress records that, at the first (its search under way: a
    resumed checkpoint accepted), clears the earlier run's outputs in ``out`` once, and a
    sequence's stage folder (``stages``) at its stage's first (:func:`clear_run`; the
    ``config.toml`` stays, since the command that resumes this run may name it); ``cleared``
    is told each folder that held an earlier run. A re-plan interrupted in its search left
    the earlier run passing for complete beside the new checkpoint, and a trial's select and
    export handed out the earlier motion, planned on other limits."""
    out = Path(out)
    done: set = set()

    def start(rec: dict) -> None:
        targets = []
        if None not in done:
            done.add(None)
            targets.append((out, stages))
        k = rec.get("sequence_stage")
        if stages is not None and isinstance(k, int) and k not in done:
            done.add(k)                          # a sequence's stage, as its own plan starts
            targets.append((out / stages[k], None))
        for folder, kinds in targets:
            if clear_run(folder, stages=kinds, keep=("config.toml",)) and cleared is not None:
                cleared(folder)
    return start


def _clear_other_kind(folder: Path, stages: list[str] | None) -> None:
    """The part of :func:`clear_run` that removes another kind of run's state."""
    import shutil

    if stages is not None:
        (folder / "checkpoint.bin").unlink(missing_ok=True)
    parent = folder / "stages"
    if parent.is_symlink() or not parent.is_dir():
        return
    keep = {Path(s).name for s in stages or ()}
    for path in parent.iterdir():
        made_here = path.is_dir() and not path.is_symlink() and any(
            (path / n).is_file() for n in (MANIFEST, "summary.json", "checkpoint.bin"))
        if made_here and path.name not in keep:
            shutil.rmtree(path)
    if not any(parent.iterdir()):
        parent.rmdir()


def write_manifest(folder: str | Path, files: list[str], info: dict | None = None) -> Path:
    """Write ``manifest.json`` listing ``files`` (paths relative to ``folder``). Its
    ``"hexaplan"`` is the command that wrote the folder, as in ``summary.json``, and
    ``"version"`` the release."""
    folder = Path(folder)
    entries = {}
    for name in files:
        p = folder / name
        entries[name] = {"bytes": p.stat().st_size, "sha256": _digest(p)}
    from . import __version__

    return write_json(folder / MANIFEST, {"hexaplan": "plan", "version": __version__,
                                          "complete": True,
                                          "files": entries, **(info or {})})


def refuse_overwrite(target: str | Path, *inputs: str | Path,
                     elsewhere: str = "give another --out") -> Path:
    """``target`` as a Path, refused (one-line :class:`UserError`, ending with ``elsewhere``)
    when it is one of the ``inputs``, a file that a run folder's manifest lists (its own
    folder's or the one above: ``run/trajectories/min_time.csv``) or one of a run folder's
    own files (its manifest, checkpoint, lock, report and the other :data:`RUN_FILES`):
    writing it would destroy what the command reads, or leave a run that no longer matches
    its manifest or can be resumed."""
    target = Path(target)
    here = Path(os.path.realpath(target))
    for given in inputs:
        if given is not None and Path(os.path.realpath(given)) == here:
            raise UserError(f"{target}: is the input file itself; {elsewhere}")
    if here.name in (MANIFEST, "checkpoint.bin", LOCK) + RUN_FILES and any(
            (here.parent / n).exists() for n in (MANIFEST, "checkpoint.bin", LOCK)):
        # the run's own files, listed or not (the manifest, the checkpoint, the lock, the
        # report): replaced, the run can no longer be read, resumed or trusted
        raise UserError(f"{target}: is a file of the run folder {here.parent} ({here.name}); "
                        f"writing it would break that run: {elsewhere}")
    for folder in (here.parent, here.parent.parent):
        if here.relative_to(folder).as_posix() in _listed(folder):   # a damaged one: none
            raise UserError(f"{target}: is a file of the run folder {folder} (its manifest lists "
                            f"it); writing it would break that run: {elsewhere}")
    return target


def running_in(folder: str | Path) -> str | None:
    """Who holds ``folder``'s lock, when its lock file names a process that still runs on this
    host (read only: no lock is taken, so a run starting now is not disturbed), else None."""
    path = Path(folder) / LOCK
    try:
        record = json.loads(path.read_text(encoding="utf-8") or "{}")
    except (OSError, ValueError):
        return None
    if not isinstance(record, dict) or record.get("pid") == os.getpid() or not _runs_here(record):
        return None
    return (f"{str(record.get('command', 'a run'))[:80]} (pid {record['pid']}, since "
            f"{str(record.get('started', '?'))[:40]})")


def check_complete(folder: str | Path, needed: tuple[str, ...] = ("front.json", "config.toml",
                                                                     "summary.json")) -> dict:
    """The manifest of a complete run folder, or a one-line UserError saying what is wrong."""
    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: a file, not a hexaplan run folder (give the folder that "
                        "plan wrote)")
    if not folder.is_dir():
        raise UserError(f"{folder}: not a hexaplan run folder (no such folder)")
    path = folder / MANIFEST
    if not path.is_file():
        busy = running_in(folder)
        if busy:
            raise UserError(f"{folder}: is in use by {busy}, which has not finished writing it; "
                            "wait for it to finish")
        missing = [n for n in needed if not (folder / n).is_file()]
        # a plan keeps an earlier run's config.toml as it starts (clear_run's keep): a folder
        # with nothing else of a run is still an interrupted plan's, or no run's
        if not any((folder / n).exists() for n in needed if n != "config.toml"):
            if (folder / "batch.csv").is_file():
                raise UserError(f"{folder}: a batch folder, not a run folder: each task's run "
                                f"folder is {folder}/ID (the ids are in {folder}/batch.csv)")
            if any(folder.glob("checkpoint.bin")) or any(folder.glob("stages/*/checkpoint.bin")):
                command = "batch" if (folder.parent / "batch.csv").is_file() else "plan"
                raise UserError(f"{folder}: an interrupted {command} (a checkpoint, no front yet): "
                                f"the same hexaplan {command} command with --resume finishes it")
            raise UserError(f"{folder}: not a hexaplan run folder (front.json, config.toml and "
                            "summary.json are missing)")
        tail = f"; missing: {', '.join(missing)}" if missing else ""
        raise UserError(f"{folder}: the run folder is incomplete (no {MANIFEST}: its run was "
                        f"interrupted while writing, ran out of disk, or is still running){tail}")
    manifest = read_json(path)
    files = manifest.get("files") if isinstance(manifest, dict) else None
    if not isinstance(files, dict) or manifest.get("complete") is not True:
        raise UserError(f"{path}: not a hexaplan manifest" if not isinstance(files, dict) else
                        f"{path}: says the run folder is not complete")
    outside = [str(n) for n in files if Path(str(n)).is_absolute() or ".." in Path(str(n)).parts]
    if outside:
        # a manifest lists its own folder's files: one naming /etc/hostname had it read
        raise UserError(f"{path}: not a hexaplan manifest: it lists {outside[0][:80]}, outside "
                        "its folder")
    bad = []
    for name, entry in files.items():
        p = folder / name
        if not p.is_file():
            bad.append(f"{name} is missing")
        elif not isinstance(entry, dict) or p.stat().st_size != entry.get("bytes"):
            bad.append(f"{name} has changed")
        elif entry["bytes"] <= DIGEST_CHECKED and entry.get("sha256") != _digest(p):
            # an edit that keeps the length (a digit changed in front.csv) steered select
            bad.append(f"{name} has changed")
    if bad:
        raise UserError(f"{folder}: the run folder is incomplete or was changed: "
                        + "; ".join(bad[:4]) + ("; ..." if len(bad) > 4 else ""))
    return manifest
